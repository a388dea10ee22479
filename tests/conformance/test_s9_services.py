"""docs/language.md §9: service ids of every cell, and calls to methods a service lacks."""

import asyncio

import pytest

from app.sim.server import start_sim
from interpreter.rpc import ServiceError
from planner.cell import load_cell, samples_dir
from tests.conformance.helpers import main, run

CELLS = sorted(p.stem for p in (samples_dir() / "cells").glob("*.yaml"))


@pytest.mark.parametrize("name", CELLS)
def test_every_cell_has_camera_and_robot_services(name):
    cell = load_cell(name)

    async def go():
        sim = await start_sim(cell, None, time_scale=0.0)
        try:
            ids = set(sim.service_ids())
            assert {"camera", "robot"} <= ids
            assert {d.id for d in cell.devices} <= ids
            assert "capture" in sim.services["camera"].methods()
            assert {"get_joints", "execute_trajectory", "set_digital_output",
                    "get_digital_input"} <= set(sim.services["robot"].methods())
            reg = await sim.registry()
            joints = await reg.call("robot", "get_joints", {}, 10.0)
            assert isinstance(joints, dict)
            with pytest.raises(ServiceError) as e:
                await reg.call("robot", "no_such_method", {}, 10.0)
            assert e.value.code == "unknown_method"
        finally:
            await sim.stop()

    asyncio.run(go())


@pytest.mark.parametrize("srv", ["camera", "robot", "vibrator"])
def test_call_service_to_a_missing_method_leaves_through_error(srv):
    prog = main(["e:RoutineEntry", ("c", "CallService", {"srv_id": srv, "method": "fly",
                                                         "response_save_var": "resp"}),
                 ("ok", "SetVariable", {"var": "r", "value": "'ok'"}),
                 ("er", "SetVariable", {"var": "r", "value": "'error'"}), "x:RoutineExit"],
                ["e.next>c", "c.ok>ok", "c.error>er", "ok.next>x", "er.next>x"])
    res = run(prog)
    assert res["status"] == "finished", res["error"]
    assert res["variables"]["r"] == "error"


def test_unknown_service_id_is_a_compile_error():
    from tests.conformance.helpers import diags

    prog = main(["e:RoutineEntry", ("c", "CallService", {"srv_id": "teleporter",
                                                         "method": "go"}),
                 "x:RoutineExit"], ["e.next>c", "c.ok>x"])
    (d,) = [d for d in diags(prog) if d.severity == "error"]
    assert (d.routine, d.node) == ("main", "c")
