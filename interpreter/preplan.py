"""The pre-planning interpreter (docs/language.md §6, paper §5.2).

:class:`PlanningInterpreter` plans every plan-routine invocation
(:mod:`interpreter.planning`) and, with ``preplan`` on (the default), keeps a
second program counter and variable map — the *shadow* — that runs ahead of
the real one with each node's ``simulate``:

* a service call marks its response *AvailableUponExecution*; a node that
  reads such a value stops the shadow until the real program has produced it;
* exception branches are guessed not to happen;
* at a plan-routine invocation the shadow starts planning it in the
  background (:class:`PlannerPool`) and, once planned, continues with the
  variables after the plan — up to :attr:`PlanningInterpreter.lookahead`
  invocations ahead of the real program.

The shadow records the nodes it predicts the real program will pass (its
*trace*). The real program checks every node it enters against the trace: a
different node is a misprediction (an exception that really happened, a
branch decided otherwise) and the shadow is reset from the real state, like a
CPU pipeline flush. When the real program reaches an invocation, a plan made
ahead whose inputs equal the real variables is used at once (a *hit*);
otherwise it is discarded and planned again (a *miss*).

Planning runs in a worker process by default: :class:`PlannerPool` builds one
:class:`planner.solve.Planner` per cell in it and keeps it across runs. A
thread is available too (``mode="thread"``), but the planner holds the GIL for
most of its time (Python search, numpy on small arrays) and stalls the event
loop by several milliseconds at a time; ``benchmarks/preplanning.py`` measures
both.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import multiprocessing
import os
import sys
import threading
import time
from collections import deque
from typing import Any, Literal

from interpreter.backend import BNode
from interpreter.cursor import STOPPED, At, Cursor, Unwired
from interpreter.events import (
    LogEvent,
    PlanningFinished,
    PlanningStarted,
    PreplanPosition,
    WaitingFinished,
    WaitingStarted,
)
from interpreter.expressions import ExpressionError
from interpreter.interpreter import Interpreter
from interpreter.nodekit import NodeError
from interpreter.planning import (
    MAX_OPTION_PATHS,
    PLAN_VAR,
    Plan,
    PlanContext,
    PlanCursor,
    Prepared,
    SkeletonError,
    copy_variables,
    failed,
    finish,
    option_paths,
    prepare,
    select_prefix,
    sim_port,
)
from interpreter.program import DEFAULT_PLAN_BUDGET_S
from interpreter.variables import AVAILABLE_UPON_EXECUTION, CannotSimulate

#: Nodes the shadow walks past one invocation before it waits (a loop without planning).
MAX_AHEAD_STEPS = 20_000



# -- the planner worker ----------------------------------------------------------------------

_WORKER_PLANNERS: dict[tuple, Any] = {}  # per worker process: (cell key, seed) → Planner


def _cell_key(cell: Any) -> str:
    return cell.model_dump_json(exclude={"source"}) if hasattr(cell, "model_dump_json") \
        else repr(cell)


def _build_planner(cell: Any, seed: int) -> Any:
    import numpy as np

    from planner.actions import MoveJoint, RelativeMove
    from planner.geometry import Pose
    from planner.ik import ik, ik_batch
    from planner.motion import TrajectoryConfig
    from planner.robot import load_robot
    from planner.solve import Planner, PlanState

    planner = Planner(load_robot(cell), seed=seed)
    # One small plan compiles the collision and IK kernels now (seconds on a fresh install),
    # not inside the first real plan's time budget; whether it succeeds does not matter.
    home = [float(v) for v in planner.robot.home]
    near = list(home)
    near[0] += 0.05
    planner.solve(PlanState(jps=np.asarray(home)),
                  [MoveJoint("warm", target=near, cfg=TrajectoryConfig(kind="planned")),
                   RelativeMove("warm_up", offset=Pose(position=(0.0, 0.0, 0.01)),
                                frame="world", cfg=TrajectoryConfig(kind="linear"))],
                  time_budget_s=120.0)
    T = planner.robot.fk_tcp(planner.robot.home, 0)
    ik(planner.robot, T, 0)
    ik_batch(planner.robot, T[None], 0)
    return planner


def _planner_in(cache: dict, cell: Any, key: str, seed: int, factory: Any) -> Any:
    k = (key, seed)
    p = cache.get(k)
    if p is None:
        p = cache[k] = (factory or _build_planner)(cell, seed)
    return p


def _worker_warm(cell: Any, key: str, seed: int, factory: Any) -> float:
    t0 = time.perf_counter()
    _planner_in(_WORKER_PLANNERS, cell, key, seed, factory)
    return time.perf_counter() - t0


def _worker_solve(cell: Any, key: str, seed: int, factory: Any, state: Any, actions: list,
                  budget: float) -> Any:
    planner = _planner_in(_WORKER_PLANNERS, cell, key, seed, factory)
    return planner.solve(state, actions, time_budget_s=budget)


PARENT_POLL_S = 0.5
"""How often a planner worker's watchdog thread checks that its parent is alive (the
fallback where the kernel's parent-death signal is not used, see :func:`_exit_with_parent`)."""

