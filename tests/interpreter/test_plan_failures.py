"""Plan failures are reported, in the user's terms, and never end the pre-planner.

* a wrong guess of the pre-planner (a fault on the path it guessed) is logged, counted
  and the pre-planner goes on planning ahead afterwards;
* a PlannerSelect none of whose options can be planned lists every option's reason;
* a plan input that is not usable (a target variable unset or of the wrong kind) is a
  plan failure (the PlanFailure exit), not the end of the run.

Real planner (a worker process), simulated ur5_bin cell, with pre-planning on and off.
"""

from __future__ import annotations

import sys

import pytest

import interpreter.preplan as preplan_mod
from interpreter.events import PlanFailure
from interpreter.preplan import PlannerPool
from tests.interpreter.progs import P, R, compiled, run_planned

HOME = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]
A_Q = [0.4, -1.57, 1.57, -1.57, -1.57, 0.0]
B_Q = [-0.4, -1.57, 1.57, -1.57, -1.57, 0.0]
#: Within the joint limits, but the arm is in the table there.
INTO_TABLE = [0.0, 0.9, 0.0, -1.57, -1.57, 0.0]
#: Three metres away: out of reach.
OUT_OF_REACH = {"position": [3.0, 0.0, 0.5], "orientation": [0, 1, 0, 0]}


@pytest.fixture(scope="module")
def pool():
    p = PlannerPool("process")
    yield p
    p.close()


def run(program, pool, preplan, time_scale=0.0, **kw):
    return run_planned(program, pool, preplan=preplan, seed=5, time_scale=time_scale, **kw)


def invoke_main(routine="plan", wired=True):
    nodes = ["e:RoutineEntry", ("inv", "RoutineInvoke", {"routine": routine}),
             ("pf", "SetVariable", {"var": "out", "value": "'plan_failure'"}),
             ("ok", "SetVariable", {"var": "out", "value": "'ok'"}), "x:RoutineExit"]
    edges = ["e.next>inv", "inv.done>ok", "ok.next>x", "pf.next>x"]
    if wired:
        edges.append("inv.PlanFailure>pf")
    else:
        nodes = [n for n in nodes if not (isinstance(n, tuple) and n[0] == "pf")]
        edges.remove("pf.next>x")
    return R("main", nodes, edges)


def user_terms(text: str) -> None:
    """No hidden variable, no Python type name in a message meant for the user."""
    for word in ("__", "NoneType", "int)", "str)", "Traceback"):
        assert word not in text, text


# -- 1. the pre-planner survives a wrong guess -----------------------------------------


def _guess_program(loops: int = 3):
    """``tour`` then a DetectObjectFalling with nothing held: it really reports `dropped`
    (k = 1), the pre-planner guesses `ok` (k = 7: ``xs[k]`` in plan-routine ``use`` fails
    while it plans that invocation ahead). Repeated ``loops`` times."""
    tour = R("tour", ["e:PlanRoutineEntry", ("a", "MoveJoint", {"target": A_Q}),
                      ("b", "MoveJoint", {"target": B_Q}), "x:RoutineExit"],
             ["e.next>a", "a.next>b", "b.next>x"], kind="plan")
    use = R("use", ["e:PlanRoutineEntry", ("s", "SetVariable", {"var": "v", "value": "xs[k]"}),
                    ("h", "MoveJoint", {"target": HOME}), "x:RoutineExit"],
            ["e.next>s", "s.next>h", "h.next>x"], kind="plan")
    main = R("main", ["e:RoutineEntry", ("t", "RoutineInvoke", {"routine": "tour"}),
                      ("held", "DetectObjectFalling", {"port": 1}),
                      ("bad", "SetVariable", {"var": "k", "value": "7"}),
                      ("good", "SetVariable", {"var": "k", "value": "1"}),
                      ("c", "RoutineInvoke", {"routine": "use"}),
                      ("pf", "SetVariable", {"var": "out", "value": "'plan_failure'"}),
                      ("inc", "IncreaseCounter", {"counter_var": "n"}),
                      ("again", "CounterBranch", {"counter_var": "n", "limit": loops}),
                      "x:RoutineExit"],
             ["e.next>t", "t.done>held", "held.ok>bad", "held.dropped!>good", "bad.next>c",
              "good.next>c", "c.done>inc", "c.PlanFailure>pf", "pf.next>inc",
              "inc.next>again", "again.below>t", "again.reached>x"])
    return compiled(P(main, tour, use, variables={"n": 0, "k": 0, "v": 0, "xs": [10, 20],
                                                  "out": ""}))


