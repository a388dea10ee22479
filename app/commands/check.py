"""``kilobot check PROGRAM [--json]``: compile a program and report its diagnostics.

Besides the compiler's diagnostics, the program's cell is loaded as a run loads it
(robot, meshes, flange, home, limits, tools): each problem is an ``E_CELL`` error
naming the cell file and field, and self-collision pairs computed for want of an
SRDF are a ``W_CELL`` warning.

Exit 0 when there is no error, 1 when there are errors, 2 when the file cannot
be read as JSON (docs/language.md §8).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from app.commands.cells import checked
from interpreter.compiler import CompileResult, Diagnostic, compile_file
from interpreter.program import ProgramError
from planner.cell import Cell, CellError, load_cell


def register(sub) -> None:
    p = sub.add_parser("check", help="compile a program and list its problems")
    p.add_argument("program", help="program file (JSON)")
    p.add_argument("--json", action="store_true", help='print {"ok": bool, "diagnostics": [...]}')
    p.set_defaults(func=run)


def _program_cell(result: CompileResult, program: str) -> Cell | None:
    """The cell the program names, when the compiler could load it."""
    if result.program is not None:
        return result.program.cell
    ref = result.source.get("cell") if isinstance(result.source, dict) else None
    if not isinstance(ref, str) or not ref or any(
            d.code == "E_UNKNOWN_CELL" for d in result.diagnostics):
        return None
    # The compiler stopped before building: resolve the name as it does.
    cand = Path(program).parent / ref
    try:
        return load_cell(cand if ("/" in ref or ref.endswith((".yaml", ".json")))
                         and cand.exists() else ref)
    except CellError:
        return None


def run(args) -> int:
    try:
        result = compile_file(args.program)
    except ProgramError as e:
        if args.json:
            # Exactly {"ok", "diagnostics"} (§8): the reason is an E_FORMAT diagnostic.
            d = {"severity": "error", "code": "E_FORMAT", "routine": None, "node": None,
                 "port": None, "message": str(e)}
            print(json.dumps({"ok": False, "diagnostics": [d]}, indent=2))
        else:
            print(str(e), file=sys.stderr)
        return 2
    cell = _program_cell(result, args.program)
    if cell is not None:
        problems, notes = checked(cell)
        result.diagnostics += [Diagnostic(severity="error", code="E_CELL", message=p)
                               for p in problems]
        result.diagnostics += [Diagnostic(severity="warning", code="W_CELL", message=n)
                               for n in notes]
    if args.json:
        print(json.dumps(result.to_json(), indent=2))
    else:
        for diag in result.diagnostics:
            print(f"{args.program}: {diag}")
        n_err = len(result.errors)
        n_warn = len(result.diagnostics) - n_err
        print(f"{args.program}: {'ok' if result.ok else 'errors'} "
              f"({n_err} error(s), {n_warn} warning(s))")
    return 0 if result.ok else 1
