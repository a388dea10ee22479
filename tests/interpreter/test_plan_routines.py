"""Plan-routine semantics with the real planner and the simulated cell (ur5_bin)."""


import pytest

from interpreter.compiler import compile_file, compile_program
from interpreter.planning import SkeletonError, prepare
from interpreter.preplan import PlannerPool
from interpreter.variables import initial_variables
from planner import actions as A
from planner.cell import samples_dir
from tests.interpreter.progs import P, R, compiled, run_planned

HOME = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]
A_Q = [0.4, -1.57, 1.57, -1.57, -1.57, 0.0]
B_Q = [-0.4, -1.57, 1.57, -1.57, -1.57, 0.0]
FAR = [0.0, 0.9, 0.0, -1.57, -1.57, 0.0]  # the arm in the table: no plan


@pytest.fixture(scope="module")
def pool():
    p = PlannerPool("process")
    yield p
    p.close()


def run(program, pool, preplan=False, **kw):
    return run_planned(program, pool, preplan=preplan, seed=1, **kw)


def invoke_main(exits, extra_nodes=(), extra_edges=()):
    nodes = ["e:RoutineEntry", ("inv", "RoutineInvoke", {"routine": "plan"}),
             ("ok", "SetVariable", {"var": "out", "value": "'ok'"}),
             ("pf", "SetVariable", {"var": "out", "value": "'plan_failure'"}),
             "x:RoutineExit", *extra_nodes]
    edges = ["e.next>inv", "ok.next>x", "pf.next>x", "inv.PlanFailure>pf",
             *[f"inv.{name}>{to}" for name, to in exits], *extra_edges]
    return R("main", nodes, edges)


def joint(nid, q):
    return (nid, "MoveJoint", {"target": q})


def test_plan_failure_port_and_reason(pool):
    plan = R("plan", ["e:PlanRoutineEntry", joint("go", FAR), "x:RoutineExit"],
             ["e.next>go", "go.next>x"], kind="plan")
    res, events, _ = run(compiled(P(invoke_main([("done", "ok")]), plan, variables={"out": ""})),
                         pool)
    assert res["status"] == "finished"
    assert res["variables"]["out"] == "plan_failure"
    [p] = res["plans"]
    assert p["result"].startswith("failed: ") and p["failure"]["node"] == "go"
    assert p["failure"]["constraint"]
    fin = [e for e in events if e.type == "planning_finished"]
    assert fin and not fin[0].ok and fin[0].failure is not None and fin[0].failure.node == "go"
    assert res["robot"]["trajectories"] == 0


def test_unwired_plan_failure_fails_the_run_with_the_reason(pool):
    plan = R("plan", ["e:PlanRoutineEntry", joint("go", FAR), "x:RoutineExit"],
             ["e.next>go", "go.next>x"], kind="plan")
    main = R("main", ["e:RoutineEntry", ("inv", "RoutineInvoke", {"routine": "plan"}),
                      "x:RoutineExit"], ["e.next>inv", "inv.done>x"])
    res, _, _ = run(compiled(P(main, plan)), pool)
    assert res["status"] == "failed"
    assert (res["error"]["code"], res["error"]["node"]) == ("E_UNHANDLED_EXCEPTION", "inv")
    assert "PlanFailure" in res["error"]["message"] and "go" in res["error"]["message"]


def test_data_flow_branch_is_decided_before_planning(pool):
    plan = R("plan", ["e:PlanRoutineEntry", ("s", "SetVariable", {"var": "k", "value": "2"}),
                      ("b", "CounterBranch", {"counter_var": "k", "limit": 3}),
                      joint("a", A_Q), joint("b2", B_Q), "x:RoutineExit"],
             ["e.next>s", "s.next>b", "b.below>a", "b.reached>b2", "a.next>x", "b2.next>x"],
             kind="plan")
    prog = compiled(P(invoke_main([("done", "ok")]), plan, variables={"out": "", "k": 0}))
    v = initial_variables(prog.cell, prog.variables, jps=HOME)
    prep = prepare(prog, "plan", v, prog.cell)
    assert [(type(a).__name__, a.label) for a in prep.actions] == [("MoveJoint", "a")]
    res, _, r = run(prog, pool)
    assert res["status"] == "finished" and res["variables"]["out"] == "ok"
    assert r.interpreter.vars["jps"] == pytest.approx(A_Q)
    assert [x["node"] for x in r.interpreter.planning.executed] == ["a"]


