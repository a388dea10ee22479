"""docs/language.md §3 (built-in variables) and §4 (node types, params, ports, where allowed)."""

import pytest

from interpreter.compiler import compile_program
from interpreter.registry import catalog
from tests.conformance.helpers import find, main, ok, program, routine, run

INTO_TABLE = [0.0, 0.9, 0.0, -1.57, -1.57, 0.0]  # the arm in the table: cannot be planned

HOME = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]
TYPES = {t["type"]: t for t in catalog()["node_types"]}
R = "required"

# type: (params {name: default or R or None for "optional"}, static ports, exception ports)
TABLE = {
    "RoutineEntry": ({}, ["next"], []),
    "PlanRoutineEntry": ({}, ["next"], []),
    "RoutineExit": ({"name": "done"}, [], []),
    "RoutineInvoke": ({"routine": R}, [], []),
    "Branch": ({"condition": R}, ["true", "false"], []),
    "If": ({"condition": R}, ["true", "false"], []),
    "CounterBranch": ({"counter_var": R, "limit": R}, ["below", "reached"], []),
    "Repeat": ({"times": R}, ["body", "done"], []),
    "PlannerSelect": ({"options": R}, [], []),
    "Wait": ({"seconds": R}, ["next"], []),
    "Stop": ({"status": None, "message": None}, [], []),
    "SetVariable": ({"var": R, "value": R}, ["next"], []),
    "IncreaseCounter": ({"counter_var": R, "step": 1}, ["next"], []),
    "ResetCounter": ({"counter_var": R}, ["next"], []),
    "FunctorVariableMutation": ({"functor": R, "args": None}, ["next"], []),
    "Log": ({"message": R, "level": None}, ["next"], []),
    "CallService": ({"srv_id": R, "method": R, "request_var": None, "response_save_var": None,
                     "timeout_s": None}, ["ok", "error", "timeout"], ["error", "timeout"]),
    "Capture": ({"srv_id": "camera"}, ["ok", "no_objects", "error", "timeout"],
                ["error", "timeout"]),
    "SetDigitalOutput": ({"port": R, "value": R}, ["next", "error"], ["error"]),
    "CheckDigitalInput": ({"port": R, "expected": None}, ["true", "false"], []),
    "DetectObjectFalling": ({"port": R}, ["ok", "dropped"], ["dropped"]),
    "MoveJoint": ({"target": R, "trajectory_config": None}, ["next"], []),
    "MovePose": ({"target": R, "trajectory_config": None}, ["next"], []),
    "RelativeMove": ({"offset": R, "frame": None, "trajectory_config": None}, ["next"], []),
    "MoveToObjectPose": ({"target": None, "trajectory_config": None}, ["next"], []),
    "MoveToPick": ({"srv_id": None, "filters": None, "trajectory_config": None}, ["next"], []),
    "PlaceObject": ({}, ["next"], []),
    "PalletizationMove": ({"pallet": R, "trajectory_config": None}, ["next"], []),
    "MoveTrajectoryByVariable": ({"var": R}, ["next"], []),
}
MOTION = ["MoveJoint", "MovePose", "RelativeMove", "MoveToObjectPose", "MoveToPick",
          "PlaceObject", "PalletizationMove", "MoveTrajectoryByVariable"]


@pytest.mark.parametrize("name", sorted(TABLE))
def test_node_type_params_and_ports(name):
    assert name in TYPES, f"node type {name} is missing"
    entry = TYPES[name]
    params, ports, exc = TABLE[name]
    schema = entry["params_schema"]
    props, required = schema.get("properties", {}), set(schema.get("required", []))
    for p, default in params.items():
        assert p in props, f"{name} has no parameter {p}"
        if default is R:
            assert p in required, f"{name}.{p} should be required"
        elif default is not None:
            assert props[p].get("default") == default, f"{name}.{p} default"
    # parameters beyond the table are additions: optional
    assert required <= {p for p, d in params.items() if d is R}, (name, required)
    assert [p["name"] for p in entry["ports"]] == ports
    assert [p["name"] for p in entry["ports"] if p["exception"]] == exc


