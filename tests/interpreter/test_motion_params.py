"""MoveToPick approach/retreat and PalletizationMove's service pattern, as node parameters."""

import copy

import numpy as np
import pytest
from pydantic import ValidationError

from interpreter.nodekit import NodeError
from interpreter.nodes import motion as M
from interpreter.registry import default_registry
from interpreter.variables import AVAILABLE_UPON_EXECUTION, CannotSimulate
from planner.timing import time_parameterize
from tests.samples.helpers import load_program, node, run_sample, warm_sphere_cache

SLOTS = {"pallet": "pallet", "box_size": [0.4, 0.3, 0.2], "pattern": {"rows": 2, "cols": 2},
         "slots": [{"row": 0, "col": 0, "layer": 0,
                    "pose": {"position": [-0.2, 0.65, -0.22], "orientation": [1, 0, 0, 0]}}]}


def make(type_name, params=None):
    cls = default_registry().get(type_name)
    return cls(cls.Params.model_validate(params or {}), node="n", routine="r")


def test_move_to_pick_approaches_on_a_straight_line_by_default():
    a = make("MoveToPick").to_action({"camera_perception": {"objects": []}}, "p")
    assert a.approach == 0.05 and a.approach_direction == (0.0, 0.0, 1.0)
    assert (a.retreat, a.retreat_direction, a.retreat_frame) == (0.0, (0.0, 0.0, 1.0), "world")


def test_move_to_pick_approach_and_retreat_become_action_fields():
    n = make("MoveToPick", {"approach": 0.08, "approach_direction": [0, 1, 1], "retreat": 0.1,
                            "retreat_direction": [0, 0, -1], "retreat_frame": "grasp"})
    a = n.to_action({"camera_perception": {"objects": []}}, "p")
    assert (a.approach, a.approach_direction) == (0.08, (0.0, 1.0, 1.0))
    assert (a.retreat, a.retreat_direction, a.retreat_frame) == (0.1, (0.0, 0.0, -1.0), "grasp")


@pytest.mark.parametrize("params, field", [
    ({"approach_direction": [0, 0, 0]}, "approach_direction"),
    ({"retreat_direction": [0, float("nan"), 1]}, "retreat_direction"),
    ({"retreat_direction": [0, 1]}, "retreat_direction"),
    ({"retreat": -0.1}, "retreat"),
    ({"retreat": 2.0}, "retreat"),
    ({"retreat_frame": "tool"}, "retreat_frame"),
])
def test_bad_approach_and_retreat_parameters_name_the_field(params, field):
    with pytest.raises(ValidationError) as e:
        M.MoveToPick.Params.model_validate(params)
    assert [err["loc"][0] for err in e.value.errors()] == [field]


def test_split_trajectory_at_a_point():
    tr = time_parameterize(np.array([[0.0, 0.0], [0.5, 0.1], [0.5, 0.4]]), [1, 1], [2, 2])
    i = len(tr.t) // 2
    a, b = M.split_trajectory(tr, i)
    assert a.t[0] == b.t[0] == 0.0 and a.duration + b.duration == pytest.approx(tr.duration)
    np.testing.assert_array_equal(a.q[-1], b.q[0])
    np.testing.assert_array_equal(np.vstack([a.q, b.q[1:]]), tr.q)


def test_palletization_move_reads_its_pattern_from_a_variable():
    n = make("PalletizationMove", {"pallet": "pallet", "pattern_var": "pallet_slots"})
    assert n.reads() == {"pallet_state", "pallet_slots"}
    assert n.to_action({"pallet_slots": SLOTS}, "put").pattern == SLOTS
    assert make("PalletizationMove", {"pallet": "pallet"}).to_action({}, "put").pattern is None
    with pytest.raises(CannotSimulate):
        n.to_action({"pallet_slots": AVAILABLE_UPON_EXECUTION}, "put")
    for bad, words in ((None, "is not set"), (3, "holds something else")):
        with pytest.raises(NodeError, match=f"pattern_var: variable 'pallet_slots' {words}"):
            n.to_action({"pallet_slots": bad}, "put")


def _one_case_from_the_service() -> dict:
    """mixed_case_palletizing for the first case only: the pallet_pattern service's slots for
    it become the pallet's pattern (no expression), and the pick retreats holding it."""
    prog = copy.deepcopy(load_program("mixed_case_palletizing"))
    prog["variables"]["pallet_slots"] = {}
    main = next(r for r in prog["routines"] if r["name"] == "main")
    main["nodes"].append({"id": "slots", "type": "CallService", "position": [232, 200],
                          "params": {"srv_id": "pallet_pattern", "method": "next_slots",
                                     "request": {"box_size": [0.4, 0.3, 0.2]},
                                     "response_save_var": "pallet_slots"}})
    for e in main["edges"]:
        if (e["from"], e["port"]) == ("cap", "ok"):
            e["to"] = "slots"
        if (e["from"], e["port"]) == ("count", "next"):
            e["to"] = "report"
    main["edges"].append({"from": "slots", "port": "ok", "to": "stack"})
    node(prog, "stack_case", "put")["params"]["pattern_var"] = "pallet_slots"
    node(prog, "stack_case", "pick")["params"]["retreat"] = 0.05
    return prog


def test_a_case_goes_into_a_slot_the_pallet_pattern_service_gave():
    warm_sphere_cache("mixed_cases")
    o = run_sample(_one_case_from_the_service(), preplan=False, scene="mixed_cases")
    assert o.result["status"] == "finished", o.result["error"]
    v = o.result["variables"]
    assert v["cases"] == 1
    answer = v["pallet_slots"]
    given = [np.array(s["pose"]["position"]) for s in answer["slots"]]
    [case] = [x for x in o.world.snapshot()["objects"] if x["placed"]]
    p = np.array(case["pose"]["position"])
    assert min(np.linalg.norm(p - g) for g in given) < 0.01, (p, given)
    [(_, steps)] = o.plans
    put = dict(steps)["put"]
    assert put.state_after.pallets["pallet"]["pattern"]["type"] == "fixed"
    assert put.slot["center"] == pytest.approx(
        put.state_after.pallets["pallet"]["boxes"][0]["center"])
    # the pick switched the suction on at the grasp (it holds the case), then retreated
    port, value, attached, _ = o.outputs[0]
    assert (port, value, attached) == (1, True, [case["id"]])
    picks = [e for e in o.executed if e["node"] == "pick"]
    assert len(picks) == 2
    up = picks[1]["trajectory"]["points"]
    assert up[0]["positions"] == picks[0]["trajectory"]["points"][-1]["positions"]
