"""The skeleton solver with the real robot, IK, collision world and motions (cell ur5_bin)."""

import numpy as np
import pytest

from planner.actions import (
    MoveJoint,
    MovePose,
    MoveToObjectPose,
    MoveToPick,
    MoveTrajectoryByVariable,
    PlaceObject,
    RelativeMove,
    Select,
)
from planner.cell import load_cell
from planner.geometry import Pose, inverse, rot_z
from planner.grasps import synthetic_bin_perception
from planner.motion import TrajectoryConfig, check_limits
from planner.robot import load_robot
from planner.solve import Planner, PlanState

BUDGET = 120.0  # a safety stop only: compiling the collision kernels may come first
LIN = TrajectoryConfig(kind="linear")
PLANNED = TrajectoryConfig(kind="planned")
TRAY = {"part_a": {"position": [0.05, 0.55, 0.117], "orientation": [1, 0, 0, 0]},
        "part_b": {"position": [0.05, 0.55, 0.122], "orientation": [1, 0, 0, 0]}}


@pytest.fixture(scope="module")
def cell():
    return load_cell("ur5_bin")


@pytest.fixture(scope="module")
def robot(cell):
    return load_robot(cell)


@pytest.fixture(scope="module")
def planner(robot):
    return Planner(robot, seed=0)


@pytest.fixture(scope="module")
def perception(cell):
    return synthetic_bin_perception(cell, 20, 16, seed=0)


def routine():
    return [
        MoveToPick("pick", "camera", TrajectoryConfig(kind="joint")),
        RelativeMove("lift", Pose(position=(0, 0, 0.25)), "world", LIN),
        MoveToObjectPose("transfer", TRAY, PLANNED),
        PlaceObject("place"),
        RelativeMove("retreat", Pose(position=(0, 0, -0.1)), "tool", LIN),
    ]


def start(robot, perception):
    return PlanState(jps=robot.home.copy(), perception={"camera": perception})


@pytest.fixture(scope="module")
def plan(planner, robot, perception):
    res = planner.solve(start(robot, perception), routine(), time_budget_s=BUDGET)
    assert res.ok, res.failure
    return res


def test_bin_picking_routine_gives_a_full_time_parameterised_plan(plan, robot, perception):
    assert [s.label for s in plan.steps] == ["pick", "lift", "transfer", "place", "retreat"]
    q = robot.home
    for s in plan.steps:
        if s.trajectory is None:
            continue
        tr = s.trajectory
        assert tr.t[0] == 0.0 and np.all(np.diff(tr.t) > 0)
        np.testing.assert_allclose(tr.q[0], q, atol=1e-9)  # continuous from step to step
        assert check_limits(tr, robot.vmax, robot.amax, tol=1e-6) == []
        assert s.certificate.ok and s.certificate.model == "spheres"
        q = tr.q[-1]
        np.testing.assert_allclose(q, s.target_q, atol=1e-9)
    pick, lift, transfer, place, retreat = plan.steps
    # the pick reaches the chosen grasp
    obj = next(o for o in perception["objects"] if o["id"] == pick.objects[0])
    g = next(g for g in obj["grasps"] if g["id"] == pick.grasp)
    T_grasp = Pose.model_validate(obj["pose"]).matrix() @ Pose.model_validate(g["pose"]).matrix()
    np.testing.assert_allclose(robot.fk_tcp(pick.target_q, 0), T_grasp, atol=1e-6)
    # the lift goes straight up by 25 cm
    d = robot.fk_tcp(lift.target_q, 0)[:3, 3] - robot.fk_tcp(pick.target_q, 0)[:3, 3]
    np.testing.assert_allclose(d, [0, 0, 0.25], atol=1e-6)
    # the object ends at its type's tray pose, up to its symmetry
    placed = place.state_after.placed[0]
    T_obj = Pose.model_validate(placed["pose"]).matrix()
    T_target = Pose.model_validate(TRAY[placed["type"]]).matrix()
    np.testing.assert_allclose(T_obj[:3, 3], T_target[:3, 3], atol=1e-6)
    n = placed["symmetry"]["order"]
    T_sym = T_target @ rot_z(2 * np.pi * transfer.symmetry / n)
    np.testing.assert_allclose(T_obj[:3, :3], T_sym[:3, :3], atol=1e-6)
    # state: the object left the perception result, was held, then placed
    left = pick.state_after.perception["camera"]["objects"]
    assert pick.objects[0] not in [o["id"] for o in left]
    assert [o["id"] for o in lift.state_after.picked] == pick.objects
    assert place.state_after.picked == []
    # the retreat moves back along the TCP z (which points down)
    d = robot.fk_tcp(retreat.target_q, 0)[:3, 3] - robot.fk_tcp(transfer.target_q, 0)[:3, 3]
    np.testing.assert_allclose(d, [0, 0, 0.1], atol=1e-6)
    assert plan.to_json()["steps"][0]["trajectory"]["points"][0]["t"] == 0.0


