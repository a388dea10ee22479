"""Write the narrow-space motion benchmark files of this folder (seeded, reproducible).

Families like MotionBenchMaker's, built around any arm given as URDF + SRDF:

* ``shelf`` — a bookshelf facing the robot (side walls, back, 3–4 boards); start and goal
  with the tool inside two different compartments, pointing in;
* ``cage`` — a cage of thin posts and bars, open at the front, on a plinth; one end inside
  the cage, the other beside it;
* ``box`` — an open box on a low table; one end deep inside the box, pointing down, the
  other on the table next to it;
* ``table`` — clutter on a table top; both ends between the clutter, a few centimetres
  above the table;
* ``under_table`` — a table with legs; one end under its top, the other above it.

The scene is placed at 55–75 % of the arm's reach in a random direction. An end pose puts
the tip of the arm (the farthest point of the geometry on the last joint along the
flange's z axis) at a sampled point, approaching along a sampled direction, and is solved
with the project's IK. Both ends are checked on the URDF meshes only (pinocchio + coal, not
the planner's sphere model): at least ``CLEARANCE`` from everything, within ``NEAR`` of an
obstacle (a real pick), and the straight joint line between them collides (otherwise the
problem is trivial). Run ``python benchmarks/problems/make_narrow.py`` to rewrite the files.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent.parent))

CLEARANCE = 0.01
"""Smallest mesh distance of a start or goal to anything (obstacles, own links), metres."""

NEAR = 0.06
"""A start or goal is a pick: its mesh distance to some obstacle is at most this, metres."""

PER_FAMILY = 12
"""Problems per family and robot."""

FAMILIES = ("shelf", "cage", "box", "table", "under_table")

ROBOTS = {
    "narrow_ur5_gripper.json": {"urdf": "ur_description/urdf/ur5_gripper.urdf",
                                "srdf": "ur_description/srdf/ur5_gripper.srdf",
                                "flange_frame": "tool0"},
    "narrow_panda.json": {"urdf": "panda_description/urdf/panda.urdf",
                          "srdf": "panda_description/srdf/panda.srdf",
                          "flange_frame": "panda_link8"},
    "narrow_xarm7.json": {"urdf": "xarm_description/urdf/xarm7.urdf",
                          "srdf": "xarm_description/srdf/xarm7.srdf",
                          "flange_frame": "link_eef"},
}


def _yaw_quat(yaw: float) -> list[float]:
    return [round(math.cos(yaw / 2), 6), 0.0, 0.0, round(math.sin(yaw / 2), 6)]


class _Scene:
    """Obstacles and pick regions in a local frame (x away from the robot, z up) placed at
    ``(d, yaw)`` from the robot base."""

    def __init__(self, d: float, yaw: float, z0: float):
        self.d, self.yaw, self.z0 = d, yaw, z0
        c, s = math.cos(yaw), math.sin(yaw)
        self.R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        self.t = np.array([d * c, d * s, z0])
        self.obstacles: list[dict] = []
        self.regions: list[tuple[np.ndarray, np.ndarray, np.ndarray, float]] = []

    def box(self, centre, half) -> None:
        p = self.R @ np.asarray(centre, float) + self.t
        self.obstacles.append({"type": "box", "half_extents": [round(float(h), 4) for h in half],
                               "pose": {"position": [round(float(x), 4) for x in p],
                                        "orientation": _yaw_quat(self.yaw)}})

    def region(self, lo, hi, approach, tilt: float = 0.25) -> None:
        """Tip points uniform in the local box [lo, hi], approach direction (local) with up
        to ``tilt`` rad of random tilt."""
        self.regions.append((np.asarray(lo, float), np.asarray(hi, float),
                             np.asarray(approach, float), tilt))

    def sample(self, rng, k: int) -> tuple[np.ndarray, np.ndarray]:
        lo, hi, a, tilt = self.regions[k]
        p = rng.uniform(lo, hi)
        a = a / np.linalg.norm(a)
        perp = np.cross(a, [0.3, 0.5, 0.8])
        perp /= np.linalg.norm(perp)
        other = np.cross(a, perp)
        ang, phi = rng.uniform(0, tilt), rng.uniform(0, 2 * math.pi)
        a = math.cos(ang) * a + math.sin(ang) * (math.cos(phi) * perp + math.sin(phi) * other)
        return self.R @ p + self.t, self.R @ a


def _shelf(rng, d, yaw, reach) -> _Scene:
    sc = _Scene(d, yaw, 0.0)
    width, depth = rng.uniform(0.6, 0.8), 0.32
    n = int(rng.integers(3, 5))
    gap = rng.uniform(0.24, 0.3)
    bottom = rng.uniform(-0.1, 0.15) * reach
    t = 0.012
    boards = [bottom + i * gap for i in range(n + 1)]
    x0 = -0.06  # front edge of the shelf, in the local frame (the robot is at -d)
    for z in boards:
        sc.box((x0 + depth / 2, 0, z), (depth / 2, width / 2, t))
    top, mid = boards[-1], 0.5 * (boards[0] + boards[-1])
    for y in (-width / 2, width / 2):
        sc.box((x0 + depth / 2, y, mid), (depth / 2, t, (top - boards[0]) / 2 + t))
    sc.box((x0 + depth + t, 0, mid), (t, width / 2, (top - boards[0]) / 2 + t))
    for lo, hi in zip(boards[:-1], boards[1:], strict=True):
        sc.region((x0 + 0.08, -width / 2 + 0.09, lo + 0.08), (x0 + 0.16, width / 2 - 0.09,
                                                                 hi - 0.08), (1, 0, 0))
    return sc


def _cage(rng, d, yaw, reach) -> _Scene:
    sc = _Scene(d, yaw, rng.uniform(-0.05, 0.2) * reach)
    s, h, r = rng.uniform(0.36, 0.46) / 2, rng.uniform(0.34, 0.44), 0.012
    sc.box((0, 0, -0.02), (s + 0.1, s + 0.25, 0.02))  # plinth, wider than the cage
    for x in (-s, s):
        for y in (-s, s):
            sc.box((x, y, h / 2), (r, r, h / 2))
    for sign in (-1, 1):
        sc.box((0, sign * s, h), (s, r, r))
        sc.box((sign * s, 0, h), (r, s, r))
        sc.box((0, sign * s, h / 2), (s, r, r))  # side bars
    sc.box((s, 0, h / 2), (r, s, r))  # back bar; the front (x = -s) is open below the top
    sc.region((-s + 0.08, -s + 0.08, 0.06), (s - 0.1, s - 0.08, h / 2 - 0.06), (1, 0, 0))
    sc.region((-s + 0.04, s + 0.1, 0.08), (s - 0.04, s + 0.2, 0.2), (0, 0, -1), 0.3)
    return sc


def _box(rng, d, yaw, reach) -> _Scene:
    sc = _Scene(d, yaw, rng.uniform(-0.15, 0.1) * reach)
    lx, ly, hz, w = rng.uniform(0.3, 0.4) / 2, rng.uniform(0.26, 0.34) / 2, rng.uniform(0.16, 0.24), 0.01
    sc.box((0, 0.12, -0.02), (0.45, 0.5, 0.02))  # table
    sc.box((0, 0, w / 2), (lx + w, ly + w, w / 2))
    for sign in (-1, 1):
        sc.box((sign * (lx + w / 2), 0, hz / 2), (w / 2, ly + w, hz / 2))
        sc.box((0, sign * (ly + w / 2), hz / 2), (lx, w / 2, hz / 2))
    sc.region((-lx + 0.06, -ly + 0.06, 0.05), (lx - 0.06, ly - 0.06, 0.09), (0, 0, -1), 0.3)
    sc.region((-0.3, ly + 0.12, 0.04), (0.3, ly + 0.45, 0.08), (0, 0, -1), 0.3)
    return sc


def _table(rng, d, yaw, reach) -> _Scene:
    sc = _Scene(d, yaw, rng.uniform(-0.15, 0.1) * reach)
    sc.box((0, 0, -0.02), (0.35, 0.5, 0.02))
    spots = []
    while len(spots) < 6:
        c = rng.uniform([-0.28, -0.42], [0.28, 0.42])
        if all(np.linalg.norm(c - o) > 0.17 for o in spots):
            spots.append(c)
    for c in spots:
        hx, hy, hz = rng.uniform(0.03, 0.06), rng.uniform(0.03, 0.06), rng.uniform(0.06, 0.14)
        sc.box((c[0], c[1], hz), (hx, hy, hz))
    sc.region((-0.25, -0.4, 0.04), (0.25, -0.05, 0.07), (0, 0, -1), 0.4)
    sc.region((-0.25, 0.05, 0.04), (0.25, 0.4, 0.07), (0, 0, -1), 0.4)
    return sc


def _under_table(rng, d, yaw, reach) -> _Scene:
    z_top = rng.uniform(0.3, 0.5) * reach
    sc = _Scene(d, yaw, -0.3 * reach)
    hz = z_top + 0.3 * reach
    sc.box((0.1, 0, hz), (0.3, 0.45, 0.02))
    for x in (-0.17, 0.37):
        for y in (-0.42, 0.42):
            sc.box((x, y, hz / 2), (0.02, 0.02, hz / 2))
    sc.region((-0.05, -0.25, hz - 0.16), (0.15, 0.25, hz - 0.08), (1, 0, -0.3), 0.25)
    sc.region((-0.05, -0.3, hz + 0.06), (0.25, 0.3, hz + 0.1), (0, 0, -1), 0.3)
    return sc


BUILDERS = {"shelf": _shelf, "cage": _cage, "box": _box, "table": _table,
            "under_table": _under_table}


def _tip(robot) -> float:
    """How far the geometry on the flange's joint reaches past the flange along its z axis."""
    from planner.spheres import geometry_surface, transform_points

    fr = robot.model.frames[robot._flange_id]
    T_joint_flange = fr.placement.homogeneous
    T_flange_joint = np.linalg.inv(T_joint_flange)
    best = 0.0
    for g in robot.collision_model.geometryObjects:
        if g.parentJoint != fr.parentJoint:
            continue
        V, _ = geometry_surface(g)
        V = transform_points(T_flange_joint @ g.placement.homogeneous, V)
        best = max(best, float(V[:, 2].max()))
    return best


