"""Faults at run time: services lost, overrun, misbehaving answers, stop at any moment.

Every run here is a real :class:`app.runner.Run` talking the service protocol over
real WebSockets on loopback — to the simulated services (in-process, or in a
``kilobot sim`` process that is killed), or to :class:`RogueService`.
"""

from __future__ import annotations

import asyncio
import os
import random
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from rel_helpers import (
    HOME,
    CutProxy,
    RogueService,
    call_node,
    check_event_stream,
    compiled,
    drain,
    move_node,
    other_tasks,
    program,
    trajectory,
)

from app.runner import Run
from app.sim import load_scene, start_sim
from interpreter.interpreter import OVERRUN_FACTOR, execution_budget
from interpreter.rpc import (
    HEARTBEAT_INTERVAL_S,
    HEARTBEAT_TIMEOUT_S,
    ServiceClient,
    ServiceRegistry,
)
from planner.cell import load_cell
from tests.wait_helpers import next_event, until

pytestmark = pytest.mark.timeout(120)


async def _run(doc: dict, services, time_scale: float = 1.0) -> tuple[dict, list[dict]]:
    run = Run(compiled(doc), services=services, time_scale=time_scale)
    q = run.subscribe()
    await run.start()
    res = await run.wait()
    return res, await drain(q)


# --------------------------------------------------------------------------- robot lost


