"""One test per diagnostic code of docs/language.md §7: the code, routine and node are reported."""

import pytest

from interpreter.compiler import compile_program
from tests.interpreter.progs import P, R, codes, main

OK_MAIN = ["e:RoutineEntry", "x:RoutineExit"]
OK_EDGES = ["e.next>x"]


def diag(program, code):
    ds = [d for d in compile_program(program).diagnostics if d.code == code]
    assert ds, f"no {code} in {[str(d) for d in compile_program(program).diagnostics]}"
    return ds


def test_valid_program_has_no_diagnostics():
    assert codes(main(OK_MAIN, OK_EDGES)) == []


@pytest.mark.parametrize("data", [
    [1, 2], "text", None,
    {"cell": "ur5_bin", "routines": []},
    {"format": "kilobot.program/9", "cell": "ur5_bin", "routines": []},
])
def test_E_FORMAT_not_a_program(data):
    (d,) = diag(data, "E_FORMAT")
    assert d.routine is None and d.node is None


def test_E_FORMAT_bad_node_names_routine_and_node():
    p = main(OK_MAIN + [{"id": "bad", "type": 5}], OK_EDGES)
    (d,) = diag(p, "E_FORMAT")
    assert (d.routine, d.node) == ("main", "bad")


def test_E_NO_MAIN():
    (d,) = diag(P(R("other", OK_MAIN, OK_EDGES)), "E_NO_MAIN")
    assert d.routine is None


def test_E_DUPLICATE_ROUTINE():
    (d,) = diag(P(R("main", OK_MAIN, OK_EDGES), R("main", OK_MAIN, OK_EDGES)),
                "E_DUPLICATE_ROUTINE")
    assert d.routine == "main"


def test_E_DUPLICATE_NODE_ID():
    (d,) = diag(main(OK_MAIN + ["x:Log"], OK_EDGES), "E_DUPLICATE_NODE_ID")
    assert (d.routine, d.node) == ("main", "x")


def test_E_NO_ENTRY():
    (d,) = diag(main(["x:RoutineExit"], []), "E_NO_ENTRY")
    assert d.routine == "main" and d.node is None


def test_E_MULTIPLE_ENTRIES():
    (d,) = diag(main(OK_MAIN + ["e2:RoutineEntry"], OK_EDGES + ["e2.next>x"]),
                "E_MULTIPLE_ENTRIES")
    assert (d.routine, d.node) == ("main", "e2")


def test_E_WRONG_ENTRY_both_ways():
    p = P(R("main", ["e:PlanRoutineEntry", "x:RoutineExit"], OK_EDGES),
          R("pr", ["e:RoutineEntry", "x:RoutineExit"], OK_EDGES, kind="plan"))
    ds = diag(p, "E_WRONG_ENTRY")
    assert {(d.routine, d.node) for d in ds} == {("main", "e"), ("pr", "e")}


def test_E_UNKNOWN_NODE_TYPE():
    (d,) = diag(main(OK_MAIN + ["z:Teleport"], OK_EDGES), "E_UNKNOWN_NODE_TYPE")
    assert (d.routine, d.node) == ("main", "z")


def test_E_BAD_PARAM_reports_each_parameter():
    p = main(["e:RoutineEntry", ("w", "Wait", {"seconds": -1, "extra": 1}), "x:RoutineExit"],
             ["e.next>w", "w.next>x"])
    ds = diag(p, "E_BAD_PARAM")
    assert len(ds) == 2 and all((d.routine, d.node) == ("main", "w") for d in ds)
    assert any("seconds" in d.message for d in ds) and any("extra" in d.message for d in ds)


