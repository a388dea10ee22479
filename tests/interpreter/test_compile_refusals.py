"""What cannot run is refused at compile time, naming the user's node and names.

1. a branch inside a plan-routine the planner cannot decide (docs/language.md §5);
2. `PlanFailure` on a lone motion node (an implicit plan-routine) may be wired;
3. an invoked ordinary routine of mostly motion nodes: a hint to make it `kind: plan`;
4. MoveJoint targets outside the robot's joint limits.
"""

import asyncio

import pytest

from interpreter.compiler import Diagnostic, _Compiler, compile_program
from interpreter.interpreter import Interpreter
from tests.interpreter.progs import P, R

JOINTS = [0.0, -1.57, 1.0, 0.0, 0.0, 0.0]
LIFT = {"offset": {"position": [0, 0, 0.1], "orientation": [1, 0, 0, 0]}}


def caller(routine: str = "pr") -> dict:
    return R("main", ["e:RoutineEntry", ("i", "RoutineInvoke", {"routine": routine}),
                      "x:RoutineExit", ("f", "Stop", {"status": "failed"})],
             ["e.next>i", "i.done>x", "i.PlanFailure>f"])


def plan(nodes: list, edges: list[str], name: str = "pr") -> dict:
    return R(name, ["e:PlanRoutineEntry", *nodes, "x:RoutineExit"], edges, kind="plan")


def diags(program: dict, code: str) -> list[Diagnostic]:
    return [d for d in compile_program(program).diagnostics if d.code == code]


def errors(program: dict) -> list[str]:
    return [str(d) for d in compile_program(program).errors]


def assert_user_names_only(d: Diagnostic) -> None:
    for backend in ("FunctorBranch", "FunctorVariableMutation", "__", "input_equals"):
        assert backend not in d.message, d.message


def skeleton_error(program: dict) -> str:
    """Compile without the new check and build the planning problem, as a run does."""
    from interpreter.planning import SkeletonError, prepare
    from interpreter.variables import initial_variables

    mp = pytest.MonkeyPatch()
    mp.setattr(_Compiler, "check_plan_branches", lambda self: None, raising=False)
    try:
        r = compile_program(program)
    finally:
        mp.undo()
    assert r.ok, [str(d) for d in r.diagnostics]
    prog = r.program
    with pytest.raises(SkeletonError) as e:
        prepare(prog, "pr", initial_variables(prog.cell, prog.variables, jps=JOINTS), prog.cell)
    return e.value.message


# -- 1. branches the planner cannot decide ------------------------------------------------

CHECK_IN_PLAN = P(caller(), plan(
    [{"id": "chk", "type": "CheckDigitalInput", "params": {"port": 3}, "label": "Part there?"},
     ("m", "MoveJoint", {"target": JOINTS})],
    ["e.next>chk", "chk.true>m", "chk.false>x", "m.next>x"]))


def test_check_digital_input_in_plan_routine_fails_at_run_time():
    assert "known only upon execution" in skeleton_error(CHECK_IN_PLAN)


def test_check_digital_input_in_plan_routine_is_refused():
    (d,) = diags(CHECK_IN_PLAN, "E_NODE_NOT_ALLOWED")
    assert (d.severity, d.routine, d.node, d.port) == ("error", "pr", "chk", None)
    assert "CheckDigitalInput 'chk'" in d.message and "Part there?" in d.message
    assert "PlannerSelect" in d.message and "`true`, `false`" in d.message
    assert_user_names_only(d)


def test_capture_in_plan_routine_is_refused():
    p = P(caller(), plan([("cap", "Capture", {}), "m:MoveToPick"],
                         ["e.next>cap", "cap.ok>m", "cap.no_objects>x", "m.next>x"]))
    (d,) = diags(p, "E_NODE_NOT_ALLOWED")
    assert (d.routine, d.node) == ("pr", "cap")
    assert_user_names_only(d)


def test_check_in_ordinary_routine_inlined_into_plan_routine_is_refused_where_it_is():
    helper = R("helper", ["e:RoutineEntry", ("chk", "CheckDigitalInput", {"port": 1}),
                          "x:RoutineExit", "y:RoutineExit"],
               ["e.next>chk", "chk.true>x", "chk.false>y"])
    p = P(caller(), plan([("h", "RoutineInvoke", {"routine": "helper"})],
                         ["e.next>h", "h.done>x"]), helper)
    (d,) = diags(p, "E_NODE_NOT_ALLOWED")
    assert (d.routine, d.node) == ("helper", "chk")
    assert "'pr'" in d.message and "inlined" in d.message


