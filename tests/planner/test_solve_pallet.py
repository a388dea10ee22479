"""Palletising and multi-pick with the real UR10 cells (ur10_palletizing, ur10_depalletizing)."""

import numpy as np
import pytest

from planner import pallet as P
from planner.actions import MoveToPick, PalletizationMove, PlaceObject, RelativeMove
from planner.cell import load_cell
from planner.geometry import Pose
from planner.motion import TrajectoryConfig, check_limits
from planner.robot import load_robot
from planner.solve import Planner, PlanState

BUDGET = 120.0  # a safety stop only: compiling the collision kernels may come first
LIN = TrajectoryConfig(kind="linear")
PLANNED = TrajectoryConfig(kind="planned", max_planning_s=0.3)
DOWN = [0.0, 1.0, 0.0, 0.0]  # TCP z pointing down


def case(oid, pos, half, tool):
    return {
        "id": oid, "type": "case", "dimensions": [2 * h for h in half],
        "shape": {"type": "box", "half_extents": list(half)},
        "pose": {"position": list(pos), "orientation": [1, 0, 0, 0]},
        "symmetry": {"axis": "z", "order": 2}, "mass": 2.0,
        "grasps": [{"id": "top", "tool": tool, "symmetry": 2,
                    "pose": {"position": [0, 0, half[2]], "orientation": DOWN}}],
        "meta": {},
    }


# --------------------------------------------------------------------------- palletising


@pytest.fixture(scope="module")
def pal():
    cell = load_cell("ur10_palletizing")
    robot = load_robot(cell)
    return cell, robot, Planner(robot, seed=0)


def pallet_routine():
    return [
        MoveToPick("pick", "camera", PLANNED),
        RelativeMove("lift", Pose(position=(0, 0, 0.3)), "world", LIN),
        PalletizationMove("stack", "pallet", PLANNED),
        PlaceObject("release"),
        RelativeMove("retreat", Pose(position=(0, 0, -0.15)), "tool", LIN),
    ]


def test_palletizing_cycles_pack_the_pallet(pal):
    cell, robot, planner = pal
    half = (0.15, 0.1, 0.075)
    belt_top = cell.conveyors[0].pose.position[2]
    state = PlanState(jps=robot.home.copy(),
                      pallets={"pallet": P.new_state(cell.pallets[0])})
    slots = []
    for i in range(3):
        box = case(f"case_{i}", (0.85, -0.15, belt_top + half[2]), half, "suction_pad")
        state = PlanState(jps=state.jps, pallets=state.pallets, placed=state.placed,
                          perception={"camera": {"frame": "world", "timestamp": 0.0,
                                                 "objects": [box]}})
        res = planner.solve(state, pallet_routine(), time_budget_s=BUDGET)
        assert res.ok, res.failure
        stack = res.steps[2]
        for s in res.steps:
            if s.trajectory is not None:
                assert check_limits(s.trajectory, robot.vmax, robot.amax, tol=1e-6) == []
        slots.append(stack.slot)
        state = res.steps[-1].state_after
        # the box was released where the slot says
        placed = state.placed[-1]
        np.testing.assert_allclose(placed["pose"]["position"], stack.slot["pose"]["position"],
                                   atol=1e-6)
    pstate = state.pallets["pallet"]
    assert [b["id"] for b in pstate["boxes"]] == ["case_0", "case_1", "case_2"]
    assert P.violations(pstate) == []
    # lowest layer first (the first case goes on the pallet itself), never the same place
    assert slots[0]["corner"][2] == pytest.approx(0.0)
    assert sorted(s["corner"][2] for s in slots) == [s["corner"][2] for s in slots]
    assert len({tuple(np.round(s["center"], 6)) for s in slots}) == 3
    assert all(s["support"] >= 0.7 for s in slots)


