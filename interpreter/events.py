"""Events of a run: pydantic models (the run's WebSocket messages) and the event bus.

Every event carries ``run_id``, ``seq`` (monotonic per run, from 1) and ``t``
(seconds since the run started). Delivery never blocks the interpreter: each
subscriber has its own bounded queue, and when a subscriber falls behind the
**oldest** queued event is dropped to make room (counted in
:attr:`EventQueue.dropped`; ``seq`` gaps show where). ``run_ended`` is always
delivered. With no subscriber, emitting costs one attribute test.
"""

from __future__ import annotations

import asyncio
import time
from typing import Annotated, Any, Literal

from pydantic import BaseModel, Field, TypeAdapter


class EventBase(BaseModel):
    """Fields of every event."""

    run_id: str = Field(..., description="The run this event belongs to.")
    seq: int = Field(..., description="Sequence number within the run, from 1, no repeats.")
    t: float = Field(..., description="Seconds since the run started.")


class NodeEntered(EventBase):
    """The interpreter entered a node."""

    type: Literal["node_entered"] = "node_entered"
    routine: str = Field(..., description="Routine of the node.")
    node: str = Field(..., description="Node id (as in the program file).")
    step: int = Field(..., description="Step counter of the run when it was entered.")


class NodeLeft(EventBase):
    """The interpreter left a node through a port."""

    type: Literal["node_left"] = "node_left"
    routine: str = Field(..., description="Routine of the node.")
    node: str = Field(..., description="Node id.")
    port: str = Field(..., description="Out-port it left through.")


class VariableChanged(EventBase):
    """A variable got a new value."""

    type: Literal["variable_changed"] = "variable_changed"
    name: str = Field(..., description="Variable name.")
    value: Any = Field(None, description="The new value (JSON).")


class LogEvent(EventBase):
    """A log message (Log node, or the runtime)."""

    type: Literal["log"] = "log"
    level: Literal["debug", "info", "warning", "error"] = Field("info", description="Severity.")
    message: str = Field(..., description="The text.")
    routine: str | None = Field(None, description="Routine of the node that logged, if any.")
    node: str | None = Field(None, description="Node that logged, if any.")


class RunEnded(EventBase):
    """The run ended; the last event of a run."""

    type: Literal["run_ended"] = "run_ended"
    status: Literal["finished", "failed", "stopped"] = Field(..., description="How it ended.")
    error: dict[str, Any] | None = Field(
        None, description="`{code, routine, node, message}` when it failed.")


class PlanningStarted(EventBase):
    """The planner started on an invocation of a plan-routine."""

    type: Literal["planning_started"] = "planning_started"
    routine: str = Field(..., description="The plan-routine being planned.")
    node: str | None = Field(None, description="The RoutineInvoke node invoking it.")
    invocation: int = Field(..., description="Which invocation of the routine (from 1).")
    preplanned: bool = Field(..., description=(
        "True when planned ahead by the pre-planner, false when the program waits for it."))


class PlanningFinished(EventBase):
    """The planner finished an invocation: its choices, trajectories, or why it failed."""

    type: Literal["planning_finished"] = "planning_finished"
    routine: str = Field(..., description="The plan-routine.")
    node: str | None = Field(None, description="The RoutineInvoke node invoking it.")
    invocation: int = Field(..., description="Which invocation of the routine (from 1).")
    preplanned: bool = Field(..., description="True when planned ahead by the pre-planner.")
    ok: bool = Field(..., description="True when a plan was found.")
    planning_s: float = Field(..., description="Planner time, seconds.")
    steps: list[dict[str, Any]] = Field(default_factory=list, description=(
        "Per planned node: `node`, `kind`, chosen `objects`, `grasp`, `tool`, `symmetry`, "
        "`slot`, `option`, `ik_branch`, trajectory `duration`."))
    trajectories: list[dict[str, Any]] = Field(default_factory=list, description=(
        "`{node, trajectory}` per movement, the trajectory in the wire format."))
    failure: dict[str, Any] | None = Field(None, description=(
        "`{node, routine, constraint, message, counts}` when no plan was found."))


class WaitingStarted(EventBase):
    """The program stands still waiting for the plan of an invocation."""

    type: Literal["waiting_started"] = "waiting_started"
    routine: str = Field(..., description="The plan-routine.")
    node: str | None = Field(None, description="The RoutineInvoke node waiting.")
    invocation: int = Field(..., description="Which invocation of the routine (from 1).")


