"""Soak run of the reliability and security checks: faults injected, figures printed.

    .venv/bin/python benchmarks/soak.py                 # the full soak (long: ~1 h)
    .venv/bin/python benchmarks/soak.py --quick         # a few minutes
    .venv/bin/python benchmarks/soak.py --cases 200000 --kills 2000 --json
    .venv/bin/python benchmarks/soak.py --only runs loop --runs 200 --loop-s 120

Each section repeats, at a larger scale, a check of ``tests/reliability/`` and
prints what it tried and what went wrong. Promised zeros: crashes, hangs,
corrupted or lost files, escapes, server errors, wrong ports, leaked tasks. The
exit status is 1 when one of them is not zero.

The memory sections (``runs``: 1,000 sequential runs of a small loop program through
the HTTP API; ``loop``: one run looping without a step limit for ``--loop-s``
seconds, 600 by default) print the server's resident memory over time, its start,
end and slope, and draw the curve to ``benchmarks/out/soak_<section>.png`` (the samples in ``.csv`` beside).

``burst``: ``--clients`` (50) clients start runs of the shipped samples at once on a real
``kilobot serve``, on a fresh server and again once warm; it prints how many were
admitted and refused (429), how many admitted runs failed (promised: none), and the
answer times of ``/api/catalog`` asked all along (p50, p99, max). ``stops``: ``--stops``
(200) runs ended at a random moment by a stop, a silently cut connection or a protective
stop while the suction holds and the robot moves or the vibrator shakes; it prints the
device states found on the service side afterwards (promised: right status, still within
0.5 s, suction kept as the cell declares) and the time from the fault to standing still.

"""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import random
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests" / "reliability"), str(ROOT / "tests" / "app")]

ZERO_KEYS = ("crashes", "hangs", "vague_errors", "corrupted_or_lost", "escapes", "server_errors",
             "wrong_port", "leaked_tasks", "not_noticed", "not_stopped", "dropped_connections",
             "failed_runs", "wrong_status", "devices_not_safe", "moving_after_5s",
             "not_still_within_0.5s")


# --------------------------------------------------------------------------- sections


def soak_saves(kills: int, seed: int) -> dict:
    """kill -9 a saving process ``kills`` times; count corrupted or lost confirmed programs."""
    from test_rel_saves import kill_saves

    with tempfile.TemporaryDirectory() as d:
        out = kill_saves(Path(d) / "ws", trials=kills, seed=seed)
    return {"faults_injected": kills, "confirmed_saves": out["confirmed_saves"],
            "corrupted_or_lost": len(out["problems"]), "examples": out["problems"][:3]}


def soak_fuzz(cases: int, seed: int) -> dict:
    """``cases`` random and mutated programs into the loader and the compiler."""
    from rel_fuzz import Hang, check_program, gen_mutated, gen_program

    crashes = hangs = vague = accepted = 0
    examples = []
    t0 = time.monotonic()
    for k in range(cases):
        case_seed = seed * 1_000_003 + k
        r = random.Random(case_seed)
        doc = gen_program(r) if k % 2 == 0 else gen_mutated(r)
        try:
            accepted += check_program(doc)["ok"]
        except Hang:
            hangs += 1
            examples.append(f"hang: seed {case_seed}")
        except AssertionError as e:
            vague += 1
            examples.append(f"seed {case_seed}: {str(e)[:200]}")
        except Exception as e:  # noqa: BLE001 - a crash is what is counted here
            crashes += 1
            examples.append(f"crash: seed {case_seed}: {type(e).__name__}: {e}"[:200])
    wall = time.monotonic() - t0
    return {"cases": cases, "accepted": accepted, "crashes": crashes, "hangs": hangs,
            "vague_errors": vague, "cases_per_s": round(cases / wall, 1) if wall else None,
            "examples": examples[:3]}


