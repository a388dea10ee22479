"""Abuse of the service protocol: malformed, oversized and out-of-order frames.

The simulated services answer every bad frame with an error naming the problem
and keep the connection; a run using the same services goes on undisturbed.
The client side drops what it cannot use and keeps its calls going.
"""

from __future__ import annotations

import asyncio
import contextlib
import json

import pytest
from rel_helpers import RogueService, check_event_stream, compiled, drain, program
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

from app.runner import Run
from app.sim import load_scene, start_sim
from interpreter.protocol import MAX_FRAME_BYTES, SUBPROTOCOL
from interpreter.rpc import ServiceClient, ServiceRegistry
from planner.cell import load_cell

pytestmark = pytest.mark.timeout(120)

MALFORMED = [
    "", " ", "{", "[]", "null", "42", '"text"', "{}", '{"id": 1}', '{"id": ""}',
    '{"id": "a"}', '{"id": "a", "service": "robot"}',
    '{"id": "a", "service": "robot", "method": "get_joints", "params": []}',
    '{"id": "a", "service": "robot", "method": "get_joints", "params": {}, "extra": 1}',
    '{"id": "a", "service": "", "method": "x"}',
    '{"id": "a", "service": "robot", "method": "get_joints", "ts": "yesterday"}',
    '{"id": "' + "i" * 500 + '", "service": "robot", "method": "get_joints"}',
    '{"id": "a", "service": "robot", "method": "get_joints", "params": {"a": NaN}}',
    '{"id": "a", "result": {}}', '{"id": "a", "progress": {}}',
    '{"id": "a", "error": {"code": "internal", "message": "x"}}',
    '{"id": "a", "service": "robot", "method": "set_digital_output", "params": {"port": -1}}',
    '{"id": "a", "service": "robot", "method": "execute_trajectory", "params": {"points": []}}',
    '{"id": "a", "service": "nope", "method": "x"}',
    '{"id": "a", "service": "robot", "method": "__init__"}',
    '{"id": "a", "service": "robot", "method": "shutdown"}',
    '{"id": "a", "service": "robot", "method": "_interp"}',
    '{"id": "a", "service": "robot", "method": "check_trajectory"}',
    "\u0000",
    json.dumps({"id": "deep", "service": "robot", "method": "get_joints",
                "params": {"a": "[" * 50}}),
    '{"id": "deep", "service": "robot", "method": "get_joints", "params": {"a": '
    + "[" * 5000 + "]" * 5000 + "}}",
    "[" * 100_000,
]


@pytest.fixture(scope="module")
def cell():
    return load_cell("ur5_bin")


async def _call_ok(ws) -> None:
    await ws.send(json.dumps({"id": "ok-1", "service": "robot", "method": "get_joints"}))
    while True:
        frame = json.loads(await ws.recv())
        if frame.get("id") == "ok-1":
            assert "result" in frame, frame
            return


async def test_malformed_frames_are_answered_with_errors_and_the_connection_survives(cell):
    sim = await start_sim(cell, None, time_scale=0.0)
    try:
        async with connect(sim.url, subprotocols=[SUBPROTOCOL], max_size=None) as ws:
            for text in [*MALFORMED, b"\x00\x01binary"]:
                await ws.send(text)
                frame = json.loads(await asyncio.wait_for(ws.recv(), 5))
                assert "error" in frame, (text[:60], frame)
                assert frame["error"]["code"] in ("bad_message", "bad_params", "unknown_service",
                                                  "unknown_method"), frame
                assert frame["error"]["message"].strip()
            await _call_ok(ws)
        assert sim.host.bad_frames >= 10
    finally:
        await sim.stop()


async def test_private_methods_of_a_service_cannot_be_called(cell):
    sim = await start_sim(cell, None, time_scale=0.0)
    try:
        reg = await sim.registry()
        for method in ("__init__", "shutdown", "check_trajectory", "methods", "sleep", "world"):
            with pytest.raises(Exception) as e:
                await reg.call("robot", method, {}, 2.0)
            assert getattr(e.value, "code", "") == "unknown_method", method
        await reg.close()
    finally:
        await sim.stop()


