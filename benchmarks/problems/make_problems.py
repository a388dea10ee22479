"""Write the motion benchmark problem files of this folder (seeded, reproducible).

``ur5_random.json``: 100 UR5 problems, each among 10 random boxes, cylinders and
spheres placed around the arm. Start and goal are random joint vectors, checked free
independently of the planner's collision model: at least 3 cm between the arm's links
(SRDF-filtered pairs) and from every obstacle on the URDF meshes (pinocchio + coal). Run
``python benchmarks/problems/make_problems.py`` to rewrite the files;
``scripts/generate.py --check`` verifies they are fresh.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROBOT = {
    "urdf": "ur_description/urdf/ur5_robot.urdf",
    "srdf": "ur_description/srdf/ur5.srdf",
    "package_dirs": [],
}


def _model():
    import pinocchio as pin

    from planner.cell import robot_data_dir

    share = robot_data_dir()
    robots = share / "example-robot-data" / "robots"
    model, geom, _ = pin.buildModelsFromUrdf(str(robots / ROBOT["urdf"]), package_dirs=[str(share)])
    geom.addAllCollisionPairs()
    pin.removeCollisionPairs(model, geom, str(robots / ROBOT["srdf"]))
    return pin, model, geom


def _link_points(pin, model, data, q) -> np.ndarray:
    pin.framesForwardKinematics(model, data, q)
    pts = [data.oMi[j].translation for j in range(1, model.njoints)]
    pts.append(data.oMf[model.getFrameId("tool0")].translation)
    pts = np.array(pts)
    mids = 0.5 * (pts[1:] + pts[:-1])
    return np.concatenate([pts, mids])


def _obstacle(rng) -> tuple[dict, np.ndarray, float]:
    r = rng.uniform(0.3, 0.7)
    a = rng.uniform(-np.pi, np.pi)
    c = np.array([r * np.cos(a), r * np.sin(a), rng.uniform(0.0, 0.7)])
    kind = ("box", "cylinder", "sphere")[int(rng.integers(3))]
    pos = [round(float(x), 4) for x in c]
    if kind == "sphere":
        rad = round(float(rng.uniform(0.05, 0.12)), 4)
        return {"type": "sphere", "radius": rad, "position": pos}, c, rad
    yaw = rng.uniform(-np.pi, np.pi)
    quat = [round(float(np.cos(yaw / 2)), 6), 0.0, 0.0, round(float(np.sin(yaw / 2)), 6)]
    pose = {"position": pos, "orientation": quat}
    if kind == "box":
        he = [round(float(x), 4) for x in rng.uniform(0.04, 0.12, 3)]
        return {"type": "box", "half_extents": he, "pose": pose}, c, float(np.linalg.norm(he))
    rad = round(float(rng.uniform(0.03, 0.08)), 4)
    length = round(float(rng.uniform(0.15, 0.4)), 4)
    return ({"type": "cylinder", "radius": rad, "length": length, "pose": pose}, c,
            float(np.hypot(rad, length / 2)))


def _with_obstacles(pin, model, geom, obs):
    """A copy of the arm's geometry with the obstacles added, link–obstacle pairs only."""
    import coal

    g = geom.copy()
    g.removeAllCollisionPairs()
    links = [i for i, o in enumerate(geom.geometryObjects) if o.parentJoint > 0]
    for k, (o, c, _) in enumerate(obs):
        if o["type"] == "sphere":
            shape, M = coal.Sphere(o["radius"]), pin.SE3(np.eye(3), c)
        else:
            w, x, y, z = o["pose"]["orientation"]
            M = pin.SE3(pin.Quaternion(w, x, y, z).normalized().matrix(), c)
            shape = (coal.Box(*(2 * np.array(o["half_extents"]))) if o["type"] == "box"
                     else coal.Cylinder(o["radius"], o["length"]))
        j = g.addGeometryObject(pin.GeometryObject(f"obstacle_{k}", 0, 0, M, shape))
        for i in links:
            g.addCollisionPair(pin.CollisionPair(i, j))
    return g


def _inflated(gdata, clearance: float = 0.03):
    """Geometry data whose contact tests report pairs closer than ``clearance`` metres."""
    for req in gdata.collisionRequests:
        req.security_margin = clearance
    return gdata


def _config(rng, pin, model, geom, data, gdata, env, edata):
    """A random configuration 3 cm clear of itself and of every obstacle."""
    for _ in range(4000):
        q = rng.uniform(-np.pi, np.pi, 6)
        q[2] = rng.uniform(-2.8, 2.8)
        q = np.round(q, 4)
        pts = _link_points(pin, model, data, q)
        if pts[1:, 2].min() < 0.05:
            continue
        # on the URDF meshes, contact tests inflated by the clearance (security margin)
        if pin.computeCollisions(model, data, geom, gdata, q, True):
            continue
        if pin.computeCollisions(model, data, env, edata, q, True):
            continue
        return q
    return None


def ur5_random(n: int = 100, n_obstacles: int = 10, seed: int = 7) -> dict:
    """``n`` random UR5 problems among ``n_obstacles`` obstacles each.

    Start and goal face different sides (shoulder pan ≥ 1.5 rad apart), so many
    direct joint lines sweep through obstacles.
    """
    pin, model, geom = _model()
    data, gdata = model.createData(), _inflated(geom.createData())
    # pairs that are always that close (e.g. wrist_2 ↔ the tiny ee_link box, seen at the
    # stretched-out zero configuration) keep a plain contact test
    pin.computeCollisions(model, data, geom, gdata, np.zeros(model.nq), False)
    for k in range(len(geom.collisionPairs)):
        if gdata.collisionResults[k].isCollision():
            gdata.collisionRequests[k].security_margin = 0.0
    rng = np.random.default_rng(seed)
    problems = []
    while len(problems) < n:
        obs = [_obstacle(rng) for _ in range(n_obstacles)]
        env = _with_obstacles(pin, model, geom, obs)
        edata = _inflated(env.createData())
        args = (rng, pin, model, geom, data, gdata, env, edata)
        start = _config(*args)
        goal = _config(*args)
        if start is None or goal is None:
            continue
        if abs((goal[0] - start[0] + np.pi) % (2 * np.pi) - np.pi) < 1.5:
            continue
        problems.append({"name": f"p{len(problems)}", "obstacles": [o[0] for o in obs],
                         "start": [round(float(x), 4) for x in start],
                         "goal": [round(float(x), 4) for x in goal]})
    return {"robot": ROBOT, "problems": problems}


def texts() -> dict[str, str]:
    """File name → content of every problem file of this folder."""
    return {"ur5_random.json": _dumps(ur5_random())}


def _dumps(doc: dict) -> str:
    # one problem per line: small files, readable diffs
    lines = [",\n  ".join(json.dumps(p) for p in doc["problems"])]
    return (f'{{"robot": {json.dumps(doc["robot"])},\n "problems": [\n  {lines[0]}\n ]}}\n')


def main() -> int:
    for name, text in texts().items():
        (HERE / name).write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(HERE.parent.parent))
    sys.exit(main())
