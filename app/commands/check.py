"""``kilobot check PROGRAM [--json]``: compile a program and report its diagnostics.

Exit 0 when there is no error, 1 when there are errors, 2 when the file cannot
be read as JSON (LANGUAGE.md §8).
"""

from __future__ import annotations

import json
import sys

from interpreter.compiler import compile_file
from interpreter.program import ProgramError


def register(sub) -> None:
    p = sub.add_parser("check", help="compile a program and list its problems")
    p.add_argument("program", help="program file (JSON)")
    p.add_argument("--json", action="store_true", help='print {"ok": bool, "diagnostics": [...]}')
    p.set_defaults(func=run)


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
    if args.json:
        print(json.dumps(result.to_json(), indent=2))
    else:
        for d in result.diagnostics:
            print(f"{args.program}: {d}")
        n_err = len(result.errors)
        n_warn = len(result.diagnostics) - n_err
        print(f"{args.program}: {'ok' if result.ok else 'errors'} "
              f"({n_err} error(s), {n_warn} warning(s))")
    return 0 if result.ok else 1