def test_enumerated_parameters():
    props = lambda t: TYPES[t]["params_schema"]["properties"]  # noqa: E731
    assert props("Stop")["status"]["enum"] == ["finished", "failed"]
    assert set(props("RelativeMove")["frame"]["enum"]) == {"tool", "world"}
    assert TYPES["RoutineInvoke"]["dynamic_ports"] == "routine_exits"
    assert TYPES["PlannerSelect"]["dynamic_ports"] == "options"
    assert TYPES["PlannerSelect"]["allowed_in"] == "plan"
    assert TYPES["Repeat"]["sugar"] and TYPES["Capture"]["sugar"]


@pytest.mark.parametrize("name", MOTION)
def test_motion_nodes_are_plan_only(name):
    assert TYPES[name]["motion"] and TYPES[name]["allowed_in"] == "plan"


def test_trajectory_config_fields():
    tc = TYPES["MoveJoint"]["params_schema"]["$defs"]["TrajectoryConfig"]["properties"]
    assert set(tc) == {"kind", "speed", "acceleration", "max_planning_s", "collision",
                       "singularity_check"}
    assert set(tc["kind"]["enum"]) == {"joint", "linear", "planned"}
    assert tc["collision"]["default"] is True
    assert tc["kind"]["default"] == "joint"
    assert tc["speed"]["default"] == 1.0 and tc["acceleration"]["default"] == 1.0


# -- ports of RoutineInvoke ----------------------------------------------------------------

def _sub(kind="routine"):
    entry = "e:PlanRoutineEntry" if kind == "plan" else "e:RoutineEntry"
    return routine("sub", [entry, ("b", "Branch", {"condition": "True"}),
                           ("x", "RoutineExit", {"name": "yes"}),
                           ("y", "RoutineExit", {"name": "no"})],
                   ["e.next>b", "b.true>x", "b.false>y"], kind=kind)


def _caller(ports):
    return routine("main", ["e:RoutineEntry", ("i", "RoutineInvoke", {"routine": "sub"}),
                            "x:RoutineExit"], ["e.next>i", *[f"i.{p}>x" for p in ports]])


def test_routine_invoke_ports_are_the_callee_exits():
    ok(program(_caller(["yes", "no"]), _sub()))
    (d,) = find(program(_caller(["yes", "no", "PlanFailure"]), _sub()), "E_UNKNOWN_PORT")
    assert (d.node, d.port) == ("i", "PlanFailure")


def test_routine_invoke_of_a_plan_routine_adds_plan_failure_as_exception():
    ok(program(_caller(["yes", "no", "PlanFailure"]), _sub("plan")))
    ok(program(_caller(["yes", "no"]), _sub("plan")))  # exception port: may stay unwired
    # an exit's port must be wired: PlanFailure is the exception, not one more exit
    (d,) = find(program(_caller(["yes", "PlanFailure"]), _sub("plan")), "E_UNWIRED_PORT")
    assert (d.node, d.port) == ("i", "no")


def test_default_exit_name_is_done():
    sub = routine("sub", ["e:RoutineEntry", "x:RoutineExit"], ["e.next>x"])
    ok(program(_caller(["done"]), sub))
    (d,) = find(program(_caller(["yes"]), sub), "E_UNKNOWN_PORT")  # its only port
    assert (d.node, d.port) == ("i", "yes") and "ports: done" in d.message


# -- run-time behaviour -------------------------------------------------------------------

def test_unwired_exception_port_fails_the_run_naming_node_and_exception():
    res = run(main(["e:RoutineEntry", ("c", "CallService", {"srv_id": "camera",
                                                            "method": "zoom"}),
                    "x:RoutineExit"], ["e.next>c", "c.ok>x"]))
    assert res["status"] == "failed"
    assert (res["error"]["routine"], res["error"]["node"]) == ("main", "c")
    assert "error" in res["error"]["message"]


