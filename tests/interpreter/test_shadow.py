"""The shadow program counter (pre-planning groundwork) and the plan-invocation hook."""

import asyncio

from interpreter.interpreter import Interpreter, Shadow
from interpreter.variables import AVAILABLE_UPON_EXECUTION
from tests.interpreter.progs import P, R, compiled
from tests.interpreter.test_interpreter import Services


def _program():
    m = R("main", ["e:RoutineEntry", ("n", "IncreaseCounter", {"counter_var": "n"}),
                   ("b", "CounterBranch", {"counter_var": "n", "limit": 3}),
                   ("i", "RoutineInvoke", {"routine": "pr"}),
                   ("cap", "Capture"),
                   ("f", "DetectObjectFalling", {"port": 1}),
                   ("w", "Wait", {"seconds": 5}), "x:RoutineExit"],
          ["e.next>n", "n.next>b", "b.below>i", "b.reached>cap", "i.done>n", "cap.ok>f",
           "cap.no_objects>x", "f.ok>w", "w.next>x"])
    pr = R("pr", ["e:PlanRoutineEntry", ("s", "SetVariable", {"var": "p", "value": "n * 10"}),
                  "x:RoutineExit"], ["e.next>s", "s.next>x"], kind="plan")
    return compiled(P(m, pr, variables={"n": 0, "p": 0}))


def test_shadow_stops_at_plan_invocations_and_unknown_values():
    prog = _program()
    sh = Shadow(prog, prog.main.entry, [], {"n": 0, "p": 0})
    stop = sh.advance()
    assert (stop.reason, stop.node.source) == ("plan", "i") and sh.vars["n"] == 1
    sh.after_plan("done", {"p": 10})
    stop = sh.advance()
    assert (stop.reason, stop.node.source) == ("plan", "i") and sh.vars["n"] == 2
    sh.after_plan("done")
    stop = sh.advance()
    # Capture's call marks the perception as available upon execution; its
    # objects check cannot be simulated, so the shadow stops there.
    assert stop.reason == "unknown" and stop.node.source == "cap"
    assert stop.variable == "camera_perception"
    assert sh.vars["camera_perception"] is AVAILABLE_UPON_EXECUTION


def test_shadow_guesses_exception_branches_do_not_happen():
    prog = _program()
    sh = Shadow(prog, prog.main.node("f"), [], {"n": 5})
    stop = sh.advance()
    assert stop.reason == "end" and sh.steps >= 3  # f → w → x, Wait simulated as nothing


def test_shadow_copies_variables():
    prog = _program()
    real = {"n": 0, "p": 0, "l": [1]}
    sh = Shadow(prog, prog.main.entry, [], real)
    sh.advance()
    assert real == {"n": 0, "p": 0, "l": [1]}


class PlanFails(Interpreter):
    async def invoke_plan_routine(self, node):
        self.planned = getattr(self, "planned", 0) + 1
        return "PlanFailure"


def test_invoke_plan_routine_hook_can_leave_through_PlanFailure():
    m = R("main", ["e:RoutineEntry", ("i", "RoutineInvoke", {"routine": "pr"}),
                   ("ok", "SetVariable", {"var": "r", "value": "'planned'"}),
                   ("bad", "SetVariable", {"var": "r", "value": "'failed'"}), "x:RoutineExit"],
          ["e.next>i", "i.done>ok", "i.PlanFailure>bad", "ok.next>x", "bad.next>x"])
    pr = R("pr", ["e:PlanRoutineEntry", "x:RoutineExit"], ["e.next>x"], kind="plan")
    prog = compiled(P(m, pr))
    out = asyncio.run(Interpreter(prog, Services()).run())
    assert out.variables["r"] == "planned"
    it = PlanFails(prog, Services())
    out = asyncio.run(it.run())
    assert out.variables["r"] == "failed" and it.planned == 1
    # unwired PlanFailure is an unhandled exception naming the invoking node
    m2 = R("main", ["e:RoutineEntry", ("i", "RoutineInvoke", {"routine": "pr"}),
                    "x:RoutineExit"], ["e.next>i", "i.done>x"])
    out = asyncio.run(PlanFails(compiled(P(m2, pr)), Services()).run())
    assert (out.status, out.error.code, out.error.node) == (
        "failed", "E_UNHANDLED_EXCEPTION", "i")
