"""Motions on the real collision world: joint line, Cartesian line, planned; timing limits."""

import numpy as np
import pinocchio as pin
import pytest
from pydantic import ValidationError

from planner.cell import BoxShape, Obstacle
from planner.collision import CollisionWorld
from planner.geometry import Pose
from planner.motion import (
    MotionResult,
    TrajectoryConfig,
    check_limits,
    path_length,
    plan_linear,
    plan_motion,
    shortcut,
)
from tests.robot_helpers import shipped_robot

ROBOT = shipped_robot("ur5_bin")  # the session's ``ur5`` (tests/conftest.py)
Q_MID = np.array([-1.2, -1.3, 1.4, -1.67, -1.57, 0.0])
Q0 = Q_MID + [-0.9, 0, 0, 0, 0, 0]
Q1 = Q_MID + [0.9, 0, 0, 0, 0, 0]


@pytest.fixture(scope="module")
def world():
    return CollisionWorld(ROBOT)


@pytest.fixture(scope="module")
def screen_world():
    """The bin cell plus a screen where the TCP passes when the base turns Q0 → Q1."""
    c = ROBOT.fk_tcp(Q_MID, 0)[:3, 3]
    screen = Obstacle(name="screen", shape=BoxShape(half_extents=(0.08, 0.08, 0.12)),
                      pose=Pose(position=tuple(c)))
    return CollisionWorld(ROBOT, obstacles=ROBOT.cell.all_obstacles() + [screen])


def _assert_good_trajectory(res: MotionResult, speed=1.0, acc=1.0):
    assert res.ok, res.reason
    tr = res.trajectory
    assert check_limits(tr, ROBOT.vmax * speed, ROBOT.amax * acc) == []
    assert tr.joint_names == ROBOT.joint_names
    np.testing.assert_allclose(tr.q[0], res.path[0], atol=1e-12)
    np.testing.assert_allclose(tr.end, res.path[-1], atol=1e-12)


def test_config_defaults_and_validation():
    cfg = TrajectoryConfig()
    assert (cfg.kind, cfg.speed, cfg.acceleration, cfg.max_planning_s, cfg.collision,
            cfg.singularity_check) == ("joint", 1.0, 1.0, 1.0, True, True)
    for bad in ({"speed": 0}, {"speed": 1.5}, {"kind": "spline"}, {"unknown": 1}):
        with pytest.raises(ValidationError):
            TrajectoryConfig(**bad)
    assert TrajectoryConfig.model_fields["speed"].description


def test_joint_line_free(world):
    res = plan_motion(world, ROBOT, Q0, Q1, TrajectoryConfig(speed=0.5, acceleration=0.25))
    _assert_good_trajectory(res, 0.5, 0.25)
    assert len(res.path) == 2 and res.certificate.ok and res.certificate.model == "spheres"
    assert world.certify(res.path, 0.02, model="mesh").ok
    # slower limits give a longer trajectory than full speed
    fast = plan_motion(world, ROBOT, Q0, Q1, TrajectoryConfig())
    assert fast.trajectory.duration < res.trajectory.duration


def test_joint_line_collides_names_the_pair(screen_world):
    res = plan_motion(screen_world, ROBOT, Q0, Q1, TrajectoryConfig(kind="joint"))
    assert not res.ok and res.trajectory is None
    assert res.reason.startswith("joint line collides:") and "screen" in res.reason
    # without collision checking the same line is accepted
    res = plan_motion(screen_world, ROBOT, Q0, Q1, TrajectoryConfig(collision=False))
    assert res.ok and res.certificate is None


def test_planned_goes_around_the_obstacle(screen_world):
    res = plan_motion(screen_world, ROBOT, Q0, Q1, TrajectoryConfig(kind="planned"), seed=3)
    _assert_good_trajectory(res)
    assert res.stats["method"] == "rrtconnect"
    assert len(res.path) >= 3
    assert res.stats["length_after"] <= res.stats["length_before"] + 1e-9
    assert res.stats["length_after"] == pytest.approx(path_length(res.path))
    assert screen_world.path_free(res.path, 0.02)
    cert = screen_world.certify(res.path, 0.02, model="mesh")
    assert cert.ok and cert.model == "mesh", cert.first_collision


def test_planned_takes_the_direct_line_when_free(world):
    res = plan_motion(world, ROBOT, Q0, Q1, TrajectoryConfig(kind="planned"))
    assert res.ok and res.stats["method"] == "direct" and len(res.path) == 2


