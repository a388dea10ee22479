"""The interpreter: runs a backend program on an asyncio loop.

One program counter walks the backend graph; ``RoutineInvoke`` pushes the
call stack, ``RoutineExit`` pops it (in ``main`` it ends the run as finished).
Plain nodes run synchronously — the loop awaits only nodes that are async
(service calls, Wait) and yields to the event loop every
:data:`YIELD_EVERY` steps so other tasks (pause, stop, the server) get their
turn. An exception port without an edge ends the run as ``failed`` naming the
node and the exception.

The interpreter is also the ``ctx`` that node types' ``execute`` receives:
``ctx.vars``, ``ctx.set(name, value)``, ``await ctx.call(srv_id, method,
params, timeout_s)``, ``await ctx.sleep(seconds)``, ``ctx.log(level, text,
node)`` and ``ctx.exception`` (what an exception port was taken for).

Pre-planning (docs/language.md §6) will add a second program counter advanced
with each node type's ``simulate``; :meth:`Interpreter.invoke_plan_routine`
is the hook where plan-routine invocations go.
"""

from __future__ import annotations

import asyncio
import os
import time
from dataclasses import dataclass, field
from typing import Any, Literal

from interpreter.backend import BackendProgram, BNode, node_name
from interpreter.cursor import STOPPED, At, Cursor, Unwired
from interpreter.events import (
    EventBus,
    LogEvent,
    NodeEntered,
    NodeLeft,
    NodePlace,
    RunEnded,
    RunError,
    RunPaused,
    RunResumed,
    VariableChanged,
)
from interpreter.expressions import ExpressionError
from interpreter.faults import Faults
from interpreter.nodekit import NodeError
from interpreter.variables import HIDDEN_PREFIX, initial_variables, user_view

YIELD_EVERY = 1024

SAFE_STATE_CALL_S = 1.0
"""Timeout of each call that drives a device to its safe state…"""

SAFE_STATE_TOTAL_S = 2.0
"""…and of all of them together (they run at once): a stop never hangs on a dead device."""

OVERRUN_FACTOR = 1.2
"""A trajectory must be confirmed within its duration (× time_scale) × this factor…"""

OVERRUN_SLACK_S = float(os.environ.get("KILOBOT_OVERRUN_SLACK_S", "0.5"))
"""…plus this many seconds, else it is stopped and reported as timed out (MoveIt's rule).

The rule is counted from the robot's last progress notification, on what remains of the
trajectory: a robot that reports where it is along it (as the simulated one does) is
behind only when it stops reporting, not when a busy machine slows it down.
``KILOBOT_OVERRUN_SLACK_S`` changes the slack, e.g. for a controller that confirms late."""


def _duration(params: Any) -> float | None:
    try:
        duration = float(params["points"][-1]["t"])
    except (KeyError, IndexError, TypeError, ValueError):
        return None
    return duration if duration >= 0 and duration != float("inf") else None


def execution_budget(params: Any, time_scale: float, done_s: float = 0.0) -> float | None:
    """Wall seconds an ``execute_trajectory`` call may take: duration × time_scale × 1.2 + 0.5
    (of what remains after ``done_s`` seconds of the trajectory; at least the slack).

    None when ``params`` is not a trajectory with a readable duration.
    """
    duration = _duration(params)
    if duration is None:
        return None
    rest = max(0.0, duration - done_s)
    return rest * max(time_scale, 0.0) * OVERRUN_FACTOR + OVERRUN_SLACK_S


@dataclass
class Outcome:
    """How an interpreter run ended."""

    status: Literal["finished", "failed", "stopped"]
    error: RunError | None
    steps: int
    wall_s: float
    variables: dict[str, Any]
    robot: dict[str, Any] = field(default_factory=lambda: {"motion_s": 0.0, "trajectories": 0})
    #: What was driven to the cell's safe state after a stop or failure (see
    #: :meth:`Interpreter.drive_safe_state`): ``[{"device", "action", "ok", "error"}]``.
    safe_state: list[dict[str, Any]] = field(default_factory=list)


class _Stopped(Exception):
    pass


class _Ended(Exception):
    def __init__(self, status: Literal["finished", "failed", "stopped"],
                 error: RunError | None = None):
        self.status = status
        self.error = error