def _warnings(events):
    return [e for e in events if e.type == "log" and e.level == "warning"
            and "pre-planning" in e.message]


def _preplanned_after(events, first_seq):
    return [e for e in events if e.type == "planning_started" and e.preplanned
            and e.seq > first_seq]


def test_a_fault_on_the_guessed_path_is_logged_counted_and_preplanning_goes_on(pool):
    prog = _guess_program(3)
    off = run(prog, pool, preplan=False)
    on = run(prog, pool, preplan=True, time_scale=0.05)
    (r_off, _, _), (r_on, ev_on, run_on) = off, on
    assert r_off["status"] == "finished", r_off["error"]
    assert r_off["variables"]["v"] == 20 and r_off["variables"]["out"] == ""
    for k in ("status", "error", "steps", "variables"):
        assert r_on[k] == r_off[k], k
    assert [p["result"] for p in r_on["plans"]] == [p["result"] for p in r_off["plans"]]

    warns = _warnings(ev_on)
    assert warns, "the pre-planner's fault was not reported"
    w = warns[0]
    assert "'use'" in w.message and "SetVariable 's': index 7" in w.message, w.message
    assert (w.routine, w.node) == ("main", "c")
    user_terms(w.message)
    # counted: in the run result (the invocation it could not plan ahead) and on the run
    it = run_on.interpreter
    assert all(p["preplan_errors"] == [] for p in r_off["plans"])
    assert it.preplan_failures and it.preplan_failures[0]["routine"] == "use"
    errs = [e for p in r_on["plans"] if p["routine"] == "use" for e in p["preplan_errors"]]
    assert errs and all("index 7" in e for e in errs)
    # the shadow waited there with the reason, and planned ahead again afterwards
    assert any(e.type == "preplan_position" and e.state == "waiting"
               and e.reason.startswith("cannot plan ahead:") for e in ev_on)
    assert _preplanned_after(ev_on, w.seq), "pre-planning stayed off after the fault"


def _tour_program(times: int):
    plan = R("tour", ["e:PlanRoutineEntry", ("a", "MoveJoint", {"target": A_Q}),
                      ("b", "MoveJoint", {"target": B_Q}), "x:RoutineExit"],
             ["e.next>a", "a.next>b", "b.next>x"], kind="plan")
    main = R("main", ["e:RoutineEntry", ("t", "RoutineInvoke", {"routine": "tour"}),
                      ("inc", "IncreaseCounter", {"counter_var": "n"}),
                      ("again", "CounterBranch", {"counter_var": "n", "limit": times}),
                      "x:RoutineExit"],
             ["e.next>t", "t.done>inc", "inc.next>again", "again.below>t",
              "again.reached>x"])
    return compiled(P(main, plan, variables={"n": 0}))


def test_any_fault_while_planning_ahead_leaves_the_preplanner_running(pool, monkeypatch):
    real_prepare = preplan_mod.prepare
    faults = []

    def prepare(*a, **kw):
        if sys._getframe(1).f_code.co_name == "_plan_ahead" and not faults:
            faults.append(1)
            raise RuntimeError("boom")
        return real_prepare(*a, **kw)

    monkeypatch.setattr(preplan_mod, "prepare", prepare)
    prog = _tour_program(5)
    res, events, r = run(prog, pool, preplan=True, time_scale=0.05)
    assert faults, "the pre-planner never planned ahead"
    assert res["status"] == "finished" and len(res["plans"]) == 5
    [w] = _warnings(events)
    assert "'tour'" in w.message and "boom" in w.message, w.message
    [f] = r.interpreter.preplan_failures
    assert f["routine"] == "tour" and "boom" in f["reason"]
    assert sum(len(p["preplan_errors"]) for p in res["plans"]) == 1
    assert _preplanned_after(events, w.seq), "pre-planning stayed off after the fault"
    assert any(p["hit"] for p in res["plans"] if p["invocation"] > f["invocation"])


# -- 2. every option of a PlannerSelect that cannot be planned ---------------------------


def _select_program():
    plan = R("plan", ["e:PlanRoutineEntry",
                      ("sel", "PlannerSelect", {"options": ["low", "away"]}),
                      ("d", "MoveJoint", {"target": INTO_TABLE}),
                      ("p", "MovePose", {"target": OUT_OF_REACH}), "x:RoutineExit"],
             ["e.next>sel", "sel.low>d", "sel.away>p", "d.next>x", "p.next>x"], kind="plan")
    return compiled(P(invoke_main(), plan, variables={"out": ""}))


