"""Motion and picking node types: registry entries, actions for the planner, simulate."""

import numpy as np
import pytest

from interpreter.backend import BNode
from interpreter.nodes import motion as M
from interpreter.planning import (
    PLAN_VAR,
    Plan,
    PlanCursor,
    apply_state,
    plan_state,
    state_updates,
)
from interpreter.registry import NodeError, default_registry
from interpreter.variables import AVAILABLE_UPON_EXECUTION, CannotSimulate, initial_variables
from planner import actions as A
from planner.cell import load_cell
from planner.solve import PlanState, StepPlan

TYPES = ["MoveJoint", "MovePose", "RelativeMove", "MoveToObjectPose", "MoveToPick",
         "PlaceObject", "PalletizationMove", "MoveTrajectoryByVariable"]
POSE = {"position": [0.4, 0.1, 0.3], "orientation": [0, 1, 0, 0]}


def make(type_name, params=None, node="n"):
    cls = default_registry().get(type_name)
    return cls(cls.Params.model_validate(params or {}), node=node, routine="r")


def test_motion_family_registered_with_documented_params():
    cat = default_registry().catalog()
    assert "motion" in cat["families"]
    entries = {e["type"]: e for e in cat["node_types"]}
    for t in TYPES:
        e = entries[t]
        assert e["family"] == "motion" and e["motion"] and e["allowed_in"] == "plan"
        assert [p["name"] for p in e["ports"]] == ["next"]
        for name, prop in e["params_schema"].get("properties", {}).items():
            assert prop.get("description"), f"{t}.{name} has no description"
    assert entries["PlannerSelect"]["allowed_in"] == "plan"


@pytest.mark.parametrize("type_name,params,cls", [
    ("MoveJoint", {"target": [0, -1.57, 1.57, -1.57, -1.57, 0]}, A.MoveJoint),
    ("MovePose", {"target": POSE}, A.MovePose),
    ("RelativeMove", {"offset": {"position": [0, 0, 0.1]}, "frame": "world"}, A.RelativeMove),
    ("MoveToObjectPose", {"target": POSE}, A.MoveToObjectPose),
    ("PlaceObject", {}, A.PlaceObject),
    ("PalletizationMove", {"pallet": "pallet"}, A.PalletizationMove),
])
def test_to_action_kinds_and_config(type_name, params, cls):
    a = make(type_name, params).to_action({}, "lbl")
    assert isinstance(a, cls) and a.label == "lbl"
    if hasattr(a, "cfg"):
        assert a.cfg is not None and a.cfg.kind in ("joint", "linear", "planned")


def test_move_to_pick_filters_become_action_fields():
    n = make("MoveToPick", {"srv_id": "cam2", "filters": {"types": ["part_a"], "max_objects": 2,
                                                         "tool": "suction", "max_tilt": 0.3}})
    assert n.reads() == {"cam2_perception"}
    a = n.to_action({"cam2_perception": {"objects": []}}, "p")
    assert (a.srv_id, a.types, a.min_objects, a.max_objects, a.tool, a.max_tilt) == (
        "cam2", ["part_a"], 1, 2, "suction", 0.3)
    with pytest.raises(CannotSimulate):
        n.to_action({"cam2_perception": AVAILABLE_UPON_EXECUTION}, "p")


def test_move_to_object_pose_target_from_variable():
    with pytest.raises(ValueError, match="target"):
        M.MoveToObjectPose.Params.model_validate({})
    n = make("MoveToObjectPose", {"target_var": "spot"})
    assert n.reads() == {"spot"}
    assert n.to_action({"spot": POSE}, "o").target == POSE
    with pytest.raises(NodeError, match="spot"):
        n.to_action({"spot": 3}, "o")
    with pytest.raises(CannotSimulate):
        n.to_action({"spot": AVAILABLE_UPON_EXECUTION}, "o")


def test_trajectory_by_variable_needs_a_trajectory_value():
    n = make("MoveTrajectoryByVariable", {"var": "traj"})
    with pytest.raises(NodeError, match="traj"):
        n.to_action({"traj": None}, "t")
    wire = {"joint_names": ["a"], "points": [{"t": 0.0, "positions": [0.0]}]}
    assert n.to_action({"traj": wire}, "t").trajectory == wire


def test_bad_params_are_rejected_with_the_field():
    with pytest.raises(ValueError, match="target"):
        M.MoveJoint.Params.model_validate({"target": []})
    with pytest.raises(ValueError, match="speed"):
        M.MoveJoint.Params.model_validate({"target": [0.0], "trajectory_config": {"speed": 2}})
    with pytest.raises(ValueError, match="orientation"):
        M.MovePose.Params.model_validate({"target": {"orientation": [2, 0, 0, 0]}})


def _plan_with(node, state):
    bn = BNode("n", "n", "r", node)
    step = StepPlan("n", node.type, state_after=state)
    return Plan("r", 1, True, 0.0, {}, pairs=[(bn, step)])


def test_simulate_needs_a_plan_and_applies_its_state():
    n = make("MoveJoint", {"target": [0.1] * 6})
    with pytest.raises(CannotSimulate):
        n.simulate({"jps": [0.0] * 6})
    after = PlanState(jps=np.full(6, 0.1), picked=[{"id": "a"}], perception={"camera": {
        "objects": []}})
    v = {"jps": [0.0] * 6, "picked_objects": [], "camera_perception": {"objects": [{"id": "a"}]}}
    v[PLAN_VAR] = PlanCursor(_plan_with(n, after))
    assert n.simulate(v) == "next"
    assert v["jps"] == [0.1] * 6 and v["picked_objects"] == [{"id": "a"}]
    assert v["camera_perception"] == {"objects": []}
    # a second simulate would leave the planned path
    with pytest.raises(NodeError, match="E_PLAN_MISMATCH|planned path"):
        n.simulate(v)


def test_variables_and_plan_state_map_one_to_one():
    cell = load_cell("ur5_bin")
    v = initial_variables(cell, {}, jps=[0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
    v["camera_perception"] = {"frame": "world", "timestamp": 1.0, "objects": []}
    st = plan_state(v, cell, {"camera"})
    assert st.perception == {"camera": v["camera_perception"]}
    ups = state_updates(st)
    assert {k: v[k] for k in ups} == ups
    seen = []
    apply_state(lambda k, x: seen.append(k), v, st)
    assert seen == []  # nothing changes: nothing is set
    v["camera_perception"] = AVAILABLE_UPON_EXECUTION
    with pytest.raises(CannotSimulate):
        plan_state(v, cell, {"camera"})