def test_endpoints_in_collision_and_limits(screen_world):
    res = plan_motion(screen_world, ROBOT, Q0, Q_MID, TrajectoryConfig(kind="planned"))
    assert not res.ok and res.reason.startswith("target in collision") and "screen" in res.reason
    res = plan_motion(screen_world, ROBOT, Q_MID, Q0, TrajectoryConfig())
    assert not res.ok and res.reason.startswith("start in collision")
    bad = Q1.copy()
    bad[2] = 4.0  # the elbow is limited to ±π
    res = plan_motion(screen_world, ROBOT, Q0, bad, TrajectoryConfig())
    assert not res.ok and "elbow_joint" in res.reason and "limits" in res.reason


def test_shortcut_never_lengthens(screen_world):
    res = plan_motion(screen_world, ROBOT, Q0, Q1, TrajectoryConfig(kind="planned"), seed=1)
    detour = np.array([Q0, Q0 + [0, -0.6, 0, 0, 0, 0], Q1 + [0, -0.6, 0, 0, 0, 0], Q1])
    if screen_world.path_free(detour, 0.02):
        out, _ = shortcut(screen_world, detour, 0.02, seed=0)
        assert path_length(out) <= path_length(detour) + 1e-9
        assert screen_world.path_free(out, 0.02)
    assert res.ok


def test_linear_moves_on_a_straight_line(world):
    T0 = ROBOT.fk_tcp(ROBOT.home, 0)
    T1 = T0.copy()
    T1[:3, 3] += [0.1, 0.05, -0.1]
    res = plan_linear(world, ROBOT, ROBOT.home, T1, TrajectoryConfig(kind="linear"), tool=0)
    _assert_good_trajectory(res)
    np.testing.assert_allclose(ROBOT.fk_tcp(res.trajectory.end, 0), T1, atol=1e-9)
    # every trajectory sample is on the segment (interpolated IK samples: within 1 mm)
    a, b = T0[:3, 3], T1[:3, 3]
    u = (b - a) / np.linalg.norm(b - a)
    for q in res.trajectory.q[::5]:
        T = ROBOT.fk_tcp(q, 0)
        p = T[:3, 3] - a
        assert np.linalg.norm(p - (p @ u) * u) < 1e-3
        assert np.linalg.norm(pin.log3(T0[:3, :3].T @ T[:3, :3])) < 1e-2
    # the joint-target form reaches the same joints
    q1 = res.trajectory.end
    again = plan_motion(world, ROBOT, ROBOT.home, q1, TrajectoryConfig(kind="linear"))
    assert again.ok and np.abs(again.path[-1] - q1).max() < 1e-6


def test_linear_refuses_a_wrist_singularity(world):
    # the line between two wrist poses on either side of q5 = 0 crosses the singularity
    qa = np.array([0.0, -1.4, 1.6, -1.77, 0.25, 0.0])
    qb = qa.copy()
    qb[4] = -0.25
    res = plan_linear(world, ROBOT, qa, ROBOT.fk_tcp(qb, 0), TrajectoryConfig(kind="linear"))
    assert not res.ok
    assert "singularity" in res.reason or "jumps" in res.reason, res.reason


def test_linear_refuses_unreachable_targets(world):
    T = ROBOT.fk_tcp(ROBOT.home, 0)
    T[:3, 3] = [1.5, 0.0, 0.3]
    res = plan_linear(world, ROBOT, ROBOT.home, T, TrajectoryConfig(kind="linear"))
    assert not res.ok and "reachable workspace" in res.reason


def test_linear_refuses_collisions(screen_world):
    T0 = ROBOT.fk_tcp(Q0, 0)
    c = ROBOT.fk_tcp(Q_MID, 0)[:3, 3]
    T1 = T0.copy()
    T1[:3, 3] = c + 0.5 * (c - T0[:3, 3])  # straight through the screen
    res = plan_linear(screen_world, ROBOT, Q0, T1, TrajectoryConfig(kind="linear"))
    assert not res.ok and "collides" in res.reason and "screen" in res.reason


def test_panda_joint_and_linear(panda):
    robot = panda
    w = CollisionWorld(robot)
    q1 = robot.home + np.array([0.3, 0.1, 0.0, 0.1, 0.0, 0.1, 0.0])
    res = plan_motion(w, robot, robot.home, q1, TrajectoryConfig(kind="joint"))
    assert res.ok and check_limits(res.trajectory, robot.vmax, robot.amax) == []
    T1 = robot.fk_tcp(robot.home, 0)
    T1[:3, 3] += [0.0, 0.05, -0.05]
    res = plan_linear(w, robot, robot.home, T1, TrajectoryConfig(kind="linear"))
    assert res.ok, res.reason
    np.testing.assert_allclose(robot.fk_tcp(res.trajectory.end, 0), T1, atol=1e-8)