def soak_expressions() -> dict:
    """The escape and bomb corpus, through parse and evaluate, with a canary file."""
    import os

    from test_rel_expressions import BOMBS, CANARY, ESCAPES

    from interpreter.expressions import ExpressionError, parse_expression

    escapes, unclear = 0, 0
    examples = []
    for text in ESCAPES + BOMBS:
        try:
            value = parse_expression(text).evaluate({"x": [1, 2, 3], "y": "abc"})
            escapes += 1
            examples.append(f"{text[:60]!r} gave {str(value)[:40]}")
        except ExpressionError as e:
            if not e.message.strip():
                unclear += 1
        except Exception as e:  # noqa: BLE001 - anything but a clear error counts
            escapes += 1
            examples.append(f"{text[:60]!r} raised {type(e).__name__}")
        if os.path.exists(CANARY):
            escapes += 1
            os.unlink(CANARY)
    return {"cases": len(ESCAPES) + len(BOMBS), "escapes": escapes, "vague_errors": unclear,
            "examples": examples[:3]}


async def _faults(rounds: int, seed: int) -> dict:
    from rel_helpers import (
        HOME,
        CutProxy,
        RogueService,
        call_node,
        compiled,
        drain,
        move_node,
        other_tasks,
        program,
        trajectory,
    )

    from app.runner import Run
    from app.sim import load_scene, start_sim
    from interpreter.rpc import ServiceRegistry
    from planner.cell import load_cell

    rng = random.Random(seed)
    modes = {"ok": "ok", "error": "error", "never": "timeout", "garbage": "timeout",
             "twice": "ok", "close": "error", "late:0.5": "timeout"}
    wrong = leaked = faults = 0
    examples = []
    # misbehaving services
    for k in range(rounds):
        mode = list(modes)[k % len(modes)]
        before = other_tasks()
        async with RogueService() as rogue:
            rogue.modes["frob"] = mode
            reg = await ServiceRegistry.connect({"robot": rogue.url, "vibrator": rogue.url})
            extra = [{"id": f"x_{p}", "type": "RoutineExit", "params": {"name": p}}
                     for p in ("error", "timeout")]
            edges = [{"from": "frob", "port": p, "to": f"x_{p}"} for p in ("error", "timeout")]
            doc = program([call_node("frob", "vibrator", "frob", timeout_s=0.25)],
                          extra_nodes=extra, extra_edges=edges)
            run = Run(compiled(doc), services=reg, time_scale=0.0)
            q = run.subscribe()
            await run.start()
            await run.wait()
            ports = [e["port"] for e in await drain(q)
                     if e["type"] == "node_left" and e["node"] == "frob"]
            if ports != [modes[mode]]:
                wrong += 1
                examples.append(f"{mode}: left through {ports}")
            faults += mode != "ok"
            await reg.close()
        await asyncio.sleep(0)
        leaked += len(other_tasks() - before)
    # connection cut silently mid-trajectory: time to notice
    cell = load_cell("ur5_bin")
    scene = load_scene("bin_parts")
    noticed, not_noticed = [], 0
    for _ in range(max(1, rounds // 10)):
        sim = await start_sim(cell, scene, time_scale=1.0)
        async with CutProxy(sim.url) as proxy:
            reg = await ServiceRegistry.connect({s: proxy.url for s in sim.service_ids()})
            doc = program([move_node("move", trajectory(list(sim.world.joints), 20.0))])
            run = Run(compiled(doc), services=reg, time_scale=1.0)
            await run.start()
            await asyncio.sleep(rng.uniform(0.2, 0.8))
            proxy.cut.set()
            t = time.monotonic()
            res = await asyncio.wait_for(run.wait(), 30)
            if res["status"] == "failed" and "heartbeat" in (res["error"] or {}).get("message", ""):
                noticed.append(time.monotonic() - t)
            else:
                not_noticed += 1
            faults += 1
            await proxy.close_all()
            await reg.close()
        await sim.stop()
    # overrun: the robot never confirms
    overrun, not_stopped = [], 0
    for _ in range(max(1, rounds // 10)):
        async with RogueService() as rogue:
            rogue.modes["execute_trajectory"] = "never"
            reg = await ServiceRegistry.connect({"robot": rogue.url})
            doc = program([move_node("move", trajectory(HOME, 5.0))])
            t = time.monotonic()
            res = await _run_wait(Run(compiled(doc), services=reg, time_scale=0.05))
            overrun.append(time.monotonic() - t)
            if res["status"] != "failed" or rogue.calls.count(("robot", "stop")) != 1:
                not_stopped += 1
            faults += 1
            await reg.close()

    def stats(xs):
        return {"n": len(xs), "median_s": round(statistics.median(xs), 3) if xs else None,
                "max_s": round(max(xs), 3) if xs else None}

    return {"faults_injected": faults, "wrong_port": wrong, "leaked_tasks": leaked,
            "not_noticed": not_noticed, "not_stopped": not_stopped,
            "cut_connection_noticed": stats(noticed), "overrun_budget_0.8s_ended": stats(overrun),
            "examples": examples[:3]}


async def _run_wait(run) -> dict:
    await run.start()
    return await run.wait()


def soak_faults(rounds: int, seed: int) -> dict:
    """Rogue services, silently cut connections and overruns, injected into real runs."""
    return asyncio.run(_faults(rounds, seed))


async def _protocol(frames: int, seed: int) -> dict:
    from test_rel_protocol import MALFORMED
    from websockets.asyncio.client import connect

    from app.sim import start_sim
    from interpreter.protocol import SUBPROTOCOL
    from planner.cell import load_cell

    rng = random.Random(seed)
    sim = await start_sim(load_cell("ur5_bin"), None, time_scale=0.0)
    unanswered = dropped = 0
    try:
        async with connect(sim.url, subprotocols=[SUBPROTOCOL], max_size=None) as ws:
            for _ in range(frames):
                text = rng.choice(MALFORMED)
                if rng.random() < 0.3:  # a random cut of a valid request
                    valid = json.dumps({"id": "r", "service": "robot", "method": "get_joints"})
                    text = valid[:rng.randrange(len(valid))]
                try:
                    await ws.send(text)
                    frame = json.loads(await asyncio.wait_for(ws.recv(), 5))
                    unanswered += "error" not in frame
                except Exception:  # noqa: BLE001 - a lost connection is what is counted
                    dropped += 1
                    break
    finally:
        await sim.stop()
    return {"frames": frames, "unanswered": unanswered, "dropped_connections": dropped}


def soak_protocol(frames: int, seed: int) -> dict:
    """Malformed and truncated frames at the simulated services; the connection must hold."""
    return asyncio.run(_protocol(frames, seed))


def soak_api(cases_per_operation: int) -> dict:
    """Schemathesis over every operation of the real app (positive and negative)."""
    import schemathesis
    from hypothesis.errors import Unsatisfiable
    from schemathesis import GenerationMode
    from schemathesis.python import asgi

    from app.main import AppConfig, create_app
    from app.security import SecurityConfig

    with tempfile.TemporaryDirectory() as d:
        app = create_app(AppConfig(workspace=Path(d) / "ws", scene3d=True,
                                   security=SecurityConfig(extra_hosts={"testserver",
                                                                        "localhost"})))
        schema = schemathesis.openapi.from_asgi("/openapi.json", app)
        counts = {"cases": 0, "server_errors": 0, "refusals_without_detail": 0,
                  "generation_errors": 0, "no_invalid_form": 0}
        examples = []
        with asgi.get_client(app) as client:
            for result in schema.get_all_operations():
                op = result.ok()
                for mode in (GenerationMode.POSITIVE, GenerationMode.NEGATIVE):
                    one = _api_test(op, op.as_strategy(generation_mode=mode), client, counts,
                                    examples, cases_per_operation)
                    try:
                        one()
                    except Unsatisfiable:  # no invalid request exists for this operation
                        counts["no_invalid_form"] += 1
                    except Exception as e:  # noqa: BLE001 - generation trouble is reported
                        counts["generation_errors"] += 1
                        examples.append(f"{op.method.upper()} {op.path}: {type(e).__name__}: "
                                        f"{str(e)[:160]}")
    vague = counts.pop("refusals_without_detail")
    return {**counts, "vague_errors": vague, "examples": examples[:3]}


def _api_test(op, strategy, client, counts: dict, examples: list, n: int):
    """A hypothesis test calling ``op`` with the cases of ``strategy`` through ``client``."""
    from hypothesis import HealthCheck, given, settings

    @settings(max_examples=n, deadline=None, database=None,
              suppress_health_check=list(HealthCheck))
    @given(strategy)
    def one(case):
        r = case.call(session=client)
        counts["cases"] += 1
        if r.status_code >= 500:
            counts["server_errors"] += 1
            examples.append(f"{op.method.upper()} {op.path}: {r.status_code}")
        elif r.status_code >= 400:
            try:
                ok = bool(r.json().get("detail"))
            except ValueError:
                ok = False
            counts["refusals_without_detail"] += not ok

    return one


# --------------------------------------------------------------------------- memory

OUT = ROOT / "benchmarks" / "out"


def rss_mb() -> float:
    """Resident memory of this process, MB."""
    import os

    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6
    except OSError:  # not Linux: the peak instead
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3


def _slope(xs: list[float], ys: list[float]) -> float | None:
    """Least-squares slope of ys over xs."""
    if len(xs) < 2:
        return None
    mx, my = statistics.fmean(xs), statistics.fmean(ys)
    var = sum((x - mx) ** 2 for x in xs)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys, strict=True)) / var if var else None


def _plot(name: str, xs: list[float], ys: list[float], xlabel: str, title: str) -> str | None:
    """The RSS curve as ``benchmarks/out/soak_<name>.png``; None without matplotlib."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    OUT.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(8, 4), dpi=100)
    ax.plot(xs, ys, lw=1.2)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("server RSS, MB")
    ax.set_ylim(0, max(ys, default=1.0) * 1.15)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path = OUT / f"soak_{name}.png"
    fig.savefig(path)
    plt.close(fig)
    (OUT / f"soak_{name}.csv").write_text(
        f"{xlabel},rss_mb\n" + "".join(f"{x:g},{y:.1f}\n" for x, y in zip(xs, ys, strict=True)),
        encoding="utf-8")
    return str(path.relative_to(ROOT))


def _memory_client(d: str):
    from tests.apiclient import make_client

    return make_client(Path(d))


def soak_runs(n: int, every: int = 10) -> dict:
    """``n`` sequential runs of a small loop program through the API; RSS after each."""
    import gc

    from test_api_runs import program, wait_end

    xs, ys, statuses = [], [], {}
    with tempfile.TemporaryDirectory() as d, _memory_client(d) as client:
        start = rss_mb()
        t0 = time.monotonic()
        for k in range(1, n + 1):
            r = client.post("/api/runs", json={"program": program(0.0, loops=5),
                                               "time_scale": 0})
            st = wait_end(client, r.json()["run_id"], 120)["status"] if r.status_code == 201 \
                else f"http {r.status_code}"
            statuses[st] = statuses.get(st, 0) + 1
            xs.append(k)
            ys.append(rss_mb())
            if k % every == 0 or k == n:
                print(f"  run {k:5d}  rss {ys[-1]:7.1f} MB  {time.monotonic() - t0:7.1f} s",
                      flush=True)
        kept = len(client.app.state.runs.runs)
        gc.collect()
        objects = len(gc.get_objects())
    half = len(xs) // 2
    slope = _slope(xs[half:], ys[half:])
    png = _plot("runs", xs, ys, "runs", f"{n} sequential runs (small loop program)")
    return {"runs": n, "statuses": statuses, "rss_start_mb": round(start, 1),
            "rss_after_first_run_mb": round(ys[0], 1), "rss_end_mb": round(ys[-1], 1), "rss_max_mb": round(max(ys), 1),
            "slope_mb_per_100_runs_second_half": round(slope * 100, 2) if slope else slope,
            "runs_kept": kept, "gc_objects_end": objects,
            "s_per_run": round((time.monotonic() - t0) / n, 2), "png": png}


def soak_loop(seconds: float, every_s: float = 1.0) -> dict:
    """One run of a loop without a step limit for ``seconds``; RSS every ``every_s``."""
    from test_api_runs import program, wait_end

    xs, ys, evs = [], [], []
    with tempfile.TemporaryDirectory() as d, _memory_client(d) as client:
        start = rss_mb()
        r = client.post("/api/runs", json={"program": program(0.0, loops=10**15),
                                           "time_scale": 0})
        rid = r.json()["run_id"]
        t0 = time.monotonic()
        xs.append(0.0)
        ys.append(rss_mb())
        evs.append(0)
        next_print = 0.0
        while time.monotonic() - t0 < seconds:
            time.sleep(every_s)
            xs.append(time.monotonic() - t0)
            ys.append(rss_mb())
            evs.append(client.get(f"/api/runs/{rid}").json()["events"])
            if xs[-1] >= next_print:
                print(f"  t {xs[-1]:6.0f} s  rss {ys[-1]:7.1f} MB  events {evs[-1]:,}",
                      flush=True)
                next_print += 10
        page = client.get(f"/api/runs/{rid}/events", params={"limit": 10_000})
        page_bytes = len(page.content)
        client.post(f"/api/runs/{rid}/stop")
        info = wait_end(client, rid, 120)
        log = client.app.state.runs.runs[rid].log
        kept = {"in_memory": log.in_memory, "spilled": log.spilled, "dropped": log.dropped,
                "spill_file_bytes": log.path.stat().st_size if log.path else 0}
    warm = [i for i, x in enumerate(xs) if x >= min(30.0, seconds / 4)]
    slope = _slope([xs[i] for i in warm], [ys[i] for i in warm]) if warm else None
    png = _plot("loop", xs, ys, "seconds", f"one run looping for {seconds:.0f} s")
    return {"seconds": seconds, "status": info["status"], "events": info["events"],
            "events_per_s": round(info["events"] / seconds), "events_kept": kept,
            "largest_page_bytes": page_bytes, "rss_start_mb": round(start, 1),
            "rss_end_mb": round(ys[-1], 1) if ys else None,
            "rss_max_mb": round(max(ys), 1) if ys else None,
            "slope_mb_per_min_after_warmup": round(slope * 60, 2) if slope is not None else None,
            "png": png}


async def _stops(rounds: int, seed: int) -> dict:
    """``rounds`` runs each ended at a random moment by a stop, a silently cut connection or
    a protective stop, while the suction holds and the robot moves or the vibrator shakes;
    then the devices are read on the service side."""
    from rel_helpers import CutProxy, call_node, compiled, move_node, program, trajectory

    from app.runner import Run
    from app.sim import load_scene, start_sim
    from interpreter.rpc import ServiceClient, ServiceRegistry
    from planner.cell import load_cell

    rng = random.Random(seed)
    cell, scene = load_cell("ur5_bin"), load_scene("bin_parts")
    suction = 1  # ur5_bin's suction output; its declared safe state: keep (a held part)
    counts = {"stop": 0, "cut": 0, "protective": 0}
    wrong_status = not_safe = moving_after = 0
    to_still: dict[str, list[float]] = {f: [] for f in counts}
    examples: list[str] = []
    for k in range(rounds):
        fault = ("stop", "cut", "protective")[k % 3]
        stage = "move" if rng.random() < 0.5 else "shake"
        counts[fault] += 1
        sim = await start_sim(cell, scene, time_scale=1.0)
        other = await ServiceClient.connect(sim.url)
        async with CutProxy(sim.url) as proxy:
            reg = await ServiceRegistry.connect({s: proxy.url for s in sim.service_ids()})
            node = (move_node("stage", trajectory(list(sim.world.joints), 20.0))
                    if stage == "move" else
                    call_node("stage", "vibrator", "start", {"seconds": 20.0}, timeout_s=60.0))
            doc = program([{"id": "on", "type": "SetDigitalOutput",
                            "params": {"port": suction, "value": True}}, node])
            run = Run(compiled(doc), services=reg, time_scale=1.0)
            q = run.subscribe()
            await run.start()
            while True:  # until the stage is entered
                ev = (await q.get()).model_dump(mode="json")
                if ev["type"] == "node_entered" and ev["node"] == "stage":
                    break
            await asyncio.sleep(rng.uniform(0.05, 0.5))
            t = time.monotonic()
            if fault == "stop":
                run.stop()
            elif fault == "cut":
                proxy.cut.set()
            else:
                await other.call("robot", "protective_stop", {"reason": "soak"}, 5.0)
            robot, vib = sim.services["robot"], sim.services["vibrator"]
            while (robot.moving or vib.running) and time.monotonic() - t < 5:
                await asyncio.sleep(0.005)  # the service side stops by itself on a cut
            to_still[fault].append(time.monotonic() - t)
            res = await asyncio.wait_for(run.wait(), 30)
            expected = "stopped" if fault == "stop" else "failed"
            if res["status"] != expected:
                wrong_status += 1
                examples.append(f"{fault}/{stage}: {res['status']} {res['error']}")
            if robot.moving or vib.running:
                moving_after += 1
                examples.append(f"{fault}/{stage}: still moving or shaking after 5 s")
            if sim.world.outputs.get(suction) is not True:  # keep: the part is not dropped
                not_safe += 1
                examples.append(f"{fault}/{stage}: suction {sim.world.outputs.get(suction)}")
            await proxy.close_all()
            await reg.close()
        await other.close()
        await sim.stop()
    return {"rounds": rounds, "faults": counts, "wrong_status": wrong_status,
            "devices_not_safe": not_safe, "moving_after_5s": moving_after,
            "not_still_within_0.5s": sum(x > 0.5 for xs in to_still.values() for x in xs),
            # from the fault to the robot and the vibrator standing still (service side)
            "fault_to_still_s": {f: {"median": round(statistics.median(xs), 3),
                                     "max": round(max(xs), 3),
                                     "over_0.5s": sum(x > 0.5 for x in xs)}
                                 for f, xs in to_still.items() if xs},
            "examples": examples[:3]}


def soak_stops(rounds: int, seed: int) -> dict:
    """Device states after random stops, cut connections and protective stops."""
    return asyncio.run(_stops(rounds, seed))


def soak_burst(clients: int, time_scale: float = 0.0) -> dict:
    """``clients`` clients start runs of the shipped samples at once on a real server, twice:
    on a fresh server (cold: cells not loaded yet) and again (warm); ``/api/catalog`` is
    asked all along. Promised: no admitted run fails, every other is refused with 429."""
    from rel_helpers import burst, served

    samples = sorted((ROOT / "samples" / "programs").glob("*.json"))
    docs = [json.loads(samples[k % len(samples)].read_text()) for k in range(clients)]
    out: dict = {"clients": clients, "time_scale": time_scale}
    failed = other = 0
    with tempfile.TemporaryDirectory() as d, served(Path(d) / "ws", "--no-3d") as (_, url):
        for phase in ("cold", "warm"):
            t0 = time.monotonic()
            got = asyncio.run(burst(url, docs, time_scale=time_scale))
            codes = [s["status_code"] for s in got["starts"]]
            lat = sorted(got["catalog_s"])
            bad = [e for e in got["ends"] if e["status"] != "finished"]
            failed += len(bad)
            other += sum(c not in (201, 429) for c in codes)
            out[phase] = {
                "admitted": codes.count(201), "refused_429": codes.count(429),
                "failed_admitted": len(bad), "burst_s": round(time.monotonic() - t0, 1),
                "catalog_requests": len(lat),
                "catalog_p50_ms": round(1000 * lat[len(lat) // 2], 1),
                "catalog_p99_ms": round(1000 * lat[min(len(lat) - 1, int(len(lat) * 0.99))], 1),
                "catalog_max_ms": round(1000 * lat[-1], 1),
                "failures": [f"{e['program']}: {e['error']}" for e in bad[:3]]}
    out["failed_runs"] = failed
    out["server_errors"] = other
    return out


# --------------------------------------------------------------------------- main

FULL = {"cases": 1_000_000, "kills": 1000, "faults": 300, "frames": 5000, "api_cases": 100,
        "runs": 1000, "loop_s": 600.0, "clients": 50, "stops": 200}
QUICK = {"cases": 20_000, "kills": 200, "faults": 40, "frames": 500, "api_cases": 20,
         "runs": 50, "loop_s": 60.0, "clients": 20, "stops": 30}


def main(argv: list[str] | None = None) -> int:
    """Run the soak; print the figures; exit 1 when a promised zero is not zero."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--cases", type=int, help="fuzz cases (default 1,000,000)")
    p.add_argument("--kills", type=int, help="kill -9 trials (default 1000)")
    p.add_argument("--faults", type=int, help="rogue-service runs (default 300)")
    p.add_argument("--frames", type=int, help="malformed frames (default 5000)")
    p.add_argument("--api-cases", type=int,
                   help="schemathesis cases per operation and mode (default 100)")
    p.add_argument("--runs", type=int, help="sequential runs, memory soak (default 1000)")
    p.add_argument("--loop-s", type=float,
                   help="seconds one looping run goes, memory soak (default 600)")
    p.add_argument("--clients", type=int, help="clients starting runs at once (default 50)")
    p.add_argument("--stops", type=int,
                   help="runs ended by a random stop, cut or protective stop (default 200)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--quick", action="store_true",
                   help="small numbers (20,000 cases, 200 kills, 40 faults, 500 frames, 20 api, "
                        "50 runs, a 60 s loop)")
    p.add_argument("--only", nargs="*", help="sections to run (saves fuzz expressions faults "
                                             "protocol api runs loop burst stops)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    a = p.parse_args(argv)
    sizes = QUICK if a.quick else FULL
    for k, v in sizes.items():
        if getattr(a, k) is None:
            setattr(a, k, v)
    logging.disable(logging.ERROR)
    sections = {
        "saves": lambda: soak_saves(a.kills, a.seed),
        "fuzz": lambda: soak_fuzz(a.cases, a.seed),
        "expressions": soak_expressions,
        "faults": lambda: soak_faults(a.faults, a.seed),
        "protocol": lambda: soak_protocol(a.frames, a.seed),
        "api": lambda: soak_api(a.api_cases),
        "runs": lambda: soak_runs(a.runs),
        "loop": lambda: soak_loop(a.loop_s),
        "burst": lambda: soak_burst(a.clients),
        "stops": lambda: soak_stops(a.stops, a.seed),
    }
    figures = {}
    for name, fn in sections.items():
        if a.only and name not in a.only:
            continue
        t0 = time.monotonic()
        figures[name] = {**fn(), "wall_s": round(time.monotonic() - t0, 1)}
        if not a.json:
            shown = {k: v for k, v in figures[name].items() if k != "examples" or v}
            print(f"{name:12s} {json.dumps(shown)}", flush=True)
    bad = {f"{s}.{k}": v for s, f in figures.items() for k, v in f.items()
           if k in ZERO_KEYS and v}
    if a.json:
        print(json.dumps({"figures": figures, "nonzero": bad}, indent=2))
    else:
        print("promised zeros: " + ("all zero" if not bad else f"NOT ZERO: {bad}"))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
