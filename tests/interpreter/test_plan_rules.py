"""Static plan-routine rules (docs/language.md §5, §7), with a test-only motion node type.

The real motion family comes later; the compiler consults only the registry's
``motion`` flag, so a stand-in registered here exercises the same code paths.
"""

import asyncio
from typing import Any

from pydantic import Field

from interpreter.compiler import compile_program
from interpreter.interpreter import Interpreter
from interpreter.nodekit import NodeType, Params, Port
from interpreter.registry import default_registry
from tests.interpreter.progs import P, R


class _MoveParams(Params):
    target: list[float] = Field(default_factory=list, description="Joint target.")


class TestMove(NodeType):
    """Test-only motion node: records that it ran."""

    __test__ = False
    type = "TestMove"
    family = "motion"
    Params = _MoveParams
    ports = (Port("next"),)
    motion = True
    allowed_in = "plan"

    def execute(self, ctx: Any) -> str:
        ctx.robot["trajectories"] += 1
        return "next"

    def simulate(self, variables: dict[str, Any]) -> str:
        variables["jps"] = list(self.params.target)
        return "next"


REG = default_registry().extended([TestMove])


def codes(program):
    return [(d.code, d.routine, d.node, d.port)
            for d in compile_program(program, registry=REG).diagnostics]


def caller(callee="pr", ports=("done", "PlanFailure")):
    return R("main", ["e:RoutineEntry", ("i", "RoutineInvoke", {"routine": callee}),
                      "x:RoutineExit"], ["e.next>i"] + [f"i.{p}>x" for p in ports])


def test_plan_routine_without_problems():
    pr = R("pr", ["e:PlanRoutineEntry", ("m", "TestMove"), "x:RoutineExit"],
           ["e.next>m", "m.next>x"], kind="plan")
    assert codes(P(caller(), pr)) == []


def test_invoke_of_plan_routine_has_PlanFailure_port():
    pr = R("pr", ["e:PlanRoutineEntry", ("m", "TestMove"), "x:RoutineExit"],
           ["e.next>m", "m.next>x"], kind="plan")
    # PlanFailure is an exception port: it may stay unwired
    assert codes(P(caller(ports=("done",)), pr)) == []
    sub = R("sub", ["e:RoutineEntry", "x:RoutineExit"], ["e.next>x"])
    assert ("E_UNKNOWN_PORT", "main", "i", "PlanFailure") in codes(P(caller("sub"), sub))


def test_E_LOOP_IN_PLAN_ROUTINE_own_loop():
    pr = R("pr", ["e:PlanRoutineEntry", ("m", "TestMove"), ("b", "Branch", {"condition": "1"}),
                  "x:RoutineExit"], ["e.next>m", "m.next>b", "b.true>m", "b.false>x"],
           kind="plan")
    got = codes(P(caller(), pr))
    assert [c for c in got if c[0] == "E_LOOP_IN_PLAN_ROUTINE"] == [
        ("E_LOOP_IN_PLAN_ROUTINE", "pr", "m", None)]


def test_E_LOOP_IN_PLAN_ROUTINE_repeat_is_a_loop():
    pr = R("pr", ["e:PlanRoutineEntry", ("r", "Repeat", {"times": 2}), ("m", "TestMove"),
                  "x:RoutineExit"], ["e.next>r", "r.body>m", "m.next>r", "r.done>x"], kind="plan")
    assert any(c[:2] == ("E_LOOP_IN_PLAN_ROUTINE", "pr") for c in codes(P(caller(), pr)))


def test_E_LOOP_IN_PLAN_ROUTINE_after_inlining():
    loop = R("looper", ["e:RoutineEntry", ("c", "CounterBranch", {"counter_var": "k",
                                                                   "limit": 3}),
                        ("inc", "IncreaseCounter", {"counter_var": "k"}), "x:RoutineExit"],
             ["e.next>c", "c.below>inc", "inc.next>c", "c.reached>x"])
    pr = R("pr", ["e:PlanRoutineEntry", ("i", "RoutineInvoke", {"routine": "looper"}),
                  "x:RoutineExit"], ["e.next>i", "i.done>x"], kind="plan")
    got = codes(P(caller(), pr, loop, variables={"k": 0}))
    assert ("E_LOOP_IN_PLAN_ROUTINE", "pr", "i", None) in got