def test_E_BAD_PARAM_unknown_frame_names_the_node_and_the_field():
    pose = {"position": [0.4, 0.1, 0.3], "orientation": [0, 1, 0, 0]}
    plan = R("p", ["e:PlanRoutineEntry",
                   ("to_tray", "MovePose", {"target": {**pose, "frame": "tray"}}),
                   ("to_shelf", "MovePose", {"target": {**pose, "frame": "shelf"}}),
                   ("put", "MoveToObjectPose", {"target": {"part_a": {**pose, "frame": "x"}}}),
                   "x:RoutineExit"],
             ["e.next>to_tray", "to_tray.next>to_shelf", "to_shelf.next>put", "put.next>x"],
             kind="plan")
    inv = main(["e:RoutineEntry", ("i", "RoutineInvoke", {"routine": "p"}), "x:RoutineExit"],
               ["e.next>i", "i.done>x", "i.PlanFailure>x"])
    ds = diag(P(inv["routines"][0], plan), "E_BAD_PARAM")
    assert [(d.routine, d.node) for d in ds] == [("p", "to_shelf"), ("p", "put")]
    assert "target.frame" in ds[0].message and "'shelf'" in ds[0].message
    assert "tray" in ds[0].message  # the frames the cell has are listed
    assert "target.part_a.frame" in ds[1].message


@pytest.mark.parametrize("budget,kind,problem", [
    (2.5, "plan", None), (0, "plan", "above 0"), (-1, "plan", "above 0"),
    ("10", "plan", "number"), (True, "plan", "number"), (1e9, "plan", "at most"),
    (2.5, "routine", "plan-routines"),
])
def test_plan_budget_of_a_routine(budget, kind, problem):
    first = "e:PlanRoutineEntry" if kind == "plan" else "e:RoutineEntry"
    r = {**R("p", [first, "x:RoutineExit"], ["e.next>x"], kind=kind), "plan_budget_s": budget}
    inv = R("main", ["e:RoutineEntry", ("i", "RoutineInvoke", {"routine": "p"}),
                     "x:RoutineExit"], ["e.next>i", "i.done>x", "i.PlanFailure>x"])
    res = compile_program(P(inv, r))
    if problem is None:
        assert res.ok and res.program.routines["p"].plan_budget_s == 2.5
        assert compile_program(P(inv, {**r, "plan_budget_s": None})).program.routines[
            "p"].plan_budget_s is None
        return
    (d,) = [d for d in res.diagnostics if d.code == "E_FORMAT"]
    assert d.routine == "p" and "plan_budget_s" in d.message and problem in d.message


def test_E_BAD_PARAM_unknown_functor():
    p = main(["e:RoutineEntry", ("f", "FunctorVariableMutation", {"functor": "nope"}),
              "x:RoutineExit"], ["e.next>f", "f.next>x"])
    (d,) = diag(p, "E_BAD_PARAM")
    assert d.node == "f" and "nope" in d.message


@pytest.mark.parametrize("cond", ["x +", "x.__class__", "__import__('os')", "open('f')"])
def test_E_BAD_EXPRESSION(cond):
    p = main(["e:RoutineEntry", ("b", "Branch", {"condition": cond}), "x:RoutineExit"],
             ["e.next>b", "b.true>x", "b.false>x"], variables={"x": 1})
    (d,) = diag(p, "E_BAD_EXPRESSION")
    assert (d.routine, d.node) == ("main", "b")


def test_E_BAD_EXPRESSION_in_log_placeholder():
    p = main(["e:RoutineEntry", ("l", "Log", {"message": "v={lambda: 1}"}), "x:RoutineExit"],
             ["e.next>l", "l.next>x"])
    (d,) = diag(p, "E_BAD_EXPRESSION")
    assert d.node == "l"


def test_E_UNKNOWN_PORT():
    (d,) = diag(main(OK_MAIN, ["e.next>x", "e.sideways>x"]), "E_UNKNOWN_PORT")
    assert (d.routine, d.node, d.port) == ("main", "e", "sideways")


def test_E_PORT_TWICE():
    p = main(OK_MAIN + ["y:RoutineExit"], ["e.next>x", "e.next>y"])
    (d,) = diag(p, "E_PORT_TWICE")
    assert (d.routine, d.node, d.port) == ("main", "e", "next")


