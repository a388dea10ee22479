"""Records of runs: everything a run did, kept on disk, exported as one JSON file, replayed.

A :class:`RecordBuilder` watches every event of a run as the server publishes it (before
the event log's bounds apply) and gathers what a replay needs: the variables, a snapshot
of all of them every :data:`SNAPSHOT_EVERY` changes, each plan with its trajectories (times
and joint positions), and each perception result. When the run ends, :meth:`RecordBuilder.build`
joins that to the events the run's log kept and to the run result: a :class:`RunRecord`,
the file ``GET /api/runs/{id}/record`` exports.

On disk a record is ``<workspace>/runs/<run_id>.record.json.gz`` (gzip of the JSON),
written when the run starts (program, options, no events yet) and when it ends, so that it
survives a restart; it goes when the run is forgotten (:data:`app.routers.runs.KEEP_RUNS`).

Bounded: the events are those the run's :class:`~interpreter.events.EventLog` kept (at most
5,000 in memory and 16 MiB spilled); ``robot_progress`` events are thinned to one per
:data:`PROGRESS_EVERY_S` of run time per motion (the first and last of each motion kept);
``planning_finished`` events carry their trajectories once, in :attr:`RunRecord.plans`,
not again in ``events``; plans and perception results stop at :data:`MAX_PLANS` and
:data:`MAX_PERCEPTION`, snapshots at :data:`MAX_SNAPSHOTS` (the last one, at the end, is
always there).

:class:`ReplayFrame` is what the 3D view shows of a record at one time (``POST
/api/replay/frame``, :mod:`app.routers.replay`).
"""

from __future__ import annotations

import contextlib
import gzip
import hashlib
import json
import logging
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from interpreter.faults import FaultSpec

log = logging.getLogger(__name__)

RECORD_FORMAT = "kilobot.run-record/1"
"""``format`` of a record file."""
SNAPSHOT_EVERY = 50
"""A snapshot of every variable is taken after this many variable changes (and at the end)."""
MAX_SNAPSHOTS = 400
"""Most snapshots kept (the one at the end is always added)."""
MAX_PLANS = 2_000
"""Most plans (with their trajectories) kept in a record."""
MAX_PERCEPTION = 2_000
"""Most perception results kept in a record."""
PROGRESS_EVERY_S = 0.05
"""Run time between two ``robot_progress`` events kept of one motion, seconds."""


def _round(x: Any, digits: int = 6) -> Any:
    return round(float(x), digits) if isinstance(x, int | float) else x


