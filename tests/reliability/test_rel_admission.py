"""Many runs at once (issue item 4): admission limits, and CPU work off the event loop.

Twenty runs started together used to fail with ``E_SERVICE … timed out during opening
handshake`` while ``/api/catalog`` stalled for seconds: compiling and building each
run's simulated world ran on the event loop that also serves every request and every
run's services. Now that work runs in worker threads, runs beyond a stated limit (per
cell and in all) are refused with 429 before anything is started, and the runs admitted
do not fail for want of a turn.
"""

from __future__ import annotations

import asyncio
import json
import threading

import pytest
from fastapi import HTTPException
from rel_helpers import ROOT, burst, served

import app.routers.runs as runs_module
import app.sim.server as sim_server
from app.routers.runs import RunManager
from app.routers.schemas import RunRequest
from tests.wait_helpers import until

pytestmark = pytest.mark.timeout(300)


def looping(cell: str = "ur5_bin", name: str = "looping") -> dict:
    """A program that waits in a loop until it is stopped."""
    return {
        "format": "kilobot.program/1", "name": name, "cell": cell, "variables": {},
        "routines": [{"name": "main", "kind": "routine", "nodes": [
            {"id": "entry", "type": "RoutineEntry"},
            {"id": "wait", "type": "Wait", "params": {"seconds": 0.05}},
        ], "edges": [
            {"from": "entry", "port": "next", "to": "wait"},
            {"from": "wait", "port": "next", "to": "wait"},
        ]}]}


async def _start(mgr: RunManager, doc: dict):
    return await mgr.start(doc, RunRequest(time_scale=1.0))


async def _stop_all(mgr: RunManager) -> list[str]:
    going = [m for m in mgr.runs.values() if not m.ended.is_set()]
    for m in going:
        m.run.stop()
    for m in going:
        await asyncio.wait_for(m.ended.wait(), 60)
    return [m.status for m in going]


async def test_runs_beyond_the_limits_are_refused_with_429_and_nothing_started(tmp_path):
    mgr = RunManager(None, workspace=tmp_path, max_runs=3, max_runs_per_cell=2)
    try:
        await _start(mgr, looping("ur5_bin"))
        await _start(mgr, looping("ur5_bin"))
        with pytest.raises(HTTPException) as e:  # a third of the same cell
            await _start(mgr, looping("ur5_bin"))
        assert e.value.status_code == 429
        assert "2 runs of cell 'ur5_bin' are going (at most 2 per cell)" in e.value.detail
        assert "--max-runs-per-cell" in e.value.detail and e.value.headers["Retry-After"]
        await _start(mgr, looping("ur10_palletizing"))  # another cell: admitted
        with pytest.raises(HTTPException) as e:  # a fourth in all
            await _start(mgr, looping("panda_table"))
        assert e.value.status_code == 429 and "at most 3" in e.value.detail
        assert len(mgr.runs) == 3 and mgr.active() == 3  # the refused left nothing behind
        assert await _stop_all(mgr) == ["stopped"] * 3
        assert mgr.active() == 0
        await _start(mgr, looping("panda_table"))  # places are free again
        assert await _stop_all(mgr) == ["stopped"]
    finally:
        await mgr.stop_all()


async def test_a_program_that_does_not_compile_gives_its_place_back(tmp_path):
    mgr = RunManager(None, workspace=tmp_path, max_runs=1, max_runs_per_cell=1)
    broken = looping()
    broken["routines"][0]["edges"].pop()  # the wait's `next` unwired
    try:
        for _ in range(3):
            with pytest.raises(HTTPException) as e:
                await _start(mgr, broken)
            assert e.value.status_code == 422
        assert mgr.active() == 0
        await _start(mgr, looping())
        assert await _stop_all(mgr) == ["stopped"]
    finally:
        await mgr.stop_all()


def _hold(monkeypatch, module, attr: str) -> tuple[threading.Event, threading.Event]:
    """Make ``module.attr`` (a function a run start calls) wait for a gate; returns the
    events (entered, gate)."""
    entered, gate = threading.Event(), threading.Event()
    real = getattr(module, attr)

    def held(*args, **kwargs):
        entered.set()
        assert gate.wait(60), "never released"
        return real(*args, **kwargs)

    monkeypatch.setattr(module, attr, held)
    return entered, gate


async def _loop_turns() -> int:
    """Give the event loop five turns: each returns only if the loop is serving others."""
    turns = 0
    for _ in range(5):
        await asyncio.sleep(0)
        turns += 1
    return turns


async def test_compiling_a_run_leaves_the_event_loop_free(monkeypatch, tmp_path):
    entered, gate = _hold(monkeypatch, runs_module, "compile_document")
    mgr = RunManager(None, workspace=tmp_path)
    try:
        start = asyncio.create_task(_start(mgr, looping()))
        # Were compiling done on the event loop, this would get its turn only after the
        # hold (60 s), and the start would be done by then.
        await asyncio.to_thread(entered.wait, 60)
        assert entered.is_set() and not start.done()
        assert await _loop_turns() == 5 and not start.done()
        gate.set()
        await start
        assert await _stop_all(mgr) == ["stopped"]
    finally:
        gate.set()
        await mgr.stop_all()


async def test_building_the_simulated_world_leaves_the_event_loop_free(monkeypatch, tmp_path):
    entered, gate = _hold(monkeypatch, sim_server, "World")
    mgr = RunManager(None, workspace=tmp_path)
    try:
        m = await _start(mgr, looping())
        await asyncio.to_thread(entered.wait, 60)  # (see above)
        assert entered.is_set() and m.run.interpreter is None and m.run.world is None
        assert await _loop_turns() == 5 and m.run.interpreter is None
        gate.set()
        await until(lambda: m.run.interpreter is not None,  # (nothing announces it)
                    "the services start once the world is built")
        assert await _stop_all(mgr) == ["stopped"]
    finally:
        gate.set()
        await mgr.stop_all()


def test_a_burst_of_clients_every_admitted_run_finishes(tmp_path):
    """16 clients post the shipped samples at once to a real server (at most 4 runs at a
    time): every run admitted finishes, every other is told 429 why, none fails."""
    samples = sorted((ROOT / "samples" / "programs").glob("*.json"))
    docs = [json.loads(samples[k % len(samples)].read_text()) for k in range(16)]
    with served(tmp_path / "ws", "--no-3d", "--max-runs", "4", "--max-runs-per-cell", "2"
                ) as (_, url):
        out = asyncio.run(burst(url, docs))
    codes = [s["status_code"] for s in out["starts"]]
    assert set(codes) <= {201, 429}, out["starts"]
    assert codes.count(201) >= 4, codes  # at least the first four
    assert [e for e in out["ends"] if e["status"] != "finished"] == []
    assert len(out["ends"]) == codes.count(201)
    for s in out["starts"]:
        if s["status_code"] == 429:
            assert "too many runs at once" in s["detail"]["message"] and s["retry_after"], s
    assert out["catalog_s"], "the catalog was never answered during the burst"


async def test_a_run_stopped_before_its_task_has_begun_ends_stopped(tmp_path):
    """Stop called right after start (before the run's task took its first step) used to
    cancel a coroutine that never ran: the run stayed `running` for ever, its place taken."""
    mgr = RunManager(None, workspace=tmp_path, max_runs=1)
    try:
        m = await _start(mgr, looping())
        m.run.stop()  # no await in between: the task has not begun
        await asyncio.wait_for(m.ended.wait(), 60)
        assert m.status == "stopped" and m.result["status"] == "stopped"
        assert mgr.active() == 0
    finally:
        await mgr.stop_all()
