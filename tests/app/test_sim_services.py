"""The simulated services over real WebSockets on loopback (port 0)."""

import asyncio
import json
import math
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from websockets.asyncio.client import connect

from app.sim import Scene, load_scene, start_sim
from interpreter.protocol import MAX_FRAME_BYTES, PerceptionResult, Trajectory
from interpreter.rpc import ServiceError
from planner.cell import load_cell
from planner.geometry import Pose
from planner.ik import ik
from planner.timing import time_parameterize
from tests.wait_helpers import until

ONE_PART = {
    "name": "one_part", "cell": "ur5_bin", "seed": 3,
    "object_types": [{
        "name": "part", "shape": {"type": "box", "half_extents": [0.04, 0.03, 0.015]}, "mass": 0.2,
        "grasps": [{"id": "top", "tool": "suction", "symmetry": 2,
                    "pose": {"position": [0, 0, 0.015], "orientation": [0, 1, 0, 0]}}],
    }],
    "spawns": [{"kind": "bin", "bin": "bin", "objects": [{"type": "part", "count": 1}]}],
}


def wire(robot, q0, q1, slow=0.5):
    """A valid trajectory q0 → q1 (joint line, trapezoid at ``slow`` × the limits)."""
    tr = time_parameterize(np.array([q0, q1]), robot.vmax * slow, robot.amax * slow,
                           joint_names=list(robot.joint_names))
    return tr.to_wire()


@pytest.fixture
async def sim(ur5):
    h = await start_sim(load_cell("ur5_bin"), Scene.model_validate(ONE_PART), time_scale=0, robot=ur5)
    reg = await h.registry()
    yield h, reg
    await h.stop()


async def raw(url, frames):
    """Send raw text frames on a fresh connection; return the decoded answers."""
    async with connect(url, max_size=None) as ws:
        out = []
        for f in frames:
            await ws.send(f)
            out.append(json.loads(await ws.recv()))
        return out


# --------------------------------------------------------------------------- protocol errors


async def test_bad_messages_get_clear_errors_and_the_connection_survives(sim):
    h, _ = sim
    big = json.dumps({"id": "big", "service": "robot", "method": "get_joints",
                      "params": {"pad": "x" * (MAX_FRAME_BYTES + 10)}})
    answers = await raw(h.url, [
        "{this is not json",
        json.dumps({"id": "1", "method": "get_joints"}),
        json.dumps({"id": "2", "service": "gripper", "method": "open"}),
        json.dumps({"id": "3", "service": "robot", "method": "fly"}),
        json.dumps({"id": "4", "service": "robot", "method": "set_digital_output", "params": {"port": -1}}),
        json.dumps({"id": "5", "service": "vibrator", "method": "start", "params": {"seconds": "long"}}),
        big,
        json.dumps({"id": "6", "service": "robot", "method": "get_joints"}),
    ])
    codes = [a.get("error", {}).get("code") for a in answers]
    assert codes == ["bad_message", "bad_message", "unknown_service", "unknown_method",
                     "bad_params", "bad_params", "bad_message", None]
    assert answers[0]["id"] is None and "JSON" in answers[0]["error"]["message"]
    assert answers[1]["id"] == "1" and "service" in answers[1]["error"]["message"]
    assert "gripper" in answers[2]["error"]["message"] and "robot" in answers[2]["error"]["message"]
    assert "fly" in answers[3]["error"]["message"] and "execute_trajectory" in answers[3]["error"]["message"]
    assert "params.port" in answers[4]["error"]["message"] and "params.value" in answers[4]["error"]["message"]
    assert "params.seconds" in answers[5]["error"]["message"]
    assert answers[6]["id"] == "big" and "limit" in answers[6]["error"]["message"]
    assert answers[7]["result"]["positions"] == pytest.approx(list(h.world.robot.home))