def test_E_PLAN_IN_PLAN_ROUTINE_direct_and_through_ordinary_routine():
    inner = R("inner", ["e:PlanRoutineEntry", "x:RoutineExit"], ["e.next>x"], kind="plan")
    via = R("via", ["e:RoutineEntry", ("j", "RoutineInvoke", {"routine": "inner"}),
                    "x:RoutineExit"], ["e.next>j", "j.done>x"])
    pr = R("pr", ["e:PlanRoutineEntry", ("i", "RoutineInvoke", {"routine": "inner"}),
                  ("k", "RoutineInvoke", {"routine": "via"}), "x:RoutineExit"],
           ["e.next>i", "i.done>k", "k.done>x"], kind="plan")
    got = [c for c in codes(P(caller(), pr, inner, via)) if c[0] == "E_PLAN_IN_PLAN_ROUTINE"]
    assert {c[1:3] for c in got} == {("pr", "i"), ("via", "j")}


def test_E_EXCEPTION_PATH_exception_port_and_flagged_edge():
    pr = R("pr", ["e:PlanRoutineEntry", ("f", "DetectObjectFalling", {"port": 1}),
                  ("m", "TestMove"), ("b", "Branch", {"condition": "1"}), ("m2", "TestMove"),
                  "x:RoutineExit", ("bad", "RoutineExit", {"name": "dropped"})],
           ["e.next>f", "f.ok>b", "f.dropped>m", "m.next>bad", "b.true>x",
            "b.false!>m2", "m2.next>x"], kind="plan")
    got = [c for c in codes(P(caller(ports=("done", "dropped")), pr))
           if c[0] == "E_EXCEPTION_PATH"]
    assert set(got) == {("E_EXCEPTION_PATH", "pr", "f", "dropped"),
                        ("E_EXCEPTION_PATH", "pr", "b", "false")}


def test_exception_edge_to_exit_is_fine():
    pr = R("pr", ["e:PlanRoutineEntry", ("m", "TestMove"), ("f", "DetectObjectFalling",
                                                              {"port": 1}),
                  "x:RoutineExit", ("bad", "RoutineExit", {"name": "dropped"})],
           ["e.next>m", "m.next>f", "f.ok>x", "f.dropped>bad"], kind="plan")
    assert codes(P(caller(ports=("done", "dropped")), pr)) == []


def test_lone_motion_node_becomes_implicit_plan_routine_and_runs():
    p = P(R("main", ["e:RoutineEntry", ("m", "TestMove"), "x:RoutineExit"],
            ["e.next>m", "m.next>x"]))
    r = compile_program(p, registry=REG)
    assert r.ok, [str(d) for d in r.diagnostics]
    sub = r.program.routines["main/m"]
    assert sub.kind == "plan" and sub.implicit
    inv = r.program.main.node("m")
    assert inv.impl.type == "RoutineInvoke" and "PlanFailure" in inv.exception_ports
    it = Interpreter(r.program)
    q = it.bus.subscribe()
    out = asyncio.run(it.run())
    assert out.status == "finished" and out.robot["trajectories"] == 1
    seen = []
    while not q.empty():
        ev = q.get_nowait()
        if ev.type in ("node_entered", "node_left"):
            seen.append((ev.type, ev.node))
    # the implicit routine is invisible: m is entered and left once
    assert seen.count(("node_entered", "m")) == 1 and seen.count(("node_left", "m")) == 1


def test_motion_in_ordinary_routine_inlined_into_plan_is_fine():
    helper = R("helper", ["e:RoutineEntry", ("m", "TestMove"), "x:RoutineExit"],
               ["e.next>m", "m.next>x"])
    pr = R("pr", ["e:PlanRoutineEntry", ("i", "RoutineInvoke", {"routine": "helper"}),
                  "x:RoutineExit"], ["e.next>i", "i.done>x"], kind="plan")
    assert codes(P(caller(), pr, helper)) == []


def test_catalog_includes_registered_motion_type():
    entry = next(t for t in REG.catalog()["node_types"] if t["type"] == "TestMove")
    assert entry["motion"] is True and entry["allowed_in"] == "plan"
    assert "motion" in REG.catalog()["families"]
    assert "TestMove" not in default_registry()