class WaitingFinished(EventBase):
    """The plan the program waited for is there."""

    type: Literal["waiting_finished"] = "waiting_finished"
    routine: str = Field(..., description="The plan-routine.")
    node: str | None = Field(None, description="The RoutineInvoke node.")
    invocation: int = Field(..., description="Which invocation of the routine (from 1).")
    waiting_s: float = Field(..., description="How long the program stood still, seconds.")
    hit: bool = Field(..., description="True when a pre-planned plan was used.")


class RobotProgress(EventBase):
    """Where the robot is along the trajectory it executes."""

    type: Literal["robot_progress"] = "robot_progress"
    routine: str = Field(..., description="Routine of the moving node.")
    node: str = Field(..., description="The motion node being executed.")
    elapsed: float = Field(..., description="Seconds since the start of the trajectory.")
    fraction: float = Field(..., description="Fraction of the trajectory done, 0..1.")
    positions: list[float] = Field(default_factory=list, description="Joint positions now.")


class PreplanPosition(EventBase):
    """Where the pre-planner's program counter is, and what it does there."""

    type: Literal["preplan_position"] = "preplan_position"
    routine: str | None = Field(None, description="Routine of the shadow program counter.")
    node: str | None = Field(None, description="Node of the shadow program counter.")
    state: Literal["advancing", "planning", "waiting", "reset"] = Field(..., description=(
        "`planning` an invocation ahead, `waiting` (stopped: for a value known only upon "
        "execution, the look-ahead limit, or the end), `reset` from the real state."))
    reason: str = Field("", description="Why it waits or was reset.")


Event = Annotated[NodeEntered | NodeLeft | VariableChanged | LogEvent | RunEnded
                  | PlanningStarted | PlanningFinished | WaitingStarted | WaitingFinished
                  | RobotProgress | PreplanPosition,
                  Field(discriminator="type")]
#: Validates/parses any event (e.g. ``EVENT_ADAPTER.validate_python(d)``).
EVENT_ADAPTER: TypeAdapter = TypeAdapter(Event)
EVENT_TYPES: tuple[type[EventBase], ...] = (NodeEntered, NodeLeft, VariableChanged, LogEvent,
                                            RunEnded, PlanningStarted, PlanningFinished,
                                            WaitingStarted, WaitingFinished, RobotProgress,
                                            PreplanPosition)

DEFAULT_QUEUE_SIZE = 10_000


class EventQueue(asyncio.Queue):
    """A subscriber's queue: bounded; when full, the oldest event is dropped."""

    def __init__(self, maxsize: int = DEFAULT_QUEUE_SIZE):
        super().__init__(maxsize=maxsize)
        #: Events dropped because this subscriber fell behind.
        self.dropped = 0

    def offer(self, event: EventBase) -> None:
        """Put without blocking, dropping the oldest queued event when full."""
        while True:
            try:
                self.put_nowait(event)
                return
            except asyncio.QueueFull:
                try:
                    self.get_nowait()
                    self.dropped += 1
                except asyncio.QueueEmpty:  # pragma: no cover - maxsize > 0
                    return


class EventBus:
    """Fans the events of one run out to its subscribers."""

    def __init__(self, run_id: str, clock=time.monotonic):
        self.run_id = run_id
        self._clock = clock
        self._t0 = clock()
        self._seq = 0
        self._subs: list[EventQueue] = []
        #: True while someone listens (the interpreter tests this before building an event).
        self.active = False

    def restart_clock(self) -> None:
        """Set t = 0 to now (at the start of the run)."""
        self._t0 = self._clock()

    def subscribe(self, maxsize: int = DEFAULT_QUEUE_SIZE) -> EventQueue:
        """A new queue receiving every later event."""
        q = EventQueue(maxsize)
        self._subs.append(q)
        self.active = True
        return q

    def unsubscribe(self, q: EventQueue) -> None:
        """Stop delivering to ``q``."""
        if q in self._subs:
            self._subs.remove(q)
        self.active = bool(self._subs)

    def emit(self, cls: type[EventBase], **fields: Any) -> EventBase | None:
        """Build an event of ``cls`` and deliver it to every subscriber."""
        if not self._subs:
            return None
        self._seq += 1
        ev = cls.model_construct(run_id=self.run_id, seq=self._seq,
                                 t=self._clock() - self._t0, **fields)
        for q in self._subs:
            q.offer(ev)
        return ev