def test_unwired_plan_failure_fails_the_run():
    p = routine("p", ["e:PlanRoutineEntry", ("m", "MoveJoint", {"target": INTO_TABLE}),
                      "x:RoutineExit"], ["e.next>m", "m.next>x"], kind="plan")
    res = run(program(routine("main", ["e:RoutineEntry",
                                       ("i", "RoutineInvoke", {"routine": "p"}),
                                       "x:RoutineExit"], ["e.next>i", "i.done>x"]), p))
    assert res["status"] == "failed" and res["error"]["node"] == "i"
    assert "PlanFailure" in res["error"]["message"]


def test_lone_motion_node_in_an_ordinary_routine_is_sugar():
    prog = main(["e:RoutineEntry", ("m", "MoveJoint", {"target": HOME}), "x:RoutineExit"],
                ["e.next>m", "m.next>x"])
    ok(prog)
    res = run(prog)
    assert res["status"] == "finished", res["error"]
    assert res["robot"]["trajectories"] == 1 and len(res["plans"]) == 1
    assert res["plans"][0]["result"] == "ok"


def test_control_and_variable_nodes_at_run_time():
    prog = main(["e:RoutineEntry", ("r", "Repeat", {"times": 3}),
                 ("i", "IncreaseCounter", {"counter_var": "n", "step": 2}),
                 ("c", "CounterBranch", {"counter_var": "n", "limit": 6}),
                 ("z", "ResetCounter", {"counter_var": "k"}),
                 ("f", "FunctorVariableMutation", {"functor": "assign",
                                                   "args": {"var": "w", "value": "n * 10"}}),
                 ("w", "Wait", {"seconds": 0.5}),
                 ("l", "Log", {"message": "n={n}", "level": "warning"}),
                 ("s", "Stop", {"status": "finished", "message": "all done"})],
                ["e.next>r", "r.body>i", "i.next>r", "r.done>c", "c.below>s", "c.reached>z",
                 "z.next>f", "f.next>w", "w.next>l", "l.next>s"], variables={"n": 0, "k": 9})
    res = run(prog)
    assert res["status"] == "finished", res["error"]
    assert res["variables"] == {"n": 6, "k": 0, "w": 60}


def test_stop_failed_ends_the_run_failed():
    res = run(main(["e:RoutineEntry", ("s", "Stop", {"status": "failed", "message": "halt"})],
                   ["e.next>s"]))
    assert res["status"] == "failed" and res["error"]["node"] == "s"
    assert "halt" in res["error"]["message"]


def test_digital_io_nodes():
    prog = main(["e:RoutineEntry", ("o", "SetDigitalOutput", {"port": 3, "value": True}),
                 ("c", "CheckDigitalInput", {"port": 3, "expected": True}),
                 ("y", "SetVariable", {"var": "r", "value": "'high'"}),
                 ("n", "SetVariable", {"var": "r", "value": "'low'"}), "x:RoutineExit"],
                ["e.next>o", "o.next>c", "c.true>y", "c.false>n", "y.next>x", "n.next>x"])
    res = run(prog)
    assert res["status"] == "finished", res["error"]
    assert res["variables"]["r"] in ("high", "low")


# -- §3 built-ins ---------------------------------------------------------------------------

BUILTINS = ["jps", "active_tool", "static_env", "picked_objects", "placed_objects",
            "camera_perception"]


