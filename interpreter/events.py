"""Events of a run: pydantic models (the run's WebSocket messages) and the event bus.

Every event carries ``run_id``, ``seq`` (monotonic per run, from 1) and ``t``
(seconds since the run started). Delivery never blocks the interpreter: each
subscriber has its own bounded queue, and when a subscriber falls behind the
**oldest** queued event is dropped to make room (counted in
:attr:`EventQueue.dropped`; ``seq`` gaps show where). ``run_ended`` is always
delivered. With no subscriber, emitting costs one attribute test.

:class:`EventLog` keeps the events of a run (as JSON dicts) in bounded memory: the
latest in a ring, older ones in a spill file, read back a page at a time.
"""

from __future__ import annotations

import asyncio
import bisect
import contextlib
import itertools
import json
import os
import time
from collections import deque
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter


class NodePlace(BaseModel):
    """A node of the program: its routine and id."""

    routine: str = Field(..., description="Routine of the node.")
    node: str = Field(..., description="Node id (as in the program file).")


class RunError(BaseModel):
    """Why a run failed or was aborted (docs/language.md §8 `error`)."""

    model_config = ConfigDict(extra="allow")

    code: str = Field(..., description="Stable code, e.g. `E_UNHANDLED_EXCEPTION`, `E_ABORTED`.")
    routine: str | None = Field(None, description="Routine the error happened in, if any.")
    node: str | None = Field(None, description="Node id the error happened at, if any.")
    message: str = Field("", description="What went wrong, for people.")


class PlanOptionFailure(BaseModel):
    """Why one option of a PlannerSelect cannot be planned (none of them could)."""

    model_config = ConfigDict(extra="allow")

    select: str | None = Field(None, description="Id of the PlannerSelect node of the option.")
    option: str = Field("", description="The option (out-port) of that PlannerSelect.")
    path: list[str] = Field([], description=(
        "The options chosen from the first PlannerSelect of the plan-routine to this one."))
    node: str | None = Field(None, description="Node the planner could not satisfy, if known.")
    routine: str | None = Field(None, description="Routine of that node.")
    constraint: str = Field("", description=(
        "The constraint that could not be met; `not_tried` when the plan budget ran out first."))
    message: str = Field("", description="Why this option has no plan, for people.")


class CollidingPair(BaseModel):
    """Two things that collide: a robot body, the tool or a held object, and what it hits."""

    body: str = Field(..., description="Robot link, tool name or held object id.")
    other: str = Field(..., description="Obstacle, object id, or another robot body.")


class PlanCollision(BaseModel):
    """A configuration the planner found in collision, for the 3D view."""

    joints: list[float] = Field(..., description="The robot's joint positions there, radians.")
    pairs: list[CollidingPair] = Field([], description="What collides there, closest first.")


class PlanFailure(BaseModel):
    """Why the planner found no plan for an invocation of a plan-routine."""

    model_config = ConfigDict(extra="allow")

    node: str | None = Field(None, description="Node the planner could not satisfy, if known.")
    routine: str | None = Field(None, description="Routine of that node.")
    constraint: str = Field("", description="The constraint that could not be met.")
    message: str = Field("", description="Why there is no plan, for people.")
    counts: dict[str, Any] = Field({}, description="Counts the planner gathered while searching.")
    collision: PlanCollision | None = Field(None, description=(
        "When the planner's targets were all in collision (`constraint` `collision`): the "
        "robot's configuration at the first of them and what collides there."))
    options: list[PlanOptionFailure] = Field([], description=(
        "When no option of the routine's PlannerSelects can be planned (`constraint` "
        "`no_option`, `node` the first PlannerSelect): each option's own reason, one entry "
        "per path through the PlannerSelects; else empty."))


class EventBase(BaseModel):
    """Fields of every event."""

    #: Built with validation, so that fields typed as models (:class:`RunError`,
    #: :class:`PlanFailure`) hold those models when the emitter passes dicts. Only for
    #: events emitted a few times per run; the frequent ones skip validation.
    validated: ClassVar[bool] = False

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


