"""Runs against the real simulated services (app.sim) through app.runner.Run."""

import asyncio
import json

import pytest

from app.runner import Run, run_program
from interpreter.compiler import compile_file, compile_program
from planner.cell import samples_dir
from tests.interpreter.progs import compiled, main
from tests.wait_helpers import next_event

SAMPLES = sorted((samples_dir() / "programs").glob("*.json"))


def _without_motion(path):
    r = compile_file(path)
    return r.ok and not any(rt.kind == "plan" for rt in r.program.routines.values())


# Programs with plan-routines need the planner; their runs are tested with it.
PLAIN = [p for p in SAMPLES if _without_motion(p)]


def test_there_are_plain_samples():
    assert len(PLAIN) >= 5


@pytest.mark.parametrize("path", PLAIN, ids=lambda p: p.stem)
def test_sample_programs_check_and_run(path):
    r = compile_file(path)
    assert r.ok and not r.diagnostics, [str(d) for d in r.diagnostics]
    result = asyncio.run(run_program(r.program, time_scale=0.0, seed=1))
    assert result["status"] == "finished", result["error"]
    assert set(result) == {"status", "error", "steps", "wall_s", "plans", "robot", "objects",
                           "variables", "safe_state", "faults", "exception_paths"}
    assert result["plans"] == [] and result["steps"] > 0
    json.dumps(result)


def test_capture_sees_the_scene():
    r = compile_file(samples_dir() / "programs" / "capture_count.json")
    result = asyncio.run(run_program(r.program, scene="bin_parts", time_scale=0.0))
    assert result["variables"]["captures"] == 3
    assert result["variables"]["seen"] == 20  # bin_parts drops twenty parts


def test_unknown_method_leaves_through_error():
    p = main(["e:RoutineEntry", ("c", "CallService", {"srv_id": "camera", "method": "zoom"}),
              ("er", "SetVariable", {"var": "r", "value": "'error'"}), "x:RoutineExit"],
             ["e.next>c", "c.ok>x", "c.error>er", "er.next>x"])
    result = asyncio.run(run_program(compiled(p), time_scale=0.0))
    assert result["variables"]["r"] == "error"
    p = main(["e:RoutineEntry", ("c", "CallService", {"srv_id": "camera", "method": "zoom"}),
              "x:RoutineExit"], ["e.next>c", "c.ok>x"])
    result = asyncio.run(run_program(compiled(p), time_scale=0.0))
    assert result["status"] == "failed"
    assert (result["error"]["code"], result["error"]["node"]) == ("E_UNHANDLED_EXCEPTION", "c")


def test_jps_comes_from_the_robot():
    p = main(["e:RoutineEntry", ("s", "SetVariable", {"var": "q", "value": "jps"}),
              "x:RoutineExit"], ["e.next>s", "s.next>x"])
    result = asyncio.run(run_program(compiled(p), time_scale=0.0))
    assert result["variables"]["q"] == pytest.approx([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])


def test_run_events_pause_step_and_prompt_stop():
    p = main(["e:RoutineEntry", ("i", "IncreaseCounter", {"counter_var": "n"}),
              ("w", "Wait", {"seconds": 3600.0}), "x:RoutineExit"],
             ["e.next>i", "i.next>w", "w.next>x"], variables={"n": 0})

    async def go():
        run = Run(compiled(p), time_scale=1.0)
        q = run.subscribe()
        progress = run.subscribe()  # the test's own view, to wait on
        assert run.status == "created"
        await run.start()
        await next_event(progress, "node_entered", "w")
        assert run.status == "running"
        run.stop()  # interrupts the hour-long Wait: the run ends long before the safety net
        result = await asyncio.wait_for(run.wait(), 60)
        events = []
        while not q.empty():
            events.append(q.get_nowait())
        return result, events

    result, events = asyncio.run(go())
    assert result["status"] == "stopped" and result["variables"] == {"n": 1}
    assert events[-1].type == "run_ended" and events[-1].status == "stopped"
    assert ("node_entered", "w") in [(e.type, getattr(e, "node", None)) for e in events]


def test_run_pause_and_step():
    p = main(["e:RoutineEntry", ("i", "IncreaseCounter", {"counter_var": "n"}),
              ("c", "CounterBranch", {"counter_var": "n", "limit": 5}), "x:RoutineExit"],
             ["e.next>i", "i.next>c", "c.below>i", "c.reached>x"], variables={"n": 0})

    async def go():
        run = Run(compiled(p), time_scale=0.0)
        q = run.subscribe()
        run.pause()  # before start: paused before the first node
        await run.start()
        # paused before the first node: run_paused, at the entry
        paused = await next_event(q, "run_paused", where=lambda ev: ev.reason == "pause")
        assert paused.node == "e" and run.status == "paused" and run.variables["n"] == 0
        for node in ("e", "i", "c"):  # one step runs one node, which it then leaves
            run.step()
            await next_event(q, "node_left", node)
        assert run.variables["n"] == 1 and run.status == "paused"
        run.resume()
        return await asyncio.wait_for(run.wait(), 60)

    assert asyncio.run(go())["variables"]["n"] == 5


def test_step_limit_through_run():
    p = main(["e:RoutineEntry", ("i", "IncreaseCounter", {"counter_var": "n"})],
             ["e.next>i", "i.next>i"], variables={"n": 0})
    result = asyncio.run(run_program(compiled(p), time_scale=0.0, max_steps=50))
    assert result["status"] == "failed" and result["error"]["code"] == "E_STEP_LIMIT"
    assert result["steps"] == 50


def test_bad_scene_fails_the_run_cleanly():
    p = compiled(main(["e:RoutineEntry", "x:RoutineExit"], ["e.next>x"]))
    result = asyncio.run(run_program(p, scene="no_such_scene", time_scale=0.0))
    assert result["status"] == "failed" and result["error"]["code"] == "E_SERVICE"
    # cleanly: before the first node, in one line naming the scene
    message = result["error"]["message"]
    assert "no scene named 'no_such_scene'" in message and "\n" not in message, message
    assert result["steps"] == 0 and result["error"]["node"] is None


def test_compile_result_program_is_reusable():
    r = compile_program(main(["e:RoutineEntry", "x:RoutineExit"], ["e.next>x"]))
    for _ in range(2):
        assert asyncio.run(run_program(r.program, time_scale=0.0))["status"] == "finished"