def test_same_inputs_give_the_same_plan(planner, robot, perception, plan):
    again = Planner(robot, seed=0).solve(start(robot, perception), routine(),
                                         time_budget_s=BUDGET)
    assert again.ok
    for s, t in zip(plan.steps, again.steps, strict=True):
        assert (s.objects, s.grasp, s.symmetry, s.ik_branch) == (t.objects, t.grasp, t.symmetry,
                                                                  t.ik_branch)
        if s.trajectory is not None:
            np.testing.assert_array_equal(s.trajectory.q, t.trajectory.q)
            np.testing.assert_array_equal(s.trajectory.t, t.trajectory.t)


def test_pick_failure_out_of_reach_names_the_action(planner, robot, perception):
    far = {"frame": "world", "timestamp": 0.0, "objects": []}
    for o in perception["objects"][:3]:
        o = dict(o, pose={"position": [3.0, 0.0, 0.5], "orientation": [1, 0, 0, 0]})
        far["objects"].append(o)
    res = planner.solve(PlanState(jps=robot.home.copy(), perception={"camera": far}),
                        [MoveToPick("grab", "camera")], time_budget_s=BUDGET)
    f = res.failure
    assert (f.label, f.kind, f.constraint) == ("grab", "MoveToPick", "reachability")
    assert f.counts["candidates"] == 48 and f.counts["out_of_reach"] == 48
    assert f.message.startswith("MoveToPick 'grab': no reachable grasp among 48 candidates")


def test_pick_failure_in_collision_counts_the_obstacle(planner, robot, perception):
    # objects lying inside the table top: every grasp puts the cup into the table
    sunk = {"frame": "world", "timestamp": 0.0, "objects": []}
    for i, o in enumerate(perception["objects"][:2]):
        p = [0.45 + 0.1 * i, 0.35, -0.04]
        sunk["objects"].append(dict(o, pose={"position": p, "orientation": [1, 0, 0, 0]}))
    res = planner.solve(PlanState(jps=robot.home.copy(), perception={"camera": sunk}),
                        [MoveToPick("grab", "camera")], time_budget_s=BUDGET)
    f = res.failure
    assert f.label == "grab" and f.constraint == "collision"
    assert f.counts["in_collision"] == f.counts["candidates"] - f.counts.get("out_of_reach", 0)
    assert f.counts["collision:table"] >= 1
    assert "in collision with" in f.message and "table" in f.message


def test_placed_object_blocks_a_later_motion(planner, robot, plan):
    # go back down to where the TCP touched the placed object, 2 cm deeper
    T = robot.fk_tcp(plan.steps[2].target_q, 0).copy()
    T[2, 3] -= 0.02
    after = plan.steps[-1].state_after
    res = planner.solve(after, [MovePose("press", T, PLANNED)], time_budget_s=BUDGET)
    assert not res.ok
    placed_id = after.placed[0]["id"]
    assert res.failure.label == "press" and res.failure.counts.get(f"collision:{placed_id}")
    # the same motion without the placed object is free
    empty = PlanState(jps=after.jps.copy(), perception={"camera": after.perception["camera"]})
    assert planner.solve(empty, [MovePose("press", T, PLANNED)], time_budget_s=BUDGET).ok


