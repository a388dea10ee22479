"""Builders shared by the conformance tests (not a test module).

``routine("main", ["e:RoutineEntry", ("s", "SetVariable", {...}), "x:RoutineExit"],
["e.next>s", "s.next>x"])``: edges are ``from.port>to``; ``from.port!>to`` marks the
edge as an exception.
"""

from __future__ import annotations

import asyncio
import json
from pathlib import Path
from typing import Any

from interpreter.compiler import compile_program
from tests.interpreter.progs import R as routine  # compact routine notation, shared

FIXTURES = Path(__file__).parent / "fixtures"
RESULT_KEYS = {"status", "error", "steps", "wall_s", "plans", "robot", "objects", "variables",
               "safe_state",  # added by the stop policy (docs/services.md §7)
               "faults", "exception_paths"}  # faults injected, coverage (docs/language.md §8)
DIAG_KEYS = {"severity", "code", "routine", "node", "port", "message"}


def program(*routines: dict, variables: dict | None = None, cell: str = "ur5_bin") -> dict:
    """A program file value."""
    return {"format": "kilobot.program/1", "name": "conformance", "cell": cell,
            "variables": variables or {}, "routines": list(routines)}


def main(nodes: list, edges: list[str], variables: dict | None = None, **kw) -> dict:
    """A one-routine program."""
    return program(routine("main", nodes, edges), variables=variables, **kw)


def ok(prog: dict):
    """Compile, assert there is no error, return the backend program."""
    r = compile_program(prog)
    assert r.ok, [str(d) for d in r.diagnostics]
    return r.program


def diags(prog: Any) -> list:
    """Every diagnostic of a program."""
    return compile_program(prog).diagnostics


def find(prog: Any, code: str):
    """The diagnostics with ``code`` (asserting there is at least one)."""
    ds = [d for d in diags(prog) if d.code == code]
    assert ds, f"no {code} among {[str(d) for d in diags(prog)]}"
    return ds


def run(prog: dict, **options: Any) -> dict:
    """Compile and run a program against the simulated services (time scale 0)."""
    from app.runner import run_program

    options.setdefault("time_scale", 0.0)
    options.setdefault("seed", 1)
    return asyncio.run(run_program(ok(prog), **options))


def write(tmp: Path, value: Any, name: str = "p.json") -> str:
    """Write a program file and return its path."""
    p = tmp / name
    p.write_text(value if isinstance(value, str) else json.dumps(value), encoding="utf-8")
    return str(p)
