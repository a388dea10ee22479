"""Pre-planning benchmark (issue 5, the paper's pre-planning figure): planning vs waiting.

Ten planning problems in user programs — the plan-routine samples of
``samples/programs`` plus variants of the bin-picking sample — each run against
the simulated cell with pre-planning off and on, repeated. Per problem it prints
the number of invocations, the mean planning time (planner time of the plan used)
and the mean waiting time (how long the interpreter stood still at the
invocation) with and without pre-planning, and writes a bar chart of them
(``benchmarks/out/preplanning.png``).

Among the problems, as in the paper: some where pre-planning cannot help (a fresh
image before every pick: the perception result is AvailableUponExecution until the
image is taken) and one whose planning takes longer than the motion it hides behind
(the bin picking with a robot five times faster).

Then the throughput of the bin-picking sample: cycle time and picks per minute with
and without pre-planning, beside the bound set by robot motion and service time
alone (the time spent inside service calls, the robot's motions included). Last,
the event loop's latency while the planner works in a thread and in a process (why
the worker is a process).

Time scale: the simulated robot runs ``--time-scale`` times its real duration (0.2
by default), the planner at its real speed — so planning weighs five times more
against motion than on a real cell. Figures are wall-clock seconds. About ten
minutes on a two-core machine with the defaults; ``--quick`` for one repeat.

    python benchmarks/preplanning.py [--repeats 2] [--time-scale 0.1] [--quick]
"""

from __future__ import annotations

import argparse
import asyncio
import copy
import json
import statistics
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from app.runner import Run  # noqa: E402
from interpreter.compiler import compile_program  # noqa: E402
from interpreter.preplan import PlannerPool, PlanningInterpreter  # noqa: E402

PROGRAMS = ROOT / "samples" / "programs"
OUT = ROOT / "benchmarks" / "out"


