"""The fast collision model is conservative, and exact where it matters.

The sphere model may report contacts the meshes do not have; ``exact_free`` confirms
those contacts on the meshes, so it agrees with a full mesh check (coal, with the
world's margin) on every configuration, and the planner never refuses or detours
around a configuration the meshes call free. Checked on the shipped robots and on
robots no shipped cell uses, among random obstacles close to the arm.
"""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planner.bench_motion import ProblemFile, _obstacles, problem_robot
from planner.collision import CollisionWorld
from planner.motion import TrajectoryConfig, plan_motion

HERE = Path(__file__).resolve().parent

ROBOTS = {
    "ur5": {"model": "ur5"},
    "ur10": {"model": "ur10"},
    "panda": {"model": "panda", "flange_frame": "panda_link8"},
    # not used by any shipped cell
    "ur5_gripper": {"urdf": "ur_description/urdf/ur5_gripper.urdf",
                    "srdf": "ur_description/srdf/ur5_gripper.srdf", "flange_frame": "tool0"},
    "xarm7": {"urdf": "xarm_description/urdf/xarm7.urdf",
              "srdf": "xarm_description/srdf/xarm7.srdf", "flange_frame": "link_eef"},
}


def _obstacle_file(spec: dict, rng) -> ProblemFile:
    obs = []
    for _ in range(8):
        r, a = rng.uniform(0.25, 0.7), rng.uniform(-np.pi, np.pi)
        c = [float(r * np.cos(a)), float(r * np.sin(a)), float(rng.uniform(0.0, 0.8))]
        obs.append({"type": "box", "half_extents": [float(x) for x in rng.uniform(0.02, 0.15, 3)],
                    "pose": {"position": c}})
    return ProblemFile.model_validate({"robot": spec, "problems": [
        {"name": "x", "obstacles": obs, "start": [], "goal": []}]})


@pytest.fixture(scope="module", params=list(ROBOTS))
def world(request):
    pf = _obstacle_file(ROBOTS[request.param], np.random.default_rng(3))
    robot = problem_robot(pf, HERE / "x.json")
    return CollisionWorld(robot, obstacles=_obstacles(pf.problems[0]))


def _mesh_free_with_margin(world, q) -> bool:
    """Every checked mesh pair farther apart than the margin (a full coal check)."""
    mesh = world.mesh_model()
    data = mesh.geom.createData()
    for req in data.collisionRequests:
        req.security_margin = world.margin
    return not pin.computeCollisions(world.robot.model, world.robot.model.createData(),
                                     mesh.geom, data, np.asarray(q, float), True)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.floats(0.0, 1.0), min_size=7, max_size=7))
def test_exact_free_agrees_with_the_meshes(world, u):
    robot = world.robot
    q = robot.lower + np.asarray(u[: robot.dof]) * (robot.upper - robot.lower)
    mesh = _mesh_free_with_margin(world, q)
    assert world.exact_free(q) == mesh
    if world.config_free(q):  # conservative: the spheres never call a mesh contact free
        assert mesh


def test_spheres_reject_some_configurations_the_meshes_free(world):
    """The case exact_free exists for: without it these would be refused."""
    robot = world.robot
    Q = np.random.default_rng(0).uniform(robot.lower, robot.upper, (400, robot.dof))
    spheres = world.configs_free(Q)
    exact = np.array([world.exact_free(q) for q in Q])
    assert np.all(exact[spheres])
    assert (exact & ~spheres).any()


def test_a_goal_only_the_spheres_reject_is_reached(world):
    """A start or goal in sphere contact but free on the meshes is planned to, never
    refused, by every motion kind that can reach it."""
    robot = world.robot
    rng = np.random.default_rng(1)
    Q = rng.uniform(robot.lower, robot.upper, (3000, robot.dof))
    free = world.configs_free(Q)
    goal = next(q for q, f in zip(Q, free, strict=True) if not f and world.exact_free(q))
    near = [q for q in Q[free] if np.abs(q - goal).max() < 0.6 and world.exact_free(q)]
    start = near[0] if near else next(q for q in Q[free])
    res = plan_motion(world, robot, start, goal, TrajectoryConfig(kind="planned"), seed=0)
    assert res.ok, res.reason
    assert res.certificate.model == "spheres+mesh"
    np.testing.assert_allclose(res.path[-1], goal)
