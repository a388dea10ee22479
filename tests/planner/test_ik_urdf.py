"""UR layout detection from any URDF: example-robot-data files, ROS2 ur_description style
(UR3e/5e/10e/16e), scrambled layouts (extra fixed frames, rotated joint origins, axis sign
flips, zero offsets, mountings), each checked with the closed form against pinocchio FK."""

import json
import math
import warnings

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from planner.cell import BUNDLED_ROBOTS, load_cell, robot_data_dir
from planner.ik import detect_kind, ik, ik_batch, ur_ik_flange, ur_layout, ur_params
from planner.robot import load_robot

ROBOTS = robot_data_dir() / "example-robot-data" / "robots"

# DH parameters (d1, a2, a3, d4, d5, d6) of the e-series, as Universal Robots publish them
E_SERIES = {
    "ur3e": (0.15185, -0.24355, -0.2132, 0.13105, 0.08535, 0.0921),
    "ur5e": (0.1625, -0.425, -0.3922, 0.1333, 0.0997, 0.0996),
    "ur10e": (0.1807, -0.6127, -0.57155, 0.17415, 0.11985, 0.11655),
    "ur16e": (0.1807, -0.4784, -0.36, 0.17415, 0.11985, 0.11655),
}
QUARTER = "1.570796327"  # ur_description's default_kinematics.yaml writes π/2 so


# --------------------------------------------------------------------------- URDF writers


def _fmt(v) -> str:
    return " ".join(x if isinstance(x, str) else repr(float(x)) for x in v)


def _urdf(name: str, links: list[str], joints: list[tuple]) -> str:
    """joints: (name, type, parent, child, xyz, rpy, axis, (lower, upper))."""
    out = [f'<robot name="{name}">']
    out += [f'  <link name="{n}"/>' for n in links]
    for jn, typ, parent, child, xyz, rpy, axis, lim in joints:
        out.append(f'  <joint name="{jn}" type="{typ}">')
        out.append(f'    <parent link="{parent}"/><child link="{child}"/>')
        out.append(f'    <origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/>')
        if typ != "fixed":
            out.append(f'    <axis xyz="{_fmt(axis)}"/>')
            out.append(f'    <limit lower="{lim[0]!r}" upper="{lim[1]!r}" effort="28" velocity="3.14"/>')
        out.append("  </joint>")
    out.append("</robot>")
    return "\n".join(out)


def ros2_ur_urdf(dh, name: str = "ur", mount: tuple | None = None) -> str:
    """A UR in the joint layout of ROS2 ur_description (ur_macro.xacro with its
    default_kinematics.yaml): base_link → base_link_inertia turned by π, joint origins
    rotated by rpy, flange and tool0 frames; ``mount`` = (xyz, rpy) of base_link in a
    ``world`` link."""
    d1, a2, a3, d4, d5, d6 = dh
    pi, turn = math.pi, (-2 * math.pi, 2 * math.pi)
    z5, z6 = -2.044881182297852e-11, -2.042830148012698e-11
    links = ["base_link", "base_link_inertia", "shoulder_link", "upper_arm_link", "forearm_link",
             "wrist_1_link", "wrist_2_link", "wrist_3_link", "flange", "tool0", "base"]
    z = (0, 0, 1)
    joints = [
        ("base_link-base_link_inertia", "fixed", "base_link", "base_link_inertia", (0, 0, 0),
         (0, 0, pi), z, None),
        ("shoulder_pan_joint", "revolute", "base_link_inertia", "shoulder_link", (0, 0, d1),
         (0, 0, 0), z, turn),
        ("shoulder_lift_joint", "revolute", "shoulder_link", "upper_arm_link", (0, 0, 0),
         (QUARTER, 0, 0), z, turn),
        ("elbow_joint", "revolute", "upper_arm_link", "forearm_link", (a2, 0, 0), (0, 0, 0), z,
         (-pi, pi)),
        ("wrist_1_joint", "revolute", "forearm_link", "wrist_1_link", (a3, 0, d4), (0, 0, 0), z,
         turn),
        ("wrist_2_joint", "revolute", "wrist_1_link", "wrist_2_link", (0, -d5, z5),
         (QUARTER, 0, 0), z, turn),
        ("wrist_3_joint", "revolute", "wrist_2_link", "wrist_3_link", (0, d6, z6),
         ("1.570796326589793", pi, pi), z, turn),
        ("wrist_3-flange", "fixed", "wrist_3_link", "flange", (0, 0, 0), (0, -pi / 2, -pi / 2),
         z, None),
        ("flange-tool0", "fixed", "flange", "tool0", (0, 0, 0), (pi / 2, 0, pi / 2), z, None),
        ("base_link-base_fixed_joint", "fixed", "base_link", "base", (0, 0, 0), (0, 0, pi), z,
         None),
    ]
    if mount is not None:
        links.insert(0, "world")
        joints.insert(0, ("world_joint", "fixed", "world", "base_link", mount[0], mount[1], z, None))
    return _urdf(name, links, joints)