BRANCH_ON_SERVICE = P(caller(), plan(
    [("c", "CallService", {"srv_id": "robot", "method": "get_joints",
                           "response_save_var": "answer"}),
     ("s", "SetVariable", {"var": "ready", "value": "answer"}),
     ("b", "Branch", {"condition": "ready == 1"}), ("m", "MoveJoint", {"target": JOINTS})],
    ["e.next>c", "c.ok>s", "s.next>b", "b.true>m", "b.false>x", "m.next>x"]))


def test_branch_on_a_service_answer_inside_plan_routine_fails_at_run_time():
    assert "'ready'" in skeleton_error(BRANCH_ON_SERVICE)


def test_branch_on_a_service_answer_inside_plan_routine_is_refused():
    (d,) = diags(BRANCH_ON_SERVICE, "E_UNDECIDABLE_BRANCH")
    assert (d.severity, d.routine, d.node) == ("error", "pr", "b")
    assert "'ready'" in d.message and "CallService 'c'" in d.message
    assert_user_names_only(d)


BRANCH_AFTER_MOTION = P(caller(), plan(
    [("m", "MoveJoint", {"target": JOINTS}), ("b", "Branch", {"condition": "jps[0] > 1"})],
    ["e.next>m", "m.next>b", "b.true>x", "b.false>x"]))


def test_branch_on_what_the_planner_chooses_fails_at_run_time():
    assert "PlannerSelect" in skeleton_error(BRANCH_AFTER_MOTION)


def test_branch_on_what_the_planner_chooses_is_refused():
    (d,) = diags(BRANCH_AFTER_MOTION, "E_UNDECIDABLE_BRANCH")
    assert (d.routine, d.node) == ("pr", "b")
    assert "'jps'" in d.message and "MoveJoint 'm'" in d.message and "PlannerSelect" in d.message


@pytest.mark.parametrize("nodes,edges", [
    # decidable as data flow: counters, expressions over variables known before planning
    ([("s", "SetVariable", {"var": "n", "value": "2"}),
      ("cb", "CounterBranch", {"counter_var": "n", "limit": 3}),
      ("m", "MoveJoint", {"target": JOINTS})],
     ["e.next>s", "s.next>cb", "cb.below>m", "cb.reached>x", "m.next>x"]),
    # a variable a service wrote is assigned again before the branch
    ([("c", "CallService", {"srv_id": "robot", "method": "get_joints",
                            "response_save_var": "answer"}),
      ("s", "SetVariable", {"var": "answer", "value": "1"}),
      ("b", "Branch", {"condition": "answer == 1"})],
     ["e.next>c", "c.ok>s", "s.next>b", "b.true>x", "b.false>x"]),
    # exception branches are not planned: the planner guesses "no exception"
    ([("m", "MoveToPick", {}), ("d", "DetectObjectFalling", {"port": 2}),
      "pl:PlaceObject"],
     ["e.next>m", "m.next>d", "d.ok>pl", "pl.next>x"]),
    # the planner's own choice
    ([("sel", "PlannerSelect", {"options": ["a", "b"]}),
      ("m", "MoveJoint", {"target": JOINTS})],
     ["e.next>sel", "sel.a>m", "sel.b>x", "m.next>x"]),
    # only on an exception path (executed node by node once the exception happened)
    ([("c", "CallService", {"srv_id": "robot", "method": "get_joints"}),
      ("chk", "CheckDigitalInput", {"port": 1}), "y:RoutineExit"],
     ["e.next>c", "c.ok>x", "c.error>chk", "chk.true>y", "chk.false>y"]),
])
def test_decidable_branches_in_plan_routines_stay_accepted(nodes, edges):
    assert errors(P(caller(), plan(nodes, edges))) == []


def test_check_digital_input_in_ordinary_routine_stays_accepted():
    p = P(R("main", ["e:RoutineEntry", ("chk", "CheckDigitalInput", {"port": 1}),
                     "x:RoutineExit"], ["e.next>chk", "chk.true>x", "chk.false>x"]))
    assert compile_program(p).diagnostics == []


# -- 2. PlanFailure of a lone motion node ------------------------------------------------

LONE = P(R("main", ["e:RoutineEntry", ("m", "MoveJoint", {"target": JOINTS}), "x:RoutineExit",
                    ("h", "Log", {"message": "no plan"}), "y:RoutineExit"],
           ["e.next>m", "m.next>x", "m.PlanFailure>h", "h.next>y"]))


def test_plan_failure_of_a_lone_motion_node_may_be_wired():
    r = compile_program(LONE)
    assert r.diagnostics == [], [str(d) for d in r.diagnostics]
    inv = r.program.main.node("m")
    assert inv.impl.type == "RoutineInvoke" and "PlanFailure" in inv.exception_ports
    assert inv.next["PlanFailure"].source == "h"