def test_planner_select_picks_the_feasible_option(pool):
    plan = R("plan", ["e:PlanRoutineEntry",
                      ("sel", "PlannerSelect", {"options": ["far", "near"]}),
                      joint("f", FAR), joint("n", B_Q), "x:RoutineExit"],
             ["e.next>sel", "sel.far>f", "sel.near>n", "f.next>x", "n.next>x"], kind="plan")
    prog = compiled(P(invoke_main([("done", "ok")]), plan, variables={"out": ""}))
    v = initial_variables(prog.cell, prog.variables, jps=HOME)
    [sel] = prepare(prog, "plan", v, prog.cell).actions
    assert isinstance(sel, A.Select) and set(sel.options) == {"far", "near"}
    res, events, r = run(prog, pool)
    assert res["status"] == "finished" and res["variables"]["out"] == "ok"
    assert [x["node"] for x in r.interpreter.planning.executed] == ["n"]
    fin = [e for e in events if e.type == "planning_finished"][0]
    assert [s["option"] for s in fin.steps if s["kind"] == "Select"] == ["near"]
    assert len(fin.trajectories) == 1 and fin.trajectories[0]["node"] == "n"
    assert fin.trajectories[0]["trajectory"]["points"][0]["t"] == 0.0


def test_exception_at_execution_takes_its_edge_and_drops_the_plan(pool):
    # nothing is held, so DetectObjectFalling really reports `dropped`; the planner ignored it
    plan = R("plan", ["e:PlanRoutineEntry", joint("a", A_Q),
                      ("held", "DetectObjectFalling", {"port": 1}), joint("b2", B_Q),
                      "x:RoutineExit", {"id": "xd", "type": "RoutineExit",
                                        "params": {"name": "dropped"}}],
             ["e.next>a", "a.next>held", "held.ok>b2", "held.dropped!>xd", "b2.next>x"],
             kind="plan")
    prog = compiled(P(invoke_main([("done", "ok"), ("dropped", "dr")],
                                  [("dr", "SetVariable", {"var": "out", "value": "'dropped'"})],
                                  ["dr.next>x"]), plan, variables={"out": ""}))
    v = initial_variables(prog.cell, prog.variables, jps=HOME)
    assert [a.label for a in prepare(prog, "plan", v, prog.cell).actions] == ["a", "b2"]
    res, _, r = run(prog, pool)
    assert res["status"] == "finished" and res["variables"]["out"] == "dropped"
    assert [x["node"] for x in r.interpreter.planning.executed] == ["a"]
    assert res["robot"]["trajectories"] == 1


def test_branch_on_planned_values_is_refused_and_still_a_plan_failure_at_run_time(
        pool, monkeypatch):
    plan = R("plan", ["e:PlanRoutineEntry", joint("a", A_Q),
                      ("b", "Branch", {"condition": "jps[0] > 0"}), joint("b2", B_Q),
                      "x:RoutineExit"],
             ["e.next>a", "a.next>b", "b.true>b2", "b.false>x", "b2.next>x"], kind="plan")
    doc = P(invoke_main([("done", "ok")]), plan, variables={"out": ""})
    refused = compile_program(doc)
    assert [(d.code, d.node) for d in refused.diagnostics if d.severity == "error"] == [
        ("E_UNDECIDABLE_BRANCH", "b")]
    # the planner's own check stays as the second line of defence
    monkeypatch.setattr("interpreter.compiler._Compiler.check_plan_branches", lambda self: None)
    prog = compiled(doc)
    v = initial_variables(prog.cell, prog.variables, jps=HOME)
    with pytest.raises(SkeletonError, match="PlannerSelect"):
        prepare(prog, "plan", v, prog.cell)
    res, _, _ = run(prog, pool)
    assert res["variables"]["out"] == "plan_failure"
    assert res["plans"][0]["failure"]["constraint"] == "undecidable_branch"
    assert res["plans"][0]["failure"]["node"] == "b"


def test_lone_motion_node_is_an_implicit_plan_routine(pool):
    main = R("main", ["e:RoutineEntry", joint("go", A_Q), "x:RoutineExit"],
             ["e.next>go", "go.next>x"])
    res, _, r = run(compiled(P(main)), pool)
    assert res["status"] == "finished"
    assert len(res["plans"]) == 1 and res["plans"][0]["result"] == "ok"
    assert r.interpreter.vars["jps"] == pytest.approx(A_Q)


def test_bin_picking_picks_and_places(pool):
    prog = compile_file(samples_dir() / "programs" / "bin_picking.json").program
    res, events, r = run(prog, pool, max_steps=120)  # a few picks are enough here
    assert res["error"]["code"] == "E_STEP_LIMIT"
    it = r.interpreter
    placed = {o["id"] for o in it.vars["placed_objects"]}
    assert len(placed) >= 3 and res["objects"]["placed"] == len(placed)
    left = {o["id"] for o in it.vars["camera_perception"]["objects"]}
    assert not placed & left
    assert all(p["result"] == "ok" for p in res["plans"][:3])
    prog_ev = [e for e in events if e.type == "robot_progress"]
    assert prog_ev and 0.0 <= prog_ev[-1].fraction <= 1.0
    # the simulated world agrees: the placed parts lie on the tray
    world = r.world.snapshot()
    on_tray = {o["id"] for o in world["objects"] if o["placed"]}
    assert placed <= on_tray | {o["id"] for o in world["objects"] if o["attached"]}


# -- the plan budget of a plan-routine ------------------------------------------------------


