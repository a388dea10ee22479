"""IDE server speed: API round trips and a run's event stream over the WebSocket.

Starts a real ``kilobot serve`` (no 3D view) on a free loopback port with a
temporary workspace, then measures, as a browser would see them:

* round-trip time of ``GET /api/catalog``, ``POST /api/compile`` (bin_picking)
  and ``PUT /api/programs/{name}`` (an atomic save with history), medians;
* a run of a tight counter loop at time scale 0: events per second delivered
  over ``WS /api/runs/{id}/events``, and how far the last event arrived after
  the run ended (stream lag).

    .venv/bin/python benchmarks/server.py [--quick]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import statistics
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "tests" / "reliability")]


def counter(loops: int) -> dict:
    """A program that counts to ``loops`` (3 nodes per iteration)."""
    return {
        "format": "kilobot.program/1", "name": "bench", "cell": "ur5_bin", "variables": {"i": 0},
        "routines": [{"name": "main", "kind": "routine", "nodes": [
            {"id": "entry", "type": "RoutineEntry"},
            {"id": "inc", "type": "IncreaseCounter", "params": {"counter_var": "i"}},
            {"id": "check", "type": "Branch", "params": {"condition": f"i < {loops}"}},
            {"id": "end", "type": "RoutineExit"}],
            "edges": [{"from": "entry", "port": "next", "to": "inc"},
                      {"from": "inc", "port": "next", "to": "check"},
                      {"from": "check", "port": "true", "to": "inc"},
                      {"from": "check", "port": "false", "to": "end"}]}],
    }


def call(url: str, method: str = "GET", body=None):
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(url, data=data, method=method,
                                 headers={"content-type": "application/json"})
    with urllib.request.urlopen(req, timeout=60) as r:
        return json.loads(r.read() or b"null")


def median_ms(fn, n: int) -> float:
    times = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t) * 1e3)
    return statistics.median(times)


async def stream(base: str, loops: int) -> dict:
    from websockets.asyncio.client import connect

    info = call(base + "api/runs", "POST", {"program": counter(loops), "time_scale": 0})
    rid = info["run_id"]
    t0 = time.perf_counter()
    n = 0
    async with connect(base.replace("http", "ws") + f"api/runs/{rid}/events",
                       max_size=None) as ws:
        async for raw in ws:
            msg = json.loads(raw)
            if msg.get("type") == "stream_end":
                break
            n += 1
    t_last = time.perf_counter() - t0
    result = call(base + f"api/runs/{rid}/result")
    return {"events": n, "received_s": t_last, "run_wall_s": result["wall_s"],
            "steps": result["steps"]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions, shorter run")
    args = ap.parse_args()
    reps, loops = (10, 500) if args.quick else (40, 3000)
    from rel_helpers import served  # the suite's way of starting a real server

    with tempfile.TemporaryDirectory(prefix="kilobot-bench-") as ws, \
            served(Path(ws), "--no-3d") as (_, url):
        base = url + "/"
        sample = json.loads((ROOT / "samples" / "programs" / "bin_picking.json").read_text())
        call(base + "api/compile", "POST", sample)  # warm the caches
        rev = [0]

        def save():
            rev[0] = call(base + "api/programs/bench", "PUT",
                          {"program": sample, "revision": rev[0]})["revision"]

        print(f"GET /api/catalog          median {median_ms(lambda: call(base + 'api/catalog'), reps):7.2f} ms")
        print(f"POST /api/compile (bin)   median "
              f"{median_ms(lambda: call(base + 'api/compile', 'POST', sample), reps):7.2f} ms")
        print(f"PUT /api/programs (save)  median {median_ms(save, reps):7.2f} ms")
        r = asyncio.run(stream(base, loops))
        rate = r["events"] / r["received_s"] if r["received_s"] > 0 else float("nan")
        print(f"run stream: {r['events']} events for {r['steps']} steps in "
              f"{r['received_s']:.2f} s = {rate:,.0f} events/s over the WebSocket "
              f"(the run itself: {r['run_wall_s']:.2f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
