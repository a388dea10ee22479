"""Compiled numeric IK: 7-DoF arms (Panda, xArm7), the Kinova Jaco (continuous joints,
loaded as revolute over ±2π), agreement with the UR closed form, determinism, batching."""

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planner.collision import _fk
from planner.ik import (
    NUMERIC_DISTINCT,
    ik,
    ik_batch,
    ik_numeric,
    numeric_chain,
    ur_params,
)
from tests.planner.test_ik_urdf import E_SERIES, ROBOTS, load, scrambled_ur_urdf, write_cell
from tests.robot_helpers import shipped_robot

PANDA = shipped_robot("panda_table")  # the session's robots (tests/conftest.py)
UR5 = shipped_robot("ur5_bin")


@pytest.fixture(scope="module")
def xarm7(tmp_path_factory):
    d = tmp_path_factory.mktemp("xarm7")
    return load(write_cell(d, ROBOTS / "xarm_description/urdf/xarm7.urdf", "link_eef",
                           [0.0, 0.0, 0.0, 0.5, 0.0, 0.5, 0.0], package_dirs=[ROBOTS.parent],
                           srdf=ROBOTS / "xarm_description/srdf/xarm7.srdf"))


@pytest.fixture(scope="module")
def kinova(tmp_path_factory):
    d = tmp_path_factory.mktemp("kinova")
    return load(write_cell(d, ROBOTS / "kinova_description/robots/kinova.urdf",
                           "j2s6s200_end_effector", [0.0, 2.9, 1.3, 4.2, 1.4, 0.0],
                           package_dirs=[ROBOTS.parent],
                           srdf=ROBOTS / "kinova_description/srdf/kinova.srdf"))


@pytest.fixture(scope="module", params=["panda", "xarm7", "kinova"])
def arm(request):
    return PANDA if request.param == "panda" else request.getfixturevalue(request.param)


def _joints(robot):
    lo, hi = robot.lower + 1e-6, robot.upper - 1e-6
    return st.lists(st.floats(0.0, 1.0), min_size=robot.dof, max_size=robot.dof).map(
        lambda u: lo + np.array(u) * (hi - lo))


def _check_solutions(robot, sols, T, seed):
    for s in sols:
        assert robot.within_limits(s)
        np.testing.assert_allclose(robot.fk_tcp(s, 0), T, atol=1e-9)
    d = [np.linalg.norm(s - seed) for s in sols]
    assert d == sorted(d), "ranked by distance to the seed"
    for i in range(len(sols)):
        for j in range(i):
            d = (sols[i] - sols[j] + math.pi) % (2 * math.pi) - math.pi
            assert np.abs(d).max() >= NUMERIC_DISTINCT


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_round_trip(arm, data):
    q = data.draw(_joints(arm))
    T = arm.fk_tcp(q, 0)
    sols = ik(arm, T, 0, seed=q)
    assert sols and len(sols) <= 8
    np.testing.assert_allclose(sols[0], q, atol=1e-9)  # the seed is the first start
    _check_solutions(arm, sols, T, q)


def test_found_from_home(arm):
    """Seeded at home, the other starts find a solution of almost every reachable pose.

    Multi-start IK is not complete: a pose whose only solutions have several joints at a
    limit is sometimes missed (3 of these 150 for the Panda, none for the others). So this is a
    rate over a fixed, seeded set of configurations (uniform within the limits, a third
    of the joints moved to within 2 % of a limit), not a property of every pose."""
    rng = np.random.default_rng(7)
    lo, hi = arm.lower + 1e-6, arm.upper - 1e-6
    found = 0
    n = 150
    for _ in range(n):
        u = rng.uniform(0.0, 1.0, arm.dof)
        edge = rng.random(arm.dof) < 1 / 3
        u[edge] = np.where(u[edge] < 0.5, 0.02, 0.98)
        T = arm.fk_tcp(lo + u * (hi - lo), 0)
        away = ik(arm, T, 0)
        _check_solutions(arm, away, T, arm.home)
        found += bool(away)
    assert found >= 0.97 * n, f"{found} of {n} poses solved from home"


def test_seven_dof_arms_get_several_solutions(xarm7):
    # the redundant arms have a continuum of solutions; the starts give spread-out ones
    for robot in (PANDA, xarm7):
        rng = np.random.default_rng(5)
        counts = []
        for q in rng.uniform(robot.lower, robot.upper, (30, robot.dof)):
            sols = ik(robot, robot.fk_tcp(q, 0), 0)
            counts.append(len(sols))
        assert np.mean(counts) >= 4, (robot.cell.name, counts)


def test_deterministic_and_batched_like_single(arm):
    rng = np.random.default_rng(8)
    qs = rng.uniform(arm.lower, arm.upper, (12, arm.dof))
    Ts = np.array([arm.fk_tcp(q, 0) for q in qs])
    sols, valid = ik_batch(arm, Ts, 0)
    assert sols.shape == (12, 8, arm.dof) and valid.shape == (12, 8)
    for i in range(12):
        single = ik(arm, Ts[i], 0)
        assert len(single) == valid[i].sum()
        np.testing.assert_array_equal(sols[i][valid[i]], np.array(single).reshape(-1, arm.dof))
        assert np.all(np.isnan(sols[i][~valid[i]]))
        again = ik(arm, Ts[i], 0)
        np.testing.assert_array_equal(np.array(again), np.array(single))


