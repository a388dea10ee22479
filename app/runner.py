"""Running a program: :class:`Run`, used by ``kilobot run`` and by the HTTP server alike.

A run starts the simulated services of the program's cell (``app.sim``) — or
uses services it is given — connects a service registry, runs the interpreter
and builds the run result of docs/language.md §8::

    run = Run(compiled, scene="bin_parts", seed=1, time_scale=0.0)
    events = run.subscribe()
    await run.start()
    result = await run.wait()      # {"status": ..., "error": ..., "steps": ..., ...}
"""

from __future__ import annotations

import asyncio
import secrets
import time
from typing import Any

from interpreter.backend import BackendProgram
from interpreter.events import EventBus, EventQueue, RunEnded, RunError
from interpreter.faults import Faults, FaultSpec
from interpreter.interpreter import Interpreter, Outcome


class RunStateError(RuntimeError):
    """A Run method called in a state where it makes no sense (e.g. start twice)."""


class Run:
    """One run of a compiled program against simulated (or given) services."""

    def __init__(self, program: BackendProgram, *, scene: Any = None, seed: int | None = 0,
                 time_scale: float = 1.0, preplan: bool = True, max_steps: int | None = None,
                 run_id: str | None = None, services: Any = None,
                 interpreter_cls: type[Interpreter] | None = None, planner_pool: Any = None,
                 workspace: Any = None, faults: list[Any] | None = None,
                 breakpoints: list[str] | None = None):
        r"""``scene``: a name, path or :class:`app.sim.Scene` (None: the first scene that
        serves the program's cell, :func:`app.sim.default_scene`).

        ``services``: a connected registry to use instead of starting the simulation.
        ``interpreter_cls``: the interpreter to run (a planning interpreter subclasses
        :class:`Interpreter`; it finds ``preplan`` as its attribute, and its ``plans``
        list becomes the result's ``plans``). None: the planning interpreter for
        programs with plan-routines (when it is installed), else :class:`Interpreter`.
        ``planner_pool``: an :class:`interpreter.preplan.PlannerPool` shared between runs
        (the server keeps one, so a run does not build its planner first); None: the
        run makes its own. ``workspace``: the workspace whose ``scenes/`` a scene name is
        also looked up in (None: :func:`planner.cell.default_workspace`). ``faults``:
        :class:`interpreter.faults.FaultSpec`\ s (or their JSON) to inject; a fault naming
        no node of the program raises :class:`interpreter.faults.FaultError`.
        ``breakpoints``: node ids (or ``routine/node``) the run pauses before.
        """
        if time_scale < 0:
            raise ValueError("time_scale must be >= 0")
        if max_steps is not None and max_steps < 1:
            raise ValueError("max_steps must be >= 1")
        self.program = program
        self.scene = scene
        self.workspace = workspace
        self.seed = seed
        self.time_scale = time_scale
        self.preplan = preplan
        self.max_steps = max_steps
        specs = [f if isinstance(f, FaultSpec) else FaultSpec.model_validate(f)
                 for f in faults or []]
        self.faults = Faults(specs, program) if specs else None
        self.breakpoints = list(breakpoints or [])
        self.id = run_id or secrets.token_hex(6)
        self.bus = EventBus(self.id)
        self._given_services = services
        self._interpreter_cls = interpreter_cls or _default_interpreter(program, planner_pool)
        self._sim: Any = None
        self._stopped_sim: Any = None  # a stopped simulation, until release() frees it
        self._world: Any = None  # kept after the services stop, until release()
        self._registry: Any = None
        self.interpreter: Interpreter | None = None
        self._task: asyncio.Task | None = None
        self._result: dict[str, Any] | None = None
        self._stop_requested = False
        self._began = False  # _main has taken its first step
        self._pause_requested = False
        self._t0 = 0.0

    # -- state ---------------------------------------------------------------------------

    @property
    def status(self) -> str:
        """``created``, ``running``, ``paused``, or the final status."""
        if self._result is not None:
            return self._result["status"]
        if self._task is None:
            return "created"
        if self.interpreter is not None and self.interpreter.paused:
            return "paused"
        return "running"

    @property
    def result(self) -> dict[str, Any] | None:
        """The run result once ended, else None."""
        return self._result

    @property
    def world(self) -> Any:
        """The simulated world (None when services were given, or once released)."""
        return self._sim.world if self._sim is not None else self._world

    @property
    def variables(self) -> dict[str, Any]:
        """The live variable map (empty before start)."""
        return self.interpreter.vars if self.interpreter is not None else {}

    # -- control -------------------------------------------------------------------------

    def subscribe(self, maxsize: int = 10_000) -> EventQueue:
        """A queue of this run's events (bounded; drops the oldest when the reader lags)."""
        return self.bus.subscribe(maxsize)

    def unsubscribe(self, q: EventQueue) -> None:
        """Stop delivering events to ``q``."""
        self.bus.unsubscribe(q)

    async def start(self) -> None:
        """Start the run in the background (services, then the interpreter)."""
        if self._task is not None:
            raise RunStateError("the run was already started")
        self._t0 = time.monotonic()
        self._task = asyncio.create_task(self._main(), name=f"run-{self.id}")

    def pause(self) -> None:
        """Pause before the next node (before the first one when called before start)."""
        self._pause_requested = True
        if self.interpreter is not None:
            self.interpreter.pause()

    def resume(self) -> None:
        """Continue a paused run."""
        self._pause_requested = False
        if self.interpreter is not None:
            self.interpreter.resume()

    def step(self) -> None:
        """Run one node, then stay paused."""
        if self.interpreter is not None:
            self.interpreter.step()

    def stop(self) -> None:
        """End the run as ``stopped`` (promptly, also during a Wait or a service call)."""
        self._stop_requested = True
        if self.interpreter is not None:
            self.interpreter.stop()
        elif self._began and self._task is not None and not self._task.done():
            self._task.cancel()  # interrupts starting the services
        # (a task not yet begun sees the request first thing: cancelled before its first
        # step, it would end without a result)

    async def wait(self) -> dict[str, Any]:
        """Wait for the end; returns the run result."""
        if self._task is None:
            raise RunStateError("the run was not started")
        await asyncio.shield(self._task)
        assert self._result is not None
        return self._result

    def release(self) -> None:
        """Drop what only a live run needs — world, interpreter, subscribers — and keep the
        result (the server calls this when a run has ended; a finished run's world is then
        freed at once, not at the next full garbage collection)."""
        if self._task is not None and not self._task.done():
            raise RunStateError("the run is still going")
        if self._stopped_sim is not None:
            _detach(self._stopped_sim)
            self._stopped_sim = None
        self._world = None
        self.interpreter = None
        self._given_services = None
        self.bus.unsubscribe_all()

    # -- the run -------------------------------------------------------------------------

    async def _services(self) -> Any:
        if self._given_services is not None:
            return self._given_services
        from app.sim import default_scene, load_scene, start_sim

        cell = self.program.cell
        scene = self.scene
        if isinstance(scene, str):  # files read and checked: off the event loop
            scene = await asyncio.to_thread(load_scene, scene, self.workspace)
        elif scene is None:
            scene = await asyncio.to_thread(default_scene, cell, self.workspace)
        self._sim = await start_sim(cell, scene, seed=self.seed, time_scale=self.time_scale)
        self._registry = await self._sim.registry()
        return self._registry

    async def _main(self) -> None:
        self._began = True
        if self._stop_requested:
            self._finish(Outcome("stopped", None, 0, 0.0, {}), emit=True)
            return
        try:
            try:
                services = await self._services()
            except asyncio.CancelledError:
                raise
            except Exception as e:  # noqa: BLE001 - reported in the result
                err = RunError(code="E_SERVICE", message=f"cannot start the services: {e}")
                self._finish(Outcome("failed", err, 0, 0.0, {}), emit=True)
                return
            self.interpreter = self._interpreter_cls(
                self.program, services, run_id=self.id, bus=self.bus, max_steps=self.max_steps,
                time_scale=self.time_scale, faults=self.faults, breakpoints=self.breakpoints)
            self.interpreter.preplan = self.preplan
            if self._sim is not None:
                self.interpreter.on_drop = self._sim.world.lose_held
            problem = self._fault_problem()
            if problem is not None:
                err = RunError(code="E_FAULT", message=problem)
                self._finish(Outcome("failed", err, 0, 0.0, {}), emit=True)
                return
            if self._pause_requested:
                self.interpreter.pause()
            if self._stop_requested:
                self.interpreter.stop()
            outcome = await self.interpreter.run()  # emits run_ended itself
            self._finish(outcome)
        except asyncio.CancelledError:
            self._finish(Outcome("stopped", None, 0, 0.0, {}), emit=True)
        except Exception as e:  # noqa: BLE001 - a fault of the runner still ends the run
            steps = self.interpreter.steps if self.interpreter is not None else 0
            err = RunError(code="E_INTERNAL", message=f"runner fault: {type(e).__name__}: {e}")
            self._finish(Outcome("failed", err, steps, 0.0, {}), emit=True)
        finally:
            if self._sim is not None:
                try:
                    await self._sim.stop()
                except Exception:  # noqa: BLE001 - the result is already recorded
                    pass
                else:  # stopped: nothing of it runs any more; release() breaks its cycles
                    self._stopped_sim = self._sim
                self._world = self._sim.world
                self._sim = self._registry = None

    def _fault_problem(self) -> str | None:
        """Why the faults asked for cannot be injected into this run (None: they can)."""
        if self.faults is None:
            return None
        ids = set(self._sim.service_ids()) if self._sim is not None else None
        for i, spec in enumerate(self.faults.specs):
            if spec.kind == "drop" and self._sim is None:
                return f"faults[{i}]: a `drop` fault needs the simulated cell"
            if ids is not None and spec.service is not None and spec.service not in ids:
                return (f"faults[{i}]: the cell has no service {spec.service!r} (it has "
                        f"{', '.join(sorted(ids))})")
        return None

    def set_breakpoints(self, nodes: list[str]) -> None:
        """Pause before any of ``nodes`` from now on (an empty list clears them)."""
        self.breakpoints = list(nodes)
        if self.interpreter is not None:
            self.interpreter.set_breakpoints(nodes)

    def _finish(self, o: Outcome, emit: bool = False) -> None:
        if emit:
            self.bus.emit(RunEnded, status=o.status, error=o.error.model_dump() if o.error else None)
        objects = {"picked": 0, "placed": 0}
        if self.interpreter is not None:
            objects["placed"] = getattr(self.interpreter, "placed_count",
                                        len(self.interpreter.vars.get("placed_objects") or []))
            objects["picked"] = getattr(self.interpreter, "picked_count", objects["placed"])
        self._result = {
            "status": o.status,
            "error": o.error.model_dump() if o.error else None,
            "steps": o.steps,
            "wall_s": round(time.monotonic() - self._t0, 6),
            "plans": list(getattr(self.interpreter, "plans", None) or []),
            "robot": {"motion_s": round(o.robot.get("motion_s", 0.0), 6),
                      "trajectories": o.robot.get("trajectories", 0)},
            "objects": objects,
            "variables": o.variables,
            # what a stop or failure drove to the cell's safe state (planner/cell.py)
            "safe_state": list(o.safe_state),
            "faults": self.faults.summary() if self.faults is not None else [],
            "exception_paths": self._exception_paths(),
        }

    def _exception_paths(self) -> dict[str, list[dict[str, Any]]]:
        """Every exception port of the program, split by whether this run took it."""
        taken = self.interpreter.exceptions_taken if self.interpreter is not None else {}
        out: dict[str, list[dict[str, Any]]] = {"taken": [], "untaken": []}
        for routine, node, port in self.program.exception_ports():
            times = taken.get((routine, node, port), 0)
            entry = {"routine": routine, "node": node, "port": port}
            if times:
                out["taken"].append({**entry, "times": times})
            else:
                out["untaken"].append(entry)
        return out


def _detach(sim: Any) -> None:
    """Break the reference cycles of a stopped simulation that hold its world.

    The services' method tables hold bound methods of the services, the services the
    world, and the websockets server (itself cyclic) the service host: left as they are,
    a run's world (some 50 MB: the robot's models, the scene's objects) would stay until
    the next full garbage collection. Emptied here, only small cyclic objects wait for
    it. The world object itself is left intact (``Run.world`` until :meth:`Run.release`).
    """
    services = dict(getattr(sim, "services", None) or {})
    for svc in services.values():
        svc.__dict__.clear()
    host = getattr(sim, "host", None)
    if host is not None:
        host.__dict__.clear()
    sim.services = {}


def _default_interpreter(program: BackendProgram, pool: Any = None) -> type[Interpreter]:
    if not any(r.kind == "plan" for r in program.routines.values()):
        return Interpreter
    try:
        from interpreter.preplan import PlanningInterpreter
    except ImportError:
        return Interpreter
    return PlanningInterpreter if pool is None else PlanningInterpreter.using(pool)


async def run_program(program: BackendProgram, **options: Any) -> dict[str, Any]:
    """Run ``program`` to its end with :class:`Run` options; returns the run result."""
    run = Run(program, **options)
    await run.start()
    return await run.wait()
