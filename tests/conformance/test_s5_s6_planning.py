"""docs/language.md §5 (plan-routines) and §6 (pre-planning: simulate table, plan records)."""

import copy
import json

import pytest

from interpreter.compiler import compile_program
from interpreter.variables import AVAILABLE_UPON_EXECUTION, CannotSimulate
from tests.conformance.helpers import FIXTURES, find, main, ok, program, routine, run

HOME = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]
AWAY = [0.3, -1.4, 1.4, -1.57, -1.57, 0.0]
FAR = [0.0, 0.9, 0.0, -1.57, -1.57, 0.0]  # the arm in the table: cannot be planned


def _invoke(callee, ports):
    return routine("main", ["e:RoutineEntry", ("i", "RoutineInvoke", {"routine": callee}),
                            "x:RoutineExit"], ["e.next>i", *[f"i.{p}>x" for p in ports]])


def test_exception_edge_to_an_exit_without_motion_is_allowed():
    p = routine("p", ["e:PlanRoutineEntry", ("m", "MoveJoint", {"target": HOME}),
                      ("d", "DetectObjectFalling", {"port": 1}),
                      ("o", "SetDigitalOutput", {"port": 1, "value": False}),
                      "x:RoutineExit", ("y", "RoutineExit", {"name": "lost"})],
                ["e.next>m", "m.next>d", "d.ok>x", "d.dropped!>o", "o.next>y"], kind="plan")
    ok(program(_invoke("p", ["done", "lost", "PlanFailure"]), p))


def test_exception_edge_must_reach_an_exit():
    p = routine("p", ["e:PlanRoutineEntry", ("m", "MoveJoint", {"target": HOME}),
                      ("d", "DetectObjectFalling", {"port": 1}), "x:RoutineExit",
                      ("s", "Stop", {"status": "failed"})],
                ["e.next>m", "m.next>d", "d.ok>x", "d.dropped!>s"], kind="plan")
    assert not compile_program(program(_invoke("p", ["done", "PlanFailure"]), p)).ok


def test_planner_select_is_allowed_in_plan_routines():
    p = routine("p", ["e:PlanRoutineEntry", ("s", "PlannerSelect", {"options": ["a", "b"]}),
                      ("ma", "MoveJoint", {"target": HOME}), ("mb", "MoveJoint", {"target": AWAY}),
                      "x:RoutineExit"], ["e.next>s", "s.a>ma", "s.b>mb", "ma.next>x", "mb.next>x"],
                kind="plan")
    ok(program(_invoke("p", ["done", "PlanFailure"]), p))


def test_planner_select_unwired_option():
    p = routine("p", ["e:PlanRoutineEntry", ("s", "PlannerSelect", {"options": ["a", "b"]}),
                      ("ma", "MoveJoint", {"target": HOME}), "x:RoutineExit"],
                ["e.next>s", "s.a>ma", "ma.next>x"], kind="plan")
    (d,) = find(program(_invoke("p", ["done", "PlanFailure"]), p), "E_UNWIRED_PORT")
    assert (d.routine, d.node, d.port) == ("p", "s", "b")


def test_planning_resolves_branches_and_planner_select_and_reports_failures():
    """One run: a decidable branch, a PlannerSelect whose first option cannot be planned,
    then an invocation that cannot be planned at all (PlanFailure naming node and
    constraint)."""
    p = routine("p", ["e:PlanRoutineEntry",
                      ("c", "CounterBranch", {"counter_var": "k", "limit": 1}),
                      ("s", "PlannerSelect", {"options": ["bad", "good"]}),
                      ("mbad", "MoveJoint", {"target": FAR}), ("mgood", "MoveJoint",
                                                                {"target": AWAY}),
                      ("mfar", "MoveJoint", {"target": FAR}),
                      ("xa", "RoutineExit", {"name": "via_bad"}),
                      ("xb", "RoutineExit", {"name": "via_good"}),
                      ("xc", "RoutineExit", {"name": "far"})],
                ["e.next>c", "c.below>s", "c.reached>mfar", "s.bad>mbad", "s.good>mgood",
                 "mbad.next>xa", "mgood.next>xb", "mfar.next>xc"], kind="plan")
    m = routine("main", ["e:RoutineEntry", ("i", "RoutineInvoke", {"routine": "p"}),
                         ("g", "SetVariable", {"var": "got", "value": "'good'"}),
                         ("w", "SetVariable", {"var": "got", "value": "'bad'"}),
                         ("k", "SetVariable", {"var": "k", "value": "1"}),
                         ("j", "RoutineInvoke", {"routine": "p"}),
                         ("pf", "SetVariable", {"var": "second", "value": "'PlanFailure'"}),
                         "x:RoutineExit"],
                ["e.next>i", "i.via_good>g", "i.via_bad>w", "i.far>x", "i.PlanFailure>x",
                 "g.next>k", "w.next>k", "k.next>j", "j.via_good>x", "j.via_bad>x", "j.far>x",
                 "j.PlanFailure>pf", "pf.next>x"])
    prog = program(m, p, variables={"k": 0})
    source = copy.deepcopy(prog)
    res = run(prog)
    assert res["status"] == "finished", res["error"]
    assert res["variables"]["got"] == "good" and res["variables"]["second"] == "PlanFailure"
    first, second = res["plans"]
    assert first["result"] == "ok" and second["result"] != "ok"
    assert "mfar" in second["result"] or "MoveJoint" in second["result"]
    assert "collision" in second["result"]
    for i, rec in enumerate(res["plans"], 1):
        assert rec["routine"] == "p" and rec["invocation"] == i
        assert isinstance(rec["planning_s"], float) and rec["planning_s"] >= 0
        assert isinstance(rec["waiting_s"], float) and rec["waiting_s"] >= 0
        assert isinstance(rec["preplanned"], bool) and isinstance(rec["hit"], bool)
        assert isinstance(rec["result"], str)
    assert res["robot"]["trajectories"] == 1
    # online-parameters are runtime data, never saved into the program
    assert prog == source


