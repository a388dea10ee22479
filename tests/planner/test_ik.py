"""IK: closed-form UR (all branches, FK round trips to 1e-9), numeric IK for the Panda."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from planner.ik import (
    ik,
    ik_batch,
    nearest_equivalents,
    ur_ik_dh,
    ur_ik_dh_batch,
    ur_ik_flange,
    ur_params,
)
from tests.robot_helpers import shipped_robot

# the session's robots (the ``ur5``, ``ur10``, ``panda`` fixtures), needed here at collection
UR5 = shipped_robot("ur5_bin")
UR10 = shipped_robot("ur10_palletizing")
PANDA = shipped_robot("panda_table")


def _same_angles(a, b, tol=1e-6):
    d = (np.asarray(a) - np.asarray(b) + math.pi) % (2 * math.pi) - math.pi
    return np.abs(d).max() < tol


def _joints(robot):
    # a hair inside the limits: a solution found to 1e-9 must not fall just outside them
    lo = np.maximum(robot.lower, -2 * math.pi) + 1e-6
    hi = np.minimum(robot.upper, 2 * math.pi) - 1e-6
    return st.lists(st.floats(0.0, 1.0), min_size=robot.dof, max_size=robot.dof).map(
        lambda u: lo + np.array(u) * (hi - lo)
    )


def test_dh_frames_match_pinocchio():
    p = ur_params(UR5)
    # the URDF base is the DH base turned by π about z
    np.testing.assert_allclose(p.C_base[:3, :3], np.diag([-1.0, -1.0, 1.0]), atol=1e-12)
    assert p.d1 == pytest.approx(0.089159) and p.a2 == pytest.approx(-0.425)


@pytest.mark.parametrize("robot", [UR5, UR10], ids=["ur5", "ur10"])
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_ur_round_trip(robot, data):
    q = data.draw(_joints(robot))
    # away from the wrist (sin q5 = 0) and elbow (sin q3 = 0) singularities, where the
    # solutions form a continuum and IK returns one representative
    assume(abs(math.sin(q[4])) > 1e-3 and abs(math.sin(q[2])) > 1e-3)
    tool = data.draw(st.integers(0, len(robot.tools) - 1))
    T = robot.fk_tcp(q, tool)
    sols = ik(robot, T, tool, seed=q)
    assert sols, "a pose reached by FK must have IK solutions"
    # q itself is among them (exactly, since the seed picks its 2π-equivalent), ranked first
    np.testing.assert_allclose(sols[0], q, atol=1e-7)
    assert len(sols) <= 8
    for s in sols:
        assert robot.within_limits(s)
        np.testing.assert_allclose(robot.fk_tcp(s, tool), T, atol=1e-9)
    # without a seed the solution set still contains q up to 2π
    assert any(_same_angles(s, q) for s in ik(robot, T, tool))


@settings(max_examples=30, deadline=None)
@given(q=_joints(UR5))
def test_flange_solutions_all_branches(q):
    assume(abs(math.sin(q[4])) > 1e-3 and abs(math.sin(q[2])) > 1e-3)
    Tb = np.linalg.inv(UR5.T_world_base) @ UR5.fk_flange(q)
    Q = ur_ik_flange(Tb, ur_params(UR5))
    assert Q.shape == (8, 6)
    ok = ~np.isnan(Q).any(axis=1)
    assert ok.sum() >= 1
    for s in Q[ok]:
        np.testing.assert_allclose(UR5.fk_flange(s), UR5.fk_flange(q), atol=1e-9)
    assert any(_same_angles(s, q) for s in Q[ok])


def test_scalar_and_batched_closed_form_agree():
    p = ur_params(UR5)
    rng = np.random.default_rng(3)
    for _ in range(50):
        q = rng.uniform(-math.pi, math.pi, 6)
        T = p.C_base_inv @ np.linalg.inv(UR5.T_world_base) @ UR5.fk_flange(q) @ p.C_flange_inv
        a = np.array(ur_ik_dh(T, p))
        b = ur_ik_dh_batch(T[None], p)[0]
        np.testing.assert_allclose(a, b[~np.isnan(b).any(axis=1)], atol=1e-12)


def test_compiled_matches_numpy_reference():
    # ik() (compiled) against the vectorised numpy closed form + limits + ranking
    p = ur_params(UR5)
    rng = np.random.default_rng(9)
    for _ in range(30):
        q = rng.uniform(UR5.lower, UR5.upper)
        seed = rng.uniform(UR5.lower, UR5.upper)
        T = UR5.fk_tcp(q, 0)
        Td = p.C_base_inv @ np.linalg.inv(UR5.T_world_base) @ T @ np.linalg.inv(
            UR5.T_flange_tcp(0)) @ p.C_flange_inv
        Q, ok = nearest_equivalents(UR5, ur_ik_dh_batch(Td[None], p)[0], seed)
        ref = Q[ok][np.argsort(np.linalg.norm(Q[ok] - seed, axis=1), kind="stable")]
        got = np.array(ik(UR5, T, 0, seed=seed))
        assert len(got) == len(ref)
        np.testing.assert_allclose(got, ref, atol=1e-9)


def test_batch_matches_single():
    rng = np.random.default_rng(1)
    qs = rng.uniform(-math.pi, math.pi, (40, 6))
    qs[:, 2] = rng.uniform(-3.0, 3.0, 40)
    Ts = np.array([UR5.fk_tcp(q, 0) for q in qs])
    sols, valid = ik_batch(UR5, Ts, 0, seed=UR5.home)
    assert sols.shape == (40, 8, 6) and valid.shape == (40, 8)
    for i in range(40):
        single = ik(UR5, Ts[i], 0, seed=UR5.home)
        got = sols[i][valid[i]]
        assert len(got) >= len(single)
        np.testing.assert_allclose(got[: len(single)], np.array(single), atol=1e-9)
        assert np.all(np.isnan(sols[i][~valid[i]]))


def test_singular_poses_still_fk_back():
    for q in ([0.3, -1.2, 1.0, 0.4, 0.0, 0.7], [0.3, -1.2, 0.0, 0.4, 1.0, 0.7]):
        T = UR5.fk_tcp(q, 0)
        sols = ik(UR5, T, 0)
        assert sols
        for s in sols:
            np.testing.assert_allclose(UR5.fk_tcp(s, 0), T, atol=1e-9)


def test_unreachable_pose_is_empty():
    T = np.eye(4)
    T[:3, 3] = [2.5, 0.0, 0.5]
    assert ik(UR5, T, 0) == []
    _, valid = ik_batch(UR5, T[None], 0)
    assert not valid.any()
    assert ik(PANDA, T, 0) == []


def test_seed_picks_the_2pi_equivalent():
    q = UR5.home.copy()
    seed = q.copy()
    seed[0] += 2 * math.pi - 0.1  # shoulder pan allows ±2π: the seed is nearer q0 + 2π
    sols = ik(UR5, UR5.fk_tcp(q, 0), 0, seed=seed)
    assert sols[0][0] == pytest.approx(q[0] + 2 * math.pi, abs=1e-7)
    assert np.linalg.norm(sols[0] - seed) <= min(np.linalg.norm(s - seed) for s in sols) + 1e-12


def test_limits_filter_solutions():
    # elbow limited to ±π: every returned elbow value is within it
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = rng.uniform(UR5.lower, UR5.upper)
        for s in ik(UR5, UR5.fk_tcp(q, 0), 0):
            assert UR5.within_limits(s)


def test_panda_numeric_ik():
    rng = np.random.default_rng(2)
    for _ in range(4):
        q = rng.uniform(PANDA.lower, PANDA.upper)
        T = PANDA.fk_tcp(q, 0)
        sols = ik(PANDA, T, 0, seed=q + 0.05, max_solutions=3)
        assert 1 <= len(sols) <= 3
        for s in sols:
            assert PANDA.within_limits(s)
            np.testing.assert_allclose(PANDA.fk_tcp(s, 0), T, atol=1e-9)
        # seeded next to q, the nearest solution is q's own neighbourhood
        assert np.abs(sols[0] - q).max() < 0.2
