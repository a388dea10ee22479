"""A pallet_pattern service's slots as the pallet's pattern (planner.pallet, the solver)."""

import math

import numpy as np
import pytest

from planner import pallet as P
from planner.actions import MoveToPick, PalletizationMove, PlaceObject, RelativeMove
from planner.cell import load_cell
from planner.geometry import Pose
from planner.motion import TrajectoryConfig
from planner.robot import load_robot
from planner.solve import Planner, PlanState

BUDGET = 120.0
LIN = TrajectoryConfig(kind="linear")
PLANNED = TrajectoryConfig(kind="planned", max_planning_s=0.3)
DOWN = [0.0, 1.0, 0.0, 0.0]
BOX = (0.3, 0.2, 0.15)


@pytest.fixture(scope="module")
def cell():
    return load_cell("ur10_palletizing")


def answer(cell, centres, box=BOX, pallet="pallet"):
    """What the service's next_slots gives: box-centre poses in the world."""
    T = cell.pallets[0].pose.matrix()
    slots = []
    for i, (x, y, z) in enumerate(centres):
        p = T @ np.array([x, y, z, 1.0])
        slots.append({"row": i, "col": 0, "layer": 0,
                      "pose": {"position": [float(v) for v in p[:3]],
                               "orientation": [1.0, 0.0, 0.0, 0.0]}})
    return {"pallet": pallet, "box_size": list(box), "pattern": {"rows": 2, "cols": 3},
            "slots": slots}


def test_service_slots_become_fixed_slots_in_the_pallet_frame(cell):
    state = P.new_state(cell.pallets[0])
    new = P.with_service_pattern(state, answer(cell, [(0.25, 0.2, 0.075)]))
    assert state["pattern"] == "extreme_points"  # the input is not changed
    slots = new["pattern"]["slots"]
    assert new["pattern"]["type"] == "fixed" and len(slots) == 2  # as held, and turned
    np.testing.assert_allclose(slots[0]["center"], [0.25, 0.2, 0.075], atol=1e-9)
    assert [s["yaw"] for s in slots] == pytest.approx([0.0, math.pi / 2])
    # a box as the service means it fits as given; one held turned fits the turned slot
    [s0] = P.candidate_slots(new, BOX, allow_rotation=False)
    assert s0.yaw == 0.0 and s0.center == pytest.approx((0.25, 0.2, 0.075))
    [s1] = P.candidate_slots(new, (0.2, 0.3, 0.15), allow_rotation=False)
    assert s1.yaw == pytest.approx(math.pi / 2) and s1.center == pytest.approx(s0.center)


def test_a_slot_a_box_already_fills_is_used(cell):
    state = P.new_state(cell.pallets[0])
    [s] = P.candidate_slots(P.with_service_pattern(state, answer(cell, [(0.25, 0.2, 0.075)])),
                            BOX, allow_rotation=False)
    full = P.place_box(state, s, "b0")
    new = P.with_service_pattern(full, answer(cell, [(0.25, 0.2, 0.075), (-0.25, 0.2, 0.075)]))
    assert [sl["used"] for sl in new["pattern"]["slots"]] == [True, True, False, False]
    assert [round(c.center[0], 6) for c in P.candidate_slots(new, BOX)] == [-0.25]


@pytest.mark.parametrize("bad, words", [
    ({"slots": "none"}, "put: expected the answer of a pallet_pattern service"),
    (None, "put: expected the answer of a pallet_pattern service"),
    ({"pallet": "other", "box_size": [0.3, 0.2, 0.1], "slots": []}, "put.pallet: the slots are"),
    ({"box_size": [0.3, -1, 0.1], "slots": []}, "put.box_size: expected 3 sizes"),
    ({"box_size": [0.3, 0.2, 0.1], "slots": [{"pose": 3}]}, "put.slots.0.pose: expected a pose"),
])
def test_a_malformed_answer_is_named(cell, bad, words):
    with pytest.raises(P.PalletError, match=words):
        P.with_service_pattern(P.new_state(cell.pallets[0]), bad, "put")


def case(oid, pos, half):
    return {
        "id": oid, "type": "case", "dimensions": [2 * h for h in half],
        "shape": {"type": "box", "half_extents": list(half)},
        "pose": {"position": list(pos), "orientation": [1, 0, 0, 0]},
        "symmetry": {"axis": "z", "order": 2}, "mass": 2.0,
        "grasps": [{"id": "top", "tool": "suction_pad", "symmetry": 2,
                    "pose": {"position": [0, 0, half[2]], "orientation": DOWN}}],
        "meta": {},
    }


def test_the_planner_stacks_into_the_service_slots(cell):
    robot = load_robot(cell)
    planner = Planner(robot, seed=0)
    half = tuple(v / 2 for v in BOX)
    belt_top = cell.conveyors[0].pose.position[2]
    # not where the planner's own pattern (extreme points) would start: the far corner
    given = answer(cell, [(0.25, 0.2, 0.075), (-0.25, 0.2, 0.075)])
    state = PlanState(jps=robot.home.copy(), pallets={"pallet": P.new_state(cell.pallets[0])})
    centres = []
    for i in range(2):
        box = case(f"case_{i}", (0.85, -0.15, belt_top + half[2]), half)
        state = PlanState(jps=state.jps, pallets=state.pallets, placed=state.placed,
                          perception={"camera": {"frame": "world", "objects": [box]}})
        res = planner.solve(state, [
            MoveToPick("pick", "camera", PLANNED),
            RelativeMove("lift", Pose(position=(0, 0, 0.3)), "world", LIN),
            PalletizationMove("stack", "pallet", PLANNED, pattern=given),
            PlaceObject("release"),
        ], time_budget_s=BUDGET)
        assert res.ok, res.failure
        centres.append(res.steps[2].slot["center"])
        state = res.steps[-1].state_after
        # the service's slots are the pallet's pattern in the state after
        assert state.pallets["pallet"]["pattern"]["type"] == "fixed"
    # the same (stale) answer twice: the second box goes into the slot still free
    np.testing.assert_allclose(centres, [[0.25, 0.2, 0.075], [-0.25, 0.2, 0.075]], atol=1e-6)
    assert P.violations(state.pallets["pallet"]) == []


def test_a_wrong_answer_fails_the_plan_naming_the_node(cell):
    robot = load_robot(cell)
    half = tuple(v / 2 for v in BOX)
    box = case("c", (0.85, -0.15, cell.conveyors[0].pose.position[2] + half[2]), half)
    state = PlanState(jps=robot.home.copy(), pallets={"pallet": P.new_state(cell.pallets[0])},
                      perception={"camera": {"frame": "world", "objects": [box]}})
    res = Planner(robot, seed=0).solve(state, [
        MoveToPick("pick", "camera", PLANNED),
        PalletizationMove("stack", "pallet", PLANNED, pattern={"pallet": "other", "slots": []}),
    ], time_budget_s=BUDGET)
    assert not res.ok
    f = res.failure
    assert (f.label, f.constraint) == ("stack", "bad_input") and "stack.pattern.pallet" in f.message
