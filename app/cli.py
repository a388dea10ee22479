"""The ``kilobot`` command.

Each subcommand is one module in :mod:`app.commands` exposing
``register(subparsers)``, which adds its parser and sets ``func`` (a callable
taking the parsed arguments and returning the exit code).
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

import app.commands


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand of :mod:`app.commands`."""
    parser = argparse.ArgumentParser(
        prog="kilobot", description="KiloBot IDE: build, check, run and serve robot programs."
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(app.commands.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"app.commands.{info.name}")
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