def test_palletizing_with_an_approach_from_above(pal):
    cell, robot, planner = pal
    half = (0.15, 0.1, 0.075)
    belt_top = cell.conveyors[0].pose.position[2]
    box = case("case_a", (0.85, -0.15, belt_top + half[2]), half, "suction_pad")
    state = PlanState(jps=robot.home.copy(), pallets={"pallet": P.new_state(cell.pallets[0])},
                      perception={"camera": {"frame": "world", "objects": [box]}})
    acts = [MoveToPick("pick", "camera", PLANNED),
            RelativeMove("lift", Pose(position=(0, 0, 0.3)), "world", LIN),
            PalletizationMove("above", "pallet", PLANNED, offset=Pose(position=(0, 0, 0.1))),
            RelativeMove("down", Pose(position=(0, 0, -0.1)), "world", LIN),
            PlaceObject("release"),
            RelativeMove("retreat", Pose(position=(0, 0, -0.15)), "tool", LIN)]
    res = planner.solve(state, acts, time_budget_s=BUDGET)
    assert res.ok, res.failure
    above, down, release = res.steps[2], res.steps[3], res.steps[4]
    slot = np.asarray(above.slot["pose"]["position"])
    T_tcp_obj = np.asarray(above.state_after.picked[0]["T_tcp_obj"])
    np.testing.assert_allclose((above.target_tcp @ T_tcp_obj)[:3, 3], slot + [0, 0, 0.1],
                               atol=1e-6)
    np.testing.assert_allclose(release.state_after.placed[0]["pose"]["position"], slot,
                               atol=1e-6)
    assert [b["id"] for b in above.state_after.pallets["pallet"]["boxes"]] == ["case_a"]
    assert down.trajectory is not None


def test_no_slot_left_is_reported(pal):
    cell, robot, planner = pal
    full = P.new_state(cell.pallets[0])
    full["max_height"] = 0.1  # lower than the box
    full["free_slots"] = P._extreme_points(full)
    belt_top = cell.conveyors[0].pose.position[2]
    box = case("case_x", (0.85, -0.15, belt_top + 0.075), (0.15, 0.1, 0.075), "suction_pad")
    state = PlanState(jps=robot.home.copy(), pallets={"pallet": full},
                      perception={"camera": {"frame": "world", "objects": [box]}})
    res = planner.solve(state, pallet_routine(), time_budget_s=BUDGET)
    f = res.failure
    assert (f.label, f.kind, f.constraint) == ("stack", "PalletizationMove", "no_slot")
    assert "no free slot" in f.message


# --------------------------------------------------------------------------- multi-pick


@pytest.fixture(scope="module")
def depal():
    cell = load_cell("ur10_depalletizing")
    robot = load_robot(cell)
    return cell, robot, Planner(robot, seed=0)


def test_multi_pick_two_boxes_with_the_zoned_tool(depal):
    cell, robot, planner = depal
    half = (0.12, 0.12, 0.1)
    top = cell.pallets[0].pose.position[2]
    boxes = [case("box_0", (0.725, 0.0, top + half[2]), half, "zoned_suction"),
             case("box_1", (0.975, 0.0, top + half[2]), half, "zoned_suction"),
             # (the tool's sphere model reaches ~6 cm past the cup: keep the third box clear)
             case("box_2", (0.85, 0.42, top + half[2]), half, "zoned_suction")]
    state = PlanState(jps=robot.home.copy(),
                      perception={"camera": {"frame": "world", "objects": boxes}})
    acts = [MoveToPick("pick", "camera", PLANNED, min_objects=2, max_objects=2),
            RelativeMove("lift", Pose(position=(0, 0, 0.3)), "world", LIN)]
    res = planner.solve(state, acts, time_budget_s=BUDGET)
    assert res.ok, res.failure
    pick = res.steps[0]
    assert len(pick.objects) == 2 and pick.outputs == [1, 2]
    assert sorted(pick.zones) == ["left", "right"]
    held = res.steps[1].state_after.picked
    assert len(held) == 2
    # both boxes go up with the tool: their world poses at the lift are 30 cm higher
    T_tcp = robot.fk_tcp(res.steps[1].target_q, 0)
    for o in held:
        T = T_tcp @ np.asarray(o["T_tcp_obj"])
        before = next(b for b in boxes if b["id"] == o["id"])["pose"]["position"]
        np.testing.assert_allclose(T[:3, 3], np.add(before, [0, 0, 0.3]), atol=1e-6)
    # only one box when the filter says so
    single = planner.solve(state, [MoveToPick("pick", "camera", PLANNED, max_objects=1)],
                           time_budget_s=BUDGET)
    assert single.ok and len(single.steps[0].objects) == 1
