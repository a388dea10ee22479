"""Fail safe: a motion stopped short, a safety stop, a cut connection (issue items 5, 6).

UR's protective stop and MoveIt's execution monitor are the anchors: a motion that does
not complete is never success, a safety stop ends the run and stays latched until it is
cleared, and the robot side stops by itself when it loses its client. Every run is a real
:class:`app.runner.Run` against the simulated services over real WebSockets.
"""

from __future__ import annotations

import asyncio
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from rel_helpers import (
    HOME,
    CutProxy,
    call_node,
    check_event_stream,
    compiled,
    drain,
    move_node,
    program,
    trajectory,
)

from app.runner import Run
from app.sim import load_scene, start_sim
from app.sim.server import DEFAULT_HEARTBEAT_TIMEOUT_S, HEARTBEAT_INTERVAL_S
from interpreter.rpc import ServiceClient, ServiceRegistry
from planner.cell import SafeState, load_cell

pytestmark = pytest.mark.timeout(120)

SUCTION = 1  # ur5_bin's suction output


def _pick_and_move(home: list[float], duration: float = 20.0, **move) -> dict:
    """Suction on → a long move → suction off → exit (the move's `error` port unwired)."""
    return program([
        {"id": "on", "type": "SetDigitalOutput", "params": {"port": SUCTION, "value": True}},
        move_node("move", trajectory(home, duration=duration), **move),
        {"id": "off", "type": "SetDigitalOutput", "params": {"port": SUCTION, "value": False}},
    ])


async def _until_moving(q) -> list[dict]:
    """Read the run's events up to the first `robot_progress` (the robot is moving)."""
    seen = []
    while True:
        ev = await q.get()
        seen.append(ev.model_dump(mode="json"))
        if seen[-1]["type"] == "robot_progress":
            return seen
        assert seen[-1]["type"] != "run_ended", seen[-1]


def _entered(events: list[dict]) -> set[str]:
    return {e["node"] for e in events if e["type"] == "node_entered"}


@pytest.fixture
async def sim():
    handle = await start_sim(load_cell("ur5_bin"), load_scene("bin_parts"), time_scale=1.0)
    try:
        yield handle
    finally:
        await handle.stop()


# --------------------------------------------------------------------------- item 5


async def _stopped_mid_move(sim, doc: dict) -> tuple[dict, list[dict]]:
    """Run ``doc`` on ``sim``; once the robot moves, `robot.stop` it from a second client (a
    protective stop as another controller sees it). Returns the result and every event."""
    reg = await sim.registry()
    other = await ServiceClient.connect(sim.url)
    try:
        run = Run(compiled(doc), services=reg)
        q = run.subscribe()
        await run.start()
        before = await _until_moving(q)
        assert (await other.call("robot", "stop", {}, 5.0))["stopped"] is True
        res = await run.wait()
        return res, before + await drain(q)
    finally:
        await other.close()


async def test_robot_stop_from_a_second_client_mid_move_takes_the_exception_port(sim):
    res, events = await _stopped_mid_move(sim, _pick_and_move(list(sim.world.joints)))
    assert res["status"] == "failed", res
    err = res["error"]
    assert err["node"] == "move" and err["code"] == "E_UNHANDLED_EXCEPTION"
    assert "'error'" in err["message"] and "incomplete" in err["message"]
    assert "robot.stop" in err["message"]  # the reason the robot gave
    assert "off" not in _entered(events)  # the suction was not switched off after it
    assert sim.world.outputs.get(SUCTION) is True
    check_event_stream(events)


async def test_an_incomplete_motion_leaves_through_a_wired_error_port_never_ok(sim):
    doc = _pick_and_move(list(sim.world.joints))
    main = doc["routines"][0]
    main["nodes"].append({"id": "why", "type": "Log", "params": {"message": "stopped short"}})
    main["nodes"].append({"id": "halted", "type": "RoutineExit", "params": {"name": "halted"}})
    main["edges"] += [{"from": "move", "port": "error", "to": "why"},
                      {"from": "why", "port": "next", "to": "halted"}]
    res, events = await _stopped_mid_move(sim, doc)
    assert res["status"] == "finished", res
    left = [(e["node"], e["port"]) for e in events if e["type"] == "node_left"]
    assert ("move", "error") in left and ("move", "ok") not in left
    assert "off" not in _entered(events)