async def test_oversized_frames_are_refused_and_the_limit_closes_only_huge_ones(cell):
    sim = await start_sim(cell, None, time_scale=0.0)
    try:
        async with connect(sim.url, subprotocols=[SUBPROTOCOL], max_size=None) as ws:
            big = json.dumps({"id": "big", "service": "robot", "method": "get_joints",
                              "params": {"pad": "x" * (MAX_FRAME_BYTES + 10)}})
            await ws.send(big)
            frame = json.loads(await ws.recv())
            assert frame["id"] == "big" and frame["error"]["code"] == "bad_message"
            assert "limit" in frame["error"]["message"]
            await _call_ok(ws)
        ws = await connect(sim.url, subprotocols=[SUBPROTOCOL], max_size=None)
        await ws.send("x" * (MAX_FRAME_BYTES * 4 + 1))  # over the WebSocket limit itself
        with pytest.raises(ConnectionClosed) as e:
            await asyncio.wait_for(ws.recv(), 5)
        assert e.value.rcvd is not None and e.value.rcvd.code == 1009
        with contextlib.suppress(Exception):  # the transport is already gone
            await ws.close()
        reg = await sim.registry()  # the endpoint still serves others
        assert (await reg.call("robot", "get_joints", {}, 2.0))["positions"]
        await reg.close()
    finally:
        await sim.stop()


async def test_out_of_order_and_duplicate_ids_are_refused_without_losing_calls(cell):
    sim = await start_sim(cell, load_scene("bin_parts"), time_scale=1.0)
    try:
        async with connect(sim.url, subprotocols=[SUBPROTOCOL], max_size=None) as ws:
            # a slow call, then the same id again while it is in flight
            slow = {"id": "dup", "service": "vibrator", "method": "start",
                    "params": {"seconds": 0.3}}
            await ws.send(json.dumps(slow))
            await ws.send(json.dumps(slow))
            # responses and progress sent *to* the server are not requests
            await ws.send(json.dumps({"id": "dup", "ts": 0, "result": {}}))
            await ws.send(json.dumps({"id": "dup", "ts": 0, "progress": {}}))
            frames = []
            while not any(f.get("id") == "dup" and "result" in f for f in frames):
                frames.append(json.loads(await asyncio.wait_for(ws.recv(), 5)))
            errors = [f for f in frames if "error" in f]
            assert len(errors) == 3, frames
            assert any("already in flight" in f["error"]["message"] for f in errors)
            results = [f for f in frames if f.get("id") == "dup" and "result" in f]
            assert len(results) == 1  # the first call was answered once, not lost
            await _call_ok(ws)
    finally:
        await sim.stop()


async def test_a_run_survives_another_client_spamming_its_services(cell):
    sim = await start_sim(cell, load_scene("bin_parts"), time_scale=0.0)
    try:
        reg = await sim.registry()
        doc = program([{"id": f"w{i}", "type": "CallService",
                        "_port": "ok", "params": {"srv_id": "robot", "method": "get_joints",
                                                  "timeout_s": 5}} for i in range(30)])
        run = Run(compiled(doc), services=reg, time_scale=0.0)
        q = run.subscribe()

        async def spam():
            async with connect(sim.url, max_size=None) as ws:
                for k in range(300):
                    await ws.send(MALFORMED[k % len(MALFORMED)])
                    await asyncio.sleep(0)

        spammer = asyncio.create_task(spam())
        await run.start()
        res = await run.wait()
        await spammer
        assert res["status"] == "finished", res
        check_event_stream(await drain(q))
        await reg.close()
    finally:
        await sim.stop()


async def test_the_client_drops_frames_it_cannot_use_and_keeps_calling():
    async with RogueService() as rogue:
        c = await ServiceClient.connect(rogue.url)
        rogue.modes["junk"] = "garbage"
        with pytest.raises(Exception) as e:
            await c.call("robot", "junk", {}, timeout_s=0.3)
        assert getattr(e.value, "code", "") == "timeout"
        assert c.malformed_frames >= 4 and c.connected
        assert (await c.call("robot", "get_joints", {}, 2.0))["positions"]
        with pytest.raises(Exception) as e:  # params that are not JSON never leave the client
            await c.call("robot", "get_joints", {"x": object()}, 2.0)
        assert getattr(e.value, "code", "") == "bad_params"
        assert c.connected and c.in_flight == 0
        await c.close()
        reg = ServiceRegistry()
        with pytest.raises(Exception) as e:
            await reg.call("ghost", "x", {}, 1.0)
        assert getattr(e.value, "code", "") == "unknown_service"
