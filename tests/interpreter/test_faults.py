"""Faults injected on purpose, breakpoints, and which exception paths a run took."""

from __future__ import annotations

import asyncio
import json
import subprocess
import sys

import pytest

from app.runner import Run
from interpreter.compiler import compile_file
from interpreter.faults import FaultError, Faults, FaultSpec, parse_fault
from planner.cell import samples_dir
from tests.interpreter.progs import compiled, main


def _bin_picking():
    r = compile_file(samples_dir() / "programs" / "bin_picking.json")
    assert r.ok, [str(d) for d in r.diagnostics]
    return r.program


async def _run(program, **kw):
    run = Run(program, time_scale=0.0, seed=1, **kw)
    q = run.subscribe()
    await run.start()
    res = await asyncio.wait_for(run.wait(), 600)
    events = []
    while not q.empty():
        ev = q.get_nowait()
        if ev is not None:
            events.append(ev)
    return res, events


def test_fault_arguments_are_parsed_and_bad_ones_refused():
    assert parse_fault("pick:plan_failure:2") == FaultSpec(node="pick", kind="plan_failure",
                                                           times=2)
    assert parse_fault("main/cap:timeout") == FaultSpec(node="main/cap", kind="timeout")
    for bad in ("pick", "pick:explode", ":error", "pick:drop:x:y"):
        with pytest.raises(FaultError, match="NODE:KIND"):
            parse_fault(bad)
    with pytest.raises(ValueError, match="exactly one"):
        FaultSpec(kind="error")
    with pytest.raises(ValueError, match="`error` or `timeout`"):
        FaultSpec(service="camera", kind="drop")


def test_a_fault_naming_no_node_is_refused_with_the_nodes_there_are():
    program = _bin_picking()
    with pytest.raises(FaultError, match=r"faults\[0\]: the program has no node 'pik'.*cap"):
        Faults([FaultSpec(node="pik", kind="plan_failure")], program)
    with pytest.raises(FaultError, match="no service 'camra'"):
        Faults([FaultSpec(service="camra", kind="error")], program, {"camera", "robot"})


@pytest.mark.parametrize("preplan", [True, False])
async def test_plan_failure_takes_the_plan_failure_path_as_many_times_as_asked(preplan):
    program = _bin_picking()
    res, events = await _run(program, preplan=preplan,
                             faults=[{"node": "pick", "kind": "plan_failure", "times": 2}])
    assert res["status"] == "finished", res["error"]
    first = [p for p in res["plans"]][:2]
    assert [p["failure"]["constraint"] for p in first] == ["injected", "injected"]
    assert all("injected fault" in p["result"] or "injected" in json.dumps(p["failure"])
               for p in first)
    assert res["plans"][2]["failure"] is None  # the third invocation plans as usual
    assert res["faults"] == [{"node": "pick", "kind": "plan_failure", "times": 2, "fired": 2}]
    taken = {(t["node"], t["port"]): t["times"] for t in res["exception_paths"]["taken"]}
    assert taken[("pick", "PlanFailure")] == 2
    fin = [e for e in events if e.type == "planning_finished" and not e.ok]
    assert len(fin) >= 2 and fin[0].failure.constraint == "injected"


async def test_a_plan_failure_at_a_motion_node_names_that_node():
    program = _bin_picking()
    res, _ = await _run(program, preplan=False,
                        faults=[{"node": "pick_place/over", "kind": "plan_failure"}])
    f = res["plans"][0]["failure"]
    assert (f["routine"], f["node"], f["constraint"]) == ("pick_place", "over", "injected")


async def test_a_service_error_at_a_node_takes_its_exception_port():
    program = _bin_picking()
    res, _ = await _run(program, preplan=False, faults=[{"node": "cap", "kind": "error"}])
    # bin_picking's capture takes the retry path on an error (count, shake, capture again)
    assert res["status"] == "finished", res["error"]
    taken = {(t["node"], t["port"]): t["times"] for t in res["exception_paths"]["taken"]}
    assert taken == {("cap", "error"): 1}
    assert res["faults"][0]["fired"] == 1 and res["variables"]["failures"] == 1


