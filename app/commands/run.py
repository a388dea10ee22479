"""``kilobot run PROGRAM [--scene SCENE] [--seed N] [--time-scale X] [--no-preplan]
[--max-steps N] [--fault NODE:KIND[:TIMES]]... [--json]``: run a program against the
simulated services (``--fault``: interpreter.faults, e.g. ``--fault pick:plan_failure:2``).

Exit 0 when the run finished, 1 when it failed or the program has errors,
2 when the file cannot be read as JSON (docs/language.md §8).
"""

from __future__ import annotations

import asyncio
import json
import sys

from interpreter.compiler import compile_file
from interpreter.program import ProgramError


def _positive_int(text: str) -> int:
    import argparse

    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError("must be at least 1")
    return v


def _scale(text: str) -> float:
    import argparse

    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not v >= 0:
        raise argparse.ArgumentTypeError("must be >= 0")
    return v


def _not_started(code: str, routine: str | None, node: str | None, message: str,
                 variables: dict) -> dict:
    """The run result of docs/language.md §8 for a run that never started (diagnostics: stderr)."""
    return {"status": "failed",
            "error": {"code": code, "routine": routine, "node": node, "message": message},
            "steps": 0, "wall_s": 0.0, "plans": [],
            "robot": {"motion_s": 0.0, "trajectories": 0},
            "objects": {"picked": 0, "placed": 0}, "variables": variables, "safe_state": [],
            "faults": [], "exception_paths": {"taken": [], "untaken": []}}


def register(sub) -> None:
    p = sub.add_parser("run", help="run a program against the simulated services")
    p.add_argument("program", help="program file (JSON)")
    p.add_argument("--scene", help="scene name or file (default: the cell's first scene)")
    p.add_argument("--seed", type=int, default=None, help="random seed of the scene")
    p.add_argument("--time-scale", type=_scale, default=1.0, dest="time_scale",
                   help="wall seconds per simulated second (0: as fast as possible)")
    p.add_argument("--no-preplan", action="store_true", help="do not plan ahead")
    p.add_argument("--max-steps", type=_positive_int, default=None, dest="max_steps",
                   help="fail the run after this many steps")
    p.add_argument("--fault", action="append", type=_fault, default=[], dest="faults",
                   metavar="NODE:KIND[:TIMES]",
                   help="inject a fault: KIND is plan_failure, error, timeout or drop; NODE a "
                        "node id (or a service id, for error and timeout); repeatable")
    p.add_argument("--json", action="store_true", help="print the run result as JSON")
    p.set_defaults(func=run)


def _fault(text: str):
    import argparse

    from interpreter.faults import FaultError, parse_fault

    try:
        return parse_fault(text)
    except FaultError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def run(args) -> int:
    try:
        compiled = compile_file(args.program)
    except ProgramError as e:
        if args.json:
            print(json.dumps(_not_started("E_FORMAT", None, None, str(e), {}), indent=2))
        print(str(e), file=sys.stderr)
        return 2
    if not compiled.ok:
        if args.json:
            err = compiled.errors[0]
            src = compiled.source if isinstance(compiled.source, dict) else {}
            given = src.get("variables")
            user: dict = given if isinstance(given, dict) else {}
            print(json.dumps(_not_started(
                "E_COMPILE", err.routine, err.node,
                f"{len(compiled.errors)} compile error(s); first: {err}", user), indent=2))
        for d in compiled.diagnostics:
            print(f"{args.program}: {d}", file=sys.stderr)
        return 1
    from app.runner import Run

    assert compiled.program is not None  # compiled.ok
    program = compiled.program

    from interpreter.faults import FaultError, Faults

    async def go() -> dict:
        r = Run(program, scene=args.scene, seed=args.seed, time_scale=args.time_scale,
                preplan=not args.no_preplan, max_steps=args.max_steps, faults=args.faults)
        await r.start()
        return await r.wait()

    try:
        Faults(args.faults, program)  # a fault that names no node: refused before running
    except FaultError as e:
        if args.json:
            print(json.dumps(_not_started("E_FAULT", None, None, str(e), {}), indent=2))
        print(f"{args.program}: {e}", file=sys.stderr)
        return 1

    try:
        result = asyncio.run(go())
    except KeyboardInterrupt:
        return 1
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        err = result["error"]
        print(f"{result['status']} after {result['steps']} steps in {result['wall_s']:.3f} s"
              + (f": {err['code']} at {err['routine']}/{err['node']}: {err['message']}"
                 if err else ""))
        for k, v in result["variables"].items():
            print(f"  {k} = {json.dumps(v)}")
    return 0 if result["status"] == "finished" else 1
