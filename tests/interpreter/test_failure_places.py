"""A failed run names the right place, in the user's words.

* a plan-routine that cannot be planned, its invoking node's ``PlanFailure`` unwired: the
  error is at the invoking node, and the ``run_ended`` event says which node inside the
  plan-routine failed (``inside``; the run result's ``error`` keeps its four keys);
* messages name nodes by their label, with the id in parentheses;
* a failure's counts read consistently (motions are not counted as candidates), and a
  tool-frame "lift" that goes down into the bin says so.

Real planner (a worker process), simulated ur5_bin cell.
"""

from __future__ import annotations

import pytest

from interpreter.preplan import PlannerPool
from planner.actions import MovePose, RelativeMove
from planner.solve.explain import _describe
from planner.solve.nodes import ActionLog
from tests.interpreter.progs import P, R, compiled, run_planned

ERROR_KEYS = {"code", "routine", "node", "message"}
"""The run result's ``error`` (docs/language.md §8): these four keys, no more."""


def inside(events: list) -> dict | None:
    """The ``inside`` of the run's ``run_ended`` event."""
    [ended] = [e for e in events if e.type == "run_ended"]
    return ended.inside.model_dump() if ended.inside is not None else None

#: Within the joint limits, but the arm is in the table there.
INTO_TABLE = [0.0, 0.9, 0.0, -1.57, -1.57, 0.0]
#: Above the middle of the bin, the tool pointing down (its z along -z of the world).
ABOVE_BIN = {"position": [0.55, -0.05, 0.3], "orientation": [0, 1, 0, 0]}


@pytest.fixture(scope="module")
def pool():
    p = PlannerPool("process")
    yield p
    p.close()


def labelled(routine: dict, labels: dict[str, str]) -> dict:
    for n in routine["nodes"]:
        if n["id"] in labels:
            n["label"] = labels[n["id"]]
    return routine


def unwired_main() -> dict:
    return labelled(R("main", ["e:RoutineEntry", ("inv", "RoutineInvoke", {"routine": "plan"}),
                               "x:RoutineExit"], ["e.next>inv", "inv.done>x"]),
                    {"inv": "Pick one part"})


@pytest.mark.parametrize("preplan", [False, True])
def test_an_unplannable_plan_routine_names_the_node_inside_it(pool, preplan):
    plan = labelled(R("plan", ["e:PlanRoutineEntry", ("d", "MoveJoint", {"target": INTO_TABLE}),
                               "x:RoutineExit"], ["e.next>d", "d.next>x"], kind="plan"),
                    {"d": "Go down"})
    res, events, _ = run_planned(compiled(P(unwired_main(), plan)), pool, preplan=preplan,
                                 seed=5, time_scale=0.0)
    assert res["status"] == "failed"
    err = res["error"]
    assert set(err) == ERROR_KEYS
    # the run stopped at the invoke (its PlanFailure port is not wired) ...
    assert (err["code"], err["routine"], err["node"]) == ("E_UNHANDLED_EXCEPTION", "main", "inv")
    # ... because of the node inside the plan-routine
    assert inside(events) == {"routine": "plan", "node": "d"}
    # both by label, with the id
    assert "“Pick one part” (inv) left through exception port 'PlanFailure'" in err["message"]
    assert "MoveJoint “Go down” (d)" in err["message"], err["message"]


def test_a_node_failing_by_itself_has_no_inside(pool):
    prog = P(labelled(R("main", ["e:RoutineEntry", ("b", "Branch", {"condition": "n < 'x'"}),
                                 "x:RoutineExit"], ["e.next>b", "b.true>x", "b.false>x"]),
                      {"b": "Compare"}), variables={"n": 1})
    res, events, _ = run_planned(compiled(prog), pool, preplan=False, seed=5, time_scale=0.0)
    err = res["error"]
    assert set(err) == ERROR_KEYS
    assert (err["node"], inside(events)) == ("b", None)
    assert "“Compare” (b)" in err["message"]


def test_a_tool_frame_lift_into_the_bin_floor_gives_a_hint(pool):
    plan = labelled(R("plan", ["e:PlanRoutineEntry", ("over", "MovePose", {"target": ABOVE_BIN}),
                               ("lift", "RelativeMove", {
                                   "offset": {"position": [0, 0, 0.4], "orientation": [1, 0, 0, 0]},
                                   "frame": "tool"}),
                               "x:RoutineExit"], ["e.next>over", "over.next>lift", "lift.next>x"],
                      kind="plan"), {"lift": "Lift"})
    res, events, _ = run_planned(compiled(P(unwired_main(), plan)), pool, preplan=False, seed=5,
                                 time_scale=0.0)
    err = res["error"]
    assert inside(events) == {"routine": "plan", "node": "lift"}, err
    assert "RelativeMove “Lift” (lift)" in err["message"]
    assert "the tool's z points down here" in err["message"]
    assert "use the world frame" in err["message"]
    # the same lift in the world frame goes up, and plans
    plan["nodes"][2]["params"]["frame"] = "world"
    plan["nodes"][2]["params"]["offset"]["position"] = [0, 0, 0.1]
    res, _, _ = run_planned(compiled(P(unwired_main(), plan)), pool, preplan=False, seed=5,
                            time_scale=0.0)
    assert res["status"] == "finished", res["error"]


def _log(action, counts: dict) -> ActionLog:
    lg = ActionLog(action, 0)
    lg.counts = dict(counts)
    return lg


POSE = {"position": [0.5, 0.0, 0.3], "orientation": [0, 1, 0, 0]}


def test_motions_are_not_counted_as_candidates_and_parentheses_balance():
    lg = _log(MovePose("place", target=POSE), {
        "candidates": 64, "path": 128, "path:part_b_3": 128})
    text = _describe(lg, "path")
    assert "among 64 candidates" in text
    assert "64 without a collision-free path (128 motions tried; blocked by part_b_3)" in text
    assert text.count("(") == text.count(")"), text
    # as many motions as candidates: no second figure
    lg = _log(MovePose("place", target=POSE), {
        "candidates": 4, "out_of_reach": 1, "path": 3, "path:bin": 3})
    text = _describe(lg, "path")
    assert "3 without a collision-free path (blocked by bin)" in text
    assert "motions tried" not in text


def test_no_hint_for_a_lift_in_the_world_frame():
    lg = _log(RelativeMove("lift", offset={"position": [0, 0, 0.1], "orientation": [1, 0, 0, 0]},
                           frame="world"), {"candidates": 1, "in_collision": 1, "collision:bin": 1})
    assert "tool's z" not in _describe(lg, "collision")