def _dh_frames(theta, dh) -> list[np.ndarray]:
    """Frames 0..6 of the standard UR DH chain at angles ``theta`` (frame 0 = identity)."""
    d1, a2, a3, d4, d5, d6 = dh
    d, a = (d1, 0, 0, d4, d5, d6), (0, a2, a3, 0, 0, 0)
    alpha = (math.pi / 2, 0, 0, math.pi / 2, -math.pi / 2, 0)
    out = [np.eye(4)]
    for i in range(6):
        ct, st = math.cos(theta[i]), math.sin(theta[i])
        ca, sa = math.cos(alpha[i]), math.sin(alpha[i])
        out.append(out[-1] @ np.array([[ct, -st * ca, st * sa, a[i] * ct],
                                       [st, ct * ca, -ct * sa, a[i] * st],
                                       [0, sa, ca, d[i]], [0, 0, 0, 1]]))
    return out


def _rigid(R, p=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def _turn_onto(u, v) -> np.ndarray:
    """A rotation taking unit vector ``u`` onto unit vector ``v``."""
    c, w = float(u @ v), np.cross(u, v)
    s = float(np.linalg.norm(w))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        perp = np.cross(u, [1.0, 0, 0] if abs(u[0]) < 0.9 else [0, 1.0, 0])
        return pin.exp3(perp / np.linalg.norm(perp) * math.pi)
    return pin.exp3(w / s * math.atan2(s, c))


def _random_rotation(rng) -> np.ndarray:
    return pin.exp3(rng.normal(size=3))


def scrambled_ur_urdf(dh, seed: int, negative_axes: bool = False):
    """A UR with every joint frame placed anywhere on its axis line, turned anyhow about
    it, its local axis x, y or z (``negative_axes``: possibly −x, −y, −z), the axis sign
    flipped at random, fixed frames in between, zero offsets and a mounting in the root.

    Returns ``(urdf, signs, offsets)``: the model's joints are ``θ = signs·q + offsets``.
    """
    rng = np.random.default_rng(seed)
    mount = _rigid(_random_rotation(rng), rng.uniform(-0.5, 0.5, 3))
    offsets = rng.uniform(-math.pi, math.pi, 6)
    signs = rng.choice([-1.0, 1.0], 6)
    D = _dh_frames(offsets, dh)
    frames = []  # joint frames in the root at q = 0, local axes
    for i in range(6):
        k = int(rng.integers(3))
        axis = np.eye(3)[k] * (rng.choice([-1.0, 1.0]) if negative_axes else 1.0)
        G = _turn_onto(axis, signs[i] * np.array([0, 0, 1.0])) @ pin.exp3(axis * rng.uniform(-3, 3))
        slide = np.eye(4)
        slide[2, 3] = rng.uniform(-0.2, 0.2)
        spin = _rigid(pin.exp3(np.array([0, 0, rng.uniform(-3, 3)])))
        frames.append((mount @ D[i] @ spin @ slide @ _rigid(G), axis))
    flange = mount @ D[6] @ _rigid(_random_rotation(rng), rng.uniform(-0.05, 0.05, 3))
    links, joints = ["root"], []
    parent, T_parent = "root", np.eye(4)
    for i, (Wi, axis) in enumerate(frames, start=1):
        if rng.random() < 0.5:  # an extra fixed frame before the joint
            E = _rigid(_random_rotation(rng), rng.uniform(-0.1, 0.1, 3))
            links.append(f"fix{i}")
            joints.append((f"fixed{i}", "fixed", parent, f"fix{i}", E[:3, 3],
                           pin.rpy.matrixToRpy(E[:3, :3]), None, None))
            parent, T_parent = f"fix{i}", T_parent @ E
        P = np.linalg.inv(T_parent) @ Wi
        links.append(f"link{i}")
        joints.append((f"joint{i}", "revolute", parent, f"link{i}", P[:3, 3],
                       pin.rpy.matrixToRpy(P[:3, :3]), axis, (-2 * math.pi, 2 * math.pi)))
        parent, T_parent = f"link{i}", Wi
    P = np.linalg.inv(T_parent) @ flange
    links.append("tool0")
    joints.append(("flange", "fixed", parent, "tool0", P[:3, 3], pin.rpy.matrixToRpy(P[:3, :3]),
                   None, None))
    return _urdf("scrambled", links, joints), signs, offsets


def write_cell(tmp_path, urdf, flange: str, home, base_pose: dict | None = None,
               srdf=None, package_dirs=(), name: str = "cell"):
    """A cell file around a URDF (text, or a path to an existing file); returns its path."""
    if isinstance(urdf, str):
        path = tmp_path / f"{name}.urdf"
        path.write_text(urdf)
        urdf = path
    robot = {"urdf": str(urdf), "flange_frame": flange, "home": [float(v) for v in home],
             "package_dirs": [str(d) for d in package_dirs]}
    if srdf is not None:
        robot["srdf"] = str(srdf)
    if base_pose is not None:
        robot["base_pose"] = base_pose
    cell = {"name": name, "robot": robot,
            "tools": [{"name": "cup", "kind": "suction", "size": [0.04, 0.04],
                       "tcp": {"position": [0.01, 0.0, 0.12]}}],
            "camera": {"pose": {"position": [0.0, 0.0, 2.0]}}}
    out = tmp_path / f"{name}.json"
    out.write_text(json.dumps(cell))
    return out


def load(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a cell without an SRDF: computed collision pairs
        return load_robot(load_cell(path))


# --------------------------------------------------------------------------- checks


def _joints(robot):
    lo = np.maximum(robot.lower, -2 * math.pi) + 1e-6
    hi = np.minimum(robot.upper, 2 * math.pi) - 1e-6
    return st.lists(st.floats(0.0, 1.0), min_size=6, max_size=6).map(
        lambda u: lo + np.array(u) * (hi - lo))


def _same_angles(a, b, tol=1e-7):
    d = (np.asarray(a) - np.asarray(b) + math.pi) % (2 * math.pi) - math.pi
    return np.abs(d).max() < tol


def _away_from_singularities(robot, q) -> bool:
    th = ur_params(robot).dh_angles(q)
    return abs(math.sin(th[4])) > 1e-3 and abs(math.sin(th[2])) > 1e-3


def check_round_trip(robot, q, tool=0):
    """IK of FK(q): q first (seeded at q), every solution within limits and on the pose."""
    T = robot.fk_tcp(q, tool)
    sols = ik(robot, T, tool, seed=q)
    assert sols, "a pose reached by FK must have IK solutions"
    np.testing.assert_allclose(sols[0], q, atol=1e-7)
    for s in sols:
        assert robot.within_limits(s)
        np.testing.assert_allclose(robot.fk_tcp(s, tool), T, atol=1e-9)
    assert len({tuple(np.round(s, 6)) for s in sols}) == len(sols)
    return sols


def check_eight_branches(robot, q):
    """All 8 branches of a pose well inside the workspace, each FK-ing back, the seed's
    solution among them; and each solution's IK gives the same 8 back."""
    T = robot.fk_tcp(q, 0)
    sols = ik(robot, T, 0, seed=q)
    assert len(sols) == 8
    np.testing.assert_allclose(sols[0], q, atol=1e-7)
    for s in sols:
        np.testing.assert_allclose(robot.fk_tcp(s, 0), T, atol=1e-9)
        again = ik(robot, robot.fk_tcp(s, 0), 0, seed=q)
        assert len(again) == 8 and all(any(_same_angles(a, b) for b in again) for a in sols)


# --------------------------------------------------------------------------- example-robot-data


@pytest.fixture(scope="module")
def ur3(tmp_path_factory):
    d = tmp_path_factory.mktemp("ur3")
    return load(write_cell(d, ROBOTS / "ur_description/urdf/ur3_robot.urdf", "tool0",
                           [0.0, -1.57, 1.57, -1.57, -1.57, 0.0], package_dirs=[ROBOTS.parent]))


def test_bundled_kinds_are_the_detected_ones():
    for name, b in BUNDLED_ROBOTS.items():
        model = pin.buildModelFromUrdf(str(ROBOTS / b["urdf"]))
        if model.nq != 6:  # the Panda's fingers: the loader locks them
            assert b["kind"] == "generic", name
            continue
        assert detect_kind(model, b["flange"]) == b["kind"], name


def test_ur3_urdf_is_ur(ur3):
    assert ur3.kind == "ur"
    p = ur_params(ur3)
    assert (p.d1, p.a2, p.a3, p.d4, p.d5, p.d6) == pytest.approx(
        (0.1519, -0.24365, -0.21325, 0.11235, 0.08535, 0.0819), abs=1e-9)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_ur3_urdf_round_trip(ur3, data):
    q = data.draw(_joints(ur3))
    assume(_away_from_singularities(ur3, q))
    check_round_trip(ur3, q)


def test_ur5_gripper_urdf(tmp_path):
    r = load(write_cell(tmp_path, ROBOTS / "ur_description/urdf/ur5_gripper.urdf", "tool0",
                        [0.0, -1.57, 1.57, -1.57, -1.57, 0.0], package_dirs=[ROBOTS.parent]))
    assert r.kind == "ur" and r.dof == 6
    check_eight_branches(r, np.array([0.4, -2.0, 2.0, -1.6, -1.4, 0.3]))
    rng = np.random.default_rng(4)
    for q in rng.uniform(-math.pi, math.pi, (20, 6)):
        if _away_from_singularities(r, q):
            check_round_trip(r, q)


# --------------------------------------------------------------------------- ROS2 ur_description

MOUNTS = {
    "floor": None,
    "upside_down": {"position": [0.2, -0.1, 2.0], "orientation": [0.0, 1.0, 0.0, 0.0]},
    "wall": {"position": [0.0, 0.5, 1.0],
             "orientation": [math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0]},
}


@pytest.mark.parametrize("mount", list(MOUNTS))
@pytest.mark.parametrize("model", list(E_SERIES))
def test_ros2_e_series(tmp_path, model, mount):
    dh = E_SERIES[model]
    r = load(write_cell(tmp_path, ros2_ur_urdf(dh, model), "tool0",
                        [0.0, -1.57, 1.57, -1.57, -1.57, 0.0], base_pose=MOUNTS[mount]))
    assert r.kind == "ur"
    p = ur_params(r)
    assert (p.d1, p.a2, p.a3, p.d4, p.d5, p.d6) == pytest.approx(dh, abs=1e-9)
    check_eight_branches(r, np.array([0.4, -2.0, 2.0, -1.6, -1.4, 0.3]))
    rng = np.random.default_rng(7)
    for q in rng.uniform(r.lower, r.upper, (25, 6)):
        if _away_from_singularities(r, q):
            check_round_trip(r, q)


def test_ros2_mounted_inside_the_urdf(tmp_path):
    # upside down by a world → base_link joint of the URDF itself, on a wall by base_pose
    urdf = ros2_ur_urdf(E_SERIES["ur10e"], mount=((0.3, 0.2, 1.5), (math.pi, 0.0, 0.4)))
    r = load(write_cell(tmp_path, urdf, "tool0", [0.0, -1.57, 1.57, -1.57, -1.57, 0.0],
                        base_pose=MOUNTS["wall"]))
    assert r.kind == "ur"
    check_eight_branches(r, np.array([-0.7, -1.9, 1.1, 0.5, 1.2, -2.0]))


@pytest.fixture(scope="module")
def ur5e(tmp_path_factory):
    d = tmp_path_factory.mktemp("ur5e")
    return load(write_cell(d, ros2_ur_urdf(E_SERIES["ur5e"], "ur5e"), "tool0",
                           [0.0, -1.57, 1.57, -1.57, -1.57, 0.0], base_pose=MOUNTS["upside_down"]))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_ros2_ur5e_round_trip(ur5e, data):
    q = data.draw(_joints(ur5e))
    assume(_away_from_singularities(ur5e, q))
    check_round_trip(ur5e, q)


def test_ros2_ur5e_batch_matches_single(ur5e):
    rng = np.random.default_rng(2)
    qs = rng.uniform(ur5e.lower, ur5e.upper, (30, 6))
    Ts = np.array([ur5e.fk_tcp(q, 0) for q in qs])
    sols, valid = ik_batch(ur5e, Ts, 0, seed=ur5e.home)
    for i in range(30):
        single = ik(ur5e, Ts[i], 0, seed=ur5e.home)
        np.testing.assert_allclose(sols[i][valid[i]][: len(single)], np.array(single), atol=1e-9)


def test_nine_digit_quarter_turns_are_polished(ur5e):
    # ur_description writes π/2 as 1.570796327: the arm is a UR to ~1e-9 only, and the
    # closed-form solutions get a Newton step on the model itself
    p = ur_params(ur5e)
    assert 1e-12 < p.residual <= 1e-9
    rng = np.random.default_rng(11)
    for q in rng.uniform(-math.pi, math.pi, (30, 6)):
        T = ur5e.fk_tcp(q, 0)
        for s in ik(ur5e, T, 0, seed=q):
            np.testing.assert_allclose(ur5e.fk_tcp(s, 0), T, atol=1e-13)


def test_seed_picks_the_2pi_equivalent_on_ros2(ur5e):
    q = np.array([0.4, -1.2, 1.3, -1.6, -1.4, -1.0])
    seed = q.copy()
    seed[5] += 2 * math.pi - 0.2  # wrist 3 allows ±2π: the seed is nearer q5 + 2π
    sols = ik(ur5e, ur5e.fk_tcp(q, 0), 0, seed=seed)
    assert sols[0][5] == pytest.approx(q[5] + 2 * math.pi, abs=1e-7)


def test_calibrated_ur_falls_back_to_numeric(tmp_path):
    # a calibrated arm whose wrist-2 axis is tilted by 1e-4 rad is no exact UR: numeric IK
    urdf = ros2_ur_urdf(E_SERIES["ur5e"]).replace(
        f'<origin xyz="{_fmt((0, -0.0997, -2.044881182297852e-11))}" rpy="{QUARTER} 0.0 0.0"/>',
        f'<origin xyz="{_fmt((0, -0.0997, -2.044881182297852e-11))}" rpy="{QUARTER} 0.0 0.0001"/>')
    assert "0.0001" in urdf
    r = load(write_cell(tmp_path, urdf, "tool0", [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]))
    assert r.kind == "generic"
    with pytest.raises(ValueError, match="UR"):
        ur_params(r)
    q = np.array([0.4, -1.2, 1.3, -1.6, -1.4, 0.3])
    T = r.fk_tcp(q, 0)
    sols = ik(r, T, 0, seed=q)
    np.testing.assert_allclose(sols[0], q, atol=1e-6)
    for s in sols:
        np.testing.assert_allclose(r.fk_tcp(s, 0), T, atol=1e-9)


# --------------------------------------------------------------------------- scrambled layouts


def _fk(model, fid, q):
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    return pin.updateFramePlacement(model, data, fid).homogeneous


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), model=st.sampled_from(list(E_SERIES)),
       negative=st.booleans(), u=st.lists(st.floats(-math.pi, math.pi), min_size=6, max_size=6))
