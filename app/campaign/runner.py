"""One campaign run, in the process that executes it (a Ray worker, or the caller).

:func:`run_job` takes a job (the program document, the concrete scene, the seed and the run
options: plain data, so it travels to any worker) and returns the run's record: the run
result's figures, the parts placed and left, planning and waiting time, and a digest of
every trajectory the robot executed (two runs with the same digest moved the robot the
same way). It never raises for a failing run: a fault of the run itself is a record with
code ``E_INTERNAL``.

A worker process keeps, between the runs it executes, the compiled programs and one
planner pool (a thread, one planner per cell, built by the first run of that cell), so
only the first run of a cell in a worker pays for loading the robot and its planner.
"""

from __future__ import annotations

import asyncio
import hashlib
import os
import socket
import time
from typing import Any

import numpy as np

#: Per worker process: compiled programs by document digest, and the planner pool.
_WORKER: dict[str, Any] = {}


def _program(doc: dict[str, Any], base_dir: str | None) -> Any:
    import json

    from interpreter.compiler import compile_program

    key = hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()
    programs = _WORKER.setdefault("programs", {})
    if key not in programs:
        result = compile_program(doc, base_dir=base_dir)
        if not result.ok:
            first = result.errors[0]
            raise RuntimeError(f"the program does not compile here: {first}")
        programs.clear()  # one campaign at a time per worker: keep only the latest
        programs[key] = result.program
    return programs[key]


def _pool() -> Any:
    from interpreter.preplan import PlannerPool

    pool = _WORKER.get("pool")
    if pool is None:
        pool = _WORKER["pool"] = PlannerPool("thread")
    return pool


def _where() -> dict[str, Any]:
    node = None
    try:
        import ray

        if ray.is_initialized():
            node = ray.get_runtime_context().get_node_id()
    except Exception:  # noqa: BLE001 - only informative
        node = None
    return {"host": socket.gethostname(), "pid": os.getpid(), "node": node}


def _record_trajectories(sim: Any, digest: Any, counter: list[int]) -> None:
    """Hash every trajectory the robot is asked to execute (times and positions, exactly)."""
    spec = sim.services["robot"].methods()["execute_trajectory"]
    inner = spec.handler

    async def recording(params: Any, progress: Any) -> dict:
        pts = params.points
        digest.update(np.array([p.t for p in pts], dtype=np.float64).tobytes())
        digest.update(np.array([p.positions for p in pts], dtype=np.float64).tobytes())
        counter[0] += 1
        return await inner(params, progress)

    spec.handler = recording


def _parts(world: Any) -> tuple[int, int]:
    """(parts the scene brought, parts placed or carried away)."""
    queued = sum(len(q) for q in world.conveyor_queue.values())
    total = len(world.objects) + len(world.removed) + queued
    placed = sum(1 for o in world.objects.values() if o.placed) + len(world.removed)
    return total, placed


async def _run(job: dict[str, Any]) -> dict[str, Any]:
    from app.runner import Run
    from app.sim import start_sim
    from app.sim.scene import Scene

    opts = job["options"]
    program = _program(job["program"], job.get("base_dir"))
    scene = Scene.model_validate(job["scene"])
    sim = await start_sim(program.cell, scene, seed=job["seed"], time_scale=opts["time_scale"])
    digest, counter = hashlib.sha256(), [0]
    timed_out = False
    try:
        _record_trajectories(sim, digest, counter)
        registry = await sim.registry()
        run = Run(program, services=registry, seed=job["seed"], time_scale=opts["time_scale"],
                  preplan=opts["preplan"], max_steps=opts["max_steps"], planner_pool=_pool())
        await run.start()
        try:
            result = await asyncio.wait_for(run.wait(), opts["timeout_s"])
        except TimeoutError:
            timed_out = True
            run.stop()
            result = await run.wait()
        total, placed = _parts(sim.world)
    finally:
        await sim.stop()
    speed = scene.robot_speed
    plans = result.get("plans") or []
    planning = sum(float(p.get("planning_s") or 0.0) for p in plans)
    waiting = sum(float(p.get("waiting_s") or 0.0) for p in plans)
    motion = float(result["robot"]["motion_s"]) / speed
    cycle = (motion + waiting) / placed if placed else None
    error = result.get("error")
    if timed_out:
        error = {"code": "E_CAMPAIGN_TIMEOUT", "routine": None, "node": None,
                 "message": f"the run took longer than {opts['timeout_s']:g} s of wall time "
                            "and was stopped"}
    failed_plans = [p for p in plans if p.get("result") not in (None, "ok")]
    return {
        "status": "failed" if timed_out else result["status"],
        "error": error,
        "steps": int(result.get("steps") or 0),
        "parts": total,
        "placed": placed,
        "remaining": total - placed,
        "motion_s": round(motion, 6),
        "planning_s": round(planning, 6),
        "waiting_s": round(waiting, 6),
        "plans": len(plans),
        "plan_failures": len(failed_plans),
        "last_plan_failure": ({"routine": failed_plans[-1].get("routine"),
                               "node": failed_plans[-1].get("node"),
                               "failure": failed_plans[-1].get("failure")}
                              if failed_plans else None),
        "cycle_s": round(cycle, 6) if cycle is not None else None,
        "picks_per_hour": round(3600.0 / cycle, 3) if cycle else None,
        "trajectories": counter[0],
        "trajectory_digest": digest.hexdigest()[:32],
        # the scalar variables only (counters, flags): lists of objects would swell the file
        "variables": {k: v for k, v in (result.get("variables") or {}).items()
                      if isinstance(v, bool | int | float) and not isinstance(v, complex)},
    }


def run_job(job: dict[str, Any]) -> dict[str, Any]:
    """Run one job to its end; returns its record (never raises for the run's own faults).

    ``job``: ``index``, ``seed``, ``attempt``, ``program`` (document), ``base_dir`` (where
    the program's relative paths start), ``scene`` (scene data), ``options``
    (:class:`app.campaign.spec.RunOptions` as data), ``values`` (the varied values).
    """
    t0, c0 = time.perf_counter(), time.process_time()
    rec: dict[str, Any] = {"index": job["index"], "seed": job["seed"],
                           "attempt": job.get("attempt", 1), "values": job.get("values", {})}
    from app.sim import SpawnError

    try:
        rec.update(asyncio.run(_run(job)))
    except Exception as e:  # noqa: BLE001 - a run's fault is its record, never the campaign's
        scene = isinstance(e, SpawnError)  # the variation made a scene that cannot be laid out
        rec.update({"status": "failed", "error": {
            "code": "E_SCENE" if scene else "E_INTERNAL", "routine": None, "node": None,
            "message": (f"the varied scene cannot be laid out: {e}" if scene else
                        f"the run could not be carried out: {type(e).__name__}: {e}")},
            "steps": 0, "parts": 0, "placed": 0, "remaining": 0, "motion_s": 0.0,
            "planning_s": 0.0, "waiting_s": 0.0, "plans": 0, "plan_failures": 0,
            "last_plan_failure": None, "cycle_s": None, "picks_per_hour": None,
            "trajectories": 0, "trajectory_digest": None, "variables": {}})
    rec["wall_s"] = round(time.perf_counter() - t0, 6)
    rec["cpu_s"] = round(time.process_time() - c0, 6)  # this process, every thread
    rec["worker"] = _where()
    return rec