@pytest.mark.parametrize("preplan", [False, True])
def test_planner_select_failure_lists_every_option(pool, preplan):
    res, events, _ = run(_select_program(), pool, preplan=preplan)
    assert res["status"] == "finished", res["error"]
    assert res["variables"]["out"] == "plan_failure"
    [p] = res["plans"]
    f = p["failure"]
    assert (f["node"], f["routine"], f["constraint"]) == ("sel", "plan", "no_option")
    msg = f["message"]
    assert "PlannerSelect 'sel'" in msg
    assert "'low'" in msg and "'d'" in msg and "table" in msg, msg
    assert "'away'" in msg and "'p'" in msg and "out of reach" in msg, msg
    assert p["result"] == f"failed: {msg}"
    user_terms(msg)
    assert [(o["select"], o["option"], o["path"], o["node"], o["constraint"])
            for o in f["options"]] == [("sel", "low", ["low"], "d", "collision"),
                                       ("sel", "away", ["away"], "p", "reachability")]
    fin = [e for e in events if e.type == "planning_finished"]
    assert fin and not fin[-1].ok and fin[-1].failure == PlanFailure.model_validate(f)


def test_a_plan_failure_without_planner_select_has_no_options(pool):
    plan = R("plan", ["e:PlanRoutineEntry", ("d", "MoveJoint", {"target": INTO_TABLE}),
                      "x:RoutineExit"], ["e.next>d", "d.next>x"], kind="plan")
    res, _, _ = run(compiled(P(invoke_main(), plan, variables={"out": ""})), pool,
                    preplan=False)
    [p] = res["plans"]
    assert p["failure"]["node"] == "d" and p["failure"]["options"] == []


# -- 3. a plan input that is not usable ------------------------------------------------


def _target_var_program(value, wired=True):
    plan = R("plan", ["e:PlanRoutineEntry",
                      ("put", "MoveToObjectPose", {"target_var": "spot"}), "x:RoutineExit"],
             ["e.next>put", "put.next>x"], kind="plan")
    return compiled(P(invoke_main(wired=wired), plan, variables={"out": "", "spot": value}))


@pytest.mark.parametrize("preplan", [False, True])
@pytest.mark.parametrize(("value", "words"), [
    (None, "variable 'spot' is not set"),
    (3, "variable 'spot' holds the number 3, not a pose"),
    ("tray", "variable 'spot' holds the text 'tray', not a pose"),
])
def test_unusable_target_variable_takes_plan_failure(pool, preplan, value, words):
    res, events, _ = run(_target_var_program(value), pool, preplan=preplan)
    assert res["status"] == "finished", res["error"]
    assert res["variables"]["out"] == "plan_failure"
    [p] = res["plans"]
    f = p["failure"]
    assert (f["node"], f["routine"], f["constraint"]) == ("put", "plan", "bad_input")
    assert f["message"].startswith("MoveToObjectPose 'put': ") and words in f["message"]
    user_terms(f["message"])
    fin = [e for e in events if e.type == "planning_finished" and not e.ok]
    failure = fin[-1].failure if fin else None
    assert failure is not None and failure.node == "put" and words in failure.message
    assert res["robot"]["trajectories"] == 0


@pytest.mark.parametrize("preplan", [False, True])
def test_unusable_target_variable_unwired_fails_the_run_as_a_plan_failure(pool, preplan):
    res, _, _ = run(_target_var_program(None, wired=False), pool, preplan=preplan)
    assert res["status"] == "failed"
    err = res["error"]
    assert (err["code"], err["routine"], err["node"]) == ("E_UNHANDLED_EXCEPTION", "main", "inv")
    assert "PlanFailure" in err["message"] and "variable 'spot' is not set" in err["message"]
    user_terms(err["message"])


def test_option_paths_cover_nested_planner_selects():
    from interpreter.planning import option_paths, select_prefix
    from planner import actions as A

    def mj(label):
        return A.MoveJoint(label, target=list(HOME))

    inner = A.Select("s2", options={"x": [mj("c")], "y": []})
    skeleton = [mj("a"), A.Select("s1", options={"p": [mj("b"), inner], "q": [mj("d")]})]
    paths = option_paths(skeleton)
    assert [(choices, [a.label for a in acts]) for choices, acts in paths] == [
        ((("s1", "p"), ("s2", "x")), ["a", "b", "c"]),
        ((("s1", "p"), ("s2", "y")), ["a", "b"]),
        ((("s1", "q"),), ["a", "d"]),
    ]
    for _, acts in paths:
        A.validate_skeleton(acts)
    assert option_paths([mj("a")]) == [] and select_prefix(skeleton) == {"a"}
