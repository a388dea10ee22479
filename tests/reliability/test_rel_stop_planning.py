"""Stopping a run while it plans or pre-plans: no planning work left, devices safe.

The shipped bin-picking program plans in a worker process; the run is stopped
at random moments after planning started.
"""

from __future__ import annotations

import asyncio
import multiprocessing
import random
import time

import pytest
from rel_helpers import check_event_stream, other_tasks

from app.runner import Run
from interpreter.compiler import compile_file
from planner.cell import samples_dir

pytestmark = pytest.mark.timeout(300)


async def _next_event(q, kind: str, timeout: float, seen: list) -> dict | None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            ev = await asyncio.wait_for(q.get(), max(0.01, deadline - time.monotonic()))
        except TimeoutError:
            return None
        if ev is None:
            return None
        d = ev.model_dump(mode="json")
        seen.append(d)
        if d["type"] == kind:
            return d
        if d["type"] == "run_ended":
            return None
    return None


async def test_stop_while_planning_leaves_no_planner_work_and_devices_safe():
    result = compile_file(samples_dir() / "programs" / "bin_picking.json")
    assert result.ok, [str(d) for d in result.diagnostics]
    rng = random.Random(8)
    hit = 0
    children_before = set(multiprocessing.active_children())
    for _ in range(3):
        before = other_tasks()
        run = Run(result.program, time_scale=1.0, seed=1)
        q = run.subscribe()
        await run.start()
        seen: list[dict] = []
        started = await _next_event(q, "planning_started", 120, seen)
        await asyncio.sleep(rng.uniform(0.0, 0.15))
        hit += started is not None
        sim = run._sim
        run.stop()
        res = await asyncio.wait_for(run.wait(), 30)
        assert res["status"] in ("stopped", "finished"), res
        while not q.empty():
            ev = q.get_nowait()
            if ev is not None:
                seen.append(ev.model_dump(mode="json"))
        check_event_stream(seen)  # nothing lost, run_ended once and last
        # the planner's worker process is gone (its exit is waited for, 60 s at most), and
        # no planning task keeps running
        for child in set(multiprocessing.active_children()) - children_before:
            await asyncio.to_thread(child.join, 60)
        # (a planner pool other tests of the session keep is not this run's)
        assert set(multiprocessing.active_children()) - children_before == set()
        await asyncio.sleep(0)
        assert other_tasks() - before == set()
        if sim is not None:
            assert sim.services["robot"]._motion is None
            for sid, svc in sim.services.items():
                if svc.kind in ("vibrator", "conveyor"):
                    assert svc.running is False, sid
    assert hit >= 1  # at least one stop landed after planning had started
