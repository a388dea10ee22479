"""IK speed and solution counts: closed-form UR and compiled numeric IK beside the
pinocchio damped least squares the planner used before (plain Python, kept here as the
reference).

Single thread; CPU time of this process (``time.process_time``, the machine is shared);
medians of repeated runs. Closed form: all 8 branches, then joint limits, 2π equivalents
and ranking by distance to the seed (numba kernels; the first call of a fresh process
loads them from numba's cache). Numeric: the compiled multi-start DLS of
:func:`planner.ik.ik_numeric` (32 starts of ≤ 40 iterations, stopping at 8 solutions).
Reference DLS: pinocchio FK + Jacobian iterations to 1e-10 in Python, 12 starts of ≤ 100
iterations. Solutions are counted as distinct when they differ by at least
``NUMERIC_DISTINCT`` in some joint (up to whole turns), for every solver alike.

Robots: the bundled UR5; a UR3 from example-robot-data's URDF; a UR5e URDF written the
way ROS2 ur_description lays it out (base_link_inertia, rpy-rotated joint origins,
mounted upside down); the Panda; the xArm7 from its URDF.

    .venv/bin/python benchmarks/ik.py
"""

from __future__ import annotations

import math
import statistics
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from planner.cell import load_cell  # noqa: E402
from planner.ik import (  # noqa: E402
    NUMERIC_DISTINCT,
    ik,
    ik_batch,
    ik_numeric,
    nearest_equivalents,
    ur_ik_dh,
    ur_params,
)
from planner.robot import load_robot  # noqa: E402
from tests.planner.test_ik_urdf import E_SERIES, ROBOTS, ros2_ur_urdf, write_cell  # noqa: E402


def dls_reference(robot, T_base_flange: np.ndarray, seed: np.ndarray, max_solutions: int = 8,
                  starts: int = 12, iterations: int = 100, tol: float = 1e-10,
                  rng_seed: int = 0) -> list[np.ndarray]:
    """The plain-Python pinocchio DLS multi-start IK (the seed, home, then random starts)."""
    m = robot.model
    data = m.createData()
    fid = robot._flange_id
    target = pin.SE3(np.asarray(T_base_flange, dtype=float))
    rng = np.random.default_rng(rng_seed)
    lo, hi = robot.lower, robot.upper
    found: list[np.ndarray] = []
    for k in range(starts):
        q = np.clip(seed, lo, hi) if k == 0 else robot.home.copy() if k == 1 else rng.uniform(lo, hi)
        for _ in range(iterations):
            pin.forwardKinematics(m, data, q)
            iMd = pin.updateFramePlacement(m, data, fid).actInv(target)
            err = pin.log6(iMd).vector
            if np.linalg.norm(err) < tol:
                break
            J = pin.computeFrameJacobian(m, data, q, fid, pin.ReferenceFrame.LOCAL)
            J = -pin.Jlog6(iMd.inverse()) @ J
            lam = 1e-6 + 1e-2 * min(1.0, float(np.linalg.norm(err)))
            dq = -J.T @ np.linalg.solve(J @ J.T + lam * lam * np.eye(6), err)
            step = np.abs(dq).max()
            if step > 0.5:
                dq *= 0.5 / step
            q = np.clip(q + dq, lo, hi)
        else:
            pin.forwardKinematics(m, data, q)
            cur = pin.updateFramePlacement(m, data, fid)
            if np.linalg.norm(pin.log6(cur.actInv(target)).vector) >= tol:
                continue
        found.append(q.copy())
        if len(found) >= max_solutions:
            break
    if not found:
        return []
    Q, valid = nearest_equivalents(robot, np.array(found), seed)
    Q = Q[valid]
    Q = Q[np.argsort(np.linalg.norm(Q - seed, axis=1), kind="stable")]
    return distinct(Q)


def distinct(sols) -> list[np.ndarray]:
    """Solutions at least NUMERIC_DISTINCT apart (up to whole turns), in order."""
    out: list[np.ndarray] = []
    for s in sols:
        if all(np.abs((s - o + math.pi) % (2 * math.pi) - math.pi).max() >= NUMERIC_DISTINCT
               for o in out):
            out.append(s)
    return out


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