class RunPaused(EventBase):
    """The run paused before a node (asked to, after a step, or at a breakpoint)."""

    type: Literal["run_paused"] = "run_paused"
    routine: str | None = Field(None, description="Routine of the node it paused before.")
    node: str | None = Field(None, description="The node it paused before.")
    reason: Literal["pause", "step", "breakpoint"] = Field(..., description=(
        "`pause` (asked), `step` (one node was run), `breakpoint` (the node has one)."))


class RunResumed(EventBase):
    """A paused run goes on."""

    type: Literal["run_resumed"] = "run_resumed"


class RunEnded(EventBase):
    """The run ended; the last event of a run."""

    type: Literal["run_ended"] = "run_ended"
    validated: ClassVar[bool] = True

    status: Literal["finished", "failed", "stopped"] = Field(..., description="How it ended.")
    error: RunError | None = Field(None, description="Why it failed; None when it did not.")
    inside: NodePlace | None = Field(None, description=(
        "When the run failed at a plan-routine that could not be planned (`error.node` is the "
        "invoking node, whose `PlanFailure` port is not wired): the node inside the "
        "plan-routine the planner could not satisfy. None otherwise. (The run result's "
        "`error` keeps its four keys, docs/language.md §8.)"))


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

    validated: ClassVar[bool] = True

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
    failure: PlanFailure | None = Field(
        None, description="Why no plan was found; None when one was.")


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


Event = Annotated[NodeEntered | NodeLeft | VariableChanged | LogEvent | RunPaused
                  | RunResumed | RunEnded | PlanningStarted | PlanningFinished | WaitingStarted | WaitingFinished
                  | RobotProgress | PreplanPosition,
                  Field(discriminator="type")]