class TimedInterpreter(PlanningInterpreter):
    """Also measures the time spent inside service calls and the program's own run time."""

    def __init__(self, *a: Any, **kw: Any):
        super().__init__(*a, **kw)
        self.service_s = 0.0
        self.loop_t0: float | None = None
        self.loop_s = 0.0

    async def call(self, *a: Any, **kw: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return await super().call(*a, **kw)
        finally:
            self.service_s += time.perf_counter() - t0

    async def read_builtins(self) -> None:
        await super().read_builtins()
        self.loop_t0 = time.perf_counter()

    async def run(self) -> Any:
        try:
            return await super().run()
        finally:
            if self.loop_t0 is not None:
                self.loop_s = time.perf_counter() - self.loop_t0


# -- the problems ----------------------------------------------------------------------------


def _load(name: str) -> dict:
    return json.loads((PROGRAMS / f"{name}.json").read_text())


def routine_of(p: dict, name: str) -> dict:
    """The routine called ``name`` of program ``p``."""
    return next(r for r in p["routines"] if r["name"] == name)


def rewire(r: dict, frm: str, port: str, to: str) -> None:
    """Point the edge leaving ``frm.port`` of routine ``r`` at ``to``."""
    for e in r["edges"]:
        if e["from"] == frm and e["port"] == port:
            e["to"] = to
            return
    raise KeyError(f"{r['name']}: no edge {frm}.{port}")


def limit_picks(p: dict, picks: int) -> dict:
    """bin_picking ending after ``picks`` parts."""
    p = copy.deepcopy(p)
    m = routine_of(p, "main")
    m["nodes"].append({"id": "enough", "type": "CounterBranch",
                       "params": {"counter_var": "picked", "limit": picks}})
    rewire(m, "count", "next", "enough")
    m["edges"] += [{"from": "enough", "port": "below", "to": "more"},
                   {"from": "enough", "port": "reached", "to": "done"}]
    return p


def _fresh_image(p: dict) -> dict:
    """A new image before every pick (the perception result is known only upon execution)."""
    p = copy.deepcopy(p)
    rewire(routine_of(p, "main"), "more", "true", "cap")
    return p


def _image_then_home(p: dict) -> dict:
    """A new image before every pick, then a move home (a lone MoveJoint) before the pick."""
    p = _fresh_image(p)
    m = routine_of(p, "main")
    m["nodes"].append({"id": "home", "type": "MoveJoint", "params": {
        "target": [0.0, -1.57, 1.57, -1.57, -1.57, 0.0],
        "trajectory_config": {"kind": "planned"}}, "label": "Home while the image is used"})
    rewire(m, "cap", "ok", "home")
    m["edges"].append({"from": "home", "port": "next", "to": "slot"})
    return p


def _one_image(p: dict, after: list[tuple[str, str]], invoke: str) -> dict:
    """A sample changed to pick again from the same image while it still shows objects."""
    p = copy.deepcopy(p)
    m = routine_of(p, "main")
    m["nodes"].append({"id": "more", "type": "Branch", "params": {
        "condition": 'len(camera_perception["objects"]) > 0'}})
    for frm, port in after:
        rewire(m, frm, port, "more")
    m["edges"] += [{"from": "more", "port": "true", "to": invoke},
                   {"from": "more", "port": "false", "to": "cap"}]
    p["name"] += "_one_image"
    return p


def _joint_tour() -> dict:
    """A plan-routine of three joint moves between stations, invoked twenty times."""
    qs = [[0.6, -1.2, 1.4, -1.8, -1.57, 0.0], [-0.6, -1.4, 1.2, -1.4, -1.57, 0.3],
          [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]]
    nodes = [{"id": "entry", "type": "PlanRoutineEntry"}]
    edges = []
    prev = "entry"
    for i, q in enumerate(qs):
        nid = f"m{i}"
        nodes.append({"id": nid, "type": "MoveJoint", "params": {
            "target": q, "trajectory_config": {"kind": "planned"}}})
        edges.append({"from": prev, "port": "next", "to": nid})
        prev = nid
    nodes.append({"id": "exit", "type": "RoutineExit"})
    edges.append({"from": prev, "port": "next", "to": "exit"})
    return {"format": "kilobot.program/1", "name": "joint_tour", "cell": "ur5_bin",
            "variables": {"n": 0},
            "routines": [
                {"name": "main", "kind": "routine", "nodes": [
                    {"id": "entry", "type": "RoutineEntry"},
                    {"id": "tour", "type": "RoutineInvoke", "params": {"routine": "tour"}},
                    {"id": "inc", "type": "IncreaseCounter", "params": {"counter_var": "n"}},
                    {"id": "again", "type": "CounterBranch",
                     "params": {"counter_var": "n", "limit": 20}},
                    {"id": "end", "type": "RoutineExit"}],
                 "edges": [{"from": "entry", "port": "next", "to": "tour"},
                           {"from": "tour", "port": "done", "to": "inc"},
                           {"from": "inc", "port": "next", "to": "again"},
                           {"from": "again", "port": "below", "to": "tour"},
                           {"from": "again", "port": "reached", "to": "end"}]},
                {"name": "tour", "kind": "plan", "nodes": nodes, "edges": edges}]}


@dataclass
class Problem:
    key: str
    title: str
    program: dict
    scene: str | None = None
    scale_factor: float = 1.0  # × the benchmark's time scale
    max_steps: int = 3000
    #: Inputs ready before the invocation (the goal "waiting ≤ 5 % of planning" applies
    #: when also planning < motion).
    ready_early: bool = True
    note: str = ""


def problems() -> list[Problem]:
    bp = _load("bin_picking")
    return [
        Problem("bin", "bin picking (sample), 10 parts", limit_picks(bp, 10), "bin_parts"),
        Problem("bin_fresh", "bin picking, new image per part", limit_picks(_fresh_image(bp), 6),
                "bin_parts", ready_early=False, note="AvailableUponExecution"),
        Problem("bin_home", "new image, move home, then pick", limit_picks(
            _image_then_home(bp), 6), "bin_parts", ready_early=False,
                note="picks planned during the home move"),
        Problem("bin_fast", "bin picking, robot 5x faster", limit_picks(bp, 8), "bin_parts",
                scale_factor=0.2, note="planning longer than motion"),
        Problem("tour", "joint tour, 3 planned moves", _joint_tour(), "bin_parts"),
        Problem("stations", "motion planning stations (sample)",
                _load("motion_planning_stations"), ready_early=False,
                note="new image before each invocation"),
        Problem("stations1", "motion planning stations, one image", _one_image(
            _load("motion_planning_stations"), [("count", "next")], "move")),
        Problem("dual1", "dual-use gripper, one image", _one_image(
            _load("dual_use_gripper"), [("n_plates", "next"), ("n_pegs", "next")], "pick"),
                max_steps=400),
        Problem("recovery", "planning failure recovery (sample)",
                _load("planning_failure_recovery"), max_steps=400, ready_early=False,
                note="new image before each invocation"),
        Problem("pallet", "mixed-case palletizing (sample)", _load("mixed_case_palletizing"),
                max_steps=400, ready_early=False, note="the next case arrives by conveyor"),
    ]


# -- running ---------------------------------------------------------------------------------


@dataclass
class Stats:
    planning: list[float] = field(default_factory=list)
    waiting: list[float] = field(default_factory=list)
    preplanned: list[bool] = field(default_factory=list)
    hits: int = 0
    invocations: int = 0
    failed_plans: int = 0
    motion_s: float = 0.0
    statuses: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)