def test_builtins_exist_with_their_meaning():
    nodes = ["e:RoutineEntry", "cap:Capture"]
    edges = ["e.next>cap", "cap.ok>s0", "cap.no_objects>s0"]
    for i, b in enumerate(BUILTINS):
        nodes.append((f"s{i}", "SetVariable", {"var": f"v_{b}", "value": b}))
        edges.append(f"s{i}.next>" + (f"s{i + 1}" if i + 1 < len(BUILTINS) else "x"))
    nodes.append("x:RoutineExit")
    res = run(main(nodes, edges), scene="bin_parts")
    assert res["status"] == "finished", res["error"]
    v = res["variables"]
    assert set(v) == {f"v_{b}" for b in BUILTINS}  # built-ins are not user variables
    assert isinstance(v["v_jps"], list) and len(v["v_jps"]) == 6
    assert all(isinstance(q, float) for q in v["v_jps"])
    assert v["v_active_tool"] == 0
    assert {"robot", "tools", "obstacles"} <= set(v["v_static_env"])
    assert v["v_picked_objects"] == [] and v["v_placed_objects"] == []
    perception = v["v_camera_perception"]
    assert perception["frame"] == "world" and len(perception["objects"]) > 0
    obj = perception["objects"][0]
    assert {"id", "type", "pose", "grasps"} <= set(obj)


def test_pallet_state_builtin():
    prog = main(["e:RoutineEntry", ("s", "SetVariable", {"var": "st", "value": "pallet_state"}),
                 "x:RoutineExit"], ["e.next>s", "s.next>x"], cell="ur10_palletizing")
    res = run(prog)
    assert res["status"] == "finished", res["error"]
    st = res["variables"]["st"]
    assert st["pallet"] == "pallet" and st["boxes"] == []  # pattern, placed boxes, free slots
    assert st["pattern"] and isinstance(st["free_slots"], list) and st["free_slots"]


@pytest.mark.parametrize("name", BUILTINS)
@pytest.mark.parametrize("node", [
    ("w", "SetVariable", {"var": "{b}", "value": "1"}),
    ("w", "IncreaseCounter", {"counter_var": "{b}"}),
    ("w", "ResetCounter", {"counter_var": "{b}"}),
    ("w", "CallService", {"srv_id": "robot", "method": "get_joints",
                          "response_save_var": "{b}"}),
    ("w", "FunctorVariableMutation", {"functor": "assign", "args": {"var": "{b}",
                                                                     "value": "1"}}),
], ids=lambda n: n[1] if isinstance(n, tuple) else n)
def test_assigning_a_builtin_is_readonly_error(name, node):
    nid, typ, params = node
    params = {k: (v.replace("{b}", name) if isinstance(v, str) else
                  {a: b.replace("{b}", name) for a, b in v.items()}) for k, v in params.items()}
    port = "ok" if typ == "CallService" else "next"
    prog = main(["e:RoutineEntry", (nid, typ, params), "x:RoutineExit"],
                ["e.next>w", f"w.{port}>x"])
    (d,) = find(prog, "E_READONLY_VARIABLE")
    assert (d.routine, d.node) == ("main", "w")


def test_builtin_in_program_variables_is_readonly_error():
    prog = main(["e:RoutineEntry", "x:RoutineExit"], ["e.next>x"], variables={"jps": [0]})
    assert find(prog, "E_READONLY_VARIABLE")


def test_pallet_state_is_readonly_too():
    prog = main(["e:RoutineEntry", ("w", "SetVariable", {"var": "pallet_state", "value": "1"}),
                 "x:RoutineExit"], ["e.next>w", "w.next>x"], cell="ur10_palletizing")
    assert find(prog, "E_READONLY_VARIABLE")


@pytest.mark.parametrize("name", BUILTINS)
def test_builtins_may_be_read_without_any_diagnostic(name):
    prog = main(["e:RoutineEntry", ("s", "SetVariable", {"var": "q", "value": name}),
                 "x:RoutineExit"], ["e.next>s", "s.next>x"])
    assert compile_program(prog).diagnostics == []


def _plan_with(node, cell="ur5_bin"):
    p = routine("p", ["e:PlanRoutineEntry", node, "x:RoutineExit"], ["e.next>m", "m.next>x"],
                kind="plan")
    return program(routine("main", ["e:RoutineEntry", ("i", "RoutineInvoke", {"routine": "p"}),
                                    "x:RoutineExit"], ["e.next>i", "i.done>x",
                                                       "i.PlanFailure>x"]), p, cell=cell)


