"""docs/language.md §7: diagnostics — shape, one program per code, all problems at once."""

import pytest

from interpreter.compiler import compile_program
from tests.conformance.helpers import DIAG_KEYS, diags, find, main, program, routine

HOME = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]


def mj(nid: str, **params) -> tuple:
    return (nid, "MoveJoint", {"target": HOME, **params})


def plan(name: str, nodes: list, edges: list[str]) -> dict:
    return routine(name, nodes, edges, kind="plan")


def invoke(callee: str, ports: list[str]) -> dict:
    return routine("main", ["e:RoutineEntry", ("i", "RoutineInvoke", {"routine": callee}),
                            "x:RoutineExit"], ["e.next>i", *[f"i.{p}>x" for p in ports]])


def one(prog, code):
    ds = find(prog, code)
    return ds[0]


def where(d):
    return d.routine, d.node, d.port


@pytest.mark.parametrize("bad", [
    [1, 2],
    "text",
    {"name": "x", "cell": "ur5_bin", "routines": []},
    {"format": "kilobot.program/99", "cell": "ur5_bin", "routines": []},
])
def test_e_format(bad):
    d = one(bad, "E_FORMAT")
    assert d.severity == "error" and where(d) == (None, None, None)


def test_e_no_main():
    d = one(program(routine("other", ["e:RoutineEntry", "x:RoutineExit"], ["e.next>x"])),
            "E_NO_MAIN")
    assert where(d) == (None, None, None)


def test_e_duplicate_routine():
    r = routine("main", ["e:RoutineEntry", "x:RoutineExit"], ["e.next>x"])
    d = one(program(r, dict(r)), "E_DUPLICATE_ROUTINE")
    assert d.routine == "main" and d.node is None


def test_e_duplicate_node_id():
    d = one(main(["e:RoutineEntry", "x:RoutineExit", "x:RoutineExit"], ["e.next>x"]),
            "E_DUPLICATE_NODE_ID")
    assert (d.routine, d.node) == ("main", "x")


def test_e_no_entry():
    d = one(main(["x:RoutineExit"], []), "E_NO_ENTRY")
    assert (d.routine, d.node) == ("main", None)


def test_e_multiple_entries():
    d = one(main(["e:RoutineEntry", "f:RoutineEntry", "x:RoutineExit"],
                 ["e.next>x", "f.next>x"]), "E_MULTIPLE_ENTRIES")
    assert (d.routine, d.node) == ("main", "f")


def test_e_wrong_entry_both_ways():
    d = one(main(["e:PlanRoutineEntry", "x:RoutineExit"], ["e.next>x"]), "E_WRONG_ENTRY")
    assert (d.routine, d.node) == ("main", "e")
    p = program(invoke("p", ["done"]), plan("p", ["e:RoutineEntry", "x:RoutineExit"],
                                            ["e.next>x"]))
    d = one(p, "E_WRONG_ENTRY")
    assert (d.routine, d.node) == ("p", "e")


def test_e_unknown_node_type():
    d = one(main(["e:RoutineEntry", "t:Teleport"], ["e.next>t"]), "E_UNKNOWN_NODE_TYPE")
    assert (d.routine, d.node) == ("main", "t")


@pytest.mark.parametrize("node", [
    ("w", "Wait", {}),                                  # missing required parameter
    ("w", "Wait", {"seconds": "long"}),                 # wrong type
    ("w", "Wait", {"seconds": 1, "colour": "red"}),     # unknown parameter
])
def test_e_bad_param(node):
    d = one(main(["e:RoutineEntry", node, "x:RoutineExit"], ["e.next>w", "w.next>x"]),
            "E_BAD_PARAM")
    assert (d.routine, d.node) == ("main", "w")


def test_e_bad_expression():
    d = one(main(["e:RoutineEntry", ("b", "Branch", {"condition": "x.__class__"}),
                  "x:RoutineExit"], ["e.next>b", "b.true>x", "b.false>x"]), "E_BAD_EXPRESSION")
    assert (d.routine, d.node) == ("main", "b")