#: Validates/parses any event (e.g. ``EVENT_ADAPTER.validate_python(d)``).
EVENT_ADAPTER: TypeAdapter = TypeAdapter(Event)
EVENT_TYPES: tuple[type[EventBase], ...] = (NodeEntered, NodeLeft, VariableChanged, LogEvent,
                                            RunPaused, RunResumed, RunEnded, PlanningStarted, PlanningFinished,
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

    def unsubscribe_all(self) -> None:
        """Stop delivering to every subscriber."""
        self._subs.clear()
        self.active = False

    def emit(self, cls: type[EventBase], **fields: Any) -> EventBase | None:
        """Build an event of ``cls`` and deliver it to every subscriber."""
        if not self._subs:
            return None
        self._seq += 1
        data = {"run_id": self.run_id, "seq": self._seq, "t": self._clock() - self._t0, **fields}
        ev = cls.model_validate(data) if cls.validated else cls.model_construct(**data)
        for q in self._subs:
            q.offer(ev)
        return ev


# --------------------------------------------------------------------------- the event log

LOG_MEMORY_EVENTS = 5_000
"""Events of a run kept in memory (the latest ones)."""

LOG_SPILL_BYTES = 16 * 1024 * 1024
"""Most bytes of a run's events written to its spill file (JSON lines, ~100,000 events)."""

_INDEX_EVERY = 256


class EventLog:
    """The events of one run (JSON-able dicts, each with its ``seq``), in bounded memory.

    Events are kept encoded (compact JSON bytes): a kept event is then one object the
    garbage collector does not look into, rather than a tree of dicts it walks on every
    full collection (with a server's 20 kept runs of 5,000 events each, those walks paused
    the event loop for a quarter of a second).

    The latest :data:`LOG_MEMORY_EVENTS` are in memory (a ring); older ones move to a
    spill file in ``spill_dir`` (a folder, or a function giving it, called on the first
    spill; the file is JSON lines, created on the first spill) until it holds
    ``spill_bytes``; later ones pushed out of the ring are dropped (counted in
    :attr:`dropped`). So a log keeps the beginning of a run (on disk) and its end (in
    memory); a gap in ``seq`` shows what was dropped between. Without ``spill_dir``
    nothing is spilled. :meth:`close` removes the file. Not thread-safe: use it from the
    event loop that appends.
    """

    def __init__(self, spill_dir: Any = None, name: str = "events",
                 memory: int = LOG_MEMORY_EVENTS, spill_bytes: int = LOG_SPILL_BYTES):
        if memory < 1:
            raise ValueError("memory must be >= 1")
        self.memory = memory
        self.spill_bytes = spill_bytes
        self._spill_dir = spill_dir
        self._name = name
        self._ring: deque[tuple[int, bytes]] = deque()
        #: Events appended; the last ``seq`` seen.
        self.total = 0
        self.last_seq = 0
        #: Events neither in memory nor on disk any more.
        self.dropped = 0
        self.path: Any = None
        self._writer: Any = None
        self._spilled = 0
        self._spill_last = 0
        self._bytes = 0
        self._full = False
        self._index: list[tuple[int, int]] = []  # (seq, byte offset) of every 256th spilled

    def __len__(self) -> int:
        """Events kept (in memory and on disk)."""
        return len(self._ring) + self._spilled

    @property
    def in_memory(self) -> int:
        """Events kept in memory."""
        return len(self._ring)

    @property
    def spilled(self) -> int:
        """Events kept in the spill file."""
        return self._spilled

    def append(self, event: dict) -> None:
        """Add the next event (its ``seq`` must not be lower than the last one's)."""
        seq = event.get("seq")
        seq = int(seq) if isinstance(seq, int) else self.last_seq
        self.last_seq = max(self.last_seq, seq)
        self.total += 1
        self._ring.append((seq, json.dumps(event, separators=(",", ":"), default=str).encode()))
        if len(self._ring) > self.memory:
            self._spill(*self._ring.popleft())

    def _spill(self, seq: int, encoded: bytes) -> None:
        if self._spill_dir is None or self._full:
            self.dropped += 1
            return
        line = encoded + b"\n"
        if self._bytes + len(line) > self.spill_bytes:
            self._full = True
            self.dropped += 1
            self.seal()
            return
        try:
            if self._writer is None:
                if self.path is None:
                    where = self._spill_dir() if callable(self._spill_dir) else self._spill_dir
                    self.path = Path(where) / f"{self._name}.jsonl"
                self._writer = open(self.path, "ab")  # noqa: SIM115 - kept open while appending
            self._writer.write(line)
        except OSError:
            self._full = True
            self.dropped += 1
            return
        if self._spilled % _INDEX_EVERY == 0:
            self._index.append((seq, self._bytes))
        self._bytes += len(line)
        self._spilled += 1
        self._spill_last = seq

    def page(self, after: int = 0, limit: int = 1000) -> list[dict]:
        """Up to ``limit`` kept events with ``seq > after``, oldest first."""
        out: list[dict] = []
        if limit <= 0:
            return out
        if self._spilled and self._spill_last > after:
            out.extend(self._read_spill(after, limit))
            if out:
                after = max(after, int(out[-1].get("seq") or 0))
        if len(out) < limit:
            start = bisect.bisect_right(self._ring, after, key=lambda x: x[0])
            out.extend(json.loads(b) for _, b in
                       itertools.islice(self._ring, start, start + limit - len(out)))
        return out

    def _read_spill(self, after: int, limit: int) -> list[dict]:
        if self._writer is not None:
            self._writer.flush()
        k = max(0, bisect.bisect_right(self._index, after, key=lambda x: x[0]) - 1)
        out: list[dict] = []
        try:
            with open(self.path, "rb") as f:
                f.seek(self._index[k][1])
                pos = self._index[k][1]
                for line in f:
                    pos += len(line)
                    if pos > self._bytes:
                        break
                    d = json.loads(line)
                    if int(d.get("seq") or 0) > after:
                        out.append(d)
                        if len(out) >= limit:
                            break
        except (OSError, ValueError):
            pass
        return out

    def seal(self) -> None:
        """Close the spill file for writing (the run ended); it can still be read."""
        if self._writer is not None:
            with contextlib.suppress(OSError):
                self._writer.close()
            self._writer = None

    def close(self) -> None:
        """Forget every event and remove the spill file."""
        self.seal()
        self._ring.clear()
        if self.path is not None:
            with contextlib.suppress(OSError):
                os.unlink(self.path)
        self._spilled = 0
        self._index.clear()
        self._full = True