async def test_an_unwired_exception_port_taken_by_a_fault_fails_the_run_naming_it():
    prog = compiled(main(
        ["e:RoutineEntry", ("call", "CallService", {"srv_id": "vibrator", "method": "start",
                                                     "request": {"seconds": 0.1}}),
         ("ok", "RoutineExit", {"name": "ok"})], ["e.next>call", "call.ok>ok"]))
    res, _ = await _run(prog, faults=[{"node": "call", "kind": "error"}])
    assert res["status"] == "failed" and res["error"]["node"] == "call"
    assert "injected fault at node 'call'" in res["error"]["message"]


async def test_a_service_timeout_fails_every_call_to_that_service():
    prog = compiled(main(
        ["e:RoutineEntry", ("call", "CallService", {"srv_id": "vibrator", "method": "start",
                                                     "request": {"seconds": 0.1}}),
         ("ok", "RoutineExit", {"name": "ok"}), ("bad", "RoutineExit", {"name": "bad"})],
        ["e.next>call", "call.ok>ok", "call.error>bad", "call.timeout>bad"]))
    res, _ = await _run(prog, faults=[{"service": "vibrator", "kind": "timeout"}])
    assert res["status"] == "finished", res["error"]
    taken = [(t["node"], t["port"]) for t in res["exception_paths"]["taken"]]
    assert taken == [("call", "timeout")]
    assert res["variables"] == {} and res["exception_paths"]["untaken"] == [
        {"routine": "main", "node": "call", "port": "error"}]
    assert res["faults"] == [{"service": "vibrator", "kind": "timeout", "times": 1, "fired": 1}]


async def test_a_drop_after_the_pick_takes_the_dropped_path_and_the_part_is_picked_again():
    program = _bin_picking()
    res, events = await _run(program, preplan=True, faults=[{"node": "pick_place/suck",
                                                             "kind": "drop"}])
    assert res["status"] == "finished", res["error"]
    taken = {(t["node"], t["port"]) for t in res["exception_paths"]["taken"]}
    assert ("held", "dropped") in taken
    assert any(e.type == "node_left" and (e.node, e.port) == ("pick", "dropped")
               for e in events)
    assert res["faults"][0]["fired"] == 1
    assert res["objects"]["placed"] == res["objects"]["picked"] - 1


async def test_untaken_exception_paths_are_listed():
    program = _bin_picking()
    res, _ = await _run(program, preplan=False)
    untaken = {(t["node"], t["port"]) for t in res["exception_paths"]["untaken"]}
    assert ("pick", "PlanFailure") in untaken and ("held", "dropped") in untaken
    assert res["faults"] == []


async def test_a_breakpoint_pauses_before_the_node_until_resumed():
    prog = compiled(main(
        ["e:RoutineEntry", ("a", "SetVariable", {"var": "n", "value": "n + 1"}),
         ("b", "SetVariable", {"var": "m", "value": "n * 10"}),
         ("x", "RoutineExit", {"name": "done"})],
        ["e.next>a", "a.next>b", "b.next>x"], variables={"n": 0, "m": 0}))
    run = Run(prog, time_scale=0.0, breakpoints=["b"])
    q = run.subscribe()
    await run.start()
    while True:
        ev = await asyncio.wait_for(q.get(), 60)
        if ev.type == "run_paused":
            break
        assert ev.type != "run_ended"
    assert (ev.node, ev.reason) == ("b", "breakpoint")
    assert run.variables["n"] == 1 and run.variables["m"] == 0  # b has not run
    assert run.status == "paused"
    run.set_breakpoints([])
    run.resume()
    res = await asyncio.wait_for(run.wait(), 60)
    assert res["status"] == "finished" and res["variables"]["m"] == 10


def test_cli_fault_flag(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "app.cli", "run", str(samples_dir() / "programs" /
                                                     "bin_picking.json"),
         "--time-scale", "0", "--no-preplan", "--fault", "pick:plan_failure", "--json"],
        capture_output=True, text=True, timeout=600)
    res = json.loads(out.stdout)
    assert res["faults"][0]["fired"] == 1, out.stderr
    bad = subprocess.run(
        [sys.executable, "-m", "app.cli", "run", str(samples_dir() / "programs" /
                                                     "bin_picking.json"),
         "--fault", "nowhere:drop"], capture_output=True, text=True, timeout=600)
    assert bad.returncode == 1 and "no node 'nowhere'" in bad.stderr