async def test_a_motion_node_of_a_plan_routine_stopped_short_fails_naming_node_and_reason(sim):
    reg = await sim.registry()
    other = await ServiceClient.connect(sim.url)
    try:
        target = list(sim.world.joints)
        target[0] += 1.0
        doc = program([
            {"id": "mj", "type": "MoveJoint", "params": {
                "target": target, "trajectory_config": {"kind": "joint", "speed": 0.05}}},
            {"id": "off", "type": "SetDigitalOutput", "params": {"port": SUCTION, "value": False}},
        ])
        run = Run(compiled(doc), services=reg)
        q = run.subscribe()
        await run.start()
        before = await _until_moving(q)
        await other.call("robot", "stop", {}, 5.0)
        res = await run.wait()
        events = before + await drain(q)
        assert res["status"] == "failed", res
        assert res["error"]["code"] == "E_ROBOT" and res["error"]["node"] == "mj"
        assert "did not complete" in res["error"]["message"]
        assert "robot.stop" in res["error"]["message"]
        assert "off" not in _entered(events)
    finally:
        await other.close()


def _start_sim_process() -> tuple[subprocess.Popen, str]:
    p = subprocess.Popen([sys.executable, "-m", "app.cli", "sim", "--cell", "ur5_bin",
                          "--port", "0", "--time-scale", "1"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    while True:
        line = p.stdout.readline()
        if line.startswith("ws://"):
            return p, line.strip()
        if not line and p.poll() is not None:
            raise AssertionError(f"kilobot sim did not start: {p.stderr.read()}")


async def test_sigterm_of_the_robot_service_mid_move_is_an_exception_not_ok():
    proc, url = _start_sim_process()
    try:
        reg = await ServiceRegistry.connect({"robot": url, "camera": url})
        run = Run(compiled(_pick_and_move(HOME)), services=reg)
        q = run.subscribe()
        await run.start()
        before = await _until_moving(q)
        os.kill(proc.pid, signal.SIGTERM)
        res = await run.wait()
        events = before + await drain(q)
        assert res["status"] == "failed", res
        assert res["error"]["node"] == "move"
        msg = res["error"]["message"]
        assert "incomplete" in msg or "disconnected" in msg, msg
        assert "off" not in _entered(events)
        check_event_stream(events)
        await reg.close()
    finally:
        proc.kill()
        proc.wait()


async def test_a_protective_stop_event_fails_the_run_and_latches_until_reset(sim):
    reg = await sim.registry()
    operator = await ServiceClient.connect(sim.url)
    try:
        # the move's error port is handled: it is the event, not the port, that ends the run
        doc = _pick_and_move(list(sim.world.joints))
        main = doc["routines"][0]
        main["nodes"].append({"id": "halted", "type": "RoutineExit", "params": {"name": "h"}})
        main["edges"].append({"from": "move", "port": "error", "to": "halted"})
        run = Run(compiled(doc), services=reg)
        q = run.subscribe()
        await run.start()
        await _until_moving(q)
        r = await operator.call("robot", "protective_stop", {"reason": "light curtain"}, 5.0)
        assert r == {"safety": "protective_stop", "stopped": True}
        res = await run.wait()
        assert res["status"] == "failed", res
        assert res["error"]["code"] == "E_ROBOT_STOP" and res["error"]["node"] == "move"
        assert "light curtain" in res["error"]["message"]

        # latched: a new motion is refused until the stop is cleared explicitly
        here = list(sim.world.joints)
        again = program([move_node("again", trajectory(here, duration=0.2, delta=0.02))])
        run2 = Run(compiled(again), services=reg)
        await run2.start()
        res2 = await run2.wait()
        assert res2["status"] == "failed" and "protective stop" in res2["error"]["message"]
        assert np.array_equal(here, sim.world.joints)
        cleared = await operator.call("robot", "reset_protective_stop", {}, 5.0)
        assert cleared["cleared"] is True
        run3 = Run(compiled(again), services=reg)
        await run3.start()
        assert (await run3.wait())["status"] == "finished"
    finally:
        await operator.close()


# --------------------------------------------------------------------------- item 6


@pytest.fixture
def shipped_heartbeat(monkeypatch):
    """The shipped heartbeat timeout (the suite raises it for a busy machine)."""
    monkeypatch.setattr("app.sim.server.HEARTBEAT_TIMEOUT_S", DEFAULT_HEARTBEAT_TIMEOUT_S)


def test_the_server_heartbeat_notices_silence_within_half_a_second():
    assert HEARTBEAT_INTERVAL_S + DEFAULT_HEARTBEAT_TIMEOUT_S + 0.05 <= 0.5


async def test_a_silent_connection_cut_stops_the_simulated_robot_within_half_a_second(
        sim, shipped_heartbeat):
    robot = sim.services["robot"]
    async with CutProxy(sim.url) as proxy:
        reg = await ServiceRegistry.connect({sid: proxy.url for sid in sim.service_ids()})
        run = Run(compiled(program([move_node("move", trajectory(list(sim.world.joints),
                                                                 duration=20.0))])),
                  services=reg)
        q = run.subscribe()
        await run.start()
        await _until_moving(q)
        motion = robot._motion
        assert motion is not None
        proxy.cut.set()  # silence: no FIN, no RST, no error
        t_at_cut = robot._trajectory_t
        # without the server's heartbeat the robot would move on for the whole 20 s (the
        # wait's 60 s is a safety net; how far it moved after the cut tells)
        done, _ = await asyncio.wait({motion}, timeout=60.0)
        assert done, "the robot kept moving after its client went silent"
        moved_after_cut = robot._trajectory_t - t_at_cut
        assert moved_after_cut <= 0.5, moved_after_cut
        assert sim.host.heartbeat_losses == 1
        # it stands still: a fresh client reads the same position twice, not moving
        watcher = await ServiceClient.connect(sim.url)
        s1 = await watcher.call("robot", "get_state", {}, 5.0)
        await run.wait()  # the client side notices too (its own heartbeat), later
        s2 = await watcher.call("robot", "get_state", {}, 5.0)
        assert not s1["moving"] and not s2["moving"]
        assert s1["positions"] == s2["positions"]
        assert run.result["status"] == "failed"
        await watcher.close()
        await proxy.close_all()
        await reg.close()


async def test_a_client_that_answers_the_heartbeat_is_not_dropped_during_a_long_call(
        sim, shipped_heartbeat):
    reg = await sim.registry()
    res = await reg.call("vibrator", "start", {"seconds": 1.0}, 10.0)  # many heartbeats long
    assert res["running"] is False
    assert sim.host.heartbeat_losses == 0
    doc = program([call_node("v", "vibrator", "status")])
    run = Run(compiled(doc), services=reg)
    await run.start()
    assert (await run.wait())["status"] == "finished"


async def test_an_idle_client_whose_loop_is_busy_keeps_its_connection(sim, shipped_heartbeat):
    """A silent peer with nothing running moves nothing: it is not dropped (a client busy
    loading a robot for a second must still find its connection)."""
    reg = await sim.registry()
    time.sleep(1.0)  # this client's event loop blocked, as by a CPU-bound load
    res = await reg.call("robot", "get_joints", {}, 5.0)
    assert len(res["positions"]) == 6
    assert sim.host.heartbeat_losses == 0


# --------------------------------------------------------------------------- item 7


def _with_safe_state(doc: dict, **safe) -> object:
    prog = compiled(doc)
    prog.cell = prog.cell.model_copy(update={"safe_state": SafeState(**safe)})
    return prog


def _by_device(result: dict) -> dict[str, dict]:
    return {r["device"]: r for r in result["safe_state"]}


async def test_stop_with_services_from_outside_stops_the_vibrator_and_keeps_outputs(sim):
    vib = sim.services["vibrator"]
    started = asyncio.Event()
    real_start = vib.start

    async def start(params, progress):
        started.set()
        return await real_start(params, progress)

    vib.start = start  # before the first call: the host reads handlers on first use
    reg = await sim.registry()
    doc = program([
        {"id": "on", "type": "SetDigitalOutput", "params": {"port": SUCTION, "value": True}},
        call_node("shake", "vibrator", "start", {"seconds": 30.0}, timeout_s=60.0),
    ])
    run = Run(_with_safe_state(doc), services=reg)  # defaults: devices off, outputs kept
    await run.start()
    await started.wait()
    assert vib.running
    run.stop()
    res = await run.wait()
    assert res["status"] == "stopped"
    assert vib.running is False  # vibrator.stop was sent, though the services are not the run's
    done = _by_device(res)
    assert done["vibrator"] == {"device": "vibrator", "action": "stop", "ok": True, "error": None}
    assert done[f"robot/output/{SUCTION}"]["action"] == "keep"
    assert sim.world.outputs.get(SUCTION) is True  # a held part is not dropped by default


async def test_failure_drives_outputs_to_their_declared_safe_state(sim):
    reg = await sim.registry()
    other = await ServiceClient.connect(sim.url)
    try:
        prog = _with_safe_state(_pick_and_move(list(sim.world.joints)), outputs={SUCTION: "off"})
        run = Run(prog, services=reg)
        q = run.subscribe()
        await run.start()
        await _until_moving(q)
        assert sim.world.outputs.get(SUCTION) is True
        await other.call("robot", "stop", {}, 5.0)
        res = await run.wait()
        assert res["status"] == "failed"
        done = _by_device(res)
        assert done[f"robot/output/{SUCTION}"] == {
            "device": f"robot/output/{SUCTION}", "action": "off", "ok": True, "error": None}
        assert done["robot"]["action"] == "stop" and done["robot"]["ok"]
        assert sim.world.outputs.get(SUCTION) is False
    finally:
        await other.close()


async def test_a_lost_robot_service_is_recorded_in_the_safe_state_without_hanging():
    proc, url = _start_sim_process()
    try:
        reg = await ServiceRegistry.connect({"robot": url, "camera": url})
        doc = _pick_and_move(HOME)
        run = Run(_with_safe_state(doc, default_output="off"), services=reg)
        q = run.subscribe()
        await run.start()
        await _until_moving(q)
        os.kill(proc.pid, signal.SIGKILL)
        res = await run.wait()
        assert res["status"] == "failed"
        done = _by_device(res)
        assert set(done) == {"robot", f"robot/output/{SUCTION}"}
        for r in done.values():
            assert r["ok"] is False and "disconnected" in r["error"]
        await reg.close()
    finally:
        proc.kill()
        proc.wait()


def test_a_finished_run_is_left_as_its_program_left_it():
    doc = program([{"id": "on", "type": "SetDigitalOutput",
                    "params": {"port": SUCTION, "value": True}}])
    run_result = asyncio.run(_finish(_with_safe_state(doc, default_output="off")))
    assert run_result["status"] == "finished" and run_result["safe_state"] == []


async def _finish(prog) -> dict:
    run = Run(prog, time_scale=0.0)
    await run.start()
    return await run.wait()


def test_the_cell_refuses_a_safe_state_for_an_unknown_device():
    cell = load_cell("ur5_bin")
    data = cell.model_dump(mode="json", exclude={"source"})
    data["safe_state"] = {"devices": {"toaster": "keep"}}
    with pytest.raises(ValueError, match="toaster"):
        type(cell).model_validate(data)
    assert cell.safe_state.output(SUCTION) == "keep" and cell.safe_state.device("vibrator") == "off"