async def test_binary_frames_and_duplicate_ids_in_flight_are_bad_messages(sim):
    h, _ = sim
    async with connect(h.url) as ws:
        await ws.send(b"\x01\x02")
        assert json.loads(await ws.recv())["error"]["code"] == "bad_message"
        q0 = h.world.joints.copy()
        q1 = q0 + 0.3
        slow = wire(h.world.robot, q0, q1)
        # a trajectory of ~1 s runs instantly at time_scale 0, so make it slow with time_scale
        for svc in h.services.values():
            svc.time_scale = 1.0
        req = {"id": "same", "service": "robot", "method": "execute_trajectory", "params": slow}
        await ws.send(json.dumps(req))
        await ws.send(json.dumps({**req, "method": "get_joints", "params": {}}))
        frames = []
        while True:
            f = json.loads(await ws.recv())
            frames.append(f)
            if "error" in f:
                break
        assert frames[-1]["id"] == "same" and "in flight" in frames[-1]["error"]["message"]
        await ws.send(json.dumps({"id": "stop", "service": "robot", "method": "stop"}))
        while True:
            f = json.loads(await ws.recv())
            if f.get("id") == "same" and "result" in f:
                assert f["result"]["completed"] is False
                break


async def test_the_client_sees_service_errors(sim):
    _, reg = sim
    with pytest.raises(ServiceError) as e:
        await reg.call("robot", "fly", {}, 2)
    assert e.value.code == "unknown_method"
    with pytest.raises(ServiceError) as e:
        await reg.call("robot", "get_digital_input", {"port": "one"}, 2)
    assert e.value.code == "bad_params"


async def test_client_timeout_on_a_slow_call(sim):
    h, reg = sim
    for svc in h.services.values():
        svc.time_scale = 1.0
    with pytest.raises(ServiceError) as e:
        await reg.call("vibrator", "start", {"seconds": 5}, timeout_s=0.1)
    assert e.value.code == "timeout"
    # the connection is still good, and the service answers other calls
    assert (await reg.call("vibrator", "status", {}, 2))["running"] is True
    await reg.call("vibrator", "stop", {}, 2)


# --------------------------------------------------------------------------- robot


async def test_execute_takes_duration_times_scale_and_reports_progress(ur5):
    h = await start_sim(load_cell("ur5_bin"), None, time_scale=0.5, robot=ur5)
    try:
        reg = await h.registry()
        r = h.world.robot
        q0 = np.array((await reg.call("robot", "get_joints", {}, 2))["positions"])
        q1 = q0 + np.array([0.4, -0.2, 0.2, 0.3, 0.0, -0.5])
        traj = wire(r, q0, q1)
        duration = traj["points"][-1]["t"]
        seen = []
        t0 = time.monotonic()
        res = await reg.call("robot", "execute_trajectory", traj, 30, on_progress=seen.append)
        took = time.monotonic() - t0
        assert took >= duration * 0.5
        assert res["completed"] is True and res["duration"] == pytest.approx(duration)
        assert res["positions"] == pytest.approx(list(q1))
        assert len(seen) >= 2 and seen[-1]["fraction"] == pytest.approx(1.0)
        assert all(a["t"] <= b["t"] for a, b in zip(seen, seen[1:], strict=False))
        got = await reg.call("robot", "get_joints", {}, 2)
        assert got["positions"] == pytest.approx(list(q1))
    finally:
        await h.stop()


async def test_a_slow_trajectory_does_not_block_other_calls(ur5):
    h = await start_sim(load_cell("ur5_bin"), None, time_scale=1.0, robot=ur5)
    try:
        reg = await h.registry()
        r = h.world.robot
        q0 = r.home.copy()
        traj = wire(r, q0, q0 + 0.5, slow=0.01)  # some 16 s: still moving at every check below
        moved = asyncio.Event()  # a progress notification past the start: the robot moves

        def on_progress(p):
            if 0 < p["fraction"] < 1:
                moved.set()

        move = asyncio.create_task(reg.call("robot", "execute_trajectory", traj, 30,
                                            on_progress=on_progress))
        await asyncio.wait_for(moved.wait(), 30)
        mid = await reg.call("robot", "get_joints", {}, 2)
        state = await reg.call("robot", "get_state", {}, 2)
        assert not move.done()
        assert state["moving"] is True
        assert 0 < mid["positions"][0] - q0[0] < 0.5
        with pytest.raises(ServiceError) as e:  # one trajectory at a time
            await reg.call("robot", "execute_trajectory", traj, 2)
        assert e.value.code == "refused"
        await reg.call("robot", "stop", {}, 2)
        res = await move
        assert res["completed"] is False
    finally:
        await h.stop()