def test_a_lone_motion_node_leaves_through_its_wired_plan_failure():
    class NoPlan(Interpreter):
        async def invoke_plan_routine(self, node):
            return "PlanFailure"

    it = NoPlan(compile_program(LONE).program)
    out = asyncio.run(it.run())
    assert out.status == "finished" and out.robot["trajectories"] == 0
    assert it.node.source == "y"


def test_plan_failure_of_a_lone_motion_node_may_stay_unwired():
    p = P(R("main", ["e:RoutineEntry", ("m", "MoveJoint", {"target": JOINTS}), "x:RoutineExit"],
            ["e.next>m", "m.next>x"]))
    assert compile_program(p).diagnostics == []


def test_motion_nodes_inside_plan_routines_have_no_plan_failure_port():
    p = P(caller(), plan([("m", "MoveJoint", {"target": JOINTS}), "y:RoutineExit"],
                         ["e.next>m", "m.next>x", "m.PlanFailure>y"]))
    (d,) = diags(p, "E_UNKNOWN_PORT")
    assert (d.routine, d.node, d.port) == ("pr", "m", "PlanFailure")


# -- 3. a forgotten plan-routine ---------------------------------------------------------

PICK_PLACE = (["e:RoutineEntry", "pk:MoveToPick", ("on", "SetDigitalOutput",
                                                   {"port": 1, "value": True}),
               ("up", "RelativeMove", LIFT), "pl:PlaceObject", "x:RoutineExit"],
              ["e.next>pk", "pk.next>on", "on.next>up", "up.next>pl", "pl.next>x"])


def test_invoked_routine_of_motion_nodes_suggests_kind_plan():
    p = P(R("main", ["e:RoutineEntry", ("i", "RoutineInvoke", {"routine": "pick_place"}),
                     "x:RoutineExit"], ["e.next>i", "i.done>x"]), R("pick_place", *PICK_PLACE))
    r = compile_program(p)
    assert r.ok
    (d,) = [d for d in r.diagnostics if d.code == "W_PLAN_ROUTINE_SUGGESTED"]
    assert (d.severity, d.routine, d.node, d.port) == ("warning", "pick_place", None, None)
    assert "kind: plan" in d.message and "'pk'" in d.message and "3 of 4" in d.message


@pytest.mark.parametrize("why", ["plan", "inlined", "not invoked", "few motions"])
def test_no_suggestion_when_it_would_not_fit(why):
    nodes, edges = PICK_PLACE
    if why == "plan":
        nodes = ["e:PlanRoutineEntry", *nodes[1:]]
        p = P(caller("pick_place"), R("pick_place", nodes, edges, kind="plan"))
    elif why == "inlined":
        p = P(caller(), plan([("h", "RoutineInvoke", {"routine": "pick_place"})],
                             ["e.next>h", "h.done>x"]), R("pick_place", nodes, edges))
    elif why == "not invoked":
        p = P(R("main", nodes, edges))
    else:
        nodes = nodes[:2] + [("w", "Wait", {"seconds": 1}), ("l", "Log", {"message": "x"})] \
            + nodes[-1:]
        p = P(R("main", ["e:RoutineEntry", ("i", "RoutineInvoke", {"routine": "r"}),
                         "x:RoutineExit"], ["e.next>i", "i.done>x"]),
              R("r", nodes, ["e.next>pk", "pk.next>w", "w.next>l", "l.next>x"]))
    assert diags(p, "W_PLAN_ROUTINE_SUGGESTED") == []


# -- 4. joint limits -----------------------------------------------------------------------


def test_joint_target_outside_the_limits_is_refused():
    target = [0.0, -1.57, 9.0, 0.0, 0.0, 0.0]
    p = P(R("main", ["e:RoutineEntry", ("m", "MoveJoint", {"target": target}), "x:RoutineExit"],
            ["e.next>m", "m.next>x"]))
    (d,) = diags(p, "E_BAD_PARAM")
    assert (d.severity, d.routine, d.node) == ("error", "main", "m")
    assert "'elbow_joint'" in d.message and "target[2]" in d.message
    assert "-3.142" in d.message and "3.142" in d.message and "9 rad" in d.message


def test_joint_target_within_the_limits_is_accepted():
    p = P(R("main", ["e:RoutineEntry", ("m", "MoveJoint", {"target": [6.2, -6.2, 3.1, 0, 0, 0]}),
                     "x:RoutineExit"], ["e.next>m", "m.next>x"]))
    assert compile_program(p).diagnostics == []