async def run_once(program: Any, pool: PlannerPool, *, scene: str | None, time_scale: float,
                   preplan: bool, seed: int, max_steps: int) -> tuple[dict, TimedInterpreter]:
    r = Run(program, scene=scene, seed=seed, time_scale=time_scale, preplan=preplan,
            max_steps=max_steps, interpreter_cls=TimedInterpreter.using(pool))
    await r.start()
    res = await r.wait()
    return res, r.interpreter


def _compile(p: dict) -> Any:
    c = compile_program(p, base_dir=PROGRAMS)
    if not c.ok:
        raise SystemExit(f"{p['name']}: " + "; ".join(str(d) for d in c.errors))
    return c.program


async def bench_problems(pool: PlannerPool, probs: list[Problem], repeats: int, scale: float
                         ) -> dict[str, dict[bool, Stats]]:
    out: dict[str, dict[bool, Stats]] = {}
    for pr in probs:
        prog = _compile(pr.program)
        out[pr.key] = {False: Stats(), True: Stats()}
        for rep in range(repeats):
            for preplan in (False, True):
                res, it = await run_once(prog, pool, scene=pr.scene,
                                         time_scale=scale * pr.scale_factor, preplan=preplan,
                                         seed=rep + 1, max_steps=pr.max_steps)
                st = out[pr.key][preplan]
                st.statuses.append(res["status"])
                if res["error"]:
                    st.errors.append(f"{res['error']['code']}: {res['error']['message'][:90]}")
                st.motion_s += res["robot"]["motion_s"] * scale * pr.scale_factor
                for p in res["plans"]:
                    st.invocations += 1
                    st.planning.append(p["planning_s"])
                    st.waiting.append(p["waiting_s"])
                    st.preplanned.append(bool(p["preplanned"]))
                    st.hits += bool(p["hit"])
                    st.failed_plans += p["result"] != "ok"
        on = out[pr.key][True]
        print(f"  {pr.key:9s} done: {on.invocations // max(repeats, 1)} invocation(s) per run, "
              f"{on.hits} hit(s); status {sorted(set(on.statuses))}", flush=True)
    return out


def _mean(xs: list[float]) -> float:
    return statistics.fmean(xs) if xs else float("nan")


