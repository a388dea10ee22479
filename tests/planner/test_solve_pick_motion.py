"""MoveToPick's straight approach and retreat: distance and direction (cell ur5_bin)."""

import numpy as np
import pytest

from planner.actions import ActionError, MoveToPick, RelativeMove, validate_skeleton
from planner.cell import load_cell
from planner.geometry import Pose, inverse
from planner.grasps import synthetic_bin_perception
from planner.motion import TrajectoryConfig, check_limits
from planner.robot import load_robot
from planner.solve import Planner, PlanState

BUDGET = 120.0  # a safety stop only: compiling the collision kernels may come first
PLANNED = TrajectoryConfig(kind="planned")
LIFT = RelativeMove("lift", Pose(position=(0, 0, 0.2)), "world", TrajectoryConfig(kind="linear"))


@pytest.fixture(scope="module")
def robot():
    return load_robot(load_cell("ur5_bin"))


@pytest.fixture(scope="module")
def planner(robot):
    return Planner(robot, seed=0)


@pytest.fixture(scope="module")
def state(robot):
    perception = synthetic_bin_perception(robot.cell, 20, 16, seed=0)
    return PlanState(jps=robot.home.copy(), perception={"camera": perception})


def _stops(tr) -> list[int]:
    return [i for i in range(1, len(tr.t) - 1) if not np.any(tr.qd[i])]


def test_approach_along_a_direction_of_the_grasp_frame(planner, robot, state):
    d = np.array([0.0, 1.0, 2.0]) / np.sqrt(5.0)  # tilted: not along the tool axis
    res = planner.solve(state, [MoveToPick("pick", "camera", PLANNED, approach=0.04,
                                           approach_direction=(0.0, 1.0, 2.0)), LIFT],
                        time_budget_s=BUDGET)
    assert res.ok, res.failure
    tr = res.steps[0].trajectory
    T_grasp = robot.fk_tcp(tr.q[-1], 0)
    T_pre = robot.fk_tcp(tr.q[_stops(tr)[-1]], 0)
    # the pre-grasp pose is 4 cm back against the direction, in the grasp frame
    np.testing.assert_allclose((inverse(T_grasp) @ T_pre)[:3, 3], -0.04 * d, atol=1e-6)


def test_retreat_straight_up_after_the_grasp(planner, robot, state):
    res = planner.solve(state, [MoveToPick("pick", "camera", PLANNED, approach=0.05,
                                           retreat=0.06), LIFT], time_budget_s=BUDGET)
    assert res.ok, res.failure
    pick, lift = res.steps
    tr = pick.trajectory
    assert check_limits(tr, robot.vmax, robot.amax, tol=1e-6) == []
    g = pick.grasp_point
    assert g is not None and g in _stops(tr)
    T_grasp = robot.fk_tcp(tr.q[g], 0)
    T_end = robot.fk_tcp(tr.q[-1], 0)
    np.testing.assert_allclose(T_end[:3, 3] - T_grasp[:3, 3], [0, 0, 0.06], atol=1e-6)
    np.testing.assert_allclose(T_end, pick.target_tcp, atol=1e-6)
    np.testing.assert_allclose(pick.state_after.jps, tr.q[-1], atol=1e-9)
    # the pick holds its objects from the grasp on, and the lift starts where it ended
    assert [o["id"] for o in pick.state_after.picked] == pick.objects
    np.testing.assert_allclose(lift.trajectory.q[0], tr.q[-1], atol=1e-9)
    assert pick.to_json()["grasp_point"] == g


def test_retreat_back_along_the_grasp_axis(planner, robot, state):
    res = planner.solve(state, [MoveToPick("pick", "camera", PLANNED, retreat=0.05,
                                           retreat_direction=(0, 0, -1),
                                           retreat_frame="grasp")], time_budget_s=BUDGET)
    assert res.ok, res.failure
    pick = res.steps[0]
    tr = pick.trajectory
    T_grasp = robot.fk_tcp(tr.q[pick.grasp_point], 0)
    T_end = robot.fk_tcp(tr.q[-1], 0)
    np.testing.assert_allclose((inverse(T_grasp) @ T_end)[:3, 3], [0, 0, -0.05], atol=1e-6)


def test_without_a_retreat_the_trajectory_ends_at_the_grasp(planner, robot, state):
    res = planner.solve(state, [MoveToPick("pick", "camera", PLANNED)], time_budget_s=BUDGET)
    assert res.ok, res.failure
    assert res.steps[0].grasp_point is None


@pytest.mark.parametrize("field, value, words", [
    ("retreat", -0.1, "pick.retreat: must be a distance >= 0"),
    ("retreat", float("nan"), "pick.retreat: must be a distance >= 0"),
    ("approach", float("inf"), "pick.approach: must be a distance >= 0"),
    ("approach_direction", (0, 0, 0), "pick.approach_direction: the direction must not be zero"),
    ("retreat_direction", (0, float("nan"), 1), "pick.retreat_direction: expected a direction"),
    ("retreat_direction", (0, 1), "pick.retreat_direction: expected a direction"),
    ("retreat_frame", "tool", "pick.retreat_frame: expected 'world' or 'grasp'"),
])
def test_bad_approach_and_retreat_parameters_name_the_field(field, value, words):
    with pytest.raises(ActionError, match=words.replace("(", r"\(")):
        validate_skeleton([MoveToPick("pick", "camera", **{field: value})])
