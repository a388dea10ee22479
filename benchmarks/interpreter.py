"""Interpreter benchmark: plain variable nodes per second, and compile time of 1,000 nodes.

    python benchmarks/interpreter.py [--iterations N]

Wall and CPU (process) time are both printed: on a shared machine the CPU figure
is the steadier one. Targets (issue 3): at least 100,000 nodes per second interpreted (no subscriber),
and a 1,000-node program compiled in under 50 ms. Prints the figures, also with
one event subscriber attached.
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from interpreter.compiler import compile_program  # noqa: E402
from interpreter.interpreter import Interpreter  # noqa: E402


def loop_program(iterations: int) -> dict:
    """A counter loop of plain variable nodes: increase, set, branch."""
    return {
        "format": "kilobot.program/1", "name": "bench_loop", "cell": "ur5_bin",
        "variables": {"i": 0, "x": 0, "n": iterations},
        "routines": [{"name": "main", "nodes": [
            {"id": "entry", "type": "RoutineEntry"},
            {"id": "inc", "type": "IncreaseCounter", "params": {"counter_var": "i"}},
            {"id": "set", "type": "SetVariable", "params": {"var": "x", "value": "x + i * 2"}},
            {"id": "loop", "type": "CounterBranch", "params": {"counter_var": "i", "limit": "n"}},
            {"id": "end", "type": "RoutineExit"},
        ], "edges": [
            {"from": "entry", "port": "next", "to": "inc"},
            {"from": "inc", "port": "next", "to": "set"},
            {"from": "set", "port": "next", "to": "loop"},
            {"from": "loop", "port": "below", "to": "inc"},
            {"from": "loop", "port": "reached", "to": "end"},
        ]}],
    }


def chain_program(n: int) -> dict:
    """A straight chain of ``n`` nodes (SetVariable, Branch and Log mixed)."""
    nodes = [{"id": "entry", "type": "RoutineEntry"}]
    edges = []
    prev, port = "entry", "next"
    for i in range(n - 2):
        nid = f"n{i}"
        if i % 3 == 0:
            nodes.append({"id": nid, "type": "SetVariable",
                          "params": {"var": f"v{i % 50}", "value": f"{i} + x * 2"}})
            edges.append({"from": prev, "port": port, "to": nid})
            prev, port = nid, "next"
        elif i % 3 == 1:
            nodes.append({"id": nid, "type": "IncreaseCounter", "params": {"counter_var": "x"}})
            edges.append({"from": prev, "port": port, "to": nid})
            prev, port = nid, "next"
        else:
            nodes.append({"id": nid, "type": "Log", "params": {"message": "x is {x}"}})
            edges.append({"from": prev, "port": port, "to": nid})
            prev, port = nid, "next"
    nodes.append({"id": "end", "type": "RoutineExit"})
    edges.append({"from": prev, "port": port, "to": "end"})
    return {"format": "kilobot.program/1", "name": "bench_chain", "cell": "ur5_bin",
            "variables": {"x": 0}, "routines": [{"name": "main", "nodes": nodes, "edges": edges}]}


async def _run(program, subscribe: bool) -> tuple[int, float]:
    it = Interpreter(program)
    if subscribe:
        q = it.bus.subscribe(maxsize=1000)
    t0 = time.perf_counter()
    out = await it.run()
    dt = time.perf_counter() - t0
    assert out.status == "finished", out
    if subscribe:
        assert q.dropped > 0 or q.qsize() > 0
    return out.steps, dt


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=100_000, help="loop iterations")
    ap.add_argument("--repeats", type=int, default=5, help="repetitions (median reported)")
    args = ap.parse_args(argv)

    res = compile_program(loop_program(args.iterations))
    assert res.ok, res.diagnostics
    for subscribe in (False, True):
        rates, cpu_rates = [], []
        steps = 0
        for _ in range(args.repeats):
            c0 = time.process_time()
            steps, dt = asyncio.run(_run(res.program, subscribe))
            rates.append(steps / dt)
            cpu_rates.append(steps / max(time.process_time() - c0, 1e-9))
        label = "with one subscriber" if subscribe else "no subscriber"
        print(f"interpreter: {statistics.median(rates):,.0f} nodes/s wall, "
              f"{statistics.median(cpu_rates):,.0f} nodes/s CPU ({label}; "
              f"{steps:,} backend nodes per run, median of {args.repeats})")

    chain = chain_program(1000)
    compile_program(chain)  # warm caches (cell file, registry)
    times, cpu = [], []
    for _ in range(max(args.repeats, 5)):
        t0, c0 = time.perf_counter(), time.process_time()
        r = compile_program(chain)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        assert r.ok, r.diagnostics[:3]
    print(f"compiler: {statistics.median(times) * 1000:.1f} ms wall, "
          f"{statistics.median(cpu) * 1000:.1f} ms CPU for a 1,000-node program "
          f"(median of {len(times)}; {r.program.node_count()} backend nodes)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