def test_without_preplanning_nothing_is_preplanned():
    p = routine("p", ["e:PlanRoutineEntry", ("m", "MoveJoint", {"target": AWAY}),
                      "x:RoutineExit"], ["e.next>m", "m.next>x"], kind="plan")
    m = routine("main", ["e:RoutineEntry", ("i", "RoutineInvoke", {"routine": "p"}),
                         ("j", "RoutineInvoke", {"routine": "p"}), "x:RoutineExit"],
                ["e.next>i", "i.done>j", "i.PlanFailure>x", "j.done>x", "j.PlanFailure>x"])
    res = run(program(m, p), preplan=False)
    assert res["status"] == "finished", res["error"]
    assert [(r["invocation"], r["preplanned"], r["hit"]) for r in res["plans"]] == [
        (1, False, False), (2, False, False)]


# -- the simulate table -----------------------------------------------------------------

def _node(prog, nid, routine_name="main"):
    return ok(prog).routines[routine_name].node(nid).impl


def _one(node, cell="ur5_bin", ports=("next",), variables=None):
    prog = main(["e:RoutineEntry", node, "x:RoutineExit"],
                ["e.next>n", *[f"n.{p}>x" for p in ports]], variables=variables, cell=cell)
    return _node(prog, "n")


def test_simulate_call_service_marks_available_upon_execution():
    n = _one(("n", "CallService", {"srv_id": "robot", "method": "get_joints",
                                   "response_save_var": "resp"}), ports=("ok",))
    v = {"resp": None}
    assert n.simulate(v) == "ok" and v["resp"] is AVAILABLE_UPON_EXECUTION


def test_simulate_variable_nodes_as_in_execution_unless_available_upon_execution():
    prog = main(["e:RoutineEntry", ("n", "IncreaseCounter", {"counter_var": "c"}),
                 ("b", "Branch", {"condition": "c > 1"}), "x:RoutineExit"],
                ["e.next>n", "n.next>b", "b.true>x", "b.false>x"], variables={"c": 1})
    inc, br = _node(prog, "n"), _node(prog, "b")
    v = {"c": 1}
    inc.simulate(v)
    assert v["c"] == 2 and br.simulate(v) == "true"
    with pytest.raises(CannotSimulate):
        br.simulate({"c": AVAILABLE_UPON_EXECUTION})


def _simulate_chain(node, ports, variables):
    """Simulate the primitives a frontend node compiles to; returns the node it leads to."""
    prog = main(["e:RoutineEntry", node, "x:RoutineExit"],
                ["e.next>n", *[f"n.{p}>x" for p in ports]], variables={"c": 1})
    b = ok(prog).routines["main"].node("n")
    while b is not None and b.source == "n":
        b = b.next.get(b.impl.simulate(variables))
    return b


@pytest.mark.parametrize("node,ports", [
    (("n", "Wait", {"seconds": 1}), ("next",)),
    (("n", "Log", {"message": "{c}"}), ("next",)),
    (("n", "SetDigitalOutput", {"port": 1, "value": True}), ("next",)),
])
def test_simulate_does_nothing(node, ports):
    v = {"c": 1, "jps": HOME}
    end = _simulate_chain(node, ports, v)
    assert end is not None and end.source == "x"
    assert v == {"c": 1, "jps": HOME}


def test_simulate_exception_branch_takes_the_first_non_exception_port():
    v = {"jps": HOME}
    end = _simulate_chain(("n", "DetectObjectFalling", {"port": 1}), ("ok",), v)
    assert end is not None and end.source == "x"  # `ok`, not the unwired `dropped`