class Interpreter:
    """Runs one backend program once. Control it from other tasks while :meth:`run` runs."""

    def __init__(self, program: BackendProgram, services: Any = None, *, run_id: str = "run",
                 bus: EventBus | None = None, max_steps: int | None = None,
                 time_scale: float = 1.0, cell: Any = None, faults: Faults | None = None,
                 breakpoints: Any = ()):
        self.program = program
        #: Faults injected on purpose (interpreter.faults); None: none.
        self.faults = faults if faults else None
        #: Called when a ``drop`` fault fires (the simulated gripper loses what it holds).
        self.on_drop: Any = None
        #: (routine, node) → how often the run left that node by that exception port.
        self.exceptions_taken: dict[tuple[str, str, str], int] = {}
        #: Anything with ``await call(srv_id, method, params, timeout_s) -> dict``.
        self.services = services
        self.bus = bus or EventBus(run_id)
        self.max_steps = max_steps
        self.time_scale = time_scale
        self.cell = cell if cell is not None else program.cell
        self.vars: dict[str, Any] = initial_variables(self.cell, program.variables)
        self.steps = 0
        #: What the last exception port was taken for (set by nodes).
        self.exception = ""
        #: Where inside an invoked plan-routine that exception happened, ``(routine, node)``
        #: (the node the planner could not satisfy), when it is known.
        self.exception_at: tuple[str, str] | None = None
        #: The node inside a plan-routine a failed run could not plan (``RunEnded.inside``).
        self.failed_inside: NodePlace | None = None
        self.node: BNode | None = None
        #: Where the program is: the node and the invocations it is inside.
        self.cursor = Cursor(program, program.main.entry)
        self.stack: list[BNode] = self.cursor.stack
        self.robot = {"motion_s": 0.0, "trajectories": 0}
        #: The plan motion nodes follow (:class:`interpreter.planning.PlanContext`; None: this
        #: interpreter does not plan).
        self.planning: Any = None
        #: Objects picked so far (MoveToPick).
        self.picked_count = 0
        #: Objects placed so far (PlaceObject), including those taken away since.
        self.placed_count = 0
        #: Whether to plan ahead (used by planning subclasses).
        self.preplan = True
        #: Plan-routine invocation records (filled by planning subclasses; docs/language.md §6).
        self.plans: list[dict[str, Any]] = []
        #: Called with every node the program enters, before it runs (the pre-planner's
        #: view of the real program counter); None: nobody watches.
        self.observer: Any = None
        self._ctl = False
        self._paused = False
        self._pause_reason = "pause"
        self._breakpoints: frozenset[str] = frozenset()
        self.set_breakpoints(breakpoints)
        self._stop = False
        self._grant = 0
        self._wake = asyncio.Event()
        self._task: asyncio.Task | None = None
        self._in_await = False
        self._started = False
        self._fault: RunError | None = None
        #: Service id → methods this run called (for the safe state).
        self._used: dict[str, set[str]] = {}
        #: (service id, port) of every digital output this run switched, → last value.
        self._switched: dict[tuple[str, int], bool] = {}
        #: The outcome of stopping the robot since its last motion began (None: not stopped).
        self._robot_stopped: dict[str, Any] | None = None

    # -- control from other tasks -----------------------------------------------------

    def pause(self) -> None:
        """Pause before the next node (a node already running finishes first)."""
        self._paused = True
        self._pause_reason = "pause"
        self._ctl = True

    def resume(self) -> None:
        """Continue after :meth:`pause`, :meth:`step` or a breakpoint."""
        self._paused = False
        self._ctl = self._stop or bool(self._breakpoints)
        self._wake.set()

    def set_breakpoints(self, nodes: Any) -> None:
        """Pause before entering any of ``nodes`` (node ids, or ``routine/node``)."""
        self._breakpoints = frozenset(str(n) for n in nodes or ())
        if self._breakpoints:
            self._ctl = True

    @property
    def breakpoints(self) -> list[str]:
        """The nodes the run pauses before."""
        return sorted(self._breakpoints)

    def _at_breakpoint(self) -> bool:
        cur = self.cursor
        node = cur.node
        return cur.left and node.first and (
            node.source in self._breakpoints or f"{node.routine}/{node.source}" in self._breakpoints)

    def step(self) -> None:
        """Run exactly one more node, then stay paused (pauses a running program first)."""
        if self._paused:
            self._grant += 1
        else:
            self._pause_reason = "pause"
        self._paused = True
        self._ctl = True
        self._wake.set()

    def stop(self) -> None:
        """End the run as ``stopped``; interrupts a pending Wait or service call at once."""
        self._stop = True
        self._ctl = True
        self._wake.set()
        if self._in_await and self._task is not None and not self._task.done():
            self._task.cancel()

    def fault(self, code: str, message: str) -> None:
        """End the run as ``failed`` with ``code`` at the current node, as promptly as :meth:`stop`.

        Used for a safety stop the robot reports (docs/language.md run result, ``E_ROBOT_STOP``).
        """
        if self._fault is None:
            node = self.node
            self._fault = RunError(code=code, routine=getattr(node, "routine", None),
                                   node=getattr(node, "source", None), message=message)
        self.stop()

    def _on_service_event(self, event: Any) -> None:
        from interpreter.protocol import STOP_EVENTS

        if event.event in STOP_EVENTS:
            what = event.event.replace("_", " ")
            self.fault("E_ROBOT_STOP", f"{event.service} reported a {what}: "
                       f"{event.reason or 'no reason given'}; motion stays refused until it is "
                       f"cleared ({event.service}.reset_protective_stop)")

    @property
    def paused(self) -> bool:
        """True while paused."""
        return self._paused

    async def _control(self) -> None:
        if not self._paused and self._breakpoints and self._at_breakpoint():
            self._paused, self._pause_reason = True, "breakpoint"
        reason = self._pause_reason
        announced = False
        while True:
            if self._stop:
                raise _Stopped
            if not self._paused:
                self._ctl = bool(self._breakpoints)
                if announced and self.bus.active:
                    self.bus.emit(RunResumed)
                return
            if self._grant > 0:
                self._grant -= 1
                self._pause_reason = "step"
                return
            if not announced:
                announced = True
                node = self.cursor.node
                if self.bus.active:
                    self.bus.emit(RunPaused, routine=node.routine, node=node.source,
                                  reason=reason)
            self._wake.clear()
            await self._wake.wait()

    # -- ctx API for node types ----------------------------------------------------------

    def set(self, name: str, value: Any) -> None:
        """Assign a variable (and publish ``variable_changed``)."""
        self.vars[name] = value
        if self.bus.active and not name.startswith(HIDDEN_PREFIX):
            self.bus.emit(VariableChanged, name=name, value=value)

    def plan_choice(self, impl: Any) -> str:
        """The option a PlannerSelect takes: the plan's choice (without a planner, the first)."""
        if self.planning is None:
            return impl.params.options[0]
        return self.planning.choice(impl)

    def log(self, level: str, message: str, node: Any = None) -> None:
        """Publish a ``log`` event."""
        if self.bus.active:
            self.bus.emit(LogEvent, level=level, message=message,
                          routine=getattr(node, "routine", None), node=getattr(node, "node", None))

    async def sleep(self, seconds: float) -> None:
        """Sleep ``seconds`` of program time (× time_scale of wall time); stop interrupts it."""
        if seconds > 0 and self.time_scale > 0:
            await asyncio.sleep(seconds * self.time_scale)

    async def call(self, srv_id: str, method: str, params: dict[str, Any], timeout_s: float,
                   on_progress: Any = None) -> dict[str, Any]:
        """Call a service (errors: :class:`interpreter.rpc.ServiceError`).

        ``on_progress`` receives the service's progress notifications (robot motion).
        """
        if self.services is None:
            from interpreter.rpc import ServiceError

            raise ServiceError("unknown_service", "no services are connected", srv_id, method)
        if self.faults is not None:
            self._inject(srv_id, method)
        self._used.setdefault(srv_id, set()).add(method)
        if method == "set_digital_output" and isinstance(params, dict):
            port, value = params.get("port"), params.get("value")
            if isinstance(port, int) and isinstance(value, bool):
                self._switched[(srv_id, port)] = value
        if method == "execute_trajectory" and srv_id == "robot":
            return await self._execute(params, timeout_s, on_progress)
        return await self.services.call(srv_id, method, params, timeout_s)

    def _inject(self, srv_id: str, method: str) -> None:
        """Raise the ``error`` / ``timeout`` a fault at this node or service asks for."""
        from interpreter.rpc import ServiceError, ServiceTimeout

        assert self.faults is not None
        node = self.node
        routine, source = (node.routine, node.source) if node is not None else (None, None)
        spec = self.faults.fire(("error", "timeout"), routine, source, srv_id)
        if spec is None:
            return
        where = f"node {spec.node!r}" if spec.node else f"service {spec.service!r}"
        if spec.kind == "timeout":
            raise ServiceTimeout("timeout", f"injected fault at {where}: no answer", srv_id,
                                 method)
        raise ServiceError("injected", f"injected fault at {where}: the call failed", srv_id,
                           method)

    def _inject_drop(self, node: BNode) -> None:
        if self.faults is not None and self.faults.fire(("drop",), node.routine, node.source):
            if self.on_drop is None:
                raise NodeError("E_FAULT", "a `drop` fault needs the simulated cell")
            self.on_drop()

    async def _execute(self, params: dict[str, Any], timeout_s: float,
                       on_progress: Any = None) -> dict[str, Any]:
        """Execute a trajectory; one not confirmed within its budget is stopped (timeout)."""
        from interpreter.rpc import ServiceTimeout

        budget = execution_budget(params, self.time_scale)
        limit = timeout_s if budget is None else min(timeout_s, budget)
        self._robot_stopped = None
        loop = asyncio.get_running_loop()
        t0 = loop.time()
        seen = {"wall": t0, "t": 0.0, "reports": 0}

        def progress(p: Any) -> None:
            if isinstance(p, dict) and isinstance(p.get("t"), (int, float)):
                seen["wall"], seen["t"] = loop.time(), float(p["t"])
                seen["reports"] += 1
            if on_progress is not None:
                on_progress(p)

        call = asyncio.ensure_future(self.services.call(
            "robot", "execute_trajectory", params, timeout_s, on_progress=progress))
        def deadline() -> float:
            at = t0 + limit
            if budget is not None and seen["reports"]:
                # the rule again, on what remains from where the robot last said it was
                rest = execution_budget(params, self.time_scale, seen["t"])
                assert rest is not None
                at = min(max(at, seen["wall"] + rest), t0 + timeout_s)
            return at

        try:
            while not call.done():
                wait = deadline() - loop.time()
                if wait <= 0:
                    raise ServiceTimeout("timeout", "", "robot", "execute_trajectory")
                await asyncio.wait({call}, timeout=wait)
            result = call.result()
        except ServiceTimeout:
            call.cancel()
            await self.stop_robot()
            if budget is not None and budget <= timeout_s:
                since = (f"last reported progress {loop.time() - seen['wall']:.2g} s ago"
                         if seen["reports"] else "reported no progress")
                why = (f"the robot did not finish the trajectory in time (it {since}): "
                       "overrun, the robot was stopped; a controller that confirms late "
                       "needs a larger KILOBOT_OVERRUN_SLACK_S")
            else:
                why = f"the trajectory was not confirmed within {limit:g} s; the robot was stopped"
            raise ServiceTimeout("timeout", why, "robot", "execute_trajectory") from None
        except asyncio.CancelledError:
            call.cancel()
            await asyncio.shield(self.stop_robot())
            raise
        except BaseException:
            call.cancel()
            raise
        self.robot["trajectories"] += 1
        if isinstance(result, dict) and isinstance(result.get("t"), (int, float)):
            self.robot["motion_s"] += float(result["t"])
        if isinstance(result, dict) and result.get("completed") is False:
            # a motion stopped short is never success (UR's protective stop, MoveIt's
            # execution monitor): the caller takes its exception port
            from interpreter.rpc import ServiceError

            why = str(result.get("reason") or "the robot gave no reason")
            where = ""
            if isinstance(result.get("t"), (int, float)) and isinstance(
                    result.get("duration"), (int, float)):
                where = f" (at t = {result['t']:.3g} s of {result['duration']:.3g} s)"
            raise ServiceError("incomplete", f"the motion did not complete: {why}{where}",
                               "robot", "execute_trajectory")
        return result

    async def stop_robot(self) -> None:
        """Ask the robot to stop where it is (best effort, never raises)."""
        if self.services is None:
            return
        try:
            await asyncio.wait_for(self.services.call("robot", "stop", {}, 1.0), 1.5)
            self._robot_stopped = {"device": "robot", "action": "stop", "ok": True,
                                   "error": None}
        except Exception as e:  # noqa: BLE001 - the robot may be gone; the run reports that
            self._robot_stopped = {"device": "robot", "action": "stop", "ok": False,
                                   "error": getattr(e, "message", None) or repr(e)}

    async def drive_safe_state(self) -> list[dict[str, Any]]:
        """Drive what this run used to the cell's ``safe_state`` (planner/cell.py).

        The robot's motion is stopped; each output the run switched goes to its declared
        state (`keep`, `off`, `on`); each device the run called and declared `off` is
        stopped (vibrator, conveyor) or has the outputs the run switched on switched off
        (`io`). All calls run at once, each with a short timeout; nothing here raises or
        hangs. Returns ``[{"device", "action", "ok", "error"}]``.
        """
        if self.services is None or not self._used:
            return []
        from planner.cell import SafeState

        safe = getattr(self.cell, "safe_state", None) or SafeState()
        devices = {d.id: d for d in getattr(self.cell, "devices", None) or []}
        todo: list[tuple[str, str, str, str, dict[str, Any]]] = []  # device, action, call…
        kept: list[dict[str, Any]] = []
        if self._robot_stopped is not None:  # already stopped (overrun, stop mid-motion)
            kept.append(dict(self._robot_stopped))
        elif "execute_trajectory" in self._used.get("robot", ()):
            todo.append(("robot", "stop", "robot", "stop", {}))
        for srv, port in sorted(self._switched):
            if srv != "robot":
                continue
            state = safe.output(port)
            if state == "keep":
                kept.append({"device": f"robot/output/{port}", "action": "keep", "ok": True,
                             "error": None})
            else:
                todo.append((f"robot/output/{port}", state, "robot", "set_digital_output",
                             {"port": port, "value": state == "on"}))
        for srv in sorted(self._used):
            dev = devices.get(srv)
            if dev is None:
                continue
            if safe.device(srv) == "keep":
                kept.append({"device": srv, "action": "keep", "ok": True, "error": None})
            elif dev.kind in ("vibrator", "conveyor"):
                todo.append((srv, "stop", srv, "stop", {}))
            elif dev.kind == "io":
                for (s2, port), value in sorted(self._switched.items()):
                    if s2 == srv and value:
                        todo.append((f"{srv}/output/{port}", "off", srv, "set_digital_output",
                                     {"port": port, "value": False}))

        async def one(item: tuple[str, str, str, str, dict[str, Any]]) -> dict[str, Any]:
            device, action, srv, method, params = item
            try:
                await asyncio.wait_for(self.services.call(srv, method, params,
                                                          SAFE_STATE_CALL_S),
                                       SAFE_STATE_CALL_S + 0.5)
                return {"device": device, "action": action, "ok": True, "error": None}
            except Exception as e:  # noqa: BLE001 - recorded: the device may be gone
                msg = getattr(e, "message", None) or str(e) or type(e).__name__
                code = getattr(e, "code", None)
                return {"device": device, "action": action, "ok": False,
                        "error": f"{code}: {msg}" if code else msg}

        tasks = [asyncio.ensure_future(one(i)) for i in todo]
        done: list[dict[str, Any]] = []
        if tasks:
            finished, pending = await asyncio.wait(tasks, timeout=SAFE_STATE_TOTAL_S)
            for t in pending:
                t.cancel()
            for item, t in zip(todo, tasks, strict=True):
                if t in finished:
                    done.append(t.result())
                else:
                    done.append({"device": item[0], "action": item[1], "ok": False,
                                 "error": f"no answer within {SAFE_STATE_TOTAL_S:g} s"})
        out = done + kept
        for r in out:
            self.log("info" if r["ok"] else "warning",
                     f"safe state: {r['device']} {r['action']}: "
                     f"{'ok' if r['ok'] else r['error']}")
        return out

    # -- running -----------------------------------------------------------------------

    async def read_builtins(self) -> None:
        """Fill ``jps`` from the robot service (if any)."""
        if self.services is None:
            return
        r = await self.services.call("robot", "get_joints", {}, 10.0)
        if isinstance(r, dict) and isinstance(r.get("positions"), list):
            self.vars["jps"] = r["positions"]

    async def invoke_plan_routine(self, node: BNode) -> str | None:
        """Hook: a ``RoutineInvoke`` of a plan-routine is about to run.

        Return None to run the plan-routine node by node (what happens without a
        planner), or a port name (``PlanFailure``) to leave the invoking node
        through it instead of entering the routine. A planner-aware subclass plans
        here and keeps the plan for the motion nodes' ``execute``.
        """
        return None

    async def run(self) -> Outcome:
        """Run the program to its end; returns the :class:`Outcome` (never raises on faults)."""
        if self._started:
            raise RuntimeError("an Interpreter runs once")
        self._started = True
        self._task = asyncio.current_task()
        t0 = time.monotonic()
        self.bus.restart_clock()
        status: Literal["finished", "failed", "stopped"] = "finished"
        error: RunError | None = None
        listen = getattr(self.services, "listen", None)
        unlisten = listen(self._on_service_event) if callable(listen) else None
        try:
            try:
                self._in_await = True
                await self.read_builtins()
            except asyncio.CancelledError:
                raise
            except Exception as e:  # noqa: BLE001 - a service fault ends the run, named
                raise _Ended("failed", RunError(
                    code="E_SERVICE", message=f"cannot read the robot's joints: {e}")) from None
            finally:
                self._in_await = False
            await self._loop()
        except _Ended as e:
            status, error = e.status, e.error
        except _Stopped:
            status = "stopped"
        except asyncio.CancelledError:
            if not self._stop:
                raise
            if self._task is not None:
                self._task.uncancel()
            status = "stopped"
        finally:
            if unlisten is not None:
                unlisten()
        if status == "stopped" and self._fault is not None:
            status, error = "failed", self._fault
        safe_state = await self.drive_safe_state() if status != "finished" else []
        wall = time.monotonic() - t0
        inside = self.failed_inside.model_dump() if error and self.failed_inside else None
        self.bus.emit(RunEnded, status=status, error=error.model_dump() if error else None,
                      inside=inside)
        return Outcome(status, error, self.steps, wall,
                       user_view(self.vars, self.program.builtins), dict(self.robot),
                       safe_state)

    def _named(self, node: BNode) -> str:
        """A node as messages name it: its type, then its label (with its id) or its id."""
        return f"{node.impl.type} {node_name(self.program, node)}"

    def _fail(self, node: BNode, code: str, message: str) -> _Ended:
        return _Ended("failed", RunError(code=code, routine=node.routine, node=node.source, message=message))

    # -- the graph cursor's visitor (interpreter.cursor) -----------------------------------

    def passing(self, node: BNode) -> None:
        """The program passes a control-flow node: counted, observed and announced like
        every node (the loop does the same, inline, for the nodes it runs)."""
        steps = self.steps + 1
        if self.max_steps is not None and steps > self.max_steps:
            raise self._fail(node, "E_STEP_LIMIT", f"step limit of {self.max_steps} reached "
                             f"(at {self._named(node)})")
        self.steps = steps
        self.node = node
        if self.observer is not None:
            self.observer(node)
        if self.cursor.left and node.first and self.bus.active:
            self.bus.emit(NodeEntered, routine=node.routine, node=node.source, step=steps)

    def returned(self, invoker: BNode, port: str) -> None:
        """An exit returned to ``invoker``, which the cursor left by ``port``."""
        if self.cursor.left and self.bus.active:
            self.bus.emit(NodeLeft, routine=invoker.routine, node=invoker.source,
                          port=invoker.report[port])

    async def _loop(self) -> None:
        cur = self.cursor
        bus = self.bus
        max_steps = self.max_steps if self.max_steps is not None else float("inf")
        NODE, PLAN, PASSED = At.NODE, At.PLAN, At.PASSED  # noqa: N806 - hot loop locals
        faults = self.faults
        steps = self.steps
        next_yield = steps + YIELD_EVERY
        settle = True  # the cursor may be at a control-flow node: let it settle first
        at = NODE
        left = True  # cur.left, kept in a local on the hot path
        while True:
            if self._ctl:
                await self._control()
            elif steps >= next_yield:
                next_yield = steps + YIELD_EVERY
                await asyncio.sleep(0)
            if settle:
                try:
                    at = cur.settle(self, single=self._ctl)
                except Unwired as e:
                    raise self._unwired(e) from None
                steps = self.steps  # the nodes it passed count
                left = cur.left
                if at is PASSED:
                    continue
            node = cur.node
            steps += 1
            if steps > max_steps:
                raise self._fail(node, "E_STEP_LIMIT", f"step limit of {self.max_steps} "
                                 f"reached (at {self._named(node)})")
            self.steps = steps
            self.node = node
            if self.observer is not None:
                self.observer(node)
            if left and node.first and bus.active:
                bus.emit(NodeEntered, routine=node.routine, node=node.source, step=steps)
            try:
                if at is NODE:
                    if node.is_async:
                        self.exception = ""
                        self.exception_at = None
                        self._in_await = True
                        try:
                            port = await node.impl.execute(self)
                        finally:
                            self._in_await = False
                    else:
                        port = node.impl.execute(self)
                elif at is PLAN:
                    self.exception_at = None
                    self._in_await = True
                    try:
                        port = await self.invoke_plan_routine(node)
                    finally:
                        self._in_await = False
                    if port is None:
                        cur.enter()
                        settle = True
                        continue
                elif cur.end == STOPPED:
                    node.impl.execute(self)  # Stop: raises for status failed
                    raise _Ended("finished")
                else:
                    if bus.active:
                        bus.emit(NodeLeft, routine=node.routine, node=node.source, port=cur.end)
                    raise _Ended("finished")
            except ExpressionError as e:
                raise self._fail(node, "E_EXPRESSION", f"{self._named(node)}: "
                                 f"{e}") from None
            except NodeError as e:
                raise self._fail(node, e.code, f"{self._named(node)}: "
                                 f"{e.message}") from None
            except (_Ended, _Stopped, asyncio.CancelledError):
                raise
            except Exception as e:  # noqa: BLE001 - a fault in a node ends the run, named
                raise self._fail(node, "E_INTERNAL", f"{self._named(node)}: "
                                 f"{type(e).__name__}: {e}") from None
            if faults is not None:
                self._inject_drop(node)
            nxt = node.fast.get(port)
            if nxt is not None:
                # Cursor.take, inlined for the hot path: a normal port to a node that runs
                cur.node = nxt
                cur.left = left = port in node.last_ports
                settle = False
            else:
                try:
                    settle = cur.take(port)
                except Unwired as e:
                    raise self._unwired(e) from None
                left = cur.left
                if left and port in node.exception_ports:
                    key = (node.routine, node.source, node.report[port])
                    self.exceptions_taken[key] = self.exceptions_taken.get(key, 0) + 1
            at = NODE
            if left and bus.active:
                bus.emit(NodeLeft, routine=node.routine, node=node.source,
                         port=node.report[port])

    def _unwired(self, e: Unwired) -> _Ended:
        node, port = e.node, e.port
        if not e.known:
            return self._fail(node, "E_INTERNAL", f"{self._named(node)} "
                              f"returned unknown port {port!r}")
        if port in node.last_ports and self.bus.active:
            self.bus.emit(NodeLeft, routine=node.routine, node=node.source,
                          port=node.report[port])
        shown = node.report.get(port, port)
        why = f": {self.exception}" if self.exception else ""
        ended = self._fail(node, "E_UNHANDLED_EXCEPTION",
                           f"{node_name(self.program, node)} left through exception port "
                           f"{shown!r}, which is not wired{why}")
        at = self.exception_at
        if at is not None and at != (node.routine, node.source):
            self.failed_inside = NodePlace(routine=at[0], node=at[1])
        return ended