def test_plan_budget_s_bounds_the_planner_and_the_failure_names_it(pool):
    plan = {**R("plan", ["e:PlanRoutineEntry", joint("go", A_Q), "x:RoutineExit"],
                ["e.next>go", "go.next>x"], kind="plan"), "plan_budget_s": 1e-9}
    res, _, r = run(compiled(P(invoke_main([("done", "ok")]), plan, variables={"out": ""})),
                    pool)
    assert res["status"] == "finished" and res["variables"]["out"] == "plan_failure"
    [p] = res["plans"]
    assert p["failure"]["constraint"] == "time_budget"
    msg = p["failure"]["message"]
    assert "plan budget of plan-routine 'plan': 1e-09 s" in msg and "plan_budget_s" in msg
    assert r.interpreter.vars["jps"] == pytest.approx(HOME)  # the robot did not move


class _BudgetRecorder:
    """A stand-in planner: records the time budget of every call and stops as if it ran out."""

    budgets: list = []

    def __init__(self, cell, seed):
        pass

    def solve(self, state, actions, time_budget_s):
        from planner.solve import Failure, PlanResult

        _BudgetRecorder.budgets.append(time_budget_s)
        a = actions[0]
        return PlanResult(False, [], Failure(a.label, a.kind, "time_budget", {},
                                             f"planning stopped by the time budget while at "
                                             f"{a.kind} {a.label!r}"), time_budget_s, {})


def test_each_plan_routine_gets_its_own_budget_or_the_default():
    from interpreter.program import DEFAULT_PLAN_BUDGET_S

    fast = {**R("fast", ["e:PlanRoutineEntry", joint("a", A_Q), "x:RoutineExit"],
                ["e.next>a", "a.next>x"], kind="plan"), "plan_budget_s": 42.0}
    plain = R("plain", ["e:PlanRoutineEntry", joint("b", B_Q), "x:RoutineExit"],
              ["e.next>b", "b.next>x"], kind="plan")
    main = R("main", ["e:RoutineEntry", ("i", "RoutineInvoke", {"routine": "fast"}),
                      ("j", "RoutineInvoke", {"routine": "plain"}), "x:RoutineExit"],
             ["e.next>i", "i.done>j", "i.PlanFailure>j", "j.done>x", "j.PlanFailure>x"])
    _BudgetRecorder.budgets = []
    stand_in = PlannerPool("thread", factory=_BudgetRecorder)
    try:
        res, _, _ = run(compiled(P(main, fast, plain)), stand_in)
    finally:
        stand_in.close()
    assert res["status"] == "finished"
    assert _BudgetRecorder.budgets == [42.0, DEFAULT_PLAN_BUDGET_S]
    first, second = (p["failure"]["message"] for p in res["plans"])
    assert "plan-routine 'fast': 42 s, its `plan_budget_s`" in first
    assert f"plan-routine 'plain': {DEFAULT_PLAN_BUDGET_S:g} s, the default" in second


def test_the_default_budget_is_documented():
    from interpreter.program import DEFAULT_PLAN_BUDGET_S, Routine
    from interpreter.registry import node_reference

    text = f"default {DEFAULT_PLAN_BUDGET_S:g} s"
    assert text in Routine.model_fields["plan_budget_s"].description
    assert text in node_reference()


def test_a_target_in_the_tray_frame_is_reached_in_the_world(pool):
    import numpy as np

    from planner.cell import load_cell
    from planner.geometry import Pose
    from planner.robot import load_robot

    rel = {"position": [0.0, 0.0, 0.25], "orientation": [0, 1, 0, 0], "frame": "tray"}
    plan = R("plan", ["e:PlanRoutineEntry", ("go", "MovePose", {"target": rel}),
                      "x:RoutineExit"], ["e.next>go", "go.next>x"], kind="plan")
    res, _, r = run(compiled(P(invoke_main([("done", "ok")]), plan, variables={"out": ""})),
                    pool)
    assert res["status"] == "finished" and res["variables"]["out"] == "ok", res["plans"]
    cell = load_cell("ur5_bin")
    want = cell.frames()["tray"].matrix() @ Pose(position=rel["position"],
                                                  orientation=rel["orientation"]).matrix()
    got = load_robot(cell).fk_tcp(np.asarray(r.interpreter.vars["jps"]), 0)
    assert np.allclose(got[:3, 3], want[:3, 3], atol=1e-3)
    assert np.allclose(got[:3, :3], want[:3, :3], atol=1e-3)


def test_bin_picking_with_a_straight_approach_picks_and_places(pool):
    import json

    doc = json.loads((samples_dir() / "programs" / "bin_picking.json").read_text())
    pp = next(r for r in doc["routines"] if r["name"] == "pick_place")
    grasp = next(n for n in pp["nodes"] if n["id"] == "grasp")
    grasp["params"]["approach"] = 0.05
    res, _, r = run(compile_program(doc).program, pool, max_steps=120)
    assert res["error"]["code"] == "E_STEP_LIMIT"
    assert res["objects"]["placed"] >= 3
    assert all(p["result"] == "ok" for p in res["plans"][:3])
