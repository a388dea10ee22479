"""Narrow-space motion planning, per robot, beside the plain way in the same run.

Problem files ``benchmarks/problems/narrow_*.json`` (written by ``make_narrow.py``:
shelf, cage, box, table-top and under-table families, starts and goals at picks near
the obstacles, robots given only as URDF + SRDF). For each file:

* ours — :func:`planner.motion.plan_motion` (kind ``planned``, 1 s budget), every path
  re-checked on the meshes before it counts (as in ``benchmarks/motion.py``);
* plain — OMPL RRTConnect with a Python validity callback on the meshes, 1 s;
* long — for the problems neither solved, ours again with 10 s: a problem counts as
  *solvable* when the plain way or either of our runs solved it.

CPU time of this process (the machine is shared); medians.

    .venv/bin/python benchmarks/narrow.py [--plain N] [FILE ...]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from motion import ours, plain  # noqa: E402

from planner.bench_motion import (  # noqa: E402
    _obstacles,
    load_problems,
    mesh_recheck,
    prepare_world,
    problem_robot,
)
from planner.collision import CollisionWorld  # noqa: E402
from planner.motion import TrajectoryConfig, plan_motion  # noqa: E402

FILES = sorted((ROOT / "benchmarks" / "problems").glob("narrow_*.json"))


def run_file(path: Path, n_plain: int) -> dict:
    pf = load_problems(path)
    robot = problem_robot(pf, path)
    problems = pf.problems
    worlds = [CollisionWorld(robot, obstacles=_obstacles(p)) for p in problems]
    for w in worlds:
        prepare_world(w)
    rows = ours(robot, problems, worlds)
    k = min(n_plain, len(problems))
    base = plain(robot, problems[:k], worlds[:k]) if k else []
    solvable = [r["ok"] or (i < k and base[i]["ok"]) for i, r in enumerate(rows)]
    long_ok = 0
    cfg = TrajectoryConfig(kind="planned", max_planning_s=10.0)
    for i, p in enumerate(problems):
        if solvable[i]:
            continue
        res = plan_motion(worlds[i], robot, np.array(p.start), np.array(p.goal), cfg, seed=i)
        if res.ok and mesh_recheck(worlds[i], res.path, 0.005)[0]:
            solvable[i] = True
            long_ok += 1
    n_solvable = sum(solvable)
    ok = [r for r in rows if r["ok"]]
    fams: dict[str, list[bool]] = {}
    for p, r in zip(problems, rows, strict=True):
        fams.setdefault(p.name.rsplit("_", 1)[0], []).append(r["ok"])
    return {
        "file": path.name, "robot": pf.robot.urdf or pf.robot.model, "dof": robot.dof,
        "n": len(problems), "solvable": n_solvable, "long_only": long_ok,
        "ours_solved": len(ok),
        "ours_median_ms": statistics.median(r["cpu"] for r in rows) * 1e3,
        "ours_p95_ms": float(np.percentile([r["cpu"] for r in rows], 95)) * 1e3,
        "ours_mesh_model": sum(r["model"] == "spheres+mesh" for r in ok),
        "plain_n": k, "plain_solved": sum(r["ok"] for r in base),
        "plain_median_ms": (statistics.median(r["plan"] + r["simplify"] for r in base) * 1e3
                            if base else None),
        "ours_median_ms_same": (statistics.median(r["cpu"] for r in rows[:k]) * 1e3
                                if k else None),
        "families": {f: f"{sum(v)}/{len(v)}" for f, v in fams.items()},
        "failures": [f"{p.name}: {r['res'].reason}" for p, r in zip(problems, rows, strict=True)
                     if not r["ok"]],
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plain", type=int, default=1000, help="problems per file for the plain way")
    ap.add_argument("files", nargs="*", type=Path, help="problem files (default: narrow_*.json)")
    args = ap.parse_args(argv)
    for path in args.files or FILES:
        t = time.time()
        r = run_file(path, args.plain)
        share = 100 * r["ours_solved"] / max(1, r["solvable"])
        print(f"{r['file']} — {r['robot']} ({r['dof']} joints), {r['n']} problems, "
              f"{r['solvable']} proven solvable ({r['long_only']} only by our 10 s run)")
        print(f"  ours:  solved {r['ours_solved']}/{r['solvable']} solvable = {share:.1f} % within "
              f"1 s; median {r['ours_median_ms']:.2f} ms CPU, p95 {r['ours_p95_ms']:.1f} ms; "
              f"{r['ours_mesh_model']} solved with the meshes where the spheres touch")
        print(f"         by family: {', '.join(f'{k} {v}' for k, v in r['families'].items())}")
        if r["plain_n"]:
            ratio = r["plain_median_ms"] / max(r["ours_median_ms_same"], 1e-9)
            print(f"  plain (first {r['plain_n']}): solved {r['plain_solved']}/{r['plain_n']} "
                  f"within 1 s; median {r['plain_median_ms']:.1f} ms vs ours "
                  f"{r['ours_median_ms_same']:.2f} ms → {ratio:.0f}×")
        for f in r["failures"]:
            print(f"  not solved: {f}")
        print(f"  ({time.time() - t:.0f} s)  target: ≥ 99 % of solvable within 1 s, "
              f"median ≤ 5 ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