def _bad_trajectories(robot, q0):
    names = list(robot.joint_names)
    good = wire(robot, q0, q0 + 0.2)

    def mod(f):
        t = json.loads(json.dumps(good))
        f(t)
        return t

    far = wire(robot, q0 + 0.05, q0 + 0.2)
    fast = {"joint_names": names, "points": [
        {"t": 0.0, "positions": list(q0)},
        {"t": 0.01, "positions": list(q0 + np.r_[0.5, 0, 0, 0, 0, 0])}]}
    jerky = {"joint_names": names, "points": [  # mean velocity fine, acceleration not
        {"t": 0.0, "positions": list(q0)},
        {"t": 0.1, "positions": list(q0)},
        {"t": 0.2, "positions": list(q0 + np.r_[0.3, 0, 0, 0, 0, 0])}]}
    return {
        "first point away from the joints": (far, "first point"),
        "velocity over the limit": (fast, "velocity"),
        "acceleration over the limit": (jerky, "acceleration"),
        "given velocity over the limit": (mod(lambda t: t["points"][3]["velocities"].__setitem__(0, 50.0)), "velocity"),
        "time going back": (mod(lambda t: t["points"][4].__setitem__("t", t["points"][2]["t"])), "time must increase"),
        "wrong joint count": (mod(lambda t: t["points"][1]["positions"].pop()), "5 values for 6 joints"),
        "wrong joint names": (mod(lambda t: t["joint_names"].reverse()), "joint_names"),
        "joint limit": ({"joint_names": names, "points": [{"t": 0.0, "positions": list(q0)}, {
            "t": 10.0, "positions": list(q0 + np.r_[0, 0, 3.2, 0, 0, 0])}]}, "outside"),
        "first t not 0": (mod(lambda t: [p.__setitem__("t", p["t"] + 0.5) for p in t["points"]]), "points.0.t"),
    }


BAD_CASES = [
    "first point away from the joints", "velocity over the limit", "acceleration over the limit",
    "given velocity over the limit", "time going back", "wrong joint count", "wrong joint names",
    "joint limit", "first t not 0",
]


@pytest.mark.parametrize("case", BAD_CASES)
async def test_bad_trajectories_are_refused_and_the_world_is_unchanged(sim, case):
    h, reg = sim
    traj, needle = _bad_trajectories(h.world.robot, h.world.joints.copy())[case]
    before = h.world.snapshot()
    with pytest.raises(ServiceError) as e:
        await reg.call("robot", "execute_trajectory", traj, 5)
    assert e.value.code == "refused", e.value
    assert needle in e.value.message
    assert h.world.snapshot() == before


async def test_nan_in_a_trajectory_is_refused(sim):
    h, _ = sim
    traj = wire(h.world.robot, h.world.joints.copy(), h.world.joints + 0.1)
    traj["points"][2]["positions"][1] = float("nan")
    before = h.world.snapshot()
    text = json.dumps({"id": "n", "service": "robot", "method": "execute_trajectory", "params": traj})
    assert "NaN" in text
    [ans] = await raw(h.url, [text])
    assert ans["error"]["code"] == "refused" and "NaN" in ans["error"]["message"]
    assert h.world.snapshot() == before


# --------------------------------------------------------------------------- suction