def _start_sim_process() -> tuple[subprocess.Popen, str]:
    p = subprocess.Popen([sys.executable, "-m", "app.cli", "sim", "--cell", "ur5_bin",
                          "--port", "0", "--time-scale", "1"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        line = p.stdout.readline()
        if line.startswith("ws://"):
            return p, line.strip()
        if not line and p.poll() is not None:
            break
    p.kill()
    raise AssertionError(f"kilobot sim did not start: {p.stderr.read()}")


async def test_robot_process_killed_mid_trajectory_fails_the_run_naming_the_node():
    proc, url = _start_sim_process()
    try:
        reg = await ServiceRegistry.connect({"robot": url, "camera": url, "vibrator": url})
        doc = program([move_node("move", trajectory(HOME, duration=20.0))])
        run = Run(compiled(doc), services=reg, time_scale=1.0)
        q = run.subscribe()
        await run.start()
        seen: list[dict] = []
        await next_event(q, "robot_progress", "move", seen=seen)  # mid-trajectory
        assert run.status == "running"
        os.kill(proc.pid, signal.SIGKILL)
        res = await asyncio.wait_for(run.wait(), 90)
        events = seen + await drain(q)
        assert res["status"] == "failed"
        assert res["error"]["node"] == "move" and res["error"]["routine"] == "main"
        # noticed from the connection's end: not the trajectory's end (20 s, it would
        # finish), a heartbeat gone silent, nor the node's timeout (60 s)
        message = res["error"]["message"]
        assert "disconnected" in message, message
        assert "heartbeat" not in message and "timeout" not in message, message
        check_event_stream(events)
        # never resumes by itself: the registry stays disconnected, later calls fail at once
        assert not reg.client("robot").connected
        await reg.close()
    finally:
        proc.kill()
        proc.wait()


async def test_connection_cut_silently_is_noticed_by_the_heartbeat_and_a_new_run_starts_from_the_robot():
    cell = load_cell("ur5_bin")
    sim = await start_sim(cell, load_scene("bin_parts"), time_scale=1.0)
    try:
        async with CutProxy(sim.url) as proxy:
            ids = sim.service_ids()
            reg = await ServiceRegistry.connect({sid: proxy.url for sid in ids})
            home = list(sim.world.joints)
            doc = program([move_node("move", trajectory(home, duration=20.0))])
            run = Run(compiled(doc), services=reg, time_scale=1.0)
            q = run.subscribe()
            await run.start()
            seen: list[dict] = []
            await next_event(q, "robot_progress", "move", seen=seen)  # mid-trajectory
            proxy.cut.set()  # silence: no FIN, no RST, no error
            res = await asyncio.wait_for(run.wait(), 90)
            events = seen + await drain(q)
            assert res["status"] == "failed", res
            assert res["error"]["node"] == "move"
            # noticed by the heartbeat: not the end of the motion (20 s), not the node's
            # 60 s timeout
            assert "heartbeat" in res["error"]["message"], res["error"]["message"]
            check_event_stream(events)
            assert not reg.client("robot").connected
            # the cut connection is dropped for good: the service ends the motion where it is
            await proxy.close_all()
            await reg.close()
            await until(lambda: not sim.services["robot"]._motion,
                        "the service ends the motion of the dropped connection")
            where = list(sim.world.joints)
            assert not np.allclose(where, home, atol=1e-4)

            # a new run reads the robot's joints; the old start point is refused (MoveIt's rule)
            reg2 = await sim.registry()
            stale = program([move_node("again", trajectory(home, duration=1.0))])
            res2, _ = await _run(stale, reg2, time_scale=1.0)
            assert res2["status"] == "failed" and res2["error"]["node"] == "again"
            assert "refused" in res2["error"]["message"]
            assert "first point" in res2["error"]["message"]
            fresh = program([move_node("again", trajectory(where, duration=0.2, delta=-0.05))])
            run3 = Run(compiled(fresh), services=reg2, time_scale=1.0)
            await run3.start()
            res3 = await run3.wait()
            assert res3["status"] == "finished", res3
            assert np.allclose(run3.variables["jps"], where, atol=1e-9)
    finally:
        await sim.stop()


def test_heartbeat_timeout_is_at_most_one_second():
    assert HEARTBEAT_INTERVAL_S + HEARTBEAT_TIMEOUT_S <= 1.0


# --------------------------------------------------------------------------- overrun


@pytest.fixture
def shipped_slack(monkeypatch):
    """The overrun rule as shipped (0.5 s of slack), not the suite's generous test value."""
    monkeypatch.setattr("interpreter.interpreter.OVERRUN_SLACK_S", 0.5)


def test_execution_budget_is_duration_times_1_2_plus_half_a_second(shipped_slack):
    traj = trajectory(HOME, duration=10.0)
    assert execution_budget(traj, 1.0) == pytest.approx(10.0 * OVERRUN_FACTOR + 0.5)
    assert execution_budget(traj, 0.5) == pytest.approx(5.0 * 1.2 + 0.5)
    assert execution_budget(traj, 0.0) == pytest.approx(0.5)
    assert execution_budget({"points": []}, 1.0) is None
    assert execution_budget({"points": [{"t": float("nan")}]}, 1.0) is None


async def test_a_robot_slowed_down_but_reporting_progress_is_not_an_overrun(monkeypatch):
    """A busy machine slows the simulated robot; while it reports progress, it is not late."""
    monkeypatch.setattr("interpreter.interpreter.OVERRUN_SLACK_S", 2.0)
    async with RogueService(time_scale=0.02) as rogue:
        # 10 s at time scale 0.02: 0.2 s expected, budget 2.24 s; the robot takes 30 times as
        # long (6 s), reporting where it is every 0.05 s
        rogue.modes["execute_trajectory"] = "slow:30"
        reg = await ServiceRegistry.connect({"robot": rogue.url, "camera": rogue.url})
        doc = program([move_node("move", trajectory(HOME, duration=10.0), timeout_s=3600)])
        res, events = await asyncio.wait_for(_run(doc, reg, time_scale=0.02), 90)
        assert res["status"] == "finished", res["error"]
        assert ("robot", "stop") not in rogue.calls
        assert sum(e["type"] == "robot_progress" for e in events) > 10
        await reg.close()


async def test_a_robot_that_stops_reporting_progress_is_stopped_as_an_overrun(shipped_slack):
    async with RogueService(time_scale=0.02) as rogue:
        rogue.modes["execute_trajectory"] = "stall:3"
        reg = await ServiceRegistry.connect({"robot": rogue.url, "camera": rogue.url})
        doc = program([move_node("move", trajectory(HOME, duration=10.0), timeout_s=3600)])
        res, _ = await asyncio.wait_for(_run(doc, reg, time_scale=0.02), 90)
        assert res["status"] == "failed" and res["error"]["node"] == "move"
        assert "overrun" in res["error"]["message"]
        assert "last reported progress" in res["error"]["message"]
        assert rogue.calls.count(("robot", "stop")) == 1
        await reg.close()


@pytest.mark.parametrize("wired", [True, False])
async def test_overrun_trajectory_is_stopped_and_reported_as_timed_out(wired, shipped_slack):
    async with RogueService() as rogue:
        rogue.modes["execute_trajectory"] = "never"
        reg = await ServiceRegistry.connect({"robot": rogue.url, "camera": rogue.url})
        extra_nodes, extra_edges = [], []
        if wired:
            extra_nodes = [{"id": "late", "type": "Log", "params": {"message": "overrun"}},
                           {"id": "x2", "type": "RoutineExit", "params": {"name": "overrun"}}]
            extra_edges = [{"from": "move", "port": "timeout", "to": "late"},
                           {"from": "late", "port": "next", "to": "x2"}]
        # 10 s of trajectory at time scale 0.02: 0.2 s expected, budget 0.74 s, node timeout 60 s
        # (the node's timeout is an hour: only the overrun rule ends the run within the
        # safety net of 90 s)
        doc = program([move_node("move", trajectory(HOME, duration=10.0), timeout_s=3600)],
                      extra_nodes=extra_nodes, extra_edges=extra_edges)
        res, events = await asyncio.wait_for(_run(doc, reg, time_scale=0.02), 90)
        assert rogue.calls.count(("robot", "stop")) == 1
        check_event_stream(events)
        if wired:
            assert res["status"] == "finished"
            left = [e for e in events if e["type"] == "node_left" and e["node"] == "move"]
            assert left[-1]["port"] == "timeout"
        else:
            assert res["status"] == "failed" and res["error"]["node"] == "move"
            assert "timeout" in res["error"]["message"] and "overrun" in res["error"]["message"]
        await reg.close()


# --------------------------------------------------------------------------- misbehaving services


@pytest.mark.parametrize("mode,port", [
    ("ok", "ok"), ("error", "error"), ("never", "timeout"), ("garbage", "timeout"),
    ("twice", "ok"), ("close", "error"), ("late:0.6", "timeout"), ("huge", "error"),
])
async def test_a_misbehaving_service_takes_the_right_port_without_hang_or_leak(mode, port):
    before = other_tasks()
    async with RogueService() as rogue:
        rogue.modes["frob"] = mode
        reg = await ServiceRegistry.connect({"robot": rogue.url, "camera": rogue.url,
                                            "vibrator": rogue.url})
        nodes = [{"id": f"via_{p}", "type": "Log", "params": {"message": p}}
                 for p in ("error", "timeout")]
        nodes += [{"id": f"x_{p}", "type": "RoutineExit", "params": {"name": p}}
                  for p in ("error", "timeout")]
        edges = [{"from": "frob", "port": p, "to": f"via_{p}"} for p in ("error", "timeout")]
        edges += [{"from": f"via_{p}", "port": "next", "to": f"x_{p}"} for p in ("error", "timeout")]
        wait = 10.0 if mode == "huge" else 0.3
        doc = program([call_node("frob", "vibrator", "frob", timeout_s=wait, save="answer"),
                       {"id": "after", "type": "Log", "params": {"message": "after"}}],
                      extra_nodes=nodes, extra_edges=edges, variables={"answer": None})
        res, events = await _run(doc, reg)
        assert res["status"] == "finished", res
        left = [e for e in events if e["type"] == "node_left" and e["node"] == "frob"]
        assert [e["port"] for e in left] == [port]
        check_event_stream(events)
        entered = [e["node"] for e in events if e["type"] == "node_entered"]
        exited = [e["node"] for e in events if e["type"] == "node_left"]
        assert entered == exited  # every node entered was left: no event lost
        if mode == "twice":
            assert reg.client("vibrator").unmatched_responses >= 1
            # the connection survives a duplicate answer: a second call works
            assert (await reg.call("vibrator", "status", {}, 2.0))["method"] == "status"
        if mode == "huge":  # an answer over the frame limit closes the connection (1009)
            assert not reg.client("vibrator").connected
        if mode == "garbage":
            assert reg.client("vibrator").malformed_frames >= 4
            assert reg.client("vibrator").connected
        await reg.close()
    await asyncio.sleep(0)
    assert other_tasks() - before == set()


async def test_unwired_exception_port_fails_the_run_naming_node_and_exception():
    async with RogueService() as rogue:
        rogue.modes["frob"] = "error"
        reg = await ServiceRegistry.connect({"robot": rogue.url, "camera": rogue.url,
                                            "vibrator": rogue.url})
        doc = program([call_node("frob", "vibrator", "frob")])
        res, events = await _run(doc, reg)
        assert res["status"] == "failed"
        assert res["error"]["node"] == "frob" and res["error"]["code"] == "E_UNHANDLED_EXCEPTION"
        assert "refused" in res["error"]["message"]
        check_event_stream(events)
        await reg.close()


# --------------------------------------------------------------------------- stop at any moment


def _stop_program() -> dict:
    home = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]
    return program([
        {"id": "suck", "type": "SetDigitalOutput", "params": {"port": 1, "value": True}},
        call_node("shake", "vibrator", "start", {"seconds": 0.4}, timeout_s=30),
        {"id": "wait", "type": "Wait", "params": {"seconds": 0.3}},
        move_node("move", trajectory(home, duration=0.8)),
        call_node("look", "camera", "capture", timeout_s=10),
    ])


@pytest.fixture(scope="module")
def bin_cell():
    return load_cell("ur5_bin")


async def test_stop_at_random_moments_leaves_nothing_running_and_devices_safe(bin_cell):
    rng = random.Random(8)
    scene = load_scene("bin_parts")
    doc = compiled(_stop_program())
    phases = set()
    for _ in range(12):
        before = other_tasks()
        sim = await start_sim(bin_cell, scene, time_scale=1.0)
        shutdowns = {"n": 0}
        for svc in sim.services.values():
            orig = svc.shutdown

            async def counted(orig=orig, box=shutdowns):
                box["n"] += 1
                await orig()

            svc.shutdown = counted
        reg = await sim.registry()
        run = Run(doc, services=reg, time_scale=1.0)
        q = run.subscribe()
        await run.start()
        await asyncio.sleep(rng.uniform(0.0, 1.6))
        robot = sim.services["robot"]
        phases.add("moving" if robot._motion else
                   "shaking" if sim.services["vibrator"].running else "other")
        outputs_before = dict(sim.world.outputs)
        run.stop()
        res = await run.wait()
        assert res["status"] in ("stopped", "finished")
        events = await drain(q)
        check_event_stream(events)
        # the interpreter stopped the motion: it ends, and the robot then stands still
        await until(lambda robot=robot: not robot._motion, "the robot's motion ends after the stop")
        still = sim.world.joints.copy()
        await asyncio.sleep(0.05)  # time passes: nothing moves the robot any more
        assert np.array_equal(still, sim.world.joints)
        # outputs are not switched by a stop (a held part is not dropped)
        assert dict(sim.world.outputs) == outputs_before
        await reg.close()
        await sim.stop()
        assert shutdowns["n"] == len(sim.services)  # each device's cleanup ran exactly once
        assert sim.services["vibrator"].running is False
        await asyncio.sleep(0)
        assert other_tasks() - before == set()
    assert "moving" in phases  # the random stops did hit a motion


async def test_a_blocked_event_loop_does_not_cut_a_healthy_connection():
    async with RogueService() as rogue:
        client = await ServiceClient.connect(rogue.url)
        ws = client._ws
        real_ping = ws.ping
        blocked = []

        async def ping_then_block(*a, **kw):
            pong = await real_ping(*a, **kw)
            if len(blocked) < 3:  # the loop blocks while the pong is on its way
                blocked.append(1)
                asyncio.get_running_loop().call_soon(time.sleep, 1.5)
            return pong

        ws.ping = ping_then_block
        await until(lambda: len(blocked) >= 3, "three heartbeats, each followed by a block")
        await asyncio.sleep(0.5)  # time passes: the heartbeat could judge the pong late
        assert client.connected
        assert (await client.call("robot", "get_joints", {}, 2.0))["positions"] == HOME
        await client.close()
