"""Subcommands of ``kilobot``: one module each, with ``register(subparsers)``."""