_PR_SET_PDEATHSIG = 1


def _kill_with_parent() -> bool:
    """Ask the kernel (Linux ``prctl(PR_SET_PDEATHSIG, SIGKILL)``) to kill this process the
    moment its parent dies; False where that is not available."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes
        import signal

        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _exit_with_parent(parent: int, kernel: bool = True) -> None:
    """Worker initializer: end this worker when its parent is gone.

    A parent killed outright (``kill -9``, out of memory) never tells its
    ProcessPoolExecutor worker, which would wait for work forever — or plan on for
    seconds. Two guards, both independent of what the worker is doing:

    * ``kernel`` (the parent started the worker from its main thread): the kernel
      SIGKILLs the worker when its parent dies (Linux ``PR_SET_PDEATHSIG``). This needs
      no Python code to run, so it works also while a plan holds the GIL in a long
      native call — where a thread of the worker could wait its turn for seconds.
      (The signal is tied to the *thread* that started the worker, hence main thread only.)
    * a watchdog thread that polls the parent pid every :data:`PARENT_POLL_S` and exits
      the process (``os._exit``) once the parent is no longer its parent.
    """
    if kernel and _kill_with_parent() and os.getppid() != parent:
        os._exit(0)  # the parent died before the signal was armed

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os._exit(0)

    threading.Thread(target=watch, name="kilobot-parent-watch", daemon=True).start()


class PlannerPool:
    """Runs :meth:`planner.solve.Planner.solve` off the event loop, one call at a time.

    ``mode="process"`` (default): a worker process (spawned, so it shares no
    state with the server) holding one Planner per cell and seed, built on first
    use and kept while the pool lives — share one pool between runs to build it
    once. ``mode="thread"``: the same in one worker thread of this process.
    ``factory(cell, seed)`` replaces the Planner (tests use stand-ins; for a
    process it must be a module-level function).
    """

    def __init__(self, mode: Literal["process", "thread"] = "process", *,
                 factory: Any = None):
        if mode not in ("process", "thread"):
            raise ValueError(f"mode must be 'process' or 'thread', not {mode!r}")
        self.mode = mode
        self.factory = factory
        self._planners: dict[tuple, Any] = {}
        self._keys: dict[int, str] = {}
        self._executor: concurrent.futures.Executor | None = None
        self._closed = False

    def _exec(self) -> concurrent.futures.Executor:
        if self._closed:
            raise RuntimeError("the planner pool is closed")
        if self._executor is None:
            if self.mode == "process":
                # The worker is started by the thread that submits first; the kernel's
                # parent-death signal follows that thread, so only the main thread's.
                main = threading.current_thread() is threading.main_thread()
                self._executor = concurrent.futures.ProcessPoolExecutor(
                    1, mp_context=multiprocessing.get_context("spawn"),
                    initializer=_exit_with_parent, initargs=(os.getpid(), main))
            else:
                self._executor = concurrent.futures.ThreadPoolExecutor(
                    1, thread_name_prefix="kilobot-planner")
        return self._executor

    def _key(self, cell: Any) -> str:
        k = self._keys.get(id(cell))
        if k is None:
            k = self._keys[id(cell)] = _cell_key(cell)
        return k

    async def warm(self, cell: Any, seed: int = 0) -> float:
        """Build the planner of ``cell`` in the worker now; returns the seconds it took."""
        loop = asyncio.get_running_loop()
        if self.mode == "process":
            return await loop.run_in_executor(self._exec(), _worker_warm, cell,
                                              self._key(cell), seed, self.factory)
        return await loop.run_in_executor(
            self._exec(), lambda: _timed(_planner_in, self._planners, cell, self._key(cell),
                                         seed, self.factory))

    async def solve(self, cell: Any, state: Any, actions: list, *, seed: int = 0,
                    time_budget_s: float = DEFAULT_PLAN_BUDGET_S) -> Any:
        """Plan ``actions`` from ``state`` for ``cell``; returns the PlanResult."""
        loop = asyncio.get_running_loop()
        key = self._key(cell)
        if self.mode == "process":
            return await loop.run_in_executor(self._exec(), _worker_solve, cell, key, seed,
                                              self.factory, state, actions, time_budget_s)

        def run() -> Any:
            p = _planner_in(self._planners, cell, key, seed, self.factory)
            return p.solve(state, actions, time_budget_s=time_budget_s)

        return await loop.run_in_executor(self._exec(), run)

    def close(self) -> None:
        """Stop the worker: queued calls are cancelled, a worker process is terminated."""
        self._closed = True
        ex, self._executor = self._executor, None
        if ex is None:
            return
        procs = list(getattr(ex, "_processes", {}).values()) if self.mode == "process" else []
        ex.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(5)

    def alive(self) -> bool:
        """True while a worker (thread or process) is running."""
        ex = self._executor
        if ex is None:
            return False
        if self.mode == "process":
            return any(p.is_alive() for p in getattr(ex, "_processes", {}).values())
        return any(t.is_alive() for t in getattr(ex, "_threads", ()))


def _timed(fn: Any, *args: Any) -> float:
    t0 = time.perf_counter()
    fn(*args)
    return time.perf_counter() - t0


# -- the shadow ------------------------------------------------------------------------------


class _Shadow:
    """The second program counter: walks ahead, plans ahead, records its trace."""

    def __init__(self, it: PlanningInterpreter):
        self.it = it
        self.gen = 0
        #: Where the shadow is (None: at the end of the program).
        self.cur: Cursor | None = None
        self.vars: dict[str, Any] = {}
        self.counts: dict[str, int] = {}
        #: (routine, invocation) → task producing the Plan, for invocations ahead.
        self.cache: dict[tuple[str, int], asyncio.Task] = {}
        self.trace: deque[BNode] = deque()
        self.appended = 0
        self.consumed = 0
        self.producer: int | None = None  # trace index of the node producing what we wait for
        self.aue_at: dict[str, int] = {}
        self.skip = False  # the first node walked after a reset is being entered already
        self.parked: str | None = "start"
        self.wake = asyncio.Event()
        self.task: asyncio.Task | None = None
        self.resets = 0

    # -- control from the real program -------------------------------------------------

    def observe(self, node: BNode) -> None:
        """The real program enters ``node``: check the prediction."""
        tr = self.trace
        if tr and tr[0] is node:
            tr.popleft()
            self.consumed += 1
            if self.producer is not None and self.consumed >= self.producer + 2:
                self.reset(node, "produced")
            return
        self.reset(node, "mispredicted" if tr else "caught up")

    def suspend(self, reason: str) -> None:
        """Drop every prediction; wait for the next :meth:`reset`."""
        self.gen += 1
        for t in self.cache.values():
            t.cancel()
        self.cache.clear()
        self.trace.clear()
        self.appended = self.consumed = 0
        self.producer = None
        self.aue_at = {}
        self.parked = reason

    def reset(self, node: BNode, reason: str) -> None:
        """Restart the shadow at the real program counter ``node`` with the real state."""
        it = self.it
        self.suspend(reason)
        self.resets += 1
        self.cur = Cursor(it.program, node, list(it.stack), base=0)
        self.skip = True
        self.vars = copy_variables(it.vars)
        self.counts = dict(it.counts)
        plan = it.planning.cursor
        if plan is not None and any(self._plans(s) for s in self.cur.stack):
            self.vars[PLAN_VAR] = plan.clone()
        self.parked = None
        self.wake.set()
        self._position(node, "reset", reason)

    def _position(self, node: BNode | None, state: str, reason: str = "") -> None:
        bus = self.it.bus
        if bus.active:
            bus.emit(PreplanPosition, routine=node.routine if node else None,
                     node=node.source if node else None, state=state, reason=reason)

    def _park(self, reason: str, node: BNode | None = None) -> None:
        self.parked = reason
        self._position(node, "waiting", reason)

    @property
    def pc(self) -> BNode | None:
        """The node the shadow is at (None: at the end)."""
        return self.cur.node if self.cur is not None else None

    def _plans(self, invoker: BNode) -> bool:
        return self.it.program.routines[invoker.impl.params.routine].kind == "plan"

    def _go(self, port: str) -> None:
        """Leave the node the shadow is at by ``port`` (an unwired port: the path ends)."""
        assert self.cur is not None
        try:
            self.cur.take(port)
        except Unwired:
            self.cur = None

    # cursor visitor: every node passed is predicted for the real program

    def passing(self, node: BNode) -> None:
        self._append(node)

    def returned(self, invoker: BNode, port: str) -> None:
        if self._plans(invoker):
            self.vars.pop(PLAN_VAR, None)

    def _append(self, node: BNode) -> None:
        self.appended += 1
        if self.skip:
            self.skip = False
            self.consumed += 1
            return
        self.trace.append(node)

    # -- walking ahead -----------------------------------------------------------------

    async def loop(self) -> None:
        while True:
            await self.wake.wait()
            self.wake.clear()
            if self.parked is not None and self.parked != "lookahead":
                continue
            self.parked = None
            gen = self.gen
            try:
                await self.advance(gen)
            except asyncio.CancelledError:
                raise
            except Exception as e:  # noqa: BLE001 - a fault of the shadow never ends it
                if gen == self.gen:
                    node = self.pc
                    routine = node.routine if node is not None else None
                    self._cannot_plan_ahead(node, routine, None, _reason(e))

    def _cannot_plan_ahead(self, node: BNode | None, routine: str | None, n: int | None,
                           reason: str) -> None:
        """The shadow met a fault on the path it guessed: say so, count it, and wait.

        Its guess is dropped when the real program catches up with it (or leaves the
        guessed path): the shadow then restarts from the real state and plans ahead again.
        """
        it = self.it
        it.preplan_failures.append({"routine": routine, "invocation": n,
                                    "node": node.source if node is not None else None,
                                    "reason": reason})
        if routine is not None and n is not None:
            it._preplan_errors.setdefault((routine, n), []).append(reason)
        what = (f"plan-routine {routine!r} (invocation {n})" if n is not None
                else "the next plan-routine")
        if it.bus.active:
            it.bus.emit(LogEvent, level="warning",
                        message=f"pre-planning could not plan {what} ahead: {reason}; it "
                                "will be planned when the program gets there, and "
                                "pre-planning goes on from there",
                        routine=node.routine if node is not None else None,
                        node=node.source if node is not None else None)
        self._park(f"cannot plan ahead: {reason}", node)

    async def advance(self, gen: int) -> None:
        walked = 0
        while gen == self.gen:
            cur = self.cur
            if cur is None:
                return self._park("end")
            try:
                at = cur.settle(self)
            except Unwired:
                self.cur = None
                return self._park("end")
            node = cur.node
            if at is At.END:
                if cur.end != STOPPED:
                    self._append(node)
                self.cur = None
                return self._park("end", node if cur.end == STOPPED else None)
            if at is At.PLAN:
                if len(self.cache) >= self.it.lookahead:
                    return self._park("lookahead", node)
                if not await self._plan_ahead(node, cur.callee().name, gen):
                    return
                walked = 0
                continue
            impl = node.impl
            try:
                if impl.plan_choice:
                    plan = self.vars.get(PLAN_VAR)
                    if plan is None:
                        raise CannotSimulate(PLAN_VAR)
                    port = plan.choice(impl)
                else:
                    port = sim_port(node, self.vars)
            except CannotSimulate as e:
                return self._unknown(node, e.variable)
            except Exception as e:  # noqa: BLE001 - the real run reports the fault
                return self._park(f"cannot simulate: {type(e).__name__}: {e}", node)
            self._append(node)
            for v in impl.writes() | impl.system_writes():
                if self.vars.get(v) is AVAILABLE_UPON_EXECUTION:
                    self.aue_at[v] = self.appended - 1
            self._go(port)
            walked += 1
            if walked >= MAX_AHEAD_STEPS:
                return self._park("look-ahead step limit", self.pc)
            if not walked % 256:
                await asyncio.sleep(0)

    def _unknown(self, node: BNode, variable: str | None) -> None:
        at = self.aue_at.get(variable) if variable else None
        self.producer = at
        self._park(f"{variable!r} is available upon execution" if variable
                   else "a value is available upon execution", node)

    async def _plan_ahead(self, node: BNode, routine: str, gen: int) -> bool:
        it = self.it
        n = self.counts.get(routine, 0) + 1
        try:
            prep = prepare(it.program, routine, self.vars, it.cell)
        except SkeletonError as e:
            if e.variable is not None:
                self._unknown(node, e.variable)
            else:
                self._cannot_plan_ahead(node, routine, n, e.message)
            return False
        except asyncio.CancelledError:
            raise
        except Exception as e:  # noqa: BLE001 - a wrong guess of any kind: wait, go on later
            self._cannot_plan_ahead(node, routine, n, _reason(e))
            return False
        self.counts[routine] = n
        self._append(node)
        task = asyncio.ensure_future(it._solve(node, prep, n, preplanned=True))
        it._tasks.add(task)
        task.add_done_callback(it._tasks.discard)
        self.cache[(routine, n)] = task
        self._position(node, "planning", f"{routine} #{n}")
        try:
            plan: Plan = await asyncio.shield(task)
        except asyncio.CancelledError:
            cur = asyncio.current_task()
            if cur is not None and cur.cancelling():
                raise
            return False
        if gen != self.gen:
            return False
        if plan.ok:
            self.vars = plan.vars_after
            for nd in plan.path:
                self._append(nd)
            if plan.exit == STOPPED:
                self.cur = None
            else:
                self._go(plan.exit)
        else:
            self._go("PlanFailure")
        return True


def _reason(e: Exception) -> str:
    """Why planning could not go on, for people (no Python type names for user faults)."""
    if isinstance(e, SkeletonError | NodeError | ExpressionError):
        return e.message
    return f"internal fault: {type(e).__name__}: {e}"


# -- the interpreter -------------------------------------------------------------------------


def _inputs_match(inputs: dict[str, Any], variables: dict[str, Any]) -> bool:
    return all(k in variables and variables[k] == v for k, v in inputs.items())


class PlanningInterpreter(Interpreter):
    """An :class:`Interpreter` that plans plan-routines, ahead of time when ``preplan``.

    ``pool``: the :class:`PlannerPool` to plan in (None: one of its own, closed
    at the end of the run). ``lookahead``: how many invocations the shadow may
    plan ahead of the real program. ``seed``: the planner's seed (same seed,
    same plans). ``time_budget_s``: the planner's time budget for a plan-routine
    that sets no ``plan_budget_s`` (a routine's own budget wins).
    """

    def __init__(self, program: Any, services: Any = None, *, pool: PlannerPool | None = None,
                 lookahead: int = 2, seed: int = 0,
                 time_budget_s: float = DEFAULT_PLAN_BUDGET_S, **kw: Any):
        super().__init__(program, services, **kw)
        if lookahead < 1:
            raise ValueError("lookahead must be >= 1")
        self.pool = pool
        self._own_pool = pool is None
        self.lookahead = lookahead
        self.seed = int(seed or 0)
        self.time_budget_s = time_budget_s
        #: Motion nodes find their planned steps here (``ctx.planning``).
        self.planning = PlanContext()
        #: Invocations so far per plan-routine.
        self.counts: dict[str, int] = {}
        #: Seconds spent building the planner before the run started.
        self.planner_warm_s = 0.0
        self._shadow: _Shadow | None = None
        self._tasks: set[asyncio.Task] = set()
        self.observer = None
        #: Every time the pre-planner could not plan an invocation ahead (its guessed path
        #: met a fault): ``{"routine", "invocation", "node", "reason"}``.
        self.preplan_failures: list[dict[str, Any]] = []
        #: (routine, invocation) → those reasons, until the invocation is recorded in
        #: :attr:`plans` (its ``preplan_errors``).
        self._preplan_errors: dict[tuple[str, int], list[str]] = {}

    @classmethod
    def using(cls, pool: PlannerPool, **options: Any) -> type[PlanningInterpreter]:
        """A subclass whose instances plan in ``pool`` (for ``Run(interpreter_cls=...)``)."""
        opts = dict(options, pool=pool)

        class _Bound(cls):  # type: ignore[misc, valid-type]
            def __init__(self, *a: Any, **kw: Any):
                super().__init__(*a, **{**opts, **kw})

        _Bound.__name__ = cls.__name__
        return _Bound

    # -- lifecycle -----------------------------------------------------------------------

    def _has_plans(self) -> bool:
        return any(r.kind == "plan" for r in self.program.routines.values())

    async def read_builtins(self) -> None:
        """Read the robot's joints, build the planner (before the first node) and start the
        shadow when pre-planning."""
        await super().read_builtins()
        if not self._has_plans():
            return
        if self.pool is None:
            self.pool = PlannerPool()
        if self.cell is not None:
            try:
                self.planner_warm_s = await self.pool.warm(self.cell, self.seed)
            except asyncio.CancelledError:
                raise
            except Exception as e:  # noqa: BLE001 - every invocation will report it
                self.log("error", f"the planner cannot be built: {type(e).__name__}: {e}")
        if self.preplan:
            self._shadow = _Shadow(self)
            self.observer = self._shadow.observe
            self._shadow.task = asyncio.create_task(self._shadow.loop(), name="preplan")

    async def run(self) -> Any:
        """Run the program; the shadow and the planning tasks never outlive it."""
        try:
            return await super().run()
        finally:
            await self.close()

    async def close(self) -> None:
        """Stop the shadow and every planning task; close the pool if it is the run's own."""
        self.observer = None
        sh, self._shadow = self._shadow, None
        tasks = list(self._tasks)
        if sh is not None and sh.task is not None:
            tasks.append(sh.task)
        for t in tasks:
            t.cancel()
        if tasks:
            await asyncio.gather(*tasks, return_exceptions=True)
        if self._own_pool and self.pool is not None:
            self.pool.close()

    # -- planning ------------------------------------------------------------------------

    async def _solve(self, node: BNode, prep: Prepared, n: int, preplanned: bool) -> Plan:
        bus = self.bus
        if bus.active:
            bus.emit(PlanningStarted, routine=prep.routine, node=node.source, invocation=n,
                     preplanned=preplanned)
        t0 = time.perf_counter()
        try:
            if self.pool is None:
                raise RuntimeError("no planner pool")
            budget = prep.budget_s if prep.budget_s is not None else self.time_budget_s
            result = await self.pool.solve(self.cell, prep.state, prep.actions, seed=self.seed,
                                           time_budget_s=budget)
            options = None
            if not result.ok:
                options = await self._explain_options(prep, result, budget, t0)
            plan = finish(self.program, prep, n, result, budget, options)
        except asyncio.CancelledError:
            raise
        except (ValueError, NodeError) as e:
            plan = failed(prep.routine, n, prep.inputs, None, "bad_input",
                          e.message if isinstance(e, NodeError) else str(e),
                          time.perf_counter() - t0)
        except Exception as e:  # noqa: BLE001 - a planner fault fails this plan, named
            plan = failed(prep.routine, n, prep.inputs, None, "internal",
                          f"planner fault: {type(e).__name__}: {e}", time.perf_counter() - t0)
        plan.preplanned = preplanned
        if bus.active:
            bus.emit(PlanningFinished, routine=prep.routine, node=node.source, invocation=n,
                     preplanned=preplanned, ok=plan.ok, planning_s=plan.planning_s,
                     steps=plan.summary()["steps"], trajectories=plan.trajectories(),
                     failure=plan.failure)
        return plan

    async def _explain_options(self, prep: Prepared, result: Any, budget: float,
                               t0: float) -> list | None:
        """When no option of the plan's PlannerSelects can be planned: plan each path through
        them alone, for its own reason (None when the failure is not about the options)."""
        f = result.failure
        if f is None or f.constraint in ("time_budget", "search_limit"):
            return None
        paths = option_paths(prep.actions)
        if len(paths) < 2 or f.label in select_prefix(prep.actions):
            return None
        out: list = []
        for choices, actions in paths[:MAX_OPTION_PATHS]:
            left = budget - (time.perf_counter() - t0)
            if left <= 0:
                out.append((choices, None))
                continue
            try:
                r = await self.pool.solve(self.cell, prep.state, actions, seed=self.seed,
                                          time_budget_s=left)
            except asyncio.CancelledError:
                raise
            except Exception:  # noqa: BLE001 - keep the reason of the whole search
                return None
            if r.ok:  # plannable alone: the search's own reason is the right one
                return None
            out.append((choices, r))
        return out

    async def _plan_now(self, node: BNode, routine: str, n: int) -> Plan:
        try:
            try:
                prep = prepare(self.program, routine, self.vars, self.cell)
            except (SkeletonError, asyncio.CancelledError):
                raise
            except Exception as e:  # noqa: BLE001 - no plan, named: the PlanFailure exit
                raise SkeletonError(None, f"cannot plan plan-routine {routine!r}: "
                                    f"{_reason(e)}", constraint="internal") from None
        except SkeletonError as e:
            plan = failed(routine, n, {}, e.node, e.constraint, e.message)
            if self.bus.active:
                self.bus.emit(PlanningFinished, routine=routine, node=node.source,
                              invocation=n, preplanned=False, ok=False, planning_s=0.0,
                              failure=plan.failure)
            return plan
        task = asyncio.ensure_future(self._solve(node, prep, n, preplanned=False))
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)
        return await task

    def _injected_failure(self, node: BNode, routine: str, n: int) -> Plan | None:
        """The failed plan a ``plan_failure`` fault at this invocation asks for (None: none)."""
        if self.faults is None:
            return None
        inside = [(b.routine, b.source) for b in self.program.routines[routine].nodes
                  if b.first and b.source != node.source]
        hit = self.faults.plan_failure(node.routine, node.source, inside)
        if hit is None:
            return None
        plan = failed(routine, n, {}, None, "injected",
                      f"injected fault: no plan (plan_failure at {hit[1]!r})")
        assert plan.failure is not None
        plan.failure["node"], plan.failure["routine"] = hit[1], hit[0]
        bus = self.bus
        if bus.active:
            bus.emit(PlanningFinished, routine=routine, node=node.source, invocation=n,
                     preplanned=False, ok=False, planning_s=0.0, steps=[], trajectories=[],
                     failure=plan.failure)
        return plan

    async def invoke_plan_routine(self, node: BNode) -> str | None:
        """Use the plan made ahead if its inputs equal the variables, else plan now.

        Records the invocation in :attr:`plans`; returns ``PlanFailure`` when there is
        no plan, else None (the routine then runs along the plan).
        """
        routine = node.impl.params.routine
        n = self.counts.get(routine, 0) + 1
        self.counts[routine] = n
        bus = self.bus
        t0 = time.perf_counter()
        waited = False
        plan: Plan | None = None
        preplanned = hit = False
        sh = self._shadow
        injected = self._injected_failure(node, routine, n)
        if injected is not None:
            if sh is not None:
                task = sh.cache.pop((routine, n), None)
                if task is not None:
                    task.cancel()
                sh.suspend("injected fault")
            plan = injected
        elif sh is not None:
            task = sh.cache.pop((routine, n), None)
            if task is not None:
                preplanned = True
                sh.wake.set()  # one invocation less ahead: the shadow may go on
                if not task.done():
                    waited = True
                    if bus.active:
                        bus.emit(WaitingStarted, routine=routine, node=node.source, invocation=n)
                plan = await task
                if _inputs_match(plan.inputs, self.vars):
                    hit = True
                else:
                    plan = None
            if not hit:
                sh.suspend("miss")
        if plan is None:
            if not waited and bus.active:
                bus.emit(WaitingStarted, routine=routine, node=node.source, invocation=n)
            waited = True
            plan = await self._plan_now(node, routine, n)
        waiting = time.perf_counter() - t0
        if waited and bus.active:
            bus.emit(WaitingFinished, routine=routine, node=node.source, invocation=n,
                     waiting_s=waiting, hit=hit)
        self.plans.append({
            "routine": routine, "invocation": n, "node": node.source,
            "planning_s": round(plan.planning_s, 6), "waiting_s": round(waiting, 6),
            "preplanned": preplanned, "hit": hit, "result": plan.message,
            "failure": plan.failure,
            "preplan_errors": self._preplan_errors.pop((routine, n), []),
        })
        if not plan.ok:
            self.exception = plan.failure["message"] if plan.failure else "no plan"
            f = plan.failure or {}
            if f.get("node") and f.get("routine"):
                self.exception_at = (str(f["routine"]), str(f["node"]))
            self.planning.cursor = None
            return "PlanFailure"
        self.planning.cursor = PlanCursor(plan)
        return None


__all__ = ["PlannerPool", "PlanningInterpreter"]
