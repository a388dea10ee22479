"""Motion and picking node types: registry entries, actions for the planner, simulate."""

import numpy as np
import pytest

from interpreter.backend import BNode
from interpreter.nodekit import NodeError
from interpreter.nodes import motion as M
from interpreter.planning import (
    PLAN_VAR,
    Plan,
    PlanCursor,
    apply_state,
    plan_state,
    state_updates,
)
from interpreter.registry import default_registry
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


# -- poses in named frames of the cell ---------------------------------------------------


def _env(cell):
    return initial_variables(cell, {}, jps=list(cell.robot.home))


def _tray_moved(dx, dy):
    cell = load_cell("ur5_bin")
    data = cell.model_dump()
    tray = next(o for o in data["obstacles"] if o["name"] == "tray")
    x, y, z = tray["pose"]["position"]
    tray["pose"] = {"position": (x + dx, y + dy, z), "orientation": (0.7071068, 0, 0, 0.7071068)}
    return type(cell).model_validate(data)


def test_a_pose_in_a_frame_of_the_cell_is_planned_in_the_world():
    from planner.geometry import Pose

    cell = load_cell("ur5_bin")
    T_tray = cell.frames()["tray"].matrix()
    rel = {"position": [0.1, 0.02, 0.15], "orientation": [0, 1, 0, 0], "frame": "tray"}
    a = make("MovePose", {"target": rel}).to_action(_env(cell), "p")
    assert isinstance(a.target, Pose) and not hasattr(a.target, "frame")
    want = T_tray @ Pose(position=(0.1, 0.02, 0.15), orientation=(0, 1, 0, 0)).matrix()
    assert np.allclose(a.target.matrix(), want)
    # a world pose (frame left out or `world`) is used as it is
    assert make("MovePose", {"target": POSE}).to_action({}, "p").target.position == (0.4, 0.1, 0.3)
    w = make("MovePose", {"target": {**POSE, "frame": "world"}}).to_action({}, "p")
    assert w.target.position == (0.4, 0.1, 0.3)


def test_moving_the_tray_in_the_cell_moves_every_target_in_its_frame():
    rel = {"position": [0.1, 0.0, 0.1], "orientation": [0, 1, 0, 0], "frame": "tray"}
    n = make("MovePose", {"target": rel})
    before = n.to_action(_env(load_cell("ur5_bin")), "p").target
    moved = _tray_moved(0.2, -0.1)
    after = n.to_action(_env(moved), "p").target
    T_rel = M.FramedPose.model_validate(rel).matrix()
    assert np.allclose(after.matrix(), moved.frames()["tray"].matrix() @ T_rel)
    assert not np.allclose(before.position, after.position)
    # the tray turned 90° about z: the target's x axis (the tray's x) turned with it
    assert np.allclose(after.matrix()[:3, 0], [0, 1, 0], atol=1e-6)


def test_object_pose_targets_per_type_and_from_a_variable_take_frames():
    cell = load_cell("ur5_bin")
    T_tray = cell.frames()["tray"].matrix()
    T_bin = cell.frames()["bin"].matrix()
    per_type = {"part_a": {"position": [0, 0, 0.1], "frame": "tray"},
                "part_b": {"position": [0.5, 0, 0.1]}}
    a = make("MoveToObjectPose", {"target": per_type}).to_action(_env(cell), "o")
    assert np.allclose(a.target["part_a"].matrix()[:3, 3], (T_tray @ [0, 0, 0.1, 1])[:3])
    assert a.target["part_b"].position == (0.5, 0.0, 0.1)
    n = make("MoveToObjectPose", {"target_var": "spot"})
    v = {**_env(cell), "spot": {"position": [0.0, 0.05, 0.02], "orientation": [1, 0, 0, 0],
                                "frame": "bin"}}
    assert np.allclose(n.to_action(v, "o").target.matrix()[:3, 3], (T_bin @ [0, 0.05, 0.02, 1])[:3])
    v["spot"] = {"part_a": {**v["spot"]}}
    assert np.allclose(n.to_action(v, "o").target["part_a"].matrix()[:3, 3],
                       (T_bin @ [0, 0.05, 0.02, 1])[:3])
    v["spot"] = {"position": [0, 0, 0], "frame": "shelf"}
    with pytest.raises(A.ActionError, match="spot.frame: no frame 'shelf'"):
        n.to_action(v, "o")


def test_frames_are_checked_against_the_cell():
    cell = load_cell("ur5_bin")
    assert make("MovePose", {"target": {**POSE, "frame": "tray"}}).check_cell(cell) == []
    [(code, param, msg)] = make("MovePose", {"target": {**POSE, "frame": "shelf"}}).check_cell(cell)
    assert (code, param) == ("E_BAD_PARAM", "target.frame")
    assert "'shelf'" in msg and "tray" in msg and "world" in msg
    [(_, param, _)] = make("MoveToObjectPose", {"target": {
        "part_a": {**POSE, "frame": "nowhere"}}}).check_cell(cell)
    assert param == "target.part_a.frame"
    assert set(initial_variables(cell, {})["static_env"]["frames"]) == set(cell.frames())


def test_move_to_pick_approach_and_pallet_offset_reach_the_planner():
    """The planner's straight approach of a pick and the pallet's stand-off are parameters."""
    cell = load_cell("ur5_bin")
    v = initial_variables(cell, {}, jps=list(cell.robot.home))
    v["camera_perception"] = {"objects": []}
    default = make("MoveToPick").to_action(v, "grasp")
    assert default.approach == 0.05  # a straight line onto the part by default
    whole = make("MoveToPick", {"approach": 0.0}).to_action(v, "grasp")
    assert isinstance(whole, A.MoveToPick) and whole.approach == 0.0  # trajectory config's
    with pytest.raises(ValueError):
        make("MoveToPick", {"approach": -0.01})
    off = {"position": [0, 0, 0.1], "orientation": [1, 0, 0, 0]}
    a = make("PalletizationMove", {"pallet": "pallet", "offset": off}).to_action(v, "stack")
    assert isinstance(a, A.PalletizationMove)
    assert list(a.offset.position) == [0, 0, 0.1]
    assert make("PalletizationMove", {"pallet": "pallet"}).to_action(v, "stack").offset is None
