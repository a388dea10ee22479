"""Running a shipped sample program headless and reading its outcome from the simulated world."""

from __future__ import annotations

import asyncio
import copy
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from app.runner import Run
from app.sim import load_scene
from app.sim.world import World, half_extents_world
from interpreter.compiler import compile_program
from interpreter.preplan import PlannerPool, PlanningInterpreter
from planner.cell import samples_dir
from planner.spheres import fit_shape

#: Safety stop of one planner call in these tests (a loaded CI machine is slow; the search
#: itself is bounded by candidate limits, not by the clock).
TIME_BUDGET_S = 60.0


def load_program(name: str) -> dict:
    """The JSON of ``samples/programs/<name>.json``."""
    return json.loads((samples_dir() / "programs" / f"{name}.json").read_text())


def node(program: dict, routine: str, node_id: str) -> dict:
    """The node ``node_id`` of ``routine`` in a program's JSON (to change a parameter)."""
    r = next(r for r in program["routines"] if r["name"] == routine)
    return next(n for n in r["nodes"] if n["id"] == node_id)


def warm_sphere_cache(scene: str) -> None:
    """Fit (and cache on disk) the sphere models of a scene's object types up front.

    The planner fits a held object's spheres the first time it attaches one; on a cold
    cache that takes seconds per type and would count against the plan's time budget.
    """
    for t in load_scene(scene).object_types:
        fit_shape(t.name, 0, t.shape, np.eye(4))


@dataclass
class Outcome:
    """What a sample run produced."""

    result: dict
    world: World
    events: list[dict]
    #: Every plan used, in order: ``[(routine, [(node id, StepPlan), ...]), ...]``.
    plans: list[tuple[str, list[tuple[str, Any]]]] = field(default_factory=list)
    #: Trajectories sent to the robot: ``[{"node", "routine", "trajectory"}]``.
    executed: list[dict] = field(default_factory=list)
    #: Digital output calls the robot received: ``[(port, value, attached, released)]``.
    outputs: list[tuple[int, bool, list[str], list[str]]] = field(default_factory=list)

    def events_of(self, kind: str) -> list[dict]:
        """The events of one type, in order."""
        return [e for e in self.events if e["type"] == kind]


class _Recorder(PlanningInterpreter):
    """The planning interpreter, recording every plan it uses (for the checks only)."""

    used: list

    async def invoke_plan_routine(self, node):
        port = await super().invoke_plan_routine(node)
        cur = self.planning.cursor
        if port is None and cur is not None:
            self.used.append((cur.plan.routine, [(bn.source, s) for bn, s in cur.plan.pairs]))
        return port


def run_sample(program: dict | str, *, preplan: bool, scene: str | None = None,
               pool: PlannerPool | None = None, seed: int = 0,
               max_steps: int = 20_000, faults: list | None = None) -> Outcome:
    """Run a sample program as fast as possible (``time_scale`` 0) against the simulation."""
    prog = load_program(program) if isinstance(program, str) else copy.deepcopy(program)
    compiled = compile_program(prog)
    assert compiled.ok, [str(d) for d in compiled.diagnostics]
    used: list = []
    outputs: list = []
    runs: list[Run] = []

    def record_outputs(world: World) -> None:
        """Wrap the world's output switch (once), to see what each switch holds and lets go."""
        if getattr(world.set_output, "recording", False):
            return
        orig = world.set_output

        def set_output(port: int, value: bool) -> dict:
            r = orig(port, value)
            outputs.append((port, bool(value), list(r["attached"]), list(r["released"])))
            return r

        set_output.recording = True  # type: ignore[attr-defined]
        world.set_output = set_output  # type: ignore[method-assign]

    class Recorder(_Recorder):
        def __init__(self, *a, **kw):
            super().__init__(*a, **{"pool": pool, "time_budget_s": TIME_BUDGET_S, "seed": seed,
                                    **kw})
            self.used = used
            # made once the simulation is up, before the first node: no switch is missed
            record_outputs(runs[0].world)

    async def main() -> Outcome:
        run = Run(compiled.program, scene=scene, time_scale=0.0, preplan=preplan,
                  max_steps=max_steps, interpreter_cls=Recorder, faults=faults)
        runs.append(run)
        q = run.subscribe(maxsize=1_000_000)
        await run.start()
        result = await run.wait()
        world = run.world
        events = []
        while not q.empty():
            e = q.get_nowait()
            events.append(e if isinstance(e, dict) else e.model_dump(mode="json"))
        executed = list(run.interpreter.planning.executed) if run.interpreter else []
        return Outcome(result, world, events, used, executed, outputs)

    return asyncio.run(main())


# -- geometry of the outcome ------------------------------------------------------------------


def aabb(world: World, obj) -> tuple[np.ndarray, np.ndarray]:
    """World-axis bounding box ``(lo, hi)`` of a free object."""
    e = half_extents_world(obj.type.shape, obj.T[:3, :3])
    return obj.T[:3, 3] - e, obj.T[:3, 3] + e


def pallet_report(world: World, pallet: str = "pallet", tol: float = 1e-3) -> dict:
    """Overlaps, support and volume use of the boxes standing on a pallet.

    ``overlaps``: pairs of boxes whose volumes intersect by more than ``tol`` along every
    axis; ``support``: per box, the fraction of its footprint resting on the pallet or on
    boxes whose top is at its bottom; ``utilisation``: box volume / (pallet footprint ×
    stack height); ``bounding_utilisation``: box volume / volume of the stack's bounding box.
    """
    p = next(p for p in world.cell.pallets if p.name == pallet)
    top = p.pose.position[2]
    boxes = {o.id: aabb(world, o) for o in world.pallet_objects(pallet)}
    ids = sorted(boxes)
    overlaps = []
    for i, a in enumerate(ids):
        for b in ids[i + 1:]:
            (alo, ahi), (blo, bhi) = boxes[a], boxes[b]
            if np.all(np.minimum(ahi, bhi) - np.maximum(alo, blo) > tol):
                overlaps.append((a, b))
    support = {}
    for a in ids:
        lo, hi = boxes[a]
        area = (hi[0] - lo[0]) * (hi[1] - lo[1])
        if lo[2] - top < 0.005:
            support[a] = 1.0
            continue
        s = 0.0
        for b in ids:
            blo, bhi = boxes[b]
            if b != a and abs(bhi[2] - lo[2]) < 0.005:
                dx = min(hi[0], bhi[0]) - max(lo[0], blo[0])
                dy = min(hi[1], bhi[1]) - max(lo[1], blo[1])
                if dx > 0 and dy > 0:
                    s += dx * dy
        support[a] = s / area
    vol = sum(float(np.prod(hi - lo)) for lo, hi in boxes.values())
    if not boxes:
        return {"boxes": [], "overlaps": [], "support": {}, "utilisation": 0.0,
                "bounding_utilisation": 0.0, "height": 0.0}
    los = np.array([lo for lo, _ in boxes.values()])
    his = np.array([hi for _, hi in boxes.values()])
    height = float(his[:, 2].max() - top)
    bbox = float(np.prod(his.max(0) - los.min(0)))
    return {"boxes": ids, "overlaps": overlaps, "support": support,
            "utilisation": vol / (p.size[0] * p.size[1] * height),
            "bounding_utilisation": vol / bbox, "height": height}


def here() -> Path:
    """This folder."""
    return Path(__file__).parent