@pytest.mark.parametrize("node,cell", [
    (("m", "MoveJoint", {"target": [0.0] * 5}), "ur5_bin"),       # §2: the robot's joints
    (("m", "MoveJoint", {"target": [0.0] * 6}), "panda_table"),
    (("m", "PalletizationMove", {"pallet": "nope"}), "ur10_palletizing"),
    (("m", "MoveToPick", {"filters": {"tool": "hammer"}}), "ur5_bin"),
    (("m", "MovePose", {"target": {"position": [0, 0, 0.2], "frame": "pallet"}}), "ur5_bin"),
    (("m", "MoveToObjectPose", {"target": {"position": [0, 0, 0.2], "frame": "tray"}}),
     "ur10_palletizing"),
])
def test_parameters_that_do_not_fit_the_cell_are_bad_params(node, cell):
    (d,) = find(_plan_with(node, cell), "E_BAD_PARAM")
    assert (d.routine, d.node) == ("p", "m")


@pytest.mark.parametrize("node,cell", [
    (("m", "MoveJoint", {"target": HOME}), "ur5_bin"),
    (("m", "MoveJoint", {"target": [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]}),
     "panda_table"),
    (("m", "PalletizationMove", {"pallet": "pallet"}), "ur10_palletizing"),
    (("m", "MoveToPick", {"filters": {"tool": "suction"}}), "ur5_bin"),
    # §2: a pose may be given in a named frame of the cell (a cell object, or `world`)
    (("m", "MovePose", {"target": {"position": [0, 0, 0.2], "frame": "tray"}}), "ur5_bin"),
    (("m", "MovePose", {"target": {"position": [0.4, 0, 0.4], "frame": "world"}}), "ur5_bin"),
    (("m", "MoveToObjectPose", {"target": {"position": [0, 0, 0.2], "frame": "pallet"}}),
     "ur10_palletizing"),
])
def test_parameters_that_fit_the_cell(node, cell):
    ok(_plan_with(node, cell))


def test_capture_leaves_through_no_objects_on_an_empty_scene(tmp_path):
    scene = tmp_path / "empty.yaml"
    scene.write_text("name: empty\ncell: ur5_bin\nobject_types:\n"
                     "  - {name: cube, shape: {type: box, half_extents: [0.02, 0.02, 0.02]}}\n"
                     "spawns: []\n")
    prog = main(["e:RoutineEntry", "c:Capture",
                 ("y", "SetVariable", {"var": "r", "value": "'ok'"}),
                 ("n", "SetVariable", {"var": "r", "value": "camera_perception['objects']"}),
                 "x:RoutineExit"], ["e.next>c", "c.ok>y", "c.no_objects>n", "y.next>x",
                                    "n.next>x"])
    res = run(prog, scene=str(scene))
    assert res["status"] == "finished", res["error"]
    assert res["variables"] == {"r": []}


@pytest.mark.parametrize("node,wired,exception", [
    (("c", "Capture", {"srv_id": "vibrator"}), ["c.ok>x", "c.no_objects>x"], "error"),
    (("c", "DetectObjectFalling", {"port": 1}), ["c.ok>x"], "dropped"),
])
def test_unwired_exception_of_a_sugar_node_names_the_node(node, wired, exception):
    res = run(main(["e:RoutineEntry", node, "x:RoutineExit"], ["e.next>c", *wired]))
    assert res["status"] == "failed"
    assert (res["error"]["routine"], res["error"]["node"]) == ("main", "c")
    assert repr(exception) in res["error"]["message"]


def test_a_plan_routine_exit_cannot_be_called_plan_failure():
    sub = _sub("plan")
    sub["nodes"][2]["params"]["name"] = "PlanFailure"
    (d,) = find(program(_caller(["PlanFailure", "no"]), sub), "E_BAD_PARAM")
    assert (d.routine, d.node) == ("sub", "x")
    ok(program(_caller(["PlanFailure", "no"]), _sub_named("PlanFailure")))


def _sub_named(exit_name):
    sub = _sub()
    sub["nodes"][2]["params"]["name"] = exit_name
    return sub