async def test_suction_attaches_moves_with_the_robot_and_releases(sim):
    h, reg = sim
    w, r = h.world, h.world.robot
    cap = PerceptionResult.model_validate(await reg.call("camera", "capture", {}, 2))
    [obj] = cap.objects
    T_obj = obj.pose.matrix()
    T_grasp = T_obj @ obj.grasps[0].pose.matrix()
    # nothing under the cup at home: nothing attaches
    nothing = await reg.call("robot", "set_digital_output", {"port": 1, "value": True}, 2)
    assert nothing["attached"] == []
    assert (await reg.call("robot", "get_digital_input", {"port": 1}, 2))["value"] is False
    await reg.call("robot", "set_digital_output", {"port": 1, "value": False}, 2)

    above = T_grasp.copy()
    above[2, 3] += 0.2
    q_above = ik(r, above, 0, seed=w.joints)[0]
    q_grasp = ik(r, T_grasp, 0, seed=q_above)[0]
    for a, b in ((w.joints.copy(), q_above), (q_above, q_grasp)):
        await reg.call("robot", "execute_trajectory", wire(r, a, b), 30)
    on = await reg.call("robot", "set_digital_output", {"port": 1, "value": True}, 2)
    assert on["attached"] == [obj.id]
    assert (await reg.call("robot", "get_digital_input", {"port": 1}, 2))["value"] is True
    state = await reg.call("robot", "get_state", {}, 2)
    assert state["attached"] == {"1": [obj.id]} and state["digital_outputs"] == {"1": True}

    await reg.call("robot", "execute_trajectory", wire(r, q_grasp, q_above), 30)
    held = next(o for o in w.snapshot()["objects"] if o["id"] == obj.id)
    assert held["attached"] == {"tool": "suction", "port": 1}
    assert held["pose"]["position"][2] == pytest.approx(T_obj[2, 3] + 0.2, abs=1e-6)
    T_tcp = r.fk_tcp(w.joints, 0)
    assert np.allclose(Pose.model_validate(held["pose"]).matrix(), T_tcp @ np.linalg.inv(T_grasp) @ T_obj,
                       atol=1e-6)
    # held objects are not seen by the camera
    assert (await reg.call("camera", "capture", {}, 2))["objects"] == []

    off = await reg.call("robot", "set_digital_output", {"port": 1, "value": False}, 2)
    assert off["released"] == [obj.id]
    assert (await reg.call("robot", "get_digital_input", {"port": 1}, 2))["value"] is False
    [again] = (await reg.call("camera", "capture", {}, 2))["objects"]
    # dropped straight down onto the bin floor (z = 0), flat
    assert again["pose"]["position"][:2] == pytest.approx(held["pose"]["position"][:2], abs=1e-6)
    assert again["pose"]["position"][2] == pytest.approx(0.015, abs=0.002)
    R = Pose.model_validate(again["pose"]).matrix()[:3, :3]
    assert abs(R[2, 2]) == pytest.approx(1.0, abs=1e-6)
    assert w.interpenetrations() == []


# --------------------------------------------------------------------------- camera and devices


async def test_capture_is_the_contract_format_sorted_by_id(ur5):
    h = await start_sim(load_cell("ur5_bin"), load_scene("bin_parts"), time_scale=0, robot=ur5)
    try:
        reg = await h.registry()
        res = await reg.call("camera", "capture", {}, 5)
        cap = PerceptionResult.model_validate(res)
        ids = [o.id for o in cap.objects]
        assert ids == sorted(ids) and len(ids) == 20
        o = res["objects"][0]
        assert set(o) == {"id", "type", "dimensions", "shape", "pose", "symmetry", "mass", "grasps", "meta"}
        assert o["grasps"][0]["tool"] == "suction"
        assert math.isclose(sum(c * c for c in o["pose"]["orientation"]), 1.0, rel_tol=1e-6)
    finally:
        await h.stop()


async def test_devices_over_the_wire():
    h = await start_sim(load_cell("ur10_palletizing"), load_scene("mixed_cases"), time_scale=0)
    try:
        reg = await h.registry()
        assert reg.ids() == ["camera", "conveyor", "pallet_pattern", "robot"]
        st = await reg.call("conveyor", "status", {}, 2)
        first = st["at_pick_spot"]
        assert first == "case_l_0" and st["queued"] == 11
        # the box is still there: advancing brings nothing
        assert (await reg.call("conveyor", "advance", {}, 2))["arrived"] is None
        slots = await reg.call("pallet_pattern", "next_slots", {"box_size": [0.39, 0.29, 0.25]}, 2)
        assert slots["pattern"] == {"rows": 2, "cols": 2} and len(slots["slots"]) == 4
        with pytest.raises(ServiceError) as e:
            await reg.call("pallet_pattern", "next_slots", {"box_size": [0.4, -0.3, 0.25]}, 2)
        assert e.value.code == "bad_params"
        assert (await reg.call("pallet_pattern", "reset", {}, 2))["removed"] == []
    finally:
        await h.stop()