def test_ik_numeric_options():
    q = np.array([0.3, -0.5, 0.2, -2.0, 0.1, 1.8, 0.6])
    Tb = np.linalg.inv(PANDA.T_world_base) @ PANDA.fk_flange(q)
    # one start from a seed near q: q's neighbourhood, as a line follower uses it
    one = ik_numeric(PANDA, Tb, q + 0.02, 1, starts=1, iterations=50)
    assert len(one) == 1 and np.abs(one[0] - q).max() < 0.1
    many = ik_numeric(PANDA, Tb, q, 8, starts=40)
    other = ik_numeric(PANDA, Tb, q, 8, starts=40, rng_seed=3)
    assert len(many) == len(other) == 8
    assert not np.array_equal(np.array(many[1:]), np.array(other[1:]))
    for s in many + other:
        np.testing.assert_allclose(PANDA.fk_flange(s), PANDA.fk_flange(q), atol=1e-9)


def test_unreachable_pose_is_empty(xarm7):
    T = np.eye(4)
    T[:3, 3] = [3.0, 0.0, 0.5]
    assert ik(xarm7, T, 0) == []
    _, valid = ik_batch(xarm7, T[None], 0)
    assert not valid.any()


def test_numeric_solutions_are_closed_form_ones():
    # on a UR the numeric IK finds (some of) the closed-form branches, exactly
    rng = np.random.default_rng(6)
    for q in rng.uniform(-math.pi, math.pi, (15, 6)):
        th = ur_params(UR5).dh_angles(q)
        if abs(math.sin(th[4])) < 1e-2 or abs(math.sin(th[2])) < 1e-2:
            continue
        T = UR5.fk_tcp(q, 0)
        closed = ik(UR5, T, 0)
        Tb = np.linalg.inv(UR5.T_world_base) @ T @ np.linalg.inv(UR5.T_flange_tcp(0))
        numeric = ik_numeric(UR5, Tb, UR5.home)
        assert numeric
        for s in numeric:
            assert min(np.abs(s - c).max() for c in closed) < 1e-7


# --------------------------------------------------------------------------- continuous joints


def test_kinova_continuous_joints_span_two_turns(kinova):
    cont = [0, 3, 5]  # joints 1, 4 and 6 are continuous in the URDF
    np.testing.assert_allclose(kinova.lower[cont], -2 * math.pi)
    np.testing.assert_allclose(kinova.upper[cont], 2 * math.pi)
    assert kinova.kind == "generic"


def test_kinova_seed_picks_the_2pi_equivalent(kinova):
    q = np.array([-1.0, 2.9, 1.3, 4.2, 1.4, -2.5])
    T = kinova.fk_tcp(q, 0)
    seed = q.copy()
    seed[0] += 2 * math.pi - 0.1
    seed[5] += 2 * math.pi + 0.1
    sols = ik(kinova, T, 0, seed=seed)
    assert sols[0][0] == pytest.approx(q[0] + 2 * math.pi, abs=1e-7)
    assert sols[0][5] == pytest.approx(q[5] + 2 * math.pi, abs=1e-7)
    np.testing.assert_allclose(sols[0][1:5], q[1:5], atol=1e-7)
    _check_solutions(kinova, sols, T, seed)


def test_kinova_solutions_are_not_2pi_copies(kinova):
    # q and q + 2π on a continuous joint are one solution: only the one nearest the seed
    rng = np.random.default_rng(12)
    for q in rng.uniform(kinova.lower, kinova.upper, (20, 6)):
        sols = ik(kinova, kinova.fk_tcp(q, 0), 0, seed=q)
        for i in range(len(sols)):
            for j in range(i):
                d = (sols[i] - sols[j] + math.pi) % (2 * math.pi) - math.pi
                assert np.abs(d).max() >= NUMERIC_DISTINCT
        for s in sols:  # and each joint is the equivalent nearest the seed within limits
            for j in range(6):
                other = s[j] + 2 * math.pi * np.sign(q[j] - s[j])
                inside = kinova.lower[j] <= other <= kinova.upper[j]
                assert abs(s[j] - q[j]) <= abs(other - q[j]) + 1e-9 or not inside


def test_kinova_round_trip_over_two_turns(kinova):
    # targets reached with continuous joints beyond ±π, seeded there: found there
    rng = np.random.default_rng(13)
    for _ in range(20):
        q = rng.uniform(kinova.lower, kinova.upper)
        q[[0, 3, 5]] = rng.choice([-1.0, 1.0], 3) * rng.uniform(math.pi, 2 * math.pi - 0.01, 3)
        T = kinova.fk_tcp(q, 0)
        sols = ik(kinova, T, 0, seed=q)
        np.testing.assert_allclose(sols[0], q, atol=1e-9)
        _check_solutions(kinova, sols, T, q)


# --------------------------------------------------------------------------- the chain


def test_chain_fk_matches_pinocchio_with_negative_axes():
    # joints about −x, −y, −z are pinocchio's RevoluteUnaligned: two rows of the chain
    m = pin.buildModelFromXML(scrambled_ur_urdf(E_SERIES["ur5e"], 3, negative_axes=True)[0])
    assert any(m.joints[j].shortname() == "JointModelRevoluteUnaligned" for j in range(1, 7))
    fid = m.getFrameId("tool0")
    ch = numeric_chain(m, fid)
    data = m.createData()
    T = np.empty((ch.jf.shape[0], 12))
    rng = np.random.default_rng(0)
    for q in rng.uniform(-math.pi, math.pi, (20, 6)):
        _fk(q, ch.jf, ch.ji, T)
        R = T[ch.fl_row, :9].reshape(3, 3) @ ch.fl[:9].reshape(3, 3)
        p = T[ch.fl_row, :9].reshape(3, 3) @ ch.fl[9:] + T[ch.fl_row, 9:]
        pin.forwardKinematics(m, data, q)
        M = pin.updateFramePlacement(m, data, fid)
        np.testing.assert_allclose(R, M.rotation, atol=1e-12)
        np.testing.assert_allclose(p, M.translation, atol=1e-12)
