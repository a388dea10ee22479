"""Pre-planning: same outcome as without it, mispredictions recovered, clean stop."""

import asyncio
import json
import time

import pytest

from app.runner import Run
from benchmarks.preplanning import limit_picks, rewire, routine_of
from interpreter.preplan import PlannerPool, PlanningInterpreter
from planner.cell import samples_dir
from tests.interpreter.progs import compiled, run_planned

SAMPLE = json.loads((samples_dir() / "programs" / "bin_picking.json").read_text())


@pytest.fixture(scope="module")
def pool():
    p = PlannerPool("process")
    yield p
    p.close()


def limited(picks=4):
    """bin_picking, ending after ``picks`` parts."""
    return limit_picks(SAMPLE, picks)


def run(program, pool, preplan, time_scale=0.0, **kw):
    return run_planned(program, pool, preplan=preplan, seed=3, time_scale=time_scale, **kw)


def same_outcome(a, b):
    (ra, _, run_a), (rb, _, run_b) = a, b
    ia, ib = run_a.interpreter, run_b.interpreter
    for k in ("status", "error", "steps", "objects", "variables"):
        assert ra[k] == rb[k], k
    assert ra["robot"]["trajectories"] == rb["robot"]["trajectories"]
    assert [p["result"] for p in ra["plans"]] == [p["result"] for p in rb["plans"]]
    assert ia.vars["placed_objects"] == ib.vars["placed_objects"]
    assert ia.planning.executed == ib.planning.executed  # the very same trajectories


def resets(events, reason):
    return [e for e in events if e.type == "preplan_position" and e.state == "reset"
            and e.reason == reason]


def test_same_outcome_and_trajectories_with_and_without_preplanning(pool):
    prog = compiled(limited(4))
    off = run(prog, pool, preplan=False)
    on = run(prog, pool, preplan=True, time_scale=0.02)
    assert off[0]["status"] == "finished" and off[0]["objects"]["placed"] == 4
    same_outcome(on, off)
    assert not any(p["preplanned"] for p in off[0]["plans"])
    # with time to plan ahead, later invocations use plans made ahead of time
    assert any(p["hit"] for p in on[0]["plans"][1:])
    assert all(p["preplanned"] for p in on[0]["plans"] if p["hit"])


def test_wrong_exception_guess_is_recovered(pool):
    # no suction: every part falls off, but the shadow guesses it stays held
    p = limited(4)
    pp = routine_of(p, "pick_place")
    rewire(pp, "grasp", "next", "lift")
    pp["nodes"] = [n for n in pp["nodes"] if n["id"] != "suck"]
    pp["edges"] = [e for e in pp["edges"] if e["from"] != "suck"]
    prog = compiled(p)
    off = run(prog, pool, preplan=False)
    on = run(prog, pool, preplan=True, time_scale=0.02)
    same_outcome(on, off)
    assert on[0]["status"] == "finished"
    assert on[0]["objects"]["placed"] == 0
    assert resets(on[1], "mispredicted"), "the wrong guess was never noticed"


def test_available_upon_execution_stops_the_shadow(pool):
    # a fresh image before every pick: nothing can be planned before the image is taken
    p = limited(3)
    rewire(routine_of(p, "main"), "more", "true", "cap")
    prog = compiled(p)
    off = run(prog, pool, preplan=False)
    on = run(prog, pool, preplan=True, time_scale=0.02)
    same_outcome(on, off)
    waits = [e for e in on[1] if e.type == "preplan_position" and e.state == "waiting"]
    assert any("camera_perception" in e.reason for e in waits)
    assert resets(on[1], "produced") or resets(on[1], "caught up")
    assert not any(p["hit"] and p["waiting_s"] == 0 for p in on[0]["plans"])