def test_pick_and_place_update_the_builtins_and_the_object_counts():
    example = json.loads((FIXTURES / "language_example.json").read_text())
    m = routine("main", ["e:RoutineEntry", "cap:Capture",
                         ("n0", "SetVariable", {"var": "before",
                                                "value": "len(camera_perception['objects'])"}),
                         ("pick", "RoutineInvoke", {"routine": "pick_place"}),
                         ("n1", "SetVariable", {"var": "after",
                                                "value": "len(camera_perception['objects'])"}),
                         ("n2", "SetVariable", {"var": "placed", "value": "len(placed_objects)"}),
                         ("n3", "SetVariable", {"var": "held", "value": "len(picked_objects)"}),
                         "x:RoutineExit"],
                ["e.next>cap", "cap.ok>n0", "cap.no_objects>x", "n0.next>pick",
                 "pick.done>n1", "n1.next>n2", "n2.next>n3", "n3.next>x"])
    res = run(program(m, example["routines"][1]), scene="bin_parts")
    assert res["status"] == "finished", res["error"]
    v = res["variables"]
    # MoveToPick removes the picked object from the perception; PlaceObject records it
    assert (v["before"] - v["after"], v["placed"], v["held"]) == (1, 1, 0)
    assert res["objects"] == {"picked": 1, "placed": 1}
    assert res["robot"]["trajectories"] >= 2 and res["robot"]["motion_s"] > 0
    (rec,) = res["plans"]
    assert (rec["routine"], rec["invocation"], rec["result"]) == ("pick_place", 1, "ok")


def test_preplanned_invocations_are_hits_when_the_inputs_still_match():
    p = routine("p", ["e:PlanRoutineEntry", ("m", "MoveJoint", {"target": AWAY}),
                      ("h", "MoveJoint", {"target": HOME}), "x:RoutineExit"],
                ["e.next>m", "m.next>h", "h.next>x"], kind="plan")
    m = routine("main", ["e:RoutineEntry", ("i", "RoutineInvoke", {"routine": "p"}),
                         ("j", "RoutineInvoke", {"routine": "p"}),
                         ("k", "RoutineInvoke", {"routine": "p"}), "x:RoutineExit"],
                ["e.next>i", "i.done>j", "i.PlanFailure>x", "j.done>k", "j.PlanFailure>x",
                 "k.done>x", "k.PlanFailure>x"])
    # the robot's motions take half their real time: the shadow plans while they run
    res = run(program(m, p), time_scale=0.5)
    assert res["status"] == "finished", res["error"]
    recs = res["plans"]
    assert [(r["routine"], r["invocation"], r["result"]) for r in recs] == [
        ("p", 1, "ok"), ("p", 2, "ok"), ("p", 3, "ok")]
    assert [(r["preplanned"], r["hit"]) for r in recs[1:]] == [(True, True), (True, True)]
    assert res["robot"]["trajectories"] == 6


def test_move_to_pick_failure_names_the_node_and_the_constraint():
    p = routine("p", ["e:PlanRoutineEntry", ("g", "MoveToPick", {"filters": {"types": ["gear"]}}),
                      "x:RoutineExit"], ["e.next>g", "g.next>x"], kind="plan")
    m = routine("main", ["e:RoutineEntry", "c:Capture", ("i", "RoutineInvoke", {"routine": "p"}),
                         ("f", "SetVariable", {"var": "r", "value": "'PlanFailure'"}),
                         "x:RoutineExit"],
                ["e.next>c", "c.ok>i", "c.no_objects>x", "i.done>x", "i.PlanFailure>f",
                 "f.next>x"])
    res = run(program(m, p), scene="bin_parts")
    assert res["status"] == "finished" and res["variables"] == {"r": "PlanFailure"}
    (rec,) = res["plans"]
    assert "MoveToPick" in rec["result"] and "'g'" in rec["result"]
    assert "20 objects" in rec["result"] and "type filter" in rec["result"]


def test_a_plan_routine_may_set_its_plan_budget():
    """§5: `plan_budget_s` on a plan-routine bounds its planning; running out is a
    PlanFailure whose reason names the budget."""
    p = {**routine("p", ["e:PlanRoutineEntry", ("m", "MoveJoint", {"target": AWAY}),
                         "x:RoutineExit"], ["e.next>m", "m.next>x"], kind="plan"),
         "plan_budget_s": 1e-9}
    m = routine("main", ["e:RoutineEntry", ("i", "RoutineInvoke", {"routine": "p"}),
                         ("pf", "SetVariable", {"var": "got", "value": "'PlanFailure'"}),
                         "x:RoutineExit"], ["e.next>i", "i.done>x", "i.PlanFailure>pf",
                                            "pf.next>x"])
    res = run(program(m, p, variables={"got": ""}))
    assert res["status"] == "finished" and res["variables"]["got"] == "PlanFailure"
    assert "plan budget" in res["plans"][0]["result"]
    assert "plan_budget_s" in res["plans"][0]["result"]
