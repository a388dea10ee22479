"""The service client over real WebSockets on loopback, against a scripted server.

The scripted server misbehaves on purpose (late, duplicate and malformed answers,
dropping the connection) so every path of the client's reader is exercised.
"""

import asyncio
import json
import logging

import pytest
from websockets.asyncio.server import serve

from interpreter.rpc import ServiceClient, ServiceError, ServiceRegistry, ServiceTimeout
from tests.wait_helpers import until


async def _script(ws):
    async def answer(req):
        rid, m, p = req["id"], req["method"], req.get("params", {})
        if m == "echo":
            await ws.send(json.dumps({"id": rid, "ts": 0, "result": {"service": req["service"], **p}}))
        elif m == "sleep":
            await asyncio.sleep(p["s"])
            await ws.send(json.dumps({"id": rid, "ts": 0, "result": {"slept": p["s"]}}))
        elif m == "dup":
            for k in range(2):
                await ws.send(json.dumps({"id": rid, "ts": 0, "result": {"k": k}}))
        elif m == "garbage":
            await ws.send("this is not JSON")
            await ws.send(json.dumps({"id": rid, "ts": 0}))  # neither result nor error
            await ws.send(json.dumps([1, 2, 3]))
            await ws.send(b"\x00\x01")
            await ws.send(json.dumps({"id": rid, "ts": 0, "result": {"ok": True}}))
        elif m == "progress":
            for k in range(3):
                await ws.send(json.dumps({"id": rid, "ts": 0, "progress": {"k": k}}))
            await ws.send(json.dumps({"id": rid, "ts": 0, "result": {"done": True}}))
        elif m == "fail":
            await ws.send(json.dumps({"id": rid, "ts": 0, "error": {"code": "refused", "message": "no way"}}))
        elif m == "die":
            await asyncio.sleep(p.get("after", 0.05))
            await ws.close()

    tasks = set()
    async for text in ws:
        t = asyncio.create_task(answer(json.loads(text)))
        tasks.add(t)
        t.add_done_callback(tasks.discard)


@pytest.fixture
async def url():
    async with serve(_script, "127.0.0.1", 0) as server:
        port = next(iter(server.sockets)).getsockname()[1]
        yield f"ws://127.0.0.1:{port}"


async def test_call_returns_the_result(url):
    c = await ServiceClient.connect(url)
    assert await c.call("robot", "echo", {"a": 1}, timeout_s=2) == {"service": "robot", "a": 1}
    await c.close()


async def test_many_calls_in_flight_each_get_their_own_answer(url):
    c = await ServiceClient.connect(url)
    delays = [0.2, 0.01, 0.15, 0.05, 0.1, 0.0, 0.12, 0.03]
    results = await asyncio.gather(*(c.call("s", "sleep", {"s": d}, timeout_s=5) for d in delays))
    assert [r["slept"] for r in results] == delays
    assert c.in_flight == 0
    await c.close()


async def test_timeout_raises_and_the_late_answer_is_dropped(url, caplog):
    c = await ServiceClient.connect(url)
    with pytest.raises(ServiceTimeout) as e:
        await c.call("robot", "sleep", {"s": 0.3}, timeout_s=0.05)
    assert e.value.code == "timeout" and e.value.service == "robot" and e.value.method == "sleep"
    assert isinstance(e.value, ServiceError)
    # another call in flight while the late answer arrives must get its own result
    with caplog.at_level(logging.WARNING, logger="interpreter.rpc"):
        r = await c.call("robot", "sleep", {"s": 0.5}, timeout_s=5)
    assert r == {"slept": 0.5}
    assert c.late_responses == 1
    assert "late" in caplog.text
    await c.close()


async def test_duplicate_answers_are_ignored(url):
    c = await ServiceClient.connect(url)
    assert await c.call("s", "dup", {}, timeout_s=2) == {"k": 0}
    assert await c.call("s", "echo", {"b": 2}, timeout_s=2) == {"service": "s", "b": 2}
    assert c.unmatched_responses == 1
    await c.close()


async def test_malformed_frames_are_counted_and_do_not_kill_the_reader(url):
    c = await ServiceClient.connect(url)
    assert await c.call("s", "garbage", {}, timeout_s=2) == {"ok": True}
    assert c.malformed_frames == 4
    assert await c.call("s", "echo", {}, timeout_s=2) == {"service": "s"}
    await c.close()


async def test_progress_notifications_reach_the_callback(url):
    c = await ServiceClient.connect(url)
    seen = []
    assert await c.call("s", "progress", {}, timeout_s=2, on_progress=seen.append) == {"done": True}
    assert seen == [{"k": 0}, {"k": 1}, {"k": 2}]
    await c.close()


async def test_service_errors_carry_code_message_service_and_method(url):
    c = await ServiceClient.connect(url)
    with pytest.raises(ServiceError) as e:
        await c.call("vibrator", "fail", {}, timeout_s=2)
    assert (e.value.code, e.value.message, e.value.service, e.value.method) == (
        "refused", "no way", "vibrator", "fail")
    assert not isinstance(e.value, ServiceTimeout)
    await c.close()


async def test_connection_loss_fails_every_pending_call_at_once(url):
    c = await ServiceClient.connect(url)
    slow = [asyncio.create_task(c.call("s", "sleep", {"s": 30}, timeout_s=60)) for _ in range(3)]
    await until(lambda: c.in_flight == 3, "the three slow calls are pending")
    with pytest.raises(ServiceError) as e:
        await c.call("s", "die", {"after": 0.05}, timeout_s=60)
    assert e.value.code == "disconnected"
    done, pending = await asyncio.wait(slow, timeout=30)
    assert not pending
    assert all(t.exception().code == "disconnected" for t in done)
    assert not c.connected
    with pytest.raises(ServiceError) as e:  # later calls fail at once
        await c.call("s", "echo", {}, timeout_s=60)
    assert e.value.code == "disconnected"
    await c.close()


async def test_close_fails_pending_calls(url):
    c = await ServiceClient.connect(url)
    t = asyncio.create_task(c.call("s", "sleep", {"s": 30}, timeout_s=60))
    await until(lambda: c.in_flight == 1, "the slow call is pending")
    await c.close()
    with pytest.raises(ServiceError) as e:
        await t
    assert e.value.code == "disconnected"


async def test_params_that_are_not_json_are_refused_before_sending(url):
    c = await ServiceClient.connect(url)
    with pytest.raises(ServiceError) as e:
        await c.call("s", "echo", {"x": float("nan")}, timeout_s=2)
    assert e.value.code == "bad_params"
    assert c.in_flight == 0
    await c.close()


async def test_connect_to_nothing_is_a_disconnected_error():
    async with serve(_script, "127.0.0.1", 0) as server:
        port = next(iter(server.sockets)).getsockname()[1]
    with pytest.raises(ServiceError) as e:
        await ServiceClient.connect(f"ws://127.0.0.1:{port}", open_timeout_s=2)
    assert e.value.code == "disconnected"


async def test_registry_routes_ids_and_shares_connections(url):
    reg = await ServiceRegistry.connect({"camera": url, "robot": url})
    assert reg.ids() == ["camera", "robot"]
    assert reg.client("camera") is reg.client("robot")
    assert (await reg.call("camera", "echo", {}, 2))["service"] == "camera"
    with pytest.raises(ServiceError) as e:
        await reg.call("conveyor", "advance", {}, 2)
    assert e.value.code == "unknown_service" and "camera, robot" in e.value.message
    await reg.close()
    assert not reg.client("robot").connected
