"""The scene knobs campaigns vary that the simulation lacked: missed and false detections,
service faults (errors, calls never answered), the robot's speed override."""

from __future__ import annotations

import asyncio

import pytest

from app.sim import load_scene, start_sim
from app.sim.scene import Scene
from interpreter.rpc import ServiceError, ServiceTimeout
from planner.cell import load_cell


def _scene(**change) -> Scene:
    base = load_scene("bin_parts").model_dump(mode="json", exclude={"source"})
    base["pose_noise"] = {"position": 0.0, "angle": 0.0}
    return Scene.model_validate({**base, **change})


async def _captures(scene: Scene, n: int, seed: int = 3) -> list:
    sim = await start_sim(load_cell("ur5_bin"), scene, seed=seed, time_scale=0)
    try:
        reg = await sim.registry()
        out = []
        for _ in range(n):
            try:
                out.append(await reg.call("camera", "capture", {}, 5.0))
            except ServiceError as e:
                out.append(e)
        return out
    finally:
        await sim.stop()


def test_misses_and_false_detections_are_drawn_per_image_and_repeat_with_the_seed():
    plain = asyncio.run(_captures(_scene(), 1))[0]
    real = {o["id"] for o in plain["objects"]}
    assert len(real) == 20
    noisy = _scene(miss_probability=0.3, false_detection_rate=1.5)
    a = asyncio.run(_captures(noisy, 8))
    b = asyncio.run(_captures(noisy, 8))
    ids = [[o["id"] for o in img["objects"]] for img in a]
    assert ids == [[o["id"] for o in img["objects"]] for img in b]
    missed = sum(len(real - set(i)) for i in ids)
    ghosts = [g for i in ids for g in i if g.startswith("ghost_")]
    assert 0.15 * 160 < missed < 0.45 * 160, missed
    assert 4 <= len(ghosts) <= 24, ghosts
    assert all(g not in real for g in ghosts)
    # a ghost is an object of a type of the scene, in the bin
    img = next(img for img in a if any(o["id"].startswith("ghost_") for o in img["objects"]))
    g = next(o for o in img["objects"] if o["id"].startswith("ghost_"))
    assert g["type"] in ("part_a", "part_b") and g["grasps"]


def test_a_service_fault_fails_calls_at_the_given_rate_in_a_seeded_order():
    faulty = _scene(faults=[{"service": "camera", "method": "capture",
                             "error_probability": 0.5}])
    a = asyncio.run(_captures(faulty, 40))
    b = asyncio.run(_captures(faulty, 40))
    errors = [isinstance(x, ServiceError) for x in a]
    assert errors == [isinstance(x, ServiceError) for x in b]
    assert 8 <= sum(errors) <= 32
    e = next(x for x in a if isinstance(x, ServiceError))
    assert e.code == "refused" and "simulated fault" in e.message


def test_a_timeout_fault_leaves_the_call_unanswered():
    async def go():
        scene = _scene(faults=[{"service": "robot", "method": "get_joints",
                                "timeout_probability": 1.0}])
        sim = await start_sim(load_cell("ur5_bin"), scene, time_scale=0)
        try:
            reg = await sim.registry()
            with pytest.raises(ServiceTimeout):
                await reg.call("robot", "get_joints", {}, 0.3)
            # other methods of the service still answer
            assert (await reg.call("robot", "get_state", {}, 5.0))["safety"] == "normal"
        finally:
            await sim.stop()

    asyncio.run(go())


def test_a_fault_must_name_a_service_and_method_of_the_cell():
    scene = _scene(faults=[{"service": "nope", "error_probability": 0.1}])
    assert "faults.0.service" in scene.check_cell(load_cell("ur5_bin"))[0]
    bad = _scene(faults=[{"service": "camera", "method": "shoot", "error_probability": 0.1}])
    with pytest.raises(ValueError, match="faults.0.method: service 'camera' has no method 'shoot'"):
        asyncio.run(_captures(bad, 1))
    with pytest.raises(ValueError, match="is more than 1"):
        _scene(faults=[{"service": "camera", "error_probability": 0.6,
                        "timeout_probability": 0.6}])
    with pytest.raises(ValueError, match="false_detection_rate"):
        Scene.model_validate({**load_scene("stations").model_dump(exclude={"source"}),
                              "false_detection_rate": 1.0})


def test_the_speed_override_stretches_the_motion_in_simulated_time():
    async def go(speed: float) -> dict:
        sim = await start_sim(load_cell("ur5_bin"), _scene(robot_speed=speed), time_scale=0)
        try:
            reg = await sim.registry()
            j = await reg.call("robot", "get_joints", {}, 5.0)
            q0 = j["positions"]
            q1 = [q0[0] + 0.1, *q0[1:]]
            traj = {"joint_names": j["joint_names"],
                    "points": [{"t": 0.0, "positions": q0}, {"t": 1.0, "positions": q1}]}
            return await reg.call("robot", "execute_trajectory", traj, 5.0)
        finally:
            await sim.stop()

    full, half = asyncio.run(go(1.0)), asyncio.run(go(0.5))
    assert full["t"] == half["t"] == 1.0 and full["completed"] and half["completed"]
    assert full["elapsed"] == pytest.approx(1.0) and half["elapsed"] == pytest.approx(2.0)