def test_stop_while_planning_and_moving_leaves_no_worker():
    prog = compiled(limited(20))

    async def go():
        pool = PlannerPool("process")
        r = Run(prog, scene="bin_parts", seed=3, time_scale=1.0, preplan=True,
                interpreter_cls=PlanningInterpreter.using(pool))
        q = r.subscribe()
        await r.start()
        seen = set()
        deadline = time.monotonic() + 120
        while not {"planning_started", "robot_progress"} <= seen:
            e = await asyncio.wait_for(q.get(), max(0.1, deadline - time.monotonic()))
            seen.add(e.type)
        r.stop()
        res = await asyncio.wait_for(r.wait(), 20)
        it = r.interpreter
        alive = [t for t in it._tasks if not t.done()]
        pool.close()
        return res, alive, pool.alive()

    res, alive, worker = asyncio.run(go())
    assert res["status"] == "stopped"
    assert alive == [] and worker is False


def test_a_run_owns_its_pool_when_given_none():
    from tests.interpreter.progs import P, R

    main = R("main", ["e:RoutineEntry", ("go", "MoveJoint", {
        "target": [0.3, -1.57, 1.57, -1.57, -1.57, 0.0]}), "x:RoutineExit"],
        ["e.next>go", "go.next>x"])
    prog = compiled(P(main))

    async def go():
        r = Run(prog, time_scale=0.0)  # the default interpreter: the planning one
        await r.start()
        res = await r.wait()
        return res, r.interpreter

    res, it = asyncio.run(go())
    assert isinstance(it, PlanningInterpreter) and res["status"] == "finished"
    assert it.pool is not None and not it.pool.alive()


def _tour(times):
    from tests.interpreter.progs import P, R

    qs = [[0.6, -1.2, 1.4, -1.8, -1.57, 0.0], [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]]
    plan = R("tour", ["e:PlanRoutineEntry", ("a", "MoveJoint", {"target": qs[0]}),
                      ("b", "MoveJoint", {"target": qs[1]}), "x:RoutineExit"],
             ["e.next>a", "a.next>b", "b.next>x"], kind="plan")
    main = R("main", ["e:RoutineEntry", ("t", "RoutineInvoke", {"routine": "tour"}),
                      ("inc", "IncreaseCounter", {"counter_var": "n"}),
                      ("again", "CounterBranch", {"counter_var": "n", "limit": times}),
                      "x:RoutineExit"],
             ["e.next>t", "t.done>inc", "inc.next>again", "again.below>t", "again.reached>x"])
    return compiled(P(main, plan, variables={"n": 0}))


def _max_ahead(events):
    entered, ahead = 0, 0
    for e in events:
        if e.type == "node_entered" and e.node == "t":
            entered += 1
        elif e.type == "planning_started" and e.preplanned:
            ahead = max(ahead, e.invocation - entered)
    return ahead


@pytest.mark.parametrize("lookahead", [1, 3])
def test_lookahead_limits_how_far_the_shadow_plans(pool, lookahead):
    async def go():
        r = Run(_tour(8), time_scale=0.1, preplan=True,
                interpreter_cls=PlanningInterpreter.using(pool, lookahead=lookahead))
        q = r.subscribe()
        await r.start()
        res = await r.wait()
        return res, [q.get_nowait() for _ in range(q.qsize())]

    res, events = asyncio.run(go())
    assert res["status"] == "finished" and len(res["plans"]) == 8
    assert _max_ahead(events) <= lookahead
    if lookahead == 3:
        assert _max_ahead(events) > 1  # the limit, not the planner, held it back at 1


def test_thread_pool_plans_too():
    from interpreter.planning import prepare
    from interpreter.variables import initial_variables

    prog = _tour(1)
    v = initial_variables(prog.cell, prog.variables, jps=[0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
    prep = prepare(prog, "tour", v, prog.cell)

    async def go():
        p = PlannerPool("thread")
        try:
            return await p.solve(prog.cell, prep.state, prep.actions), p
        finally:
            p.close()

    result, p = asyncio.run(go())
    assert result.ok and [s.label for s in result.steps] == ["a", "b"]
    with pytest.raises(RuntimeError, match="closed"):
        asyncio.run(p.solve(prog.cell, prep.state, prep.actions))