def test_E_DANGLING_EDGE_both_ends():
    ds = diag(main(OK_MAIN, ["e.next>x", "ghost.next>x", "e.other>ghost2"]), "E_DANGLING_EDGE")
    assert {d.node for d in ds} == {"ghost", "e"}


def test_E_UNWIRED_PORT():
    p = main(["e:RoutineEntry", ("b", "Branch", {"condition": "1 > 0"}), "x:RoutineExit"],
             ["e.next>b", "b.true>x"])
    (d,) = diag(p, "E_UNWIRED_PORT")
    assert (d.routine, d.node, d.port) == ("main", "b", "false")


def test_unwired_exception_port_is_allowed():
    p = main(["e:RoutineEntry", ("c", "CallService", {"srv_id": "robot", "method": "get_state"}),
              "x:RoutineExit"], ["e.next>c", "c.ok>x"])
    assert codes(p) == []


def test_E_UNKNOWN_ROUTINE():
    p = main(["e:RoutineEntry", ("i", "RoutineInvoke", {"routine": "nowhere"}), "x:RoutineExit"],
             ["e.next>i"])
    (d,) = diag(p, "E_UNKNOWN_ROUTINE")
    assert (d.routine, d.node) == ("main", "i")


def test_E_RECURSION():
    a = R("main", ["e:RoutineEntry", ("i", "RoutineInvoke", {"routine": "a"}), "x:RoutineExit"],
          ["e.next>i", "i.done>x"])
    b = R("a", ["e:RoutineEntry", ("j", "RoutineInvoke", {"routine": "b"}), "x:RoutineExit"],
          ["e.next>j", "j.done>x"])
    c = R("b", ["e:RoutineEntry", ("k", "RoutineInvoke", {"routine": "a"}), "x:RoutineExit"],
          ["e.next>k", "k.done>x"])
    (d,) = diag(P(a, b, c), "E_RECURSION")
    assert (d.routine, d.node) == ("b", "k") and "a → b → a" in d.message


def test_E_NODE_NOT_ALLOWED_planner_select_outside_plan():
    p = main(["e:RoutineEntry", ("s", "PlannerSelect", {"options": ["a", "b"]}), "x:RoutineExit"],
             ["e.next>s", "s.a>x", "s.b>x"])
    (d,) = diag(p, "E_NODE_NOT_ALLOWED")
    assert (d.routine, d.node) == ("main", "s")


def test_planner_select_inside_plan_routine_is_fine():
    pr = R("pr", ["e:PlanRoutineEntry", ("s", "PlannerSelect", {"options": ["a", "b"]}),
                  ("x", "RoutineExit", {"name": "done"})], ["e.next>s", "s.a>x", "s.b>x"],
           kind="plan")
    m = R("main", ["e:RoutineEntry", ("i", "RoutineInvoke", {"routine": "pr"}), "x:RoutineExit"],
          ["e.next>i", "i.done>x"])
    assert codes(P(m, pr)) == []


def test_E_READONLY_VARIABLE():
    p = main(["e:RoutineEntry", ("s", "CallService", {"srv_id": "robot", "method": "get_joints",
                                                      "response_save_var": "jps"}),
              "x:RoutineExit"], ["e.next>s", "s.ok>x"])
    (d,) = diag(p, "E_READONLY_VARIABLE")
    assert (d.routine, d.node) == ("main", "s") and "jps" in d.message


def test_E_READONLY_VARIABLE_counter_and_declared():
    p = main(["e:RoutineEntry", ("c", "IncreaseCounter", {"counter_var": "active_tool"}),
              "x:RoutineExit"], ["e.next>c", "c.next>x"], variables={"static_env": 1})
    ds = diag(p, "E_READONLY_VARIABLE")
    assert {(d.routine, d.node) for d in ds} == {("main", "c"), (None, None)}


