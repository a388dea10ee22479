"""``kilobot cells [--json]``: list the shipped cells, or check one cell file."""

from __future__ import annotations

import json
import sys

from planner.cell import CellError, list_cells, load_cell


def register(sub) -> None:
    p = sub.add_parser("cells", help="list the shipped cells (name, robot, tools)")
    p.add_argument("cell", nargs="?", help="check one cell (name or path) instead of listing")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    paths = [args.cell] if args.cell else list_cells()
    rows, errors = [], []
    for p in paths:
        try:
            c = load_cell(p)
        except CellError as e:
            errors.append(str(e))
            continue
        rows.append({
            "name": c.name,
            "robot": c.robot.model or c.robot.urdf,
            "tools": [{"name": t.name, "kind": t.kind} for t in c.tools],
            "devices": [d.id for d in c.devices],
            "description": c.description,
            "file": c.source,
        })
    if args.json:
        print(json.dumps({"cells": rows, "errors": errors}, indent=2))
    else:
        for r in rows:
            tools = ", ".join(f"{t['name']} ({t['kind']})" for t in r["tools"])
            print(f"{r['name']:<22} {r['robot']:<8} {tools}")
        for e in errors:
            print(e, file=sys.stderr)
    return 1 if errors else 0
