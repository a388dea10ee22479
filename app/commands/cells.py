"""``kilobot cells [CELL] [--json] [--write-srdf OUT]``: list the cells, or check one.

Without ``CELL``: every cell file on the search path (name, robot, tools). With
``CELL``: that cell is loaded as a run loads it (robot, meshes, flange, home,
limits, self-collision pairs, tool meshes) and every problem is printed, naming
the file and the field. Exit 0 when all is well, 1 when there are problems.
"""

from __future__ import annotations

import json
import os
import sys
import warnings
from pathlib import Path

from planner.acm import ComputedPairsWarning
from planner.cell import Cell, CellError, duplicate_of, load_cell, sample_files
from planner.robot import check_cell, urdf_collision_matrix


def register(sub) -> None:
    p = sub.add_parser("cells", help="list the cells (name, robot, source, tools), or check one cell")
    p.add_argument("cell", nargs="?",
                   help="check one cell (name or path): load its robot, meshes and tools")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--write-srdf", metavar="OUT",
                   help="with CELL: write the self-collision pairs computed from the robot's "
                        "meshes to OUT as an SRDF, to review and set as robot.srdf")
    p.set_defaults(func=run)


def checked(cell: Cell) -> tuple[list[str], list[str]]:
    """``(problems, warnings)`` of loading ``cell``'s robot and tools
    (:func:`planner.robot.check_cell`); the warnings say when self-collision pairs were
    computed rather than read from an SRDF."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ComputedPairsWarning)
        problems = check_cell(cell)
    notes = []
    for w in caught:
        if issubclass(w.category, ComputedPairsWarning):
            notes.append(str(w.message))
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return problems, notes


def _write_srdf(cell: Cell, out: str) -> tuple[str | None, str | None]:
    """Write the computed pairs of ``cell``'s URDF to ``out``: ``(message, problem)``."""
    try:
        m = urdf_collision_matrix(cell)
    except CellError as e:
        return None, str(e).splitlines()[0]
    path = Path(out)
    try:
        path.write_text(m.srdf(), encoding="utf-8")
    except OSError as e:
        return None, f"{out}: cannot write: {e.strerror}"
    base = Path(cell.source).resolve().parent if cell.source else Path.cwd()
    rel = os.path.relpath(path.resolve(), base)
    return (f"wrote {len(m.disabled)} disabled pairs to {out} ({m.summary()}); to use them, "
            f"set `srdf: {rel}` in the robot section of {cell.source or 'the cell'}"), None


def run(args) -> int:
    if args.write_srdf and not args.cell:
        print("--write-srdf needs a CELL", file=sys.stderr)
        return 2
    rows, errors, notes, done = [], [], [], []
    files = sample_files("cells")
    if args.cell:
        found = [f for f in files if f.name == args.cell]
        entries: list[tuple[str, str]] = [(args.cell, found[0].source if found else "file")]
    else:
        entries = []
        for f in files:
            dup = duplicate_of(f, files)
            if dup:
                errors.append(f"{f.path}: {dup}")
            else:
                entries.append((str(f.path), f.source))
    for p, source in entries:
        try:
            c = load_cell(p)
        except CellError as e:
            errors.append(str(e))
            continue
        if args.cell:
            problems, warned = checked(c)
            errors += problems
            notes += warned
            if args.write_srdf:
                message, problem = _write_srdf(c, args.write_srdf)
                done += [message] if message else []
                errors += [problem] if problem else []
        rows.append({
            "name": c.name,
            "robot": c.robot.model or c.robot.urdf,
            "tools": [{"name": t.name, "kind": t.kind} for t in c.tools],
            "devices": [d.id for d in c.devices],
            "description": c.description,
            "file": c.source,
            "source": source,
        })
    if args.json:
        out = {"cells": rows, "errors": errors, "warnings": notes}
        if args.write_srdf:
            out["wrote"] = done
        print(json.dumps(out, indent=2))
    else:
        width = max([10] + [len(r["source"]) for r in rows])
        for r in rows:
            tools = ", ".join(f"{t['name']} ({t['kind']})" for t in r["tools"])
            robot = Path(r["robot"]).name if r["robot"] else "?"
            print(f"{r['name']:<22} {robot:<16} {r['source']:<{width}} {tools}")
        for m in done:
            print(m)
        for n in notes:
            print(f"warning: {n}", file=sys.stderr)
        for e in errors:
            print(e, file=sys.stderr)
    return 1 if errors else 0
