"""Validation campaigns on Ray: parallel efficiency, overhead per run, scale-out, driver memory.

    .venv/bin/python benchmarks/campaign.py                        # every section, the issue's sizes
    .venv/bin/python benchmarks/campaign.py --runs 20 --small-runs 300 --scale-runs 12
    .venv/bin/python benchmarks/campaign.py --only parallel --runs 40 --json

``parallel``: ``--runs`` (200) runs of the shipped bin-picking campaign at time scale 0,
once one after another in this process (after one warm-up run, so the planner is built)
and once as a campaign on a local Ray of ``--workers`` CPUs (default: this machine's).
Printed: both wall times, the parallel efficiency (sequential time / workers / campaign
time; ideal 1.0; Ray's workers at the niceness of this process, as the sequential
pass), each worker's first run (it builds its planner: the sequential pass
had that done by its warm-up run), the overhead per run beyond the run itself (worker
time not spent inside a run, per run: scheduling, transfer, recording, and the idle tail
at the end — an upper bound), and how many runs gave the same trajectories both ways.

``scale``: the same campaign (``--scale-runs``, 40) over a local head and 2 worker processes
started with ``ray start`` (1 CPU each, the head running no runs), through ``--address``;
printed: wall time, per-run cost (worker CPU-seconds per run) and how many such workers
10,000 runs in 10 minutes need.

``memory``: ``--small-runs`` (5,000) runs of a tiny program (``counter_loop``, one part in
the bin) as one campaign; the driver's resident memory is sampled every 1 % of the runs;
printed: at the start, at the end, the largest, and the slope over the second half.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

ENV = {"KILOBOT_OVERRUN_SLACK_S": "5", "KILOBOT_HEARTBEAT_TIMEOUT_S": "5",
       # Ray runs its workers at niceness 15; the sequential pass runs at 0: on a machine
       # others use too, that alone would make the campaign look slow
       "RAY_worker_niceness": "0"}


def _rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def _plan(campaign: str, **change):
    from app.campaign.engine import prepare
    from app.campaign.spec import load_campaign

    c = load_campaign(campaign)
    if change:
        c = c.model_copy(update=change)
    return prepare(c)


def _records(out: Path) -> list[dict]:
    return [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]


def parallel(runs: int, workers: int) -> dict:
    import ray

    from app.campaign.engine import execute
    from app.campaign.runner import run_job

    plan = _plan("bin_picking")
    run_job(plan.job(runs))  # warm-up: compile the program, build the planner
    t0 = time.perf_counter()
    seq = [run_job(plan.job(i)) for i in range(runs)]
    sequential = time.perf_counter() - t0
    tmp = Path(tempfile.mkdtemp(prefix="kbbench-"))
    try:
        os.environ.update({k: os.environ.get(k, v) for k, v in ENV.items()})
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False,
                 logging_level="WARNING", _temp_dir=str(tmp / "ray"))
        ray.get([ray.remote(lambda: 0).remote() for _ in range(workers)])  # workers up
        t0 = time.perf_counter()
        execute(plan, tmp / "out", runs=runs)
        campaign = time.perf_counter() - t0
        recs = _records(tmp / "out")
    finally:
        ray.shutdown()
        shutil.rmtree(tmp, ignore_errors=True)
    first: dict[int, dict] = {}
    for r in sorted(recs, key=lambda r: r["index"]):
        first.setdefault(r["worker"]["pid"], r)
    inside = sum(r["wall_s"] for r in recs)
    pairs = list(zip(sorted(recs, key=lambda r: r["index"]), seq, strict=True))
    same = sum(1 for a, b in pairs
               if a["trajectory_digest"] == b["trajectory_digest"] and a["status"] == b["status"])
    differ = [f"run {a['index']}: {(a['error'] or {}).get('code', a['status'])} in Ray, "
              f"{(b['error'] or {}).get('code', b['status'])} alone" for a, b in pairs
              if a["trajectory_digest"] != b["trajectory_digest"] or a["status"] != b["status"]]
    return {
        "runs": runs, "workers": workers,
        "sequential_s": round(sequential, 2), "campaign_s": round(campaign, 2),
        "efficiency": round(sequential / workers / campaign, 3),
        "overhead_per_run_ms": round(1000 * (campaign * workers - inside) / runs, 1),
        "worker_first_run_s": round(statistics.mean(r["wall_s"] for r in first.values()), 2),
        "run_median_s": round(statistics.median(r["wall_s"] for r in seq), 3),
        "run_cpu_s_sequential": round(statistics.mean(r["cpu_s"] for r in seq), 3),
        "run_cpu_s_in_ray": round(statistics.mean(r["cpu_s"] for r in recs), 3),
        "run_wall_s_in_ray": round(statistics.mean(r["wall_s"] for r in recs), 3),
        "same_as_sequential": f"{same}/{runs}", "differing": differ,
    }


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def scale(runs: int) -> dict:
    env = {**os.environ, **ENV}
    temp = Path(tempfile.mkdtemp(prefix="kbray-"))
    port = _free_port()
    ray_bin = str(Path(sys.executable).with_name("ray"))
    procs = []

    def start(args: list[str], log: Path) -> None:
        procs.append(subprocess.Popen([ray_bin, "start", *args, "--disable-usage-stats",
                                       "--block"], stdout=log.open("w"),
                                      stderr=subprocess.STDOUT, env=env,
                                      start_new_session=True))
        while "Ray runtime started" not in log.read_text():
            if procs[-1].poll() is not None:
                raise RuntimeError(log.read_text()[-2000:])
            time.sleep(0.1)

    try:
        start(["--head", "--node-ip-address", "127.0.0.1", "--port", str(port), "--num-cpus",
               "0", "--include-dashboard", "false", "--temp-dir", str(temp)], temp / "head.log")
        for k in range(2):
            start(["--address", f"127.0.0.1:{port}", "--node-ip-address", "127.0.0.1",
                   "--num-cpus", "1"], temp / f"worker{k}.log")
        out = temp / "out"
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "app.cli", "campaign", "bin_picking",
                            "--runs", str(runs), "--address", f"127.0.0.1:{port}", "--out",
                            str(out), "--json"], capture_output=True, text=True, env=env)
        wall = time.perf_counter() - t0
        if not (out / "results.jsonl").exists():
            raise RuntimeError(r.stderr[-2000:])
        recs = _records(out)
    finally:
        for p in reversed(procs):
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            p.wait()
        shutil.rmtree(temp, ignore_errors=True)
    pids = {r["worker"]["pid"] for r in recs}
    nodes = {r["worker"]["node"] for r in recs}
    per_run = statistics.mean(r["wall_s"] for r in recs)
    steady = statistics.mean(r["wall_s"] for r in recs[2:]) if len(recs) > 4 else per_run
    cpu = statistics.mean(r.get("cpu_s", r["wall_s"]) for r in recs[2:] or recs)
    return {"runs": len(recs), "nodes": len(nodes), "worker_processes": len(pids),
            "wall_s": round(wall, 2), "per_run_s": round(per_run, 3),
            "per_run_steady_s": round(steady, 3), "per_run_cpu_s": round(cpu, 3),
            "workers_for_10000_in_10_min": int(-(-10_000 * steady // 600))}


def memory(runs: int, workers: int) -> dict:
    import ray

    from app.campaign.engine import execute
    from app.campaign.spec import PartsVariation, Variation

    plan = _plan("bin_picking", name="memory", program="counter_loop",
                 vary=Variation(parts=[PartsVariation(count={"fixed": 1})]))
    plan.campaign.expect.success = "finished"
    samples: list[tuple[int, float]] = []
    step = max(1, runs // 100)

    def on_event(d: dict) -> None:
        if d["type"] == "campaign_progress" and d["done"] % step == 0:
            samples.append((d["done"], _rss_mb()))

    tmp = Path(tempfile.mkdtemp(prefix="kbbench-"))
    try:
        os.environ.update({k: os.environ.get(k, v) for k, v in ENV.items()})
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False,
                 logging_level="WARNING", _temp_dir=str(tmp / "ray"))
        start = _rss_mb()
        t0 = time.perf_counter()
        execute(plan, tmp / "out", runs=runs, on_event=on_event)
        wall = time.perf_counter() - t0
        statuses: dict[str, int] = {}
        for r in _records(tmp / "out"):
            key = r["status"] if not r["error"] else f"{r['status']} {r['error']['code']}"
            statuses[key] = statuses.get(key, 0) + 1
    finally:
        ray.shutdown()
        shutil.rmtree(tmp, ignore_errors=True)
    half = samples[len(samples) // 2:]
    slope = 0.0
    if len(half) >= 2:
        xs, ys = [x for x, _ in half], [y for _, y in half]
        mx, my = statistics.mean(xs), statistics.mean(ys)
        slope = sum((x - mx) * (y - my) for x, y in half) / max(1e-9, sum((x - mx) ** 2
                                                                          for x in xs))
    return {"runs": runs, "statuses": statuses, "wall_s": round(wall, 1),
            "runs_per_s": round(runs / wall, 1),
            "rss_start_mb": round(start, 1), "rss_end_mb": round(samples[-1][1], 1),
            "rss_max_mb": round(max(y for _, y in samples), 1),
            "slope_kb_per_1000_runs_second_half": round(slope * 1024 * 1000, 1)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=200, help="runs of the parallel section")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--scale-runs", type=int, default=40, dest="scale_runs")
    ap.add_argument("--small-runs", type=int, default=5000, dest="small_runs")
    ap.add_argument("--only", nargs="+", choices=("parallel", "scale", "memory"))
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    home = tempfile.mkdtemp(prefix="kbhome-")  # Ray's auth token goes to ~/.ray: not the user's
    os.environ["HOME"] = home
    sections = a.only or ["parallel", "scale", "memory"]
    out = {}
    for s in sections:
        if s == "parallel":
            out[s] = parallel(a.runs, a.workers)
        elif s == "scale":
            out[s] = scale(a.scale_runs)
        else:
            out[s] = memory(a.small_runs, a.workers)
        if not a.json:
            print(f"{s}: " + ", ".join(f"{k} {v}" for k, v in out[s].items()), flush=True)
    if a.json:
        print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
