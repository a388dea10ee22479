"""Collision-check speed: the sphere model (numba) beside the plain way.

The plain way is one ``pin.computeCollisions`` call per configuration on the
URDF meshes, tool and obstacle shapes, no broadphase, the same pairs
(:class:`planner.collision.MeshModel`). Figures are medians of repeated runs,
single thread, measured in CPU time of this process (``time.process_time``):
the machine is shared, and wall-clock figures would mostly measure the others.

    .venv/bin/python benchmarks/collision.py [--quick] [--cold]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from planner.cell import BoxShape, CylinderShape, Obstacle, SphereShape, load_cell  # noqa: E402
from planner.collision import CollisionWorld  # noqa: E402
from planner.geometry import Pose  # noqa: E402
from planner.robot import load_robot  # noqa: E402


def per_call_us(fn, args_list, repeat: int = 5) -> float:
    """Median over ``repeat`` runs of the mean time of ``fn(a)`` over ``args_list``, µs."""
    runs = []
    for _ in range(repeat):
        t = time.process_time()
        for a in args_list:
            fn(a)
        runs.append((time.process_time() - t) / len(args_list) * 1e6)
    return statistics.median(runs)


def batch_rate(fn, Q, repeat: int = 5) -> float:
    """Median configurations per second of ``fn(Q)``."""
    runs = []
    for _ in range(repeat):
        t = time.process_time()
        fn(Q)
        runs.append(len(Q) / (time.process_time() - t))
    return statistics.median(runs)


def ten_obstacle_scene(robot, rng) -> list[Obstacle]:
    """The table plus 9 boxes, cylinders and spheres around the arm, none touching home."""
    obs = [o for o in robot.cell.all_obstacles() if o.name == "table"]
    while len(obs) < 10:
        r, a = rng.uniform(0.3, 0.8), rng.uniform(-np.pi, np.pi)
        pos = (r * np.cos(a), r * np.sin(a), rng.uniform(0.05, 0.8))
        kind = len(obs) % 3
        shape = (BoxShape(half_extents=tuple(rng.uniform(0.03, 0.12, 3))) if kind == 0 else
                 CylinderShape(radius=rng.uniform(0.03, 0.08), length=rng.uniform(0.1, 0.4))
                 if kind == 1 else SphereShape(radius=rng.uniform(0.04, 0.1)))
        o = Obstacle(name=f"obstacle_{len(obs)}", shape=shape, pose=Pose(position=pos))
        trial = CollisionWorld(robot, obstacles=[*obs, o])
        if trial.config_free(robot.home) and not trial.mesh_model().in_collision(robot.home):
            obs.append(o)
    return obs


def samples(robot, world, rng, n):
    """Uniform random configurations, and configurations known free (sphere model)."""
    Q = rng.uniform(robot.lower, robot.upper, (n, robot.dof))
    near = robot.home + rng.normal(0.0, 0.5, (20 * n, robot.dof))
    near = np.clip(near, robot.lower, robot.upper)
    free = near[world.configs_free(near)][:n]
    return Q, free


def free_segments(robot, world, rng, n, length=1.0):
    """Pairs of free configurations ``length`` rad apart (max joint), free in between."""
    out = []
    while len(out) < n:
        q0 = np.clip(robot.home + rng.normal(0, 0.5, robot.dof), robot.lower, robot.upper)
        d = rng.normal(0, 1, robot.dof)
        q1 = np.clip(q0 + length * d / np.abs(d).max(), robot.lower, robot.upper)
        if world.segment_free(q0, q1, 0.02):
            out.append((q0, q1))
    return out


def bench(label: str, robot, obstacles, n: int, rng) -> None:
    world = CollisionWorld(robot, obstacles=obstacles)
    mesh = world.mesh_model()
    Q, F = samples(robot, world, rng, n)
    m = max(200, n // 20)
    print(f"\n## {label}: {robot.dof}-DoF, {len(world.obstacle_names)} obstacles, "
          f"{sum(b.count for b, _, _ in world._bodies())} spheres, "
          f"{len(mesh.geom.collisionPairs)} mesh pairs; "
          f"{world.configs_free(Q).mean():.0%} of uniform samples free")
    rows = []
    for name, S in (("uniform random", Q), ("free only", F)):
        ours = per_call_us(world.config_free, list(S[:m]))
        plain = per_call_us(mesh.in_collision, list(S[:m]), repeat=3)
        rows.append((f"config check, {name}", f"{ours:8.2f} µs", f"{plain:8.1f} µs",
                     plain / ours))
    for name, S in (("uniform random", Q), ("free only", F)):
        ours = batch_rate(world.configs_free, S)
        plain = batch_rate(lambda X: [mesh.in_collision(q) for q in X], S[:m], repeat=3)
        rows.append((f"batched, {name}", f"{ours:10,.0f} /s", f"{plain:10,.0f} /s", ours / plain))
    segs = free_segments(robot, world, rng, 50)
    steps = int(np.ceil(1.0 / 0.02)) + 1
    ours = per_call_us(lambda s: world.segment_free(s[0], s[1], 0.02), segs)

    def plain_segment(s):
        for t in np.linspace(0, 1, steps):
            if mesh.in_collision(s[0] + t * (s[1] - s[0])):
                return False
        return True

    plain = per_call_us(plain_segment, segs[:10], repeat=1)
    rows.append((f"free 1 rad segment @0.02 rad ({steps} configs)", f"{ours:8.1f} µs",
                 f"{plain:8.0f} µs", plain / ours))
    path = np.stack([segs[0][0], segs[0][1]])
    world.certify(path[:1], resolution=0.005)  # warm: kernels and the mesh model's pair index
    t = time.process_time()
    cert = world.certify(path, resolution=0.005)
    cert_ms = (time.process_time() - t) * 1e3
    print(f"{'figure':<46} {'ours (spheres)':>16} {'plain (meshes)':>16} {'ratio':>8}")
    for r in rows:
        print(f"{r[0]:<46} {r[1]:>16} {r[2]:>16} {r[3]:>7.0f}×")
    print(f"mesh certificate of a 1 rad segment @0.005 rad: {cert_ms:.0f} ms "
          f"({cert.checked_configs} configs, coal distances), min clearance "
          f"{cert.min_clearance * 1000:.1f} mm, ok={cert.ok}")


COLD = """
import resource, time
t = time.process_time()
from planner.cell import load_cell
from planner.collision import CollisionWorld
from planner.robot import load_robot
robot = load_robot(load_cell("ur5_bin"))
_ = robot.collision_spheres
t_fit = time.process_time() - t
w = CollisionWorld(robot)
t = time.process_time()
w.config_free(robot.home)
w.configs_free(robot.home[None])
w.segment_free(robot.home, robot.home)
print(f"{t_fit:.1f} {time.process_time() - t:.1f}")
"""


def cold_start() -> str:
    """Sphere fit and kernel compile costs with empty caches (in a child process)."""
    import os
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "KILOBOT_CACHE": tmp, "NUMBA_CACHE_DIR": tmp}
        out = subprocess.run([sys.executable, "-c", COLD], env=env, capture_output=True,
                             text=True, cwd=Path(__file__).resolve().parent.parent, check=True)
    fit, first = out.stdout.split()
    return f"cold (empty caches): UR5 sphere fit {fit} s CPU, first checks (numba compile) {first} s CPU"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer samples")
    ap.add_argument("--cold", action="store_true",
                    help="also measure the sphere fit and kernel compile with empty caches")
    args = ap.parse_args()
    n = 20_000 if args.quick else 200_000
    rng = np.random.default_rng(0)

    t = time.process_time()
    ur5 = load_robot(load_cell("ur5_bin"))
    _ = ur5.collision_spheres
    t_fit = time.process_time() - t
    t = time.process_time()
    w = CollisionWorld(ur5)
    w.config_free(ur5.home)
    w.configs_free(ur5.home[None])
    w.segment_free(ur5.home, ur5.home)
    t_first = time.process_time() - t
    print("# Collision checks: sphere model (numba) vs pin.computeCollisions on meshes")
    print("(CPU time of this process; medians; single thread)")
    print(f"robot load + sphere model: {t_fit:.2f} s (fits are cached on disk); "
          f"first checks (cached kernels): {t_first:.2f} s")
    if args.cold:
        print(cold_start())
    bench("UR5, ur5_bin cell", ur5, None, n, rng)
    bench("UR5, 10-obstacle scene", ur5, ten_obstacle_scene(ur5, rng), n, rng)
    panda = load_robot(load_cell("panda_table"))
    bench("Panda, panda_table cell", panda, None, n, rng)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