def test_scrambled_layouts_are_found(seed, model, negative, u):
    dh = E_SERIES[model]
    urdf, signs, offsets = scrambled_ur_urdf(dh, seed, negative)
    m = pin.buildModelFromXML(urdf)
    p = ur_layout(m, "tool0")
    assert p is not None
    # the intrinsic lengths are the arm's whatever the frames (signs follow the axis choice)
    np.testing.assert_allclose(np.abs([p.a2, p.a3, p.d4, p.d5]), np.abs(dh[1:5]), atol=1e-9)
    q = np.array(u)
    th = p.dh_angles(q)
    assume(abs(math.sin(th[4])) > 1e-3 and abs(math.sin(th[2])) > 1e-3)
    fid = m.getFrameId("tool0")
    T = _fk(m, fid, q)
    Q = ur_ik_flange(T, p)
    ok = ~np.isnan(Q).any(axis=1)
    assert any(_same_angles(s, q) for s in Q[ok])
    for s in Q[ok]:
        np.testing.assert_allclose(_fk(m, fid, s), T, atol=1e-9)


def test_scrambled_layout_through_load_robot(tmp_path):
    for seed in range(6):
        urdf, _, _ = scrambled_ur_urdf(E_SERIES["ur16e"], seed)
        r = load(write_cell(tmp_path, urdf, "tool0", np.zeros(6), name=f"s{seed}",
                            base_pose=MOUNTS["wall"]))
        assert r.kind == "ur"
        rng = np.random.default_rng(seed)
        for q in rng.uniform(-math.pi, math.pi, (10, 6)):
            if _away_from_singularities(r, q):
                check_round_trip(r, q)