def test_e_unknown_port():
    d = one(main(["e:RoutineEntry", "x:RoutineExit"], ["e.next>x", "e.sideways>x"]),
            "E_UNKNOWN_PORT")
    assert where(d) == ("main", "e", "sideways")


def test_e_port_twice():
    d = one(main(["e:RoutineEntry", "x:RoutineExit", "y:RoutineExit"], ["e.next>x", "e.next>y"]),
            "E_PORT_TWICE")
    assert where(d) == ("main", "e", "next")


def test_e_dangling_edge():
    d = one(main(["e:RoutineEntry"], ["e.next>ghost"]), "E_DANGLING_EDGE")
    assert where(d) == ("main", "e", "next")
    d = one(main(["e:RoutineEntry", "x:RoutineExit"], ["e.next>x", "ghost.next>x"]),
            "E_DANGLING_EDGE")
    assert (d.routine, d.node, d.port) == ("main", "ghost", "next")


def test_e_unwired_port():
    d = one(main(["e:RoutineEntry", ("b", "Branch", {"condition": "True"}), "x:RoutineExit"],
                 ["e.next>b", "b.true>x"]), "E_UNWIRED_PORT")
    assert where(d) == ("main", "b", "false")


def test_e_unwired_port_of_routine_invoke_exits():
    sub = routine("sub", ["e:RoutineEntry", ("b", "Branch", {"condition": "True"}),
                          ("x", "RoutineExit", {"name": "yes"}),
                          ("y", "RoutineExit", {"name": "no"})],
                  ["e.next>b", "b.true>x", "b.false>y"])
    d = one(program(invoke("sub", ["yes"]), sub), "E_UNWIRED_PORT")
    assert where(d) == ("main", "i", "no")


def test_e_unknown_routine():
    d = one(program(invoke("nowhere", ["done"])), "E_UNKNOWN_ROUTINE")
    assert (d.routine, d.node) == ("main", "i")


def test_e_recursion():
    a = routine("a", ["e:RoutineEntry", ("i", "RoutineInvoke", {"routine": "b"}),
                      "x:RoutineExit"], ["e.next>i", "i.done>x"])
    b = routine("b", ["e:RoutineEntry", ("i", "RoutineInvoke", {"routine": "a"}),
                      "x:RoutineExit"], ["e.next>i", "i.done>x"])
    d = one(program(invoke("a", ["done"]), a, b), "E_RECURSION")
    assert d.routine in ("a", "b") and d.node == "i"


def test_e_loop_in_plan_routine():
    p = plan("p", ["e:PlanRoutineEntry", ("b", "Branch", {"condition": "True"}), mj("m"),
                   "x:RoutineExit"], ["e.next>b", "b.true>m", "m.next>b", "b.false>x"])
    d = one(program(invoke("p", ["done", "PlanFailure"]), p), "E_LOOP_IN_PLAN_ROUTINE")
    assert d.routine == "p" and d.node in ("b", "m")


def test_e_loop_in_plan_routine_after_inlining():
    looping = routine("spin", ["e:RoutineEntry", ("c", "CounterBranch",
                                                   {"counter_var": "n", "limit": 3}),
                               ("i", "IncreaseCounter", {"counter_var": "n"}), "x:RoutineExit"],
                      ["e.next>c", "c.below>i", "i.next>c", "c.reached>x"])
    p = plan("p", ["e:PlanRoutineEntry", ("s", "RoutineInvoke", {"routine": "spin"}), mj("m"),
                   "x:RoutineExit"], ["e.next>s", "s.done>m", "m.next>x"])
    prog = program(invoke("p", ["done", "PlanFailure"]), p, looping, variables={"n": 0})
    d = one(prog, "E_LOOP_IN_PLAN_ROUTINE")
    assert (d.routine, d.node) == ("p", "s")