def ur5_details(robot) -> None:
    """The closed form's layers on the UR5 beside one-solution DLS (warm and cold)."""
    rng = np.random.default_rng(0)
    qs = rng.uniform(-np.pi, np.pi, (2000, 6))
    qs[:, 2] = rng.uniform(-3.0, 3.0, 2000)
    Ts = np.array([robot.fk_tcp(q, 0) for q in qs])
    p = ur_params(robot)
    L = p.C_base_inv @ np.linalg.inv(robot.T_world_base)
    R = np.linalg.inv(robot.T_flange_tcp(0)) @ p.C_flange_inv
    Td = [L @ T @ R for T in Ts]
    Tb = [np.linalg.inv(robot.T_world_base) @ T @ np.linalg.inv(robot.T_flange_tcp(0)) for T in Ts]

    few = list(range(100))
    warm = per_call_us(lambda i: dls_reference(robot, Tb[i], qs[i] + 0.05, 1, starts=1), few, 3)
    cold = per_call_us(lambda i: dls_reference(robot, Tb[i], robot.home, 1, starts=1), few, 3)
    conv = sum(bool(dls_reference(robot, Tb[i], robot.home, 1, starts=1)) for i in few)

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


def robots(tmp: Path) -> list[tuple[str, object]]:
    home6 = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # cells without an SRDF: computed collision pairs
        ur3 = load_robot(load_cell(write_cell(
            tmp, ROBOTS / "ur_description/urdf/ur3_robot.urdf", "tool0", home6,
            package_dirs=[ROBOTS.parent], name="ur3")))
        ur5e = load_robot(load_cell(write_cell(
            tmp, ros2_ur_urdf(E_SERIES["ur5e"], "ur5e"), "tool0", home6, name="ur5e",
            base_pose={"position": [0.0, 0.0, 2.0], "orientation": [0.0, 1.0, 0.0, 0.0]})))
        xarm7 = load_robot(load_cell(write_cell(
            tmp, ROBOTS / "xarm_description/urdf/xarm7.urdf", "link_eef",
            [0.0, 0.0, 0.0, 0.5, 0.0, 0.5, 0.0], package_dirs=[ROBOTS.parent],
            srdf=ROBOTS / "xarm_description/srdf/xarm7.srdf", name="xarm7")))
    return [
        ("UR5 (bundled)", load_robot(load_cell("ur5_bin"))),
        ("UR3 (ur3_robot.urdf)", ur3),
        ("UR5e (ROS2-style URDF)", ur5e),
        ("Panda (7-DoF)", load_robot(load_cell("panda_table"))),
        ("xArm7 (xarm7.urdf)", xarm7),
    ]


def compare(label: str, robot, n_ours: int = 300, n_ref: int = 20) -> None:
    """Per-pose time and mean distinct solutions: ik() / ik_batch() / numeric / reference."""
    rng = np.random.default_rng(1)
    lo, hi = np.maximum(robot.lower, -math.pi), np.minimum(robot.upper, math.pi)
    qs = rng.uniform(lo, hi, (n_ours, robot.dof))
    Ts = np.array([robot.fk_tcp(q, 0) for q in qs])
    Tb = np.linalg.inv(robot.T_world_base) @ Ts @ np.linalg.inv(robot.T_flange_tcp(0))
    ik(robot, Ts[0], 0)
    ik_batch(robot, Ts[:2], 0)
    ik_numeric(robot, Tb[0], robot.home)
    single = per_call_us(lambda T: ik(robot, T, 0), Ts, 3)
    t = time.process_time()
    ik_batch(robot, Ts, 0)
    batch = (time.process_time() - t) / n_ours * 1e6
    sols = [len(distinct(ik(robot, T, 0))) for T in Ts]
    num = per_call_us(lambda T: ik_numeric(robot, T, robot.home), Tb, 1)
    num_sols = [len(distinct(ik_numeric(robot, T, robot.home))) for T in Tb]
    t = time.process_time()
    ref_sols = [len(dls_reference(robot, T, robot.home)) for T in Tb[:n_ref]]
    ref = (time.process_time() - t) / n_ref * 1e6
    solver = "closed form" if robot.kind == "ur" else "numeric"
    print(f"  {label:<24} {robot.kind:<8} {solver:<12} {single:10.1f} µs {batch:10.1f} µs "
          f"{np.mean(sols):5.2f} (min {min(sols)}) | numeric {num / 1e3:6.2f} ms "
          f"{np.mean(num_sols):5.2f} (min {min(num_sols)}) | reference DLS {ref / 1e3:7.1f} ms "
          f"{np.mean(ref_sols):5.2f} | ×{ref / single:,.0f}")


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        arms = robots(Path(tmp))
        ur5_details(arms[0][1])
        print()
        print("IK per pose from home, up to 8 solutions: kind detected, the solver ik() uses, "
              "its time single and batched (CPU),")
        print("mean (min) distinct solutions; the compiled numeric IK on the same poses; the "
              "reference DLS on 20 of them; speed-up of ik() over it")
        for label, robot in arms:
            compare(label, robot)
        print("  targets: non-UR arms ≤ 5 ms per pose with ≥ 4 distinct solutions on a 7-DoF arm, "
              "≥ 20× the reference DLS")
    return 0


if __name__ == "__main__":
    sys.exit(main())