def test_non_ur_arms_are_generic(tmp_path):
    kinova = pin.buildModelFromUrdf(str(ROBOTS / "kinova_description/robots/kinova.urdf"))
    assert detect_kind(kinova, "j2s6s200_end_effector") == "generic"
    xarm = pin.buildModelFromUrdf(str(ROBOTS / "xarm_description/urdf/xarm7.urdf"))
    assert detect_kind(xarm, "link_eef") == "generic"
    # a UR whose wrist 3 is not perpendicular to wrist 2
    bent = ros2_ur_urdf(E_SERIES["ur3e"]).replace('rpy="1.570796326589793', 'rpy="1.4')
    assert detect_kind(pin.buildModelFromXML(bent), "tool0") == "generic"


def test_flange_at_the_wrist_centre():
    # wrist_3_link's origin is where the last two axes meet (no d6): the DH flange is put
    # on the last axis anyway and the fixed transform after it absorbs the difference
    m = pin.buildModelFromUrdf(str(ROBOTS / "ur_description/urdf/ur3_robot.urdf"))
    p = ur_layout(m, "wrist_3_link")
    assert p is not None
    fid = m.getFrameId("wrist_3_link")
    rng = np.random.default_rng(3)
    for q in rng.uniform(-math.pi, math.pi, (20, 6)):
        if abs(math.sin(q[4])) < 1e-3 or abs(math.sin(q[2])) < 1e-3:
            continue
        T = _fk(m, fid, q)
        Q = ur_ik_flange(T, p)
        ok = ~np.isnan(Q).any(axis=1)
        assert any(_same_angles(s, q) for s in Q[ok])
        for s in Q[ok]:
            np.testing.assert_allclose(_fk(m, fid, s), T, atol=1e-9)