def test_e_plan_in_plan_routine():
    inner = plan("inner", ["e:PlanRoutineEntry", mj("m"), "x:RoutineExit"],
                 ["e.next>m", "m.next>x"])
    outer = plan("outer", ["e:PlanRoutineEntry", ("i", "RoutineInvoke", {"routine": "inner"}),
                           "x:RoutineExit"], ["e.next>i", "i.done>x", "i.PlanFailure>x"])
    d = one(program(invoke("outer", ["done", "PlanFailure"]), outer, inner),
            "E_PLAN_IN_PLAN_ROUTINE")
    assert (d.routine, d.node) == ("outer", "i")


def test_e_node_not_allowed_planner_select_outside_plan():
    d = one(main(["e:RoutineEntry", ("s", "PlannerSelect", {"options": ["a", "b"]}),
                  "x:RoutineExit"], ["e.next>s", "s.a>x", "s.b>x"]), "E_NODE_NOT_ALLOWED")
    assert (d.routine, d.node) == ("main", "s")


def test_e_exception_path():
    p = plan("p", ["e:PlanRoutineEntry", mj("m"), ("d", "DetectObjectFalling", {"port": 1}),
                   mj("back"), "x:RoutineExit", ("y", "RoutineExit", {"name": "lost"})],
             ["e.next>m", "m.next>d", "d.ok>x", "d.dropped!>back", "back.next>y"])
    d = one(program(invoke("p", ["done", "lost", "PlanFailure"]), p), "E_EXCEPTION_PATH")
    assert d.routine == "p" and d.node in ("d", "back")


def test_e_readonly_variable():
    d = one(main(["e:RoutineEntry", ("s", "SetVariable", {"var": "jps", "value": "[0]"}),
                  "x:RoutineExit"], ["e.next>s", "s.next>x"]), "E_READONLY_VARIABLE")
    assert (d.routine, d.node) == ("main", "s")


def test_w_unreachable_node():
    d = one(main(["e:RoutineEntry", "x:RoutineExit", "y:RoutineExit"], ["e.next>x"]),
            "W_UNREACHABLE_NODE")
    assert d.severity == "warning" and (d.routine, d.node) == ("main", "y")
    assert compile_program(main(["e:RoutineEntry", "x:RoutineExit", "y:RoutineExit"],
                                ["e.next>x"])).ok


def test_w_read_before_write():
    d = one(main(["e:RoutineEntry", ("l", "Log", {"message": "{ghost}"}), "x:RoutineExit"],
                 ["e.next>l", "l.next>x"]), "W_READ_BEFORE_WRITE")
    assert d.severity == "warning" and (d.routine, d.node) == ("main", "l")


def test_every_diagnostic_has_exactly_the_six_keys():
    prog = main(["e:RoutineEntry", ("b", "Branch", {"condition": "import os"}),
                 "t:Teleport", ("w", "Wait", {}), "x:RoutineExit", "y:RoutineExit"],
                ["e.next>b", "b.true>x", "b.true>y", "b.maybe>x", "x.next>ghost"])
    ds = diags(prog)
    assert len(ds) >= 5
    for d in ds:
        dumped = d.model_dump()
        assert set(dumped) == DIAG_KEYS
        assert dumped["severity"] in ("error", "warning")
        assert dumped["code"][:2] in ("E_", "W_") and dumped["message"]


def test_all_problems_reported_at_once():
    sub = routine("sub", ["x:RoutineExit"], [])
    prog = program(
        routine("main", ["e:RoutineEntry", ("b", "Branch", {"condition": "1 +"}),
                         "t:Teleport", ("s", "SetVariable", {"var": "jps", "value": "1"}),
                         ("i", "RoutineInvoke", {"routine": "gone"}), "x:RoutineExit",
                         "y:RoutineExit"],
                ["e.next>b", "b.true>s", "b.false>x", "s.next>i", "s.next>y"]), sub)
    got = {d.code for d in diags(prog)}
    assert {"E_BAD_EXPRESSION", "E_UNKNOWN_NODE_TYPE", "E_READONLY_VARIABLE",
            "E_UNKNOWN_ROUTINE", "E_PORT_TWICE", "E_NO_ENTRY"} <= got
