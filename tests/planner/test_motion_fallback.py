"""Planned motions ask the meshes where the conservative sphere model touches."""

from pathlib import Path

import numpy as np
import pytest

from planner.bench_motion import _obstacles, load_problems, mesh_recheck, problem_robot
from planner.collision import CollisionWorld
from planner.motion import TrajectoryConfig, _MeshFallback, plan_motion

PROBLEMS = Path(__file__).resolve().parents[2] / "benchmarks" / "problems" / "ur5_random.json"


@pytest.fixture(scope="module")
def setup():
    pf = load_problems(PROBLEMS)
    robot = problem_robot(pf, PROBLEMS)
    # p27: its goal is in collision on the sphere model (upper_arm_link ↔ wrist_3_link),
    # free with more than the margin on the meshes
    p = next(x for x in pf.problems if x.name == "p27")
    return robot, CollisionWorld(robot, obstacles=_obstacles(p)), np.array(p.start), \
        np.array(p.goal)


def test_sphere_colliding_goal_is_reached_with_the_meshes(setup):
    robot, world, start, goal = setup
    assert world.config_free(start) and not world.config_free(goal)
    res = plan_motion(world, robot, start, goal, TrajectoryConfig(kind="planned"), seed=2)
    assert res.ok, res.reason
    assert res.certificate.model == "spheres+mesh"
    np.testing.assert_allclose(res.path[[0, -1]], [start, goal])
    ok, first = mesh_recheck(world, res.path, 0.005)
    assert ok, first


def test_joint_kind_confirms_sphere_contacts_on_the_meshes(setup):
    robot, world, start, goal = setup
    res = plan_motion(world, robot, start, goal, TrajectoryConfig(kind="joint"))
    # the goal is free on the meshes, so it is never refused as "in collision"
    assert not (res.reason or "").startswith("target in collision")
    if res.ok:
        assert res.certificate.model == "spheres+mesh"
        assert mesh_recheck(world, res.path, 0.005)[0]
    else:
        assert res.reason.startswith("joint line collides")


def test_fallback_is_never_freer_than_the_meshes(setup):
    robot, world, _, _ = setup
    check = _MeshFallback(world)
    mesh = world.mesh_model()
    Q = np.random.default_rng(0).uniform(robot.lower, robot.upper, (200, robot.dof))
    free = check.configs_free(Q)
    spheres = world.configs_free(Q)
    assert np.all(free[spheres])  # the sphere model's free answers are kept
    assert free.sum() > spheres.sum()  # and the meshes free some the spheres reject
    for q in Q[free & ~spheres]:
        assert not mesh.in_collision(q)
        assert mesh.min_distance(q) >= world.margin - 1e-9
    for q, f in zip(Q[:40], free[:40], strict=True):
        assert check.config_free(q) == f
