"""Arms whose revolute joints turn about −x, −y, −z or a tilted axis (pinocchio's
``JointModelRevoluteUnaligned``): loading, the packed chain's FK, the sphere model,
IK (numeric and UR closed form) and motion planning, on URDFs with primitive links."""

import json
import math
import warnings

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planner.cell import BoxShape, CylinderShape, Obstacle, SphereShape, load_cell, robot_data_dir
from planner.collision import CollisionWorld, _chain, _fk_batch
from planner.geometry import Pose
from planner.ik import NUMERIC_DISTINCT, ik, ik_batch, ur_params
from planner.motion import TrajectoryConfig, plan_motion
from planner.robot import load_robot
from planner.solve import RealBackend

ROBOTS = robot_data_dir() / "example-robot-data" / "robots"
S = math.sqrt(0.5)
SETTINGS = settings(max_examples=30, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


# --------------------------------------------------------------------------- URDF writer


def _rot(axis, angle) -> np.ndarray:
    return pin.exp3(np.asarray(axis, dtype=float) * angle)


def _T(R=None, p=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = np.eye(3) if R is None else R
    T[:3, 3] = p
    return T


def _origin(T) -> str:
    xyz = " ".join(repr(float(v)) for v in T[:3, 3])
    rpy = " ".join(repr(float(v)) for v in pin.rpy.matrixToRpy(T[:3, :3]))
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


def _geometry(shape) -> str:
    kind, dims = shape
    if kind == "cylinder":
        return f'<cylinder radius="{dims[0]}" length="{dims[1]}"/>'
    if kind == "box":
        return f'<box size="{dims[0]} {dims[1]} {dims[2]}"/>'
    return f'<sphere radius="{dims[0]}"/>'


def arm_urdf(joints, name="axes_arm") -> str:
    """A serial arm: ``joints`` = (placement wrt the parent's nominal frame, nominal axis,
    twist G, shapes [(shape, pose in the nominal frame)], limits).

    The URDF joint frame is the nominal frame turned by G and its axis Gᵀ·axis, the
    child placements and shapes compensated: a twist changes how the URDF writes the
    arm (the joint type pinocchio builds), not where it is.
    """
    out = [f'<robot name="{name}">', '  <link name="base_link"><collision><geometry>'
           '<cylinder radius="0.08" length="0.1"/></geometry>'
           '<origin xyz="0 0 0.05"/></collision></link>']
    parent, G_parent = "base_link", np.eye(3)
    for i, (T, axis, G, shapes, lim) in enumerate(joints, start=1):
        P = _T(G_parent.T) @ T @ _T(G)
        a = G.T @ np.asarray(axis, dtype=float)
        link = [f'  <link name="link{i}">']
        for shape, pose in shapes:
            g = _T(G.T) @ pose
            link.append(f"    <collision>{_origin(g)}<geometry>{_geometry(shape)}</geometry>"
                        f"</collision>")
            link.append(f"    <visual>{_origin(g)}<geometry>{_geometry(shape)}</geometry></visual>")
        link.append("  </link>")
        out += link
        out.append(f'  <joint name="joint{i}" type="revolute"><parent link="{parent}"/>'
                   f'<child link="link{i}"/>{_origin(P)}'
                   f'<axis xyz="{" ".join(repr(float(v)) for v in a)}"/>'
                   f'<limit lower="{lim[0]}" upper="{lim[1]}" effort="50" velocity="2"/></joint>')
        parent, G_parent = f"link{i}", G
    out.append('  <link name="tool0"/>')
    out.append(f'  <joint name="flange" type="fixed"><parent link="{parent}"/>'
               f'<child link="tool0"/>{_origin(_T(G_parent.T) @ _T(p=(0, 0, 0.05)))}</joint>')
    out.append("</robot>")
    return "\n".join(out)


def _cyl(r, length, z0=0.0, axis="z"):
    """A cylinder of ``length`` from ``z0`` along the frame's z (or y) axis."""
    if axis == "z":
        return ("cylinder", (r, length)), _T(p=(0, 0, z0 + length / 2))
    return ("cylinder", (r, length)), _T(_rot((1, 0, 0), math.pi / 2), (0, z0 + length / 2, 0))


I3 = np.eye(3)
TILT = _rot((1, 0, 0), math.pi / 4)  # a frame turned so that its z axis reads (0, S, S)
LIM = (-2.8, 2.8)

# a 7-joint arm, axes −z, −y, tilted, −y, −z, a really tilted one (world axis off the
# link), +z; one twisted frame writing an aligned world axis as "0 0.7071 0.7071"
GENERIC = [
    (_T(p=(0, 0, 0.1)), (0, 0, -1), I3, [_cyl(0.06, 0.12)], LIM),
    (_T(p=(0, 0, 0.12)), (0, -1, 0), I3, [_cyl(0.05, 0.35)], (-2.0, 2.0)),
    (_T(p=(0, 0, 0.35)), (0, 0, 1), TILT, [_cyl(0.045, 0.12)], LIM),
    (_T(p=(0, 0, 0.12)), (0, -1, 0), I3, [_cyl(0.045, 0.3)], (-2.5, 2.5)),
    (_T(p=(0, 0, 0.3)), (0, 0, -1), I3, [_cyl(0.04, 0.05)], LIM),
    (_T(p=(0, 0, 0.1)), (S, 0, S), I3, [(("sphere", (0.04,)), _T())], (-2.0, 2.0)),
    (_T(p=(0, 0, 0.07)), (0, 0, 1), I3, [_cyl(0.035, 0.05)], LIM),
]

# the UR5 layout, axes flipped and one twisted frame: UR closed form must still apply
UR = [
    (_T(p=(0, 0, 0.089159)), (0, 0, -1), I3, [_cyl(0.06, 0.12, -0.06)], (-6.2, 6.2)),
    (_T(_rot((0, 1, 0), math.pi / 2), (0, 0.13585, 0)), (0, -1, 0), I3,
     [_cyl(0.05, 0.3, 0.06)], (-6.2, 6.2)),
    (_T(p=(0, -0.1197, 0.425)), (0, 1, 0), TILT, [_cyl(0.04, 0.3, 0.05)], (-3.1, 3.1)),
    (_T(_rot((0, 1, 0), math.pi / 2), (0, 0, 0.39225)), (0, -1, 0), I3,
     [_cyl(0.04, 0.06, -0.03)], (-6.2, 6.2)),
    (_T(p=(0, 0.093, 0)), (0, 0, -1), I3, [_cyl(0.04, 0.06, -0.03)], (-6.2, 6.2)),
    (_T(p=(0, 0, 0.09465)), (0, 1, 0), TILT, [_cyl(0.035, 0.04, 0.0, "y")], (-6.2, 6.2)),
]

BASE = {"position": [0.1, -0.2, 0.02], "orientation": [0.9659258, 0.0, 0.0, 0.2588190]}


def write_cell(tmp_path, urdf: str, name: str, home, obstacles=()) -> str:
    (tmp_path / f"{name}.urdf").write_text(urdf)
    cell = {
        "name": name,
        "robot": {"urdf": f"{name}.urdf", "flange_frame": "tool0", "home": list(home),
                  "base_pose": BASE},
        "tools": [{"name": "cup", "kind": "suction", "size": [0.04, 0.04],
                   "tcp": {"position": [0.0, 0.0, 0.1]},
                   "geometry": [{"shape": {"type": "cylinder", "radius": 0.02, "length": 0.1},
                                 "pose": {"position": [0.0, 0.0, 0.05]}}]}],
        "obstacles": list(obstacles),
        "camera": {"pose": {"position": [0.0, 0.0, 2.0]}},
    }
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(cell))
    return str(path)


def _load(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # no SRDF: computed self-collision pairs
        return load_robot(load_cell(path))


TABLE = {"name": "table", "shape": {"type": "box", "half_extents": [0.8, 0.8, 0.02]},
         "pose": {"position": [0.0, 0.0, -0.021]}}
HOME7 = [0.0, -1.1, 1.2, 1.8, -0.3, 1.7, 1.2]
HOME_UR = [0.0, 0.4, -0.4, -0.5, -0.5, -2.5]


@pytest.fixture(scope="module")
def generic(tmp_path_factory):
    d = tmp_path_factory.mktemp("axes7")
    return _load(write_cell(d, arm_urdf(GENERIC), "axes7", HOME7, [TABLE]))


@pytest.fixture(scope="module")
def ur_like(tmp_path_factory):
    d = tmp_path_factory.mktemp("axes_ur")
    return _load(write_cell(d, arm_urdf(UR, "axes_ur"), "axes_ur", HOME_UR, [TABLE]))


@pytest.fixture(scope="module", params=["generic", "ur_like"])
def arm(request):
    return request.getfixturevalue(request.param)


def _joints(robot):
    lo = np.maximum(robot.lower, -math.pi) + 1e-6
    hi = np.minimum(robot.upper, math.pi) - 1e-6
    return st.lists(st.floats(0.0, 1.0), min_size=robot.dof, max_size=robot.dof).map(
        lambda u: lo + np.array(u) * (hi - lo))


# --------------------------------------------------------------------------- loading


def test_axes_load_as_unaligned_joints(generic, ur_like):
    for robot, n in ((generic, 7), (ur_like, 6)):
        shorts = [robot.model.joints[j].shortname() for j in range(1, robot.model.njoints)]
        assert robot.dof == n and "JointModelRevoluteUnaligned" in shorts
        _, ji = _chain(robot)
        codes = set(ji[1:, 1].tolist())
        assert codes & {3, 4, 5}, "−x/−y/−z joints use the aligned fast path"
        assert 6 in codes, "a tilted axis uses the general rotation"
    assert generic.kind == "generic"
    assert ur_like.kind == "ur", "flipped and twisted axes keep the UR layout"


def test_twisted_frames_do_not_move_the_arm(generic):
    # the arm written without twists has the same flange poses
    plain = pin.buildModelFromXML(arm_urdf([(T, ax, I3, sh, lim) for T, ax, _, sh, lim in GENERIC]))
    fid = plain.getFrameId("tool0")
    d = plain.createData()
    rng = np.random.default_rng(1)
    for q in rng.uniform(generic.lower, generic.upper, (10, 7)):
        pin.framesForwardKinematics(plain, d, q)
        np.testing.assert_allclose(generic.T_world_base @ d.oMf[fid].homogeneous,
                                   generic.fk_flange(q), atol=1e-12)


# --------------------------------------------------------------------------- packed chain FK


@SETTINGS
@given(data=st.data())
def test_packed_chain_fk_matches_pinocchio(arm, data):
    q = data.draw(_joints(arm))
    w = CollisionWorld(arm)
    jf, ji = w._r.jf, w._r.ji
    out = np.empty((1, jf.shape[0], 12))
    _fk_batch(q[None], jf, ji, out)
    m = arm.model
    d = m.createData()
    pin.framesForwardKinematics(m, d, q)
    for j in range(1, m.njoints):
        ref = arm.T_world_base @ d.oMi[j].homogeneous
        np.testing.assert_allclose(out[0, j, :9].reshape(3, 3), ref[:3, :3], atol=1e-12)
        np.testing.assert_allclose(out[0, j, 9:], ref[:3, 3], atol=1e-12)
    f = m.frames[arm._flange_id]
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = out[0, f.parentJoint, :9].reshape(3, 3), out[0, f.parentJoint, 9:]
    np.testing.assert_allclose(T @ f.placement.homogeneous,
                               arm.T_world_base @ d.oMf[arm._flange_id].homogeneous, atol=1e-12)


# --------------------------------------------------------------------------- sphere model


def _cluttered(robot):
    """The table and a few shapes around the arm."""
    obs = list(robot.cell.all_obstacles())
    rng = np.random.default_rng(4)
    for k in range(6):
        r, a = rng.uniform(0.25, 0.6), rng.uniform(-math.pi, math.pi)
        pos = (r * math.cos(a), r * math.sin(a), rng.uniform(0.1, 0.7))
        shape = (BoxShape(half_extents=tuple(rng.uniform(0.03, 0.1, 3))) if k % 3 == 0 else
                 CylinderShape(radius=0.05, length=0.3) if k % 3 == 1 else
                 SphereShape(radius=0.08))
        obs.append(Obstacle(name=f"obstacle_{k}", shape=shape, pose=Pose(position=pos)))
    return CollisionWorld(robot, obstacles=obs)


@pytest.fixture(scope="module")
def cluttered(arm):
    return _cluttered(arm)


@SETTINGS
@given(data=st.data())
def test_sphere_free_implies_mesh_free(arm, cluttered, data):
    q = data.draw(_joints(arm))
    if cluttered.config_free(q):
        assert not cluttered.mesh_model().in_collision(q), cluttered.mesh_model().colliding_pairs(q)


def test_sphere_model_sees_both_outcomes(arm, cluttered):
    rng = np.random.default_rng(2)
    Q = rng.uniform(np.maximum(arm.lower, -math.pi), np.minimum(arm.upper, math.pi),
                    (300, arm.dof))
    free = cluttered.configs_free(Q)
    assert 0.05 < free.mean() < 0.95
    mesh = cluttered.mesh_model()
    for q in Q[free]:
        assert not mesh.in_collision(q)
    # every mesh contact is a sphere contact
    assert all(not f for q, f in zip(Q, free, strict=True) if mesh.in_collision(q))


# --------------------------------------------------------------------------- IK


def _check_solutions(robot, sols, T, seed):
    for s in sols:
        assert robot.within_limits(s)
        np.testing.assert_allclose(robot.fk_tcp(s, 0), T, atol=1e-9)
    d = [np.linalg.norm(s - seed) for s in sols]
    assert d == sorted(d)


@SETTINGS
@given(data=st.data())
def test_ik_round_trip(arm, data):
    q = data.draw(_joints(arm))
    T = arm.fk_tcp(q, 0)
    sols = ik(arm, T, 0, seed=q)
    assert sols and len(sols) <= 8
    if arm.kind == "ur":  # the seed itself is among the branches, away from singularities
        th = ur_params(arm).dh_angles(q)
        if abs(math.sin(th[4])) > 1e-3 and abs(math.sin(th[2])) > 1e-3:
            np.testing.assert_allclose(sols[0], q, atol=1e-7)
    else:  # the seed is the first start
        np.testing.assert_allclose(sols[0], q, atol=1e-9)
    _check_solutions(arm, sols, T, q)
    _check_solutions(arm, ik(arm, T, 0), T, arm.home)


def test_ik_from_home_finds_most_poses(generic):
    rng = np.random.default_rng(3)
    Q = rng.uniform(np.maximum(generic.lower, -math.pi), np.minimum(generic.upper, math.pi),
                    (20, 7))
    found = [bool(ik(generic, generic.fk_tcp(q, 0), 0)) for q in Q]
    assert sum(found) >= 16


def test_ur_closed_form_gets_every_branch(ur_like):
    rng = np.random.default_rng(5)
    for q in rng.uniform(-math.pi, math.pi, (10, 6)):
        T = ur_like.fk_tcp(q, 0)
        sols = ik(ur_like, T, 0, seed=q)
        np.testing.assert_allclose(sols[0], q, atol=1e-9)
        assert len(sols) >= 4
        _check_solutions(ur_like, sols, T, q)


@pytest.mark.parametrize("max_solutions", [1, 3, 8])
def test_backend_ik_batch_is_ik_pose_by_pose(arm, max_solutions):
    rng = np.random.default_rng(6)
    Q = rng.uniform(np.maximum(arm.lower, -math.pi), np.minimum(arm.upper, math.pi),
                    (6, arm.dof))
    Ts = [arm.fk_tcp(q, 0) for q in Q] + [np.eye(4)]
    Ts[-1][:3, 3] = (5.0, 0.0, 0.0)  # out of reach
    seed = arm.home + 0.1
    got = RealBackend(arm).ik_batch(Ts, 0, seed, max_solutions)
    assert len(got) == len(Ts) and got[-1] == []
    for T, sols in zip(Ts, got, strict=True):
        ref = ik(arm, T, 0, seed, max_solutions)
        assert len(sols) == len(ref) <= max_solutions
        for a, b in zip(sols, ref, strict=True):
            np.testing.assert_allclose(a, b, atol=1e-12)
        _check_solutions(arm, sols, T, seed)
        for i in range(len(sols)):
            for j in range(i):
                d = (sols[i] - sols[j] + math.pi) % (2 * math.pi) - math.pi
                assert np.abs(d).max() >= min(NUMERIC_DISTINCT, 1e-6)
    sols, valid = ik_batch(arm, np.array(Ts), 0, seed, max_solutions)
    assert sols.shape == (len(Ts), 8, arm.dof) and valid.sum(axis=1).max() <= max_solutions


# --------------------------------------------------------------------------- motion


def test_joint_and_planned_motions(arm):
    q_mid = arm.home.copy()
    q0, q1 = q_mid.copy(), q_mid.copy()
    q0[0], q1[0] = -1.0, 1.0
    c = arm.fk_tcp(q_mid, 0)[:3, 3]
    screen = Obstacle(name="screen", shape=BoxShape(half_extents=(0.06, 0.06, 0.1)),
                      pose=Pose(position=tuple(c)))
    free_world = CollisionWorld(arm, obstacles=arm.cell.all_obstacles())
    res = plan_motion(free_world, arm, q0, q1, TrajectoryConfig(kind="joint"))
    assert res.ok, res.reason
    assert free_world.certify(res.path, 0.02, model="mesh").ok
    world = CollisionWorld(arm, obstacles=arm.cell.all_obstacles() + [screen])
    assert world.config_free(q0) and world.config_free(q1)
    res = plan_motion(world, arm, q0, q1, TrajectoryConfig(kind="joint"))
    assert not res.ok and "screen" in res.reason
    res = plan_motion(world, arm, q0, q1, TrajectoryConfig(kind="planned", max_planning_s=5.0),
                      seed=2)
    assert res.ok, res.reason
    assert res.stats["method"] == "rrtconnect" and world.path_free(res.path, 0.02)
    cert = world.certify(res.path, 0.02, model="mesh")
    assert cert.ok, cert.first_collision


# --------------------------------------------------------------------------- example-robot-data


@pytest.mark.parametrize("urdf,srdf,flange,dof", [
    ("z1_description/urdf/z1.urdf", "z1_description/srdf/z1.srdf", "link06", 6),
    # (flange "gripper" names both a link and a joint: load_robot cannot pick the frame)
    ("so_arm_description/urdf/so100.urdf", None, "jaw", 6),
    # its two joints turn about −z
    ("borinot_description/urdf/borinot_flying_arm_2.urdf",
     "borinot_description/srdf/borinot_flying_arm_2.srdf", "flying_arm_2__ee", 2),
])
def test_example_robot_data_arms_load(tmp_path, urdf, srdf, flange, dof):
    cell = {"name": "erd", "robot": {"urdf": str(ROBOTS / urdf), "flange_frame": flange,
                                     "home": [0.0] * dof, "package_dirs": [str(ROBOTS.parent)]},
            "tools": [{"name": "cup", "kind": "suction", "size": [0.04, 0.04]}],
            "camera": {"pose": {"position": [0.0, 0.0, 2.0]}}}
    if srdf:
        cell["robot"]["srdf"] = str(ROBOTS / srdf)
    path = tmp_path / "erd.json"
    path.write_text(json.dumps(cell))
    robot = _load(str(path))
    assert robot.dof == dof
    if "borinot" in urdf:
        assert set(_chain(robot)[1][1:, 1].tolist()) == {5}
    w = CollisionWorld(robot)
    rng = np.random.default_rng(0)
    Q = rng.uniform(robot.lower, robot.upper, (20, dof))
    out = np.empty((len(Q), robot.model.njoints, 12))
    _fk_batch(Q, w._r.jf, w._r.ji, out)
    d = robot.model.createData()
    for q, T in zip(Q, out, strict=True):
        pin.forwardKinematics(robot.model, d, q)
        for j in range(1, robot.model.njoints):
            np.testing.assert_allclose(T[j, 9:], (robot.T_world_base @ d.oMi[j].homogeneous)[:3, 3],
                                       atol=1e-12)