def report(probs: list[Problem], data: dict[str, dict[bool, Stats]], repeats: int) -> list[dict]:
    rows = []
    print()
    print(f"{'problem':38s} {'inv':>4s} {'plan off':>9s} {'wait off':>9s} {'plan on':>9s} "
          f"{'wait on':>9s} {'hits':>5s} {'motion/inv':>10s}  note")
    for pr in probs:
        off, on = data[pr.key][False], data[pr.key][True]
        n = on.invocations // max(repeats, 1)
        motion_per_inv = on.motion_s / on.invocations if on.invocations else float("nan")
        row = {"key": pr.key, "title": pr.title, "invocations": n,
               "planning_off": _mean(off.planning), "waiting_off": _mean(off.waiting),
               "planning_on": _mean(on.planning), "waiting_on": _mean(on.waiting),
               "hit_rate": on.hits / on.invocations if on.invocations else 0.0,
               "motion_per_invocation": motion_per_inv, "ready_early": pr.ready_early,
               "failed_plans": on.failed_plans, "errors": sorted(set(on.errors)),
               "ahead": [(pl, w) for pl, w, pre in zip(on.planning, on.waiting, on.preplanned,
                                                       strict=True)
                         if pre and pl < motion_per_inv]}
        rows.append(row)
        print(f"{pr.title:38s} {n:4d} {row['planning_off']:9.3f} {row['waiting_off']:9.3f} "
              f"{row['planning_on']:9.3f} {row['waiting_on']:9.3f} {row['hit_rate']:5.0%} "
              f"{motion_per_inv:10.3f}  {pr.note}")
    print("(seconds; means over every invocation of every run; 'motion/inv': robot motion "
          "wall time per invocation)")
    for r in rows:
        for e in r["errors"]:
            print(f"  note: {r['key']}: run ended with {e}")
    print()
    print("goal: waiting <= 5 % of planning where inputs are ready early and planning < motion")
    print("  (all invocations; then only those planned ahead whose planning was shorter than "
          "the motion per invocation)")
    for r in rows:
        if not (r["ready_early"] and r["planning_on"] < r["motion_per_invocation"]):
            continue
        ratio = r["waiting_on"] / r["planning_on"] if r["planning_on"] > 0 else float("nan")
        ah = r["ahead"]
        pa = sum(pl for pl, _ in ah)
        ra = sum(w for _, w in ah) / pa if pa > 0 else float("nan")
        print(f"  {r['title']:38s} all: {ratio:6.1%} {'met' if ratio <= 0.05 else 'NOT met':7s}"
              f"  planned ahead ({len(ah)}): {ra:6.1%} {'met' if ra <= 0.05 else 'NOT met'}")
    return rows


