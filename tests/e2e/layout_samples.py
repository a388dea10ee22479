"""Lay out the shipped sample programs with the editor's auto-layout (its "Layout" button).

    .venv/bin/python -m tests.e2e.layout_samples [FILE.json ...]

Only the editor-only ``position`` of each node changes; everything else in a file is kept as it
is. The positions come from the editor's own layout code (web/src/layout.ts, bundled for Node by
``npm run layout-positions``), with the node catalog of the interpreter for the ports.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
WEB = ROOT / "web"
BUNDLE = WEB / "node_modules" / ".cache" / "layout-positions" / "layout-positions.mjs"


def positions(catalog: Path, program: Path) -> dict[str, dict[str, list[int]]]:
    """Auto-layout positions of one program file: {routine: {node id: [x, y]}}."""
    out = subprocess.run(["node", str(BUNDLE), str(catalog), str(program)], check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out)[str(program)]


def apply(path: Path, pos: dict[str, dict[str, list[int]]]) -> bool:
    """Write the positions into the file (read afresh); True when it changed."""
    text = path.read_text()
    doc = json.loads(text)
    for r in doc["routines"]:
        for n in r["nodes"]:
            p = pos.get(r["name"], {}).get(n["id"])
            if p is None:
                raise SystemExit(f"{path}: routine {r['name']} node {n['id']} changed meanwhile; "
                                 "run again")
            n["position"] = list(p)
    new = json.dumps(doc, indent=2) + "\n"
    if new == text:
        return False
    path.write_text(new)
    return True


def main(argv: list[str] | None = None) -> int:
    """Lay out the given files (default: every shipped sample); returns the exit code."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="*", type=Path)
    args = ap.parse_args(argv)
    files = args.files or sorted((ROOT / "samples" / "programs").glob("*.json"))
    subprocess.run(["npm", "run", "--silent", "layout-positions"], cwd=WEB, check=True,
                   stdout=subprocess.DEVNULL)
    sys.path.insert(0, str(ROOT))
    from interpreter.registry import catalog

    with tempfile.TemporaryDirectory() as tmp:
        cat = Path(tmp) / "catalog.json"
        cat.write_text(json.dumps(catalog()))
        for f in files:
            changed = apply(f, positions(cat, f.resolve()))
            print(f"{f.name}: {'laid out' if changed else 'unchanged'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