async def test_vibrator_and_safe_state_after_stop(ur5):
    h = await start_sim(load_cell("ur5_bin"), load_scene("bin_tangled"), time_scale=1.0, robot=ur5)
    reg = await h.registry()
    leaning = [o.id for o in h.world.objects.values() if o.meta.get("leaning")]
    assert len(leaning) == 4
    vibrator = h.services["vibrator"]
    task = asyncio.create_task(reg.call("vibrator", "start", {"seconds": 30}, 60))
    await until(lambda: vibrator.running, "the vibrator started")
    assert (await reg.call("vibrator", "status", {}, 2))["running"] is True
    await reg.call("vibrator", "stop", {}, 2)
    res = await task
    assert sorted(res["shuffled"]) == sorted(h.world.objects)
    assert not any(o.meta.get("leaning") for o in h.world.objects.values())
    assert h.world.interpenetrations() == []
    task = asyncio.create_task(reg.call("vibrator", "start", {"seconds": 30}, 60))
    await until(lambda: vibrator.running, "the vibrator started again")
    await h.stop()
    assert h.services["vibrator"].running is False
    with pytest.raises(ServiceError) as e:
        await task
    assert e.value.code == "disconnected"


async def test_browser_pages_cannot_connect(sim):
    from websockets.exceptions import InvalidStatus

    h, _ = sim
    with pytest.raises(InvalidStatus) as e:
        async with connect(h.url, origin="http://evil.example"):
            pass
    assert e.value.response.status_code == 403


async def test_the_protocol_subprotocol_is_selected_when_offered(sim):
    h, _ = sim
    async with connect(h.url, subprotocols=["kilobot.services.1"]) as ws:
        assert ws.subprotocol == "kilobot.services.1"


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0, allow_subnormal=False), min_size=6, max_size=6), st.floats(0.2, 1.0))
def test_planner_trajectories_are_accepted_and_faster_ones_refused(ur5, delta, slow):
    from app.sim import World
    from app.sim.services import Refused, RobotService

    w = World(load_cell("ur5_bin"), None, robot=ur5)
    svc = RobotService("robot", w, 0.0)
    q1 = np.clip(w.joints + np.array(delta), ur5.lower, ur5.upper)
    traj = Trajectory.model_validate(wire(ur5, w.joints.copy(), q1, slow=slow))
    svc.check_trajectory(traj)  # a trajectory timed within the limits is accepted
    if np.abs(q1 - w.joints).max() > 0.05:
        fast = traj.model_copy(deep=True)
        for p in fast.points:  # the same path in 40 % of the time breaks a limit
            p.t *= 0.4 * slow
            p.velocities = None
            p.accelerations = None
        with pytest.raises(Refused, match="velocity|acceleration"):
            svc.check_trajectory(fast)


async def test_too_many_calls_in_flight_are_refused(sim, monkeypatch):
    import app.sim.server as server

    h, reg = sim
    monkeypatch.setattr(server, "MAX_IN_FLIGHT", 2)
    for svc in h.services.values():
        svc.time_scale = 1.0
    long_move = wire(h.world.robot, h.world.joints, h.world.joints + 0.5, slow=0.01)  # ~16 s
    slow = [asyncio.create_task(reg.call("vibrator", "start", {"seconds": 30}, 60)),
            asyncio.create_task(reg.call("robot", "execute_trajectory", long_move, 60))]
    await until(lambda: h.services["vibrator"].running and h.services["robot"].moving,
                "both slow calls are running")
    with pytest.raises(ServiceError) as e:
        await reg.call("robot", "get_joints", {}, 2)
    assert e.value.code == "refused" and "in flight" in e.value.message
    # the connection is full, so stop them in process
    h.services["vibrator"]._stop.set()
    h.services["robot"]._stop.set()
    await asyncio.gather(*slow)
    assert (await reg.call("robot", "get_joints", {}, 2))["positions"]