def test_move_joint_and_move_pose(planner, robot):
    st = PlanState(jps=robot.home.copy())
    q1 = robot.home + np.array([0.3, 0.1, -0.1, 0.0, 0.2, 0.0])
    T = robot.fk_tcp(q1, 0)
    res = planner.solve(st, [MoveJoint("j", list(q1)), MovePose("p", robot.fk_tcp(robot.home, 0)),
                             RelativeMove("r", Pose(position=(0.05, 0, 0)), "tool", LIN)],
                        time_budget_s=BUDGET)
    assert res.ok, res.failure
    j, p, r = res.steps
    np.testing.assert_allclose(j.target_q, q1, atol=1e-9)
    np.testing.assert_allclose(robot.fk_tcp(p.target_q, 0), robot.fk_tcp(robot.home, 0),
                               atol=1e-6)
    # the nearest IK branch of the home pose from q1 is home itself
    assert p.ik_branch == 0
    np.testing.assert_allclose(p.target_q, robot.home, atol=1e-6)
    T_r = robot.fk_tcp(r.target_q, 0)
    np.testing.assert_allclose(inverse(robot.fk_tcp(robot.home, 0)) @ T_r,
                               Pose(position=(0.05, 0, 0)).matrix(), atol=1e-6)
    assert T.shape == (4, 4)


def test_move_trajectory_by_variable(planner, robot, plan):
    wire = plan.steps[1].trajectory.to_wire()  # the lift, replayed from its start
    st = plan.steps[0].state_after
    res = planner.solve(st, [MoveTrajectoryByVariable("replay", wire)], time_budget_s=BUDGET)
    assert res.ok, res.failure
    np.testing.assert_allclose(res.steps[0].target_q, plan.steps[1].target_q)
    assert res.steps[0].certificate.ok
    res = planner.solve(PlanState(jps=robot.home.copy()),
                        [MoveTrajectoryByVariable("replay", wire)], time_budget_s=BUDGET)
    assert res.failure.constraint == "start_mismatch"


def test_select_chooses_the_option_that_can_be_planned(planner, robot):
    T_free = robot.fk_tcp(robot.home, 0).copy()
    T_table = T_free.copy()
    T_table[2, 3] = -0.02  # the TCP inside the table
    acts = [Select("where", {"table": [MovePose("down", T_table, PLANNED)],
                             "air": [MovePose("up", T_free, PLANNED)]})]
    res = planner.solve(PlanState(jps=robot.home.copy() + 0.1), acts, time_budget_s=BUDGET)
    assert res.ok
    assert [s.label for s in res.steps] == ["where", "up"] and res.steps[0].option == "air"


def test_pick_with_a_straight_approach(planner, robot, perception):
    acts = [MoveToPick("pick", "camera", PLANNED, approach=0.05), routine()[1]]
    res = planner.solve(start(robot, perception), acts, time_budget_s=BUDGET)
    assert res.ok, res.failure
    pick = res.steps[0]
    tr = pick.trajectory
    assert check_limits(tr, robot.vmax, robot.amax, tol=1e-6) == []
    T_grasp = robot.fk_tcp(tr.q[-1], 0)
    np.testing.assert_allclose(T_grasp, pick.target_tcp, atol=1e-6)
    # the robot stops 5 cm back along the TCP z, then moves straight onto the grasp
    stops = [i for i in range(1, len(tr.t) - 1) if not np.any(tr.qd[i])]
    assert stops
    T_pre = robot.fk_tcp(tr.q[stops[-1]], 0)
    np.testing.assert_allclose(inverse(T_grasp) @ T_pre, Pose(position=(0, 0, -0.05)).matrix(),
                               atol=1e-6)
