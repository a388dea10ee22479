"""``kilobot bench``: the motion benchmark on a problem file, and the benchmark scripts.

* ``kilobot bench motion PROBLEMS.json [--json]`` plans every problem of the file
  (format in :mod:`planner.bench_motion`), re-checks each returned path on the meshes
  and prints per problem ``solved``, ``planning_s``, path length and waypoints, plus
  medians. ``--json`` prints one document instead.
* ``kilobot bench NAME`` runs ``benchmarks/NAME.py``; ``kilobot bench all`` runs them all.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parent.parent.parent / "benchmarks"


def register(sub) -> None:
    p = sub.add_parser(
        "bench",
        help="run benchmarks: `bench motion PROBLEMS.json`, `bench NAME` or `bench all`",
        description="`motion PROBLEMS.json`: plan a problem file; `NAME`: run "
        "benchmarks/NAME.py; `all`: every benchmark script.",
    )
    p.add_argument("target", help="`motion`, a benchmark script name, or `all`")
    p.add_argument("problems", nargs="?", help="problem file (JSON) for `motion`")
    p.add_argument("--json", action="store_true", help="print one JSON document (motion)")
    p.add_argument("--check", choices=["mesh", "certificate", "none"], default="mesh",
                   help="re-check of each path (motion): `mesh` contact check on the meshes "
                   "(default), `certificate` coal distances with the margin (slow), `none`")
    p.set_defaults(func=run)


def scripts() -> list[str]:
    """Names of the benchmark scripts (``benchmarks/*.py``)."""
    return sorted(f.stem for f in BENCHMARKS.glob("*.py") if not f.name.startswith("_"))


def run(args) -> int:
    if args.target == "motion" and args.problems:
        return _motion(args)
    if args.problems:
        print(f"bench {args.target}: takes no problem file (only `bench motion` does)",
              file=sys.stderr)
        return 2
    names = scripts() if args.target == "all" else [args.target]
    for name in names:
        script = BENCHMARKS / f"{name}.py"
        if not script.exists():
            print(f"bench: no benchmark {name!r}; known: {', '.join(scripts()) or 'none'}",
                  file=sys.stderr)
            return 2
        print(f"== {name}", flush=True)
        rc = subprocess.call([sys.executable, str(script)], cwd=BENCHMARKS.parent)
        if rc:
            print(f"bench: {name} failed (exit {rc})", file=sys.stderr)
            return rc
    return 0


def _motion(args) -> int:
    from planner.bench_motion import run_problems, summary
    from planner.cell import CellError

    path = Path(args.problems)
    if not path.exists():
        print(f"bench motion: no such file: {path}", file=sys.stderr)
        return 2

    def show(r) -> None:
        if args.json:
            return
        length = f"{r.path_length:7.3f} rad" if r.path_length is not None else "      — rad"
        wp = f"{r.waypoints:3d}" if r.waypoints is not None else "  —"
        extra = f"  ({r.method})" if r.method else ""
        if not r.solved and r.reason:
            extra += f"  {r.reason}"
        print(f"{r.name:<12} {'solved' if r.solved else 'FAILED':<7} "
              f"{r.planning_s * 1e3:9.3f} ms  {length}  {wp} waypoints{extra}", flush=True)

    try:
        results = run_problems(path, certify=args.check, progress=show)
    except CellError as e:
        print(f"bench motion: {e}", file=sys.stderr)
        return 2
    doc = summary(results)
    if args.json:
        print(json.dumps(doc, indent=2))
        return 0
    solved = [r for r in results if r.solved]
    print(f"solved {doc['solved']}/{len(results)}; median planning "
          f"{doc['median_planning_s'] * 1e3:.3f} ms", end="")
    if solved:
        lengths = [r.path_length for r in solved if r.path_length is not None]
        waypoints = [r.waypoints for r in solved if r.waypoints is not None]
        print(f"; median path length {statistics.median(lengths):.3f} rad"
              f", median waypoints {statistics.median(waypoints):g}")
    else:
        print()
    return 0