def _canonical(x: Any) -> Any:
    """``x`` with every whole float as an integer (``1.0`` → ``1``, as a browser writes it)."""
    if isinstance(x, float) and x.is_integer():
        return int(x)
    if isinstance(x, dict):
        return {k: _canonical(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_canonical(v) for v in x]
    return x


def program_digest(program: Any) -> str:
    """Digest of a program document: sha256 of its canonical JSON (keys sorted, no spaces,
    whole numbers without a decimal point), first 16 hex digits. Equal documents have equal
    digests, whatever their key order and however their numbers were written."""
    text = json.dumps(_canonical(program), sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# --------------------------------------------------------------------------- the file


class RecordTrajectory(BaseModel):
    """One planned movement: its times and joint positions."""

    node: str | None = Field(None, description="The motion node it moves for.")
    joint_names: list[str] = Field([], description="Joint names, in the order of `positions`.")
    duration: float = Field(0.0, description="Duration, seconds.")
    times: list[float] = Field([], description="Time of each point from the start of the "
                                               "movement, seconds.")
    positions: list[list[float]] = Field([], description="Joint positions at each point, "
                                                         "radians.")


class RecordPlan(BaseModel):
    """A plan the planner made for an invocation of a plan-routine (or why it made none)."""

    model_config = ConfigDict(extra="allow")

    seq: int = Field(..., description="`seq` of its `planning_finished` event.")
    t: float = Field(..., description="When planning finished, seconds since the run started.")
    routine: str = Field(..., description="The plan-routine.")
    invocation: int = Field(..., description="Which invocation of the routine (from 1).")
    node: str | None = Field(None, description="The invoking node.")
    preplanned: bool = Field(False, description="Planned ahead by the pre-planner.")
    ok: bool = Field(True, description="A plan was found.")
    planning_s: float = Field(0.0, description="Planner time, seconds.")
    steps: list[dict[str, Any]] = Field([], description="Per planned node: its choices "
                                                        "(as in `planning_finished`).")
    trajectories: list[RecordTrajectory] = Field([], description="The plan's movements.")
    failure: dict[str, Any] | None = Field(None, description="Why there is no plan.")


class RecordPerception(BaseModel):
    """A perception result: the value a `{service}_perception` variable got."""

    seq: int = Field(..., description="`seq` of its `variable_changed` event.")
    t: float = Field(..., description="Seconds since the run started.")
    variable: str = Field(..., description="The variable, e.g. `camera_perception`.")
    service: str = Field(..., description="The service that perceived, e.g. `camera`.")
    value: Any = Field(None, description="The result: objects with their poses and shapes.")


class RecordSnapshot(BaseModel):
    """Every variable of the run at one moment."""

    seq: int = Field(..., description="`seq` of the last event before the snapshot.")
    t: float = Field(..., description="Seconds since the run started.")
    values: dict[str, Any] = Field({}, description="Each variable's value.")


class RecordOptions(BaseModel):
    """How the run was asked to go (the options of `POST /api/runs`)."""

    speed: float | None = Field(None, description="Speed of simulated time (0: as fast as "
                                                  "possible).")
    preplan: bool = Field(True, description="Pre-planning on.")
    max_steps: int | None = Field(None, description="Step limit, if any.")
    breakpoints: list[str] = Field([], description="Breakpoints the run started with.")


class RunRecord(BaseModel):
    """Everything a run did, as one file (`GET /api/runs/{id}/record`)."""

    model_config = ConfigDict(extra="allow")

    format: Literal["kilobot.run-record/1"] = Field("kilobot.run-record/1",
                                                    description="Format and version.")
    run_id: str = Field(..., description="The run.")
    status: str = Field(..., description="`running` while it goes, then how it ended "
                                         "(`finished`, `failed`, `stopped`, `aborted`).")
    program_name: str = Field(..., description="Name of the program run.")
    program: dict[str, Any] | None = Field(None, description="The program document run "
                                                             "(docs/language.md §1).")
    revision: int | None = Field(None, description=(
        "Revision of the stored program the run ran, when it ran a stored one unchanged; "
        "None for a document with unsaved edits."))
    digest: str | None = Field(None, description=(
        "Digest of the program document (sha256 of its canonical JSON, 16 hex digits)."))
    cell: str | None = Field(None, description="Cell of the program.")
    scene: str | None = Field(None, description=(
        "Scene simulated: the one the run request named, else the cell's default scene (None: "
        "no scene serves the cell)."))
    seed: int | None = Field(None, description="Seed of the simulation.")
    options: RecordOptions = Field(RecordOptions(), description="Run options.")
    faults: list[FaultSpec] = Field([], description="Faults injected.")
    started_at: float | None = Field(None, description="Start, seconds since the epoch.")
    ended_at: float | None = Field(None, description="End, seconds since the epoch.")
    duration_s: float = Field(0.0, description="Time of the last event, seconds since the "
                                               "run started.")
    events: list[dict[str, Any]] = Field([], description=(
        "The run's events, oldest first, each with its `seq` and `t` (docs/language.md "
        "§8 and the run event types); `planning_finished` without its trajectories (they "
        "are in `plans`), `robot_progress` thinned."))
    events_emitted: int = Field(0, description="Events the run emitted in all.")
    events_left_out: int = Field(0, description=(
        "Events not in `events`: dropped by the bounded event log, or thinned "
        "`robot_progress`."))
    variables: list[RecordSnapshot] = Field([], description=(
        f"Snapshots of every variable: after each {SNAPSHOT_EVERY} changes, and at the end."))
    plans: list[RecordPlan] = Field([], description="Every plan, in order, with its "
                                                    "trajectories.")
    perception: list[RecordPerception] = Field([], description="Every perception result, "
                                                               "in order.")
    result: dict[str, Any] | None = Field(None, description="The run result "
                                                            "(docs/language.md §8).")


class ReplayFrame(BaseModel):
    """What the 3D view shows of a recorded run at one moment."""

    run_id: str = Field(..., min_length=1, max_length=100, description="The recorded run.")
    cell: str = Field(..., description="The run's cell.")
    t: float = Field(0.0, ge=0, description="The moment shown, seconds since the run started.")
    positions: list[float] | None = Field(None, max_length=64, description=(
        "Joint positions of the robot then, radians; None: the cell's home."))
    variables: dict[str, Any] = Field({}, description=(
        "Values then of the variables the 3D view draws: `{service}_perception` (perceived "
        "objects), `picked_objects` (held by the tool), `placed_objects`."))
    trajectories: list[RecordTrajectory] = Field([], max_length=200, description=(
        "Movements of the plan of that moment (their tool paths are drawn)."))


# --------------------------------------------------------------------------- building one


def _trajectory(entry: Any) -> RecordTrajectory | None:
    """``{node, trajectory}`` of a ``planning_finished`` event as a :class:`RecordTrajectory`."""
    if not isinstance(entry, dict):
        return None
    wire = entry.get("trajectory")
    if not isinstance(wire, dict):
        wire = entry
    points = wire.get("points")
    if not isinstance(points, list):
        return None
    times, positions = [], []
    for p in points:
        if isinstance(p, dict) and isinstance(p.get("positions"), list):
            times.append(_round(p.get("t", 0.0)))
            positions.append([_round(v) for v in p["positions"]])
    names = wire.get("joint_names")
    return RecordTrajectory(node=entry.get("node"),
                            joint_names=list(names) if isinstance(names, list) else [],
                            duration=times[-1] if times else 0.0, times=times,
                            positions=positions)


class RecordBuilder:
    """Gathers the record of one run from its events (see the module doc)."""

    def __init__(self, *, run_id: str, program_name: str, program: dict | None,
                 revision: int | None, cell: str | None, scene: str | None, seed: int | None,
                 options: RecordOptions, faults: list[FaultSpec], started_at: float | None):
        self.head = {"run_id": run_id, "program_name": program_name, "program": program,
                     "revision": revision,
                     "digest": program_digest(program) if program is not None else None,
                     "cell": cell, "scene": scene, "seed": seed,
                     "options": options.model_dump(mode="json"),
                     "faults": [f.model_dump(mode="json", exclude_none=True) for f in faults],
                     "started_at": started_at}
        self.variables: dict[str, Any] = {}
        self.changes = 0
        self.snapshots: list[dict] = []
        self.plans: list[dict] = []
        self.perception: list[dict] = []
        self.last = (0, 0.0)  # (seq, t) of the last event seen
        self._progress: dict[str, float] = {}  # motion node -> t of the last kept progress
        self._thinned: set[int] = set()  # seq of robot_progress events left out

    def see(self, ev: dict) -> None:
        """Take in one event (every event of the run, in order)."""
        seq, t = int(ev.get("seq") or 0), float(ev.get("t") or 0.0)
        self.last = (seq, t)
        kind = ev.get("type")
        if kind == "variable_changed":
            name = str(ev.get("name", ""))
            self.variables[name] = ev.get("value")
            self.changes += 1
            if name.endswith("_perception") and len(self.perception) < MAX_PERCEPTION:
                self.perception.append({"seq": seq, "t": t, "variable": name,
                                        "service": name[: -len("_perception")],
                                        "value": ev.get("value")})
            if self.changes % SNAPSHOT_EVERY == 0 and len(self.snapshots) < MAX_SNAPSHOTS:
                self.snapshots.append({"seq": seq, "t": t, "values": dict(self.variables)})
        elif kind == "planning_finished" and len(self.plans) < MAX_PLANS:
            trajs = [tr for tr in map(_trajectory, ev.get("trajectories") or []) if tr]
            self.plans.append({
                "seq": seq, "t": t, "routine": ev.get("routine"),
                "invocation": ev.get("invocation"), "node": ev.get("node"),
                "preplanned": bool(ev.get("preplanned")), "ok": bool(ev.get("ok")),
                "planning_s": _round(ev.get("planning_s", 0.0)),
                "steps": list(ev.get("steps") or []),
                "trajectories": [tr.model_dump(mode="json") for tr in trajs],
                "failure": ev.get("failure")})
        elif kind == "robot_progress":
            key = f"{ev.get('routine')}/{ev.get('node')}"
            fraction = float(ev.get("fraction") or 0.0)
            last = self._progress.get(key)
            if (last is None or float(ev.get("elapsed") or 0.0) == 0.0 or fraction >= 1.0
                    or t - last >= PROGRESS_EVERY_S):
                self._progress[key] = t
            else:
                self._thinned.add(seq)
            if fraction >= 1.0:
                self._progress.pop(key, None)

    def build(self, events: list[dict], *, status: str, result: dict | None,
              ended_at: float | None, emitted: int) -> dict:
        """The record (a :class:`RunRecord` as JSON) with ``events`` (those the log kept)."""
        kept = []
        for ev in events:
            if ev.get("type") == "robot_progress" and ev.get("seq") in self._thinned:
                continue
            if ev.get("type") == "planning_finished" and ev.get("trajectories"):
                ev = {**ev, "trajectories": []}
            kept.append(ev)
        seq, t = self.last
        if result is not None:
            result = _as_served(result)
        snapshots = list(self.snapshots)
        if self.variables and (not snapshots or snapshots[-1]["seq"] != seq):
            snapshots.append({"seq": seq, "t": t, "values": dict(self.variables)})
        return {"format": RECORD_FORMAT, **self.head, "status": status, "ended_at": ended_at,
                "duration_s": t, "events": kept, "events_emitted": emitted,
                "events_left_out": max(0, emitted - len(kept)), "variables": snapshots,
                "plans": self.plans, "perception": self.perception, "result": result}


def _as_served(result: dict) -> dict:
    """The run result as ``GET /api/runs/{id}/result`` serves it (every field there)."""
    from pydantic import ValidationError

    from app.routers.schemas import RunResult

    try:
        return RunResult.model_validate(result).model_dump(mode="json")
    except ValidationError:
        return result


# --------------------------------------------------------------------------- on disk


def record_path(folder: Path, run_id: str) -> Path:
    """Where the record of ``run_id`` is kept in a records folder."""
    return folder / f"{run_id}.record.json.gz"


def encode(record: dict) -> bytes:
    """A record as the bytes of its JSON file."""
    return json.dumps(record, separators=(",", ":"), default=str).encode()


def write_record(folder: Path, record: dict) -> int:
    """Write ``record`` (gzip of its JSON) atomically; returns the bytes written."""
    from app.store import atomic_write

    data = gzip.compress(encode(record), compresslevel=6, mtime=0)
    atomic_write(record_path(folder, str(record["run_id"])), data)
    return len(data)


def read_record(folder: Path, run_id: str) -> bytes | None:
    """The JSON bytes of the record of ``run_id`` kept in ``folder``; None when there is none
    (or it cannot be read: logged)."""
    p = record_path(folder, run_id)
    try:
        return gzip.decompress(p.read_bytes())
    except FileNotFoundError:
        return None
    except (OSError, EOFError, gzip.BadGzipFile) as e:
        log.warning("run record %s unreadable: %s", p.name, e)
        return None


def drop_record(folder: Path, run_id: str) -> None:
    """Remove the record of ``run_id`` (when the run is forgotten)."""
    with contextlib.suppress(OSError):
        record_path(folder, run_id).unlink(missing_ok=True)