def chart(rows: list[dict], path: Path, scale: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    x = np.arange(len(rows))
    w = 0.27
    fig, ax = plt.subplots(figsize=(11, 5.2))
    ax.bar(x - w, [r["planning_on"] for r in rows], w, label="planning time", color="#4472c4")
    ax.bar(x, [r["waiting_on"] for r in rows], w, label="waiting time, pre-planning on",
           color="#ed7d31")
    ax.bar(x + w, [r["waiting_off"] for r in rows], w, label="waiting time, pre-planning off",
           color="#a5a5a5")
    ax.set_xticks(x, [f"{i + 1}. {r['title']}" for i, r in enumerate(rows)], rotation=30,
                  ha="right", fontsize=8)
    ax.set_ylabel("seconds per invocation (mean)")
    ax.set_title(f"Planning vs waiting per plan-routine invocation (robot time scale {scale:g})")
    ax.legend()
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


async def throughput(pool: PlannerPool, scale: float, seed: int = 1) -> dict:
    prog = _compile(_load("bin_picking"))
    out = {}
    for preplan in (False, True):
        res, it = await run_once(prog, pool, scene="bin_parts", time_scale=scale,
                                 preplan=preplan, seed=seed, max_steps=5000)
        picks = res["objects"]["placed"]
        out[preplan] = {"picks": picks, "loop_s": it.loop_s, "service_s": it.service_s,
                        "status": res["status"],
                        "waiting_s": sum(p["waiting_s"] for p in res["plans"])}
    print()
    print(f"bin picking sample, {out[True]['picks']} parts, robot time scale {scale:g}:")
    b = out[True]
    bound_cycle = b["service_s"] / b["picks"] if b["picks"] else float("nan")
    for preplan in (False, True):
        o = out[preplan]
        cyc = o["loop_s"] / o["picks"] if o["picks"] else float("nan")
        print(f"  pre-planning {'on ' if preplan else 'off'}: cycle {cyc:6.3f} s, "
              f"{60 / cyc:6.1f} picks/min, waiting {o['waiting_s']:6.2f} s in all, "
              f"{(o['service_s'] / o['loop_s']):6.1%} of the bound ({o['status']})")
    print(f"  bound (robot motion + service time alone): cycle {bound_cycle:6.3f} s, "
          f"{60 / bound_cycle:6.1f} picks/min")
    print(f"  in robot time (÷ time scale): cycle with pre-planning "
          f"{b['loop_s'] / b['picks'] / scale:6.2f} s, bound {bound_cycle / scale:6.2f} s")
    print("  goal: throughput with pre-planning >= 97 % of the bound: "
          f"{'met' if b['service_s'] / b['loop_s'] >= 0.97 else 'NOT met'}")
    return out


async def loop_latency(seconds: float = 3.0) -> None:
    """Event-loop latency (lateness of a 2 ms sleep) while planning bin picks back to back."""
    import numpy as np

    from app.sim.scene import load_scene
    from app.sim.world import World
    from planner import actions as A
    from planner.cell import load_cell
    from planner.solve import PlanState

    cell = load_cell("ur5_bin")
    world = World(cell, load_scene("bin_parts"), seed=0)
    state = PlanState(jps=np.asarray(cell.robot.home),
                      perception={"camera": world.capture().model_dump(mode="json")})
    acts = [A.MoveToPick("pick", srv_id="camera"),
            A.RelativeMove("lift", offset={"position": [0, 0, 0.1]}, frame="world")]

    async def measure(pool: PlannerPool | None) -> tuple[list[float], int]:
        lat: list[float] = []
        done = asyncio.Event()

        async def tick() -> None:
            while not done.is_set():
                t = time.perf_counter()
                await asyncio.sleep(0.002)
                lat.append(time.perf_counter() - t - 0.002)

        task = asyncio.create_task(tick())
        n = 0
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            if pool is None:
                await asyncio.sleep(0.05)
            else:
                await pool.solve(cell, state, acts)
                n += 1
        done.set()
        await task
        return sorted(lat), n

    print()
    print(f"event-loop latency while planning (2 ms sleeps, {seconds:g} s each):")
    idle, _ = await measure(None)
    rows = [("idle", idle, 0)]
    for mode in ("thread", "process"):
        pool = PlannerPool(mode)
        try:
            await pool.warm(cell)
            lat, n = await measure(pool)
        finally:
            pool.close()
        rows.append((f"planner in a {mode}", lat, n))
    for name, lat, n in rows:
        if not lat:
            continue
        p50, p95, p99 = (lat[min(len(lat) - 1, int(f * len(lat)))] * 1e3
                         for f in (0.5, 0.95, 0.99))
        print(f"  {name:20s} p50 {p50:6.2f} ms  p95 {p95:6.2f} ms  p99 {p99:7.2f} ms "
              f" max {lat[-1] * 1e3:7.2f} ms" + (f"  ({n} plans)" if n else ""))


async def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=2, help="runs per problem and mode")
    ap.add_argument("--time-scale", type=float, default=0.2, dest="scale",
                    help="wall seconds per simulated robot second")
    ap.add_argument("--throughput-scale", type=float, default=0.4, dest="tscale",
                    help="time scale of the throughput runs")
    ap.add_argument("--only", nargs="*", help="problem keys to run")
    ap.add_argument("--quick", action="store_true", help="one repeat, no latency section")
    ap.add_argument("--chart", type=Path, default=OUT / "preplanning.png")
    args = ap.parse_args(argv)
    repeats = 1 if args.quick else args.repeats
    probs = [p for p in problems() if not args.only or p.key in args.only]
    pool = PlannerPool("process")
    t0 = time.perf_counter()
    try:
        print(f"{len(probs)} problems × {repeats} repeat(s) × pre-planning off/on, "
              f"robot time scale {args.scale:g}", flush=True)
        data = await bench_problems(pool, probs, repeats, args.scale)
        rows = report(probs, data, repeats)
        chart(rows, args.chart, args.scale)
        print(f"chart: {args.chart.relative_to(ROOT) if args.chart.is_relative_to(ROOT) else args.chart}")
        await throughput(pool, args.tscale)
    finally:
        pool.close()
    if not args.quick:
        await loop_latency()
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(asyncio.run(main(sys.argv[1:])))