def _reach(robot, rng) -> float:
    Q = rng.uniform(robot.lower, robot.upper, (400, robot.dof))
    return max(float(np.linalg.norm(robot.fk_flange(q)[:3, 3] - robot.T_world_base[:3, 3]))
               for q in Q)


def _pose(p: np.ndarray, a: np.ndarray, roll: float, tip: float) -> np.ndarray:
    z = a / np.linalg.norm(a)
    x = np.cross(z, [0.0, 0.0, 1.0] if abs(z[2]) < 0.9 else [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    c, s = math.cos(roll), math.sin(roll)
    x, y = c * x + s * y, -s * x + c * y
    T = np.eye(4)
    T[:3, :3] = np.stack([x, y, z], axis=1)
    T[:3, 3] = p - (tip + 0.005) * z
    return T


def _obstacle_distance(mesh, q) -> float:
    import pinocchio as pin

    pin.updateGeometryPlacements(mesh.world.robot.model, mesh._pdata, mesh.geom, mesh._data,
                                 np.asarray(q, float))
    best = math.inf
    for k, (a, b) in enumerate(mesh.pair_names):
        if a.startswith("obstacle_") or b.startswith("obstacle_"):
            best = min(best, pin.computeDistance(mesh.geom, mesh._data, k).min_distance)
    return best


def _end(robot, world, scene, region, rng, tip, tries: int = 40):
    from planner.ik import ik

    mesh = world.mesh_model()
    for _ in range(tries):
        p, a = scene.sample(rng, region)
        T = _pose(p, a, rng.uniform(-math.pi, math.pi), tip)
        seed = rng.uniform(robot.lower, robot.upper)
        for q in ik(robot, T, 0, seed, max_solutions=4):
            if mesh.min_distance(q) < CLEARANCE:
                continue
            if _obstacle_distance(mesh, q) > NEAR:
                continue
            return q
    return None


def make(robot_spec: dict, per_family: int, seed: int) -> dict:
    from planner.bench_motion import ProblemFile, _obstacles, mesh_recheck, problem_robot
    from planner.collision import CollisionWorld

    pf = ProblemFile.model_validate({"robot": robot_spec, "problems": [
        {"name": "-", "start": [], "goal": []}]})
    robot = problem_robot(pf, HERE / "x.json")
    rng = np.random.default_rng(seed)
    reach, tip = _reach(robot, rng), _tip(robot)
    problems = []
    for fam in FAMILIES:
        made, attempts = 0, 0
        while made < per_family and attempts < 60 * per_family:
            attempts += 1
            scene = BUILDERS[fam](rng, rng.uniform(0.55, 0.75) * reach,
                                  rng.uniform(-math.pi, math.pi), reach)
            ends = [0, 1] if len(scene.regions) > 1 else [0, 0]
            if fam == "shelf":
                ends = list(rng.choice(len(scene.regions), 2, replace=False))
            entry = {"name": "", "obstacles": scene.obstacles, "start": [0.0] * robot.dof,
                     "goal": [0.0] * robot.dof}
            tmp = ProblemFile.model_validate({"robot": robot_spec, "problems": [entry]})
            world = CollisionWorld(robot, obstacles=_obstacles(tmp.problems[0]))
            q0 = _end(robot, world, scene, int(ends[0]), rng, tip)
            q1 = _end(robot, world, scene, int(ends[1]), rng, tip) if q0 is not None else None
            if q1 is None or np.abs(q1 - q0).max() < 0.3:
                continue
            if mesh_recheck(world, np.stack([q0, q1]), 0.02)[0]:
                continue  # the straight joint line is free: not a narrow-space problem
            entry.update(name=f"{fam}_{made}", start=[round(float(x), 6) for x in q0],
                         goal=[round(float(x), 6) for x in q1])
            problems.append(entry)
            made += 1
            print(f"  {fam}_{made - 1} after {attempts} scenes", file=sys.stderr)
    return {"robot": robot_spec, "problems": problems}


def main() -> int:
    for i, (name, spec) in enumerate(ROBOTS.items()):
        if len(sys.argv) > 1 and name not in sys.argv[1:]:
            continue
        print(name, file=sys.stderr)
        data = make(spec, per_family=PER_FAMILY, seed=100 + i)
        text = json.dumps(data, separators=(",", ":"))
        (HERE / name).write_text(text.replace('{"name"', '\n {"name"') + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