def test_capture_may_write_its_perception_variable():
    p = main(["e:RoutineEntry", ("c", "Capture"), "x:RoutineExit"],
             ["e.next>c", "c.ok>x", "c.no_objects>x"])
    assert codes(p) == []


def test_W_UNREACHABLE_NODE():
    p = main(OK_MAIN + [("l", "Log", {"message": "never"})], OK_EDGES + ["l.next>x"])
    ds = compile_program(p)
    assert ds.ok
    assert [(d.code, d.routine, d.node) for d in ds.diagnostics] == [
        ("W_UNREACHABLE_NODE", "main", "l")]


def test_W_READ_BEFORE_WRITE():
    p = main(["e:RoutineEntry", ("b", "Branch", {"condition": "ghost > 1"}),
              ("s", "SetVariable", {"var": "late", "value": "1"}),
              ("l", "Log", {"message": "{late}"}), "x:RoutineExit"],
             ["e.next>b", "b.true>s", "b.false>l", "s.next>l", "l.next>x"])
    r = compile_program(p)
    assert r.ok
    got = [(d.code, d.routine, d.node) for d in r.diagnostics]
    # `late` is written on one path before `l`, so only `ghost` is flagged.
    assert got == [("W_READ_BEFORE_WRITE", "main", "b")]
    assert "ghost" in r.diagnostics[0].message


def test_W_READ_BEFORE_WRITE_sees_writes_of_invoked_routines_and_loops():
    m = R("main", ["e:RoutineEntry", ("i", "RoutineInvoke", {"routine": "setter"}),
                   ("l", "Log", {"message": "{v}"}), "x:RoutineExit"],
          ["e.next>i", "i.done>l", "l.next>x"])
    s = R("setter", ["e:RoutineEntry", ("s", "SetVariable", {"var": "v", "value": "2"}),
                     "x:RoutineExit"], ["e.next>s", "s.next>x"])
    assert codes(P(m, s)) == []
    # declared variables and built-ins are never flagged
    p = main(["e:RoutineEntry", ("l", "Log", {"message": "{d} {jps} {camera_perception}"}),
              "x:RoutineExit"], ["e.next>l", "l.next>x"], variables={"d": 1})
    assert codes(p) == []


def test_E_UNKNOWN_CELL_and_E_UNKNOWN_SERVICE():
    p = main(OK_MAIN, OK_EDGES, cell="no_such_cell")
    assert ("E_UNKNOWN_CELL", None, None) in codes(p)
    p = main(["e:RoutineEntry", ("c", "CallService", {"srv_id": "laser", "method": "fire"}),
              "x:RoutineExit"], ["e.next>c", "c.ok>x"])
    assert ("E_UNKNOWN_SERVICE", "main", "c") in codes(p)


def test_E_NO_IN_PORT():
    p = main(["e:RoutineEntry", ("l", "Log", {"message": "x"}), "x:RoutineExit"],
             ["e.next>l", "l.next>e"])
    assert ("E_NO_IN_PORT", "main", "l") in codes(p)


def test_all_problems_reported_at_once():
    p = P(R("main", ["e:RoutineEntry", "z:Nope", ("w", "Wait", {"seconds": "x"}),
                     ("b", "Branch", {"condition": "1 +"})], ["e.next>w", "q.next>e"]),
          R("main", OK_MAIN, OK_EDGES))
    got = {c for c, _, _ in codes(p)}
    assert {"E_UNKNOWN_NODE_TYPE", "E_BAD_PARAM", "E_BAD_EXPRESSION", "E_DANGLING_EDGE",
            "E_DUPLICATE_ROUTINE"} <= got


def test_diagnostic_json_shape():
    r = compile_program(main(OK_MAIN, ["e.next>x", "e.bad>x"]))
    j = r.to_json()
    assert j["ok"] is False
    assert set(j["diagnostics"][0]) == {"severity", "code", "routine", "node", "port", "message"}
