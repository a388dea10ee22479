"""IK speed: the closed-form UR solver beside pinocchio damped least squares (the plain way).

Single thread; CPU time of this process (``time.process_time``, the machine is shared);
medians of repeated runs. Closed form: all 8 branches, then joint limits, 2π equivalents
and ranking by distance to the seed (numba kernels; the first call of a fresh process
loads them from numba's cache). DLS: pinocchio FK + Jacobian iterations to 1e-10,
warm (started 0.05 rad from the answer) and cold (started at home), one solution.

    .venv/bin/python benchmarks/ik.py
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from planner.cell import load_cell  # noqa: E402
from planner.ik import ik, ik_batch, ik_numeric, ur_ik_dh, ur_params  # noqa: E402
from planner.robot import load_robot  # noqa: E402


def per_call_us(fn, items, repeat: int = 5) -> float:
    """Median over ``repeat`` runs of the mean CPU time of ``fn(item)``, µs."""
    runs = []
    for _ in range(repeat):
        t = time.process_time()
        for x in items:
            fn(x)
        runs.append((time.process_time() - t) / len(items) * 1e6)
    return statistics.median(runs)


def row(label: str, ours: float, plain: float, plain_label: str) -> None:
    print(f"  {label:<44} {ours:9.2f} µs   {plain_label:<26} {plain:9.1f} µs   "
          f"ratio {plain / ours:7.1f}×")


def main() -> int:
    robot = load_robot(load_cell("ur5_bin"))
    rng = np.random.default_rng(0)
    qs = rng.uniform(-np.pi, np.pi, (2000, 6))
    qs[:, 2] = rng.uniform(-3.0, 3.0, 2000)
    Ts = np.array([robot.fk_tcp(q, 0) for q in qs])
    p = ur_params(robot)
    L = p.C_base_inv @ np.linalg.inv(robot.T_world_base)
    R = np.linalg.inv(robot.T_flange_tcp(0)) @ p.C_flange_inv
    Td = [L @ T @ R for T in Ts]
    Tb = [np.linalg.inv(robot.T_world_base) @ T @ np.linalg.inv(robot.T_flange_tcp(0)) for T in Ts]

    # the plain way: pinocchio DLS, one solution
    few = list(range(100))
    warm = per_call_us(lambda i: ik_numeric(robot, Tb[i], qs[i] + 0.05, 1, starts=1), few, 3)
    cold = per_call_us(lambda i: ik_numeric(robot, Tb[i], robot.home, 1, starts=1), few, 3)
    conv = sum(bool(ik_numeric(robot, Tb[i], robot.home, 1, starts=1)) for i in few)

    raw = per_call_us(lambda T: ur_ik_dh(T, p), Td)
    ik(robot, Ts[0], 0)
    ik_batch(robot, Ts[:2], 0)  # load the compiled kernels before timing
    full = per_call_us(lambda T: ik(robot, T, 0), Ts)
    runs = []
    for _ in range(7):
        t = time.process_time()
        ik_batch(robot, Ts, 0)
        runs.append((time.process_time() - t) / len(Ts) * 1e6)
    batch = statistics.median(runs)

    print("UR5 inverse kinematics (closed form: all 8 branches; DLS: one solution)")
    row("closed form in plain Python, 8 branches only", raw, warm, "pinocchio DLS warm")
    row("ik(): compiled, + limits, 2π, ranking", full, warm, "pinocchio DLS warm")
    row("ik_batch(): 2000 poses, per pose", batch, warm, "pinocchio DLS warm")
    row("closed form, batched, per pose", batch, cold, "pinocchio DLS cold")
    print(f"  (cold DLS from home converged on {conv}/100 poses; the closed form finds every "
          "branch of every pose)")
    print(f"  targets: ≤ 15 µs single (ik() {full:.1f}), ≤ 5 µs batched ({batch:.2f}); "
          "numba kernels, compiled once and cached on disk")

    panda = load_robot(load_cell("panda_table"))
    pq = rng.uniform(panda.lower, panda.upper, (20, 7))
    PT = [panda.fk_tcp(q, 0) for q in pq]
    one = per_call_us(lambda i: ik(panda, PT[i], 0, seed=pq[i] + 0.05, max_solutions=1),
                      range(20), 3)
    multi = per_call_us(lambda i: ik(panda, PT[i], 0, seed=pq[i] + 0.05), range(20), 1)
    print("Panda (7-DoF) numeric IK (DLS, multi-start)")
    print(f"  seeded near the answer, 1 solution: {one / 1e3:8.2f} ms")
    print(f"  up to 8 distinct solutions (12 starts): {multi / 1e3:8.2f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
