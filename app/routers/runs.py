"""``/api/runs``: start a program against the simulated services, control it, stream its events.

A run is an :class:`app.runner.Run`. The :class:`RunManager` keeps each run's
events so that a WebSocket opened late (or reopened with ``?since=<seq>``) replays
them before following live ones, and hands robot and planning events to the 3D
scene.

Memory is bounded: a run's events are an :class:`interpreter.events.EventLog` (the
latest :data:`~interpreter.events.LOG_MEMORY_EVENTS` in memory, older ones in a spill
file of at most :data:`~interpreter.events.LOG_SPILL_BYTES` in a temporary folder, the
rest dropped); a run that has ended releases its simulated world, services and
interpreter (:meth:`app.runner.Run.release`) and keeps its result and its event log;
beyond :data:`KEEP_RUNS` finished runs, the oldest are forgotten (log, spill file and
record removed).

With a ``records`` folder (``<workspace>/runs``), each run also leaves a small
JSON record — written when it starts and when it ends — so that after a server
restart (or crash) the runs of the previous process are listed, and one that was
still going shows as ``aborted``, never as ``running``. Beside it is the run's full
record (:mod:`app.records`: program, options, events, variables, plans with their
trajectories, perception results, result), exported by ``GET /api/runs/{id}/record``.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import os
import shutil
import tempfile
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fastapi import APIRouter, HTTPException, Query, Response, WebSocket

from app import records
from app.routers.compile import compile_document
from app.routers.deps import Runs, Store, api_error
from app.routers.schemas import (
    BreakpointsRequest,
    ErrorResponse,
    HelloMessage,
    RunCounts,
    RunInfo,
    RunList,
    RunRequest,
    RunResult,
    RunSummary,
    StreamEndMessage,
)
from app.routers.streams import refuse_unknown, stream
from app.store import StoreError
from interpreter.events import LOG_MEMORY_EVENTS, LOG_SPILL_BYTES, EventLog, EventQueue
from interpreter.faults import FaultError

log = logging.getLogger(__name__)

router = APIRouter(prefix="/api/runs", tags=["runs"],
                   responses={404: {"model": ErrorResponse, "description": "no run with that id"}})

KEEP_RUNS = 20
"""Finished runs remembered (events and result); older ones are forgotten."""

MAX_RUNS = 8
"""Runs going at once on one server, by default (``kilobot serve --max-runs``)."""
MAX_RUNS_PER_CELL = 4
"""Runs of one cell going at once, by default (``kilobot serve --max-runs-per-cell``).

Each run simulates its cell in its own world, and every run's plans share the server's
planner worker: beyond these, runs would slow each other down until timeouts fail them.
"""

PAGE_DEFAULT = 1000
"""Events per page of ``GET /api/runs/{id}/events`` when no ``limit`` is given."""
PAGE_MAX = 10_000
"""Most events per page of ``GET /api/runs/{id}/events``."""
LIST_DEFAULT = 50
"""Runs per page of ``GET /api/runs`` when no ``limit`` is given."""
LIST_MAX = 500
"""Most runs per page of ``GET /api/runs``."""

def event_dict(ev: Any) -> dict:
    """An interpreter event as a JSON-able dict."""
    if hasattr(ev, "model_dump"):
        return ev.model_dump(mode="json")
    return dict(ev)


@dataclass
class ManagedRun:
    """A run and what the server keeps of it."""

    run_id: str
    program: str
    scene: str | None
    run: Any
    cell: str | None = None
    status: str = "starting"
    log: EventLog = field(default_factory=EventLog)
    listeners: set[EventQueue] = field(default_factory=set)
    result: dict | None = None
    pump: asyncio.Task | None = None
    ended: asyncio.Event = field(default_factory=asyncio.Event)
    speed: float | None = None
    started_at: float | None = None
    ended_at: float | None = None
    #: Gathers the run's full record from its events (None for runs of an earlier process).
    record: records.RecordBuilder | None = None

    def summary(self) -> RunSummary:
        """The run as listed: state and figures, without the result."""
        if not self.ended.is_set():
            live = getattr(self.run, "status", None)
            if live in ("running", "paused"):
                self.status = live
        res = self.result if isinstance(self.result, dict) else None
        counts = error = None
        if res is not None:
            objects = res.get("objects") if isinstance(res.get("objects"), dict) else {}
            plans = res.get("plans")
            counts = RunCounts(steps=int(res.get("steps") or 0),
                               plans=len(plans) if isinstance(plans, list) else 0,
                               picked=int(objects.get("picked") or 0),
                               placed=int(objects.get("placed") or 0))
            err = res.get("error")
            error = str(err.get("code")) if isinstance(err, dict) and err.get("code") else None
        return RunSummary(run_id=self.run_id, status=self.status, program=self.program,
                          cell=self.cell, scene=self.scene, speed=self.speed,
                          started_at=self.started_at, ended_at=self.ended_at,
                          events=self.log.total, counts=counts, error_code=error)

    def info(self) -> RunInfo:
        """The run's public state, with its result once ended."""
        return RunInfo(**self.summary().model_dump(), result=self.result)


class RunManager:
    """The runs of this server process."""

    def __init__(self, scene=None, records: Path | None = None, workspace: Path | None = None,
                 max_runs: int = MAX_RUNS, max_runs_per_cell: int = MAX_RUNS_PER_CELL):
        from interpreter.preplan import PlannerPool

        self.runs: dict[str, ManagedRun] = {}
        self.scene = scene
        self.records = records
        #: The workspace whose ``cells/`` and ``scenes/`` names are also looked up in.
        self.workspace = workspace
        # One planner worker for every run of this server: its planners are built once per
        # cell (the worker process starts on the first plan, or when warmed).
        self.planner_pool = PlannerPool()
        #: Most runs going at once on this server, and of one cell (more are refused, 429).
        self.max_runs = max_runs
        self.max_runs_per_cell = max_runs_per_cell
        self._admitting: list[str | None] = []  # cells of runs admitted, still compiling
        self._spill_dir: Path | None = None
        #: Per run: events kept in memory, and bytes of the spill file.
        self.log_memory = LOG_MEMORY_EVENTS
        self.log_spill_bytes = LOG_SPILL_BYTES
        if records is not None:
            self._load_records()

    def _new_log(self, run_id: str) -> EventLog:
        """An event log spilling to this server's temporary folder."""
        return EventLog(self._spill_folder, run_id, self.log_memory, self.log_spill_bytes)

    def _spill_folder(self) -> Path:
        """This server's private folder of spill files, made when a run first spills."""
        if self._spill_dir is None:
            self._spill_dir = Path(tempfile.mkdtemp(prefix="kilobot-events-"))
        return self._spill_dir

    # -- records of runs (survive a restart) -------------------------------------------

    def _record(self, m: ManagedRun) -> None:
        if self.records is None:
            return
        from app.store import atomic_write

        data = {"run_id": m.run_id, "program": m.program, "scene": m.scene, "cell": m.cell,
                "status": m.status, "result": m.result, "events": m.log.total,
                "speed": m.speed, "started_at": m.started_at, "ended_at": m.ended_at,
                "pid": os.getpid(), "saved_at": time.time()}
        try:
            atomic_write(self.records / f"{m.run_id}.json", json.dumps(data, default=str))
        except OSError:
            log.exception("run %s: cannot write its record", m.run_id)

    def _write_full_record(self, m: ManagedRun) -> None:
        """Write the run's full record (:mod:`app.records`) beside its small one."""
        if self.records is None or m.record is None:
            return
        try:
            records.write_record(self.records, self._build_record(m))
        except OSError:
            log.exception("run %s: cannot write its full record", m.run_id)

    def _build_record(self, m: ManagedRun) -> dict:
        """The full record of a run this process ran (its events as its log kept them)."""
        assert m.record is not None
        events: list[dict] = []
        after = 0
        while True:
            page = m.log.page(after, PAGE_MAX)
            if not page:
                break
            events.extend(page)
            after = int(page[-1].get("seq") or after)
        return m.record.build(events, status=m.status, result=m.result, ended_at=m.ended_at,
                              emitted=m.log.total)

    def record_bytes(self, m: ManagedRun) -> bytes | None:
        """The JSON of the run's full record: as kept on disk, else built from memory;
        None when there is none (a run of an earlier server that kept none)."""
        if self.records is not None:
            data = records.read_record(self.records, m.run_id)
            if data is not None:
                return data
        if m.record is not None:
            return records.encode(self._build_record(m))
        return None

    def _load_records(self) -> None:
        """Runs of earlier server processes; those that were still going become ``aborted``."""
        self.records.mkdir(parents=True, exist_ok=True)
        found = []
        for p in self.records.glob("*.json"):
            try:
                d = json.loads(p.read_text(encoding="utf-8"))
                found.append((float(d.get("started_at") or d.get("saved_at") or 0), d))
            except (OSError, ValueError, AttributeError):
                log.warning("run record %s unreadable; ignored", p.name)
        found.sort(key=lambda x: x[0])
        for _, d in found[:-KEEP_RUNS]:
            if d.get("status") not in ("starting", "running", "paused"):
                self._drop_record(str(d.get("run_id", "")))
        for _, d in found[-KEEP_RUNS:]:
            rid = str(d.get("run_id", ""))
            if not rid or rid in self.runs:
                continue
            m = ManagedRun(run_id=rid, program=str(d.get("program", "program")),
                           scene=d.get("scene"), run=None, cell=d.get("cell"),
                           status=str(d.get("status", "aborted")), result=d.get("result"),
                           speed=_number(d.get("speed")), started_at=_number(d.get("started_at")),
                           ended_at=_number(d.get("ended_at")))
            if m.status in ("starting", "running", "paused") and not _alive_elsewhere(d):
                m.status = "aborted"
                m.result = {"status": "aborted", "error": {
                    "code": "E_ABORTED", "routine": None, "node": None,
                    "message": "the server stopped while the run was going; it was not "
                               "resumed (check where the robot is before running again)"}}
                m.ended_at = _number(d.get("saved_at"))
                self._record(m)
                self._mark_aborted(m)
            m.ended.set()
            self.runs[rid] = m

    def _mark_aborted(self, m: ManagedRun) -> None:
        """Give the full record of a run found aborted its status and result."""
        assert self.records is not None
        data = records.read_record(self.records, m.run_id)
        if data is None:
            return
        try:
            rec = json.loads(data)
            rec.update(status=m.status, result=m.result, ended_at=m.ended_at)
            records.write_record(self.records, rec)
        except (OSError, ValueError, AttributeError, KeyError):
            log.warning("run %s: its full record could not be marked aborted", m.run_id)

    # -- admission ---------------------------------------------------------------------

    def active(self, cell: str | None = None) -> int:
        """Runs admitted and not ended (of ``cell``, or all): starting ones included."""
        going = [m.cell for m in self.runs.values() if not m.ended.is_set()]
        going += self._admitting
        return len(going) if cell is None else sum(1 for c in going if c == cell)

    def _admit(self, cell: str | None) -> None:
        """Take a place for a run of ``cell``, or refuse it with 429 (nothing is started)."""
        total, here = self.active(), self.active(cell)
        limit = None
        if total >= self.max_runs:
            limit = f"{total} runs are going on this server (at most {self.max_runs})"
        elif here >= self.max_runs_per_cell:
            limit = (f"{here} runs of cell {cell!r} are going (at most "
                     f"{self.max_runs_per_cell} per cell)")
        if limit is not None:
            raise HTTPException(429, f"too many runs at once: {limit}; wait for one to end "
                                     "and start again (kilobot serve --max-runs and "
                                     "--max-runs-per-cell set the limits)",
                                headers={"Retry-After": "1"})
        self._admitting.append(cell)

    async def start(self, program: dict, req: RunRequest,
                    revision: int | None = None) -> ManagedRun:
        """Compile and start ``program``; 422 with the diagnostics when it does not compile,
        429 when :attr:`max_runs` (or :attr:`max_runs_per_cell`) runs are going already.
        ``revision``: the stored revision ``program`` is (for its record), if it is one.

        Compiling, and loading the cell for the 3D view, run in a worker thread: the event
        loop goes on serving every other request (and every run's services) meanwhile.
        """
        try:
            from app.runner import Run
        except ImportError as e:
            raise HTTPException(503, f"the runner is not available: {e}") from None
        from app.routers.deps import plain_name
        from app.sim.scene import default_scene

        scene = None
        if req.scene is not None:
            plain_name(req.scene, "scene")
            scene = await asyncio.to_thread(self._scene, req.scene)
        cell = program.get("cell") if isinstance(program, dict) else None
        cell = cell if isinstance(cell, str) else None
        self._admit(cell)
        try:
            result = await asyncio.to_thread(compile_document, program, self.workspace)
            if not result.ok:
                raise api_error(422, "the program has errors; fix them before running it",
                                code="compile_errors", where="body.program",
                                diagnostics=[d.model_dump() for d in result.diagnostics])
            if scene is not None:
                await asyncio.to_thread(self._check_scene_serves, scene, result.program.cell)
            else:  # the cell's default, resolved here so the run list and record name it
                scene = await asyncio.to_thread(default_scene, result.program.cell,
                                                self.workspace)
            scene_name = scene.name if scene is not None else None
            scale = req.wall_scale()
            try:
                run = Run(result.program, scene=scene, seed=req.seed,
                          time_scale=scale, preplan=req.preplan, max_steps=req.max_steps,
                          run_id=uuid.uuid4().hex[:12], planner_pool=self.planner_pool,
                          workspace=self.workspace, faults=req.faults,
                          breakpoints=req.breakpoints)
            except FaultError as e:
                raise api_error(422, str(e), code="bad_fault", where="body.faults") from None
            rid = run.id
            m = ManagedRun(run_id=str(rid), program=str(program.get("name", "program")),
                           scene=scene_name, run=run, cell=cell, log=self._new_log(str(rid)),
                           speed=0.0 if scale == 0 else 1.0 / scale, started_at=time.time())
            m.record = records.RecordBuilder(
                run_id=m.run_id, program_name=m.program, program=program, revision=revision,
                cell=cell, scene=scene_name, seed=req.seed,
                options=records.RecordOptions(speed=m.speed, preplan=req.preplan,
                                              max_steps=req.max_steps,
                                              breakpoints=req.breakpoints),
                faults=req.faults, started_at=m.started_at)
            queue = run.subscribe()
            self.runs[m.run_id] = m
        finally:
            self._admitting.remove(cell)
        self._forget_old()
        try:
            if self.scene is not None and m.cell:
                # Loading a cell's meshes takes a moment: not on the event loop.
                await asyncio.to_thread(self.scene.follow_run, m.run_id, m.cell)
            await run.start()
        except BaseException:
            m.status, m.result = "failed", {"status": "failed", "error": {
                "code": "E_INTERNAL", "routine": None, "node": None,
                "message": "the run could not be started"}}
            m.ended_at = time.time()
            m.ended.set()
            raise
        m.status = "running"
        self._record(m)
        self._write_full_record(m)  # program and options now: kept if the server dies
        m.pump = asyncio.create_task(self._pump(m, queue))
        return m

    def _scenes(self) -> list[tuple[str, Any]]:
        """The scenes runs may name: (name, loaded scene), in search-path order; files that
        do not load, or whose name two files share, are left out."""
        from app.sim.scene import load_scene
        from app.store import NAME_RE
        from planner.cell import CellError, duplicate_of, sample_files

        files = [f for f in sample_files("scenes", self.workspace) if NAME_RE.match(f.name)]
        out = []
        for f in files:
            if duplicate_of(f, files) is not None:
                continue
            try:
                out.append((f.name, load_scene(f.path)))
            except CellError:
                continue
        return out

    def _scene(self, name: str) -> Any:
        """The scene ``name`` of the search path, loaded; 422 naming it and listing the
        available ones when there is none (or it does not load)."""
        from app.sim.scene import load_scene
        from planner.cell import CellError, samples_dir

        try:
            return load_scene(name, self.workspace)
        except CellError as e:
            available = [n for n, _ in self._scenes()]
            why = str(e).replace(str(samples_dir()), "samples")
            if self.workspace is not None:
                why = why.replace(str(self.workspace), "<workspace>")
            raise api_error(
                422, f"scene {name!r} cannot be used: {why}; available scenes: "
                     f"{', '.join(available) or 'none'} (GET /api/scenes)",
                code="unknown_scene", where="body.scene", available=available) from None

    def _check_scene_serves(self, scene: Any, cell: Any) -> None:
        """422 when ``scene`` lacks what ``cell`` needs, listing the scenes that serve it."""
        problems = scene.check_cell(cell)
        if not problems:
            return
        available = [n for n, s in self._scenes() if not s.check_cell(cell)]
        shown = "; ".join(problems[:3]) + (f" ({len(problems) - 3} more)"
                                           if len(problems) > 3 else "")
        raise api_error(
            422, f"scene {scene.name!r} does not serve cell {cell.name!r}: {shown}; "
                 "scenes that serve it: "
                 f"{', '.join(available) or 'none'} (GET /api/scenes)",
            code="scene_not_for_cell", where="body.scene", available=available)

    async def _pump(self, m: ManagedRun, queue: asyncio.Queue) -> None:
        try:
            while True:
                ev = await queue.get()
                if ev is None:
                    break
                d = event_dict(ev)
                self._publish(m, d)
                if d.get("type") == "run_ended":
                    m.status = str(d.get("status", "finished"))
                    break
            res = await m.run.wait()
            result = res.model_dump(mode="json") if hasattr(res, "model_dump") else dict(res)
            # Free the world, services and interpreter now (before the result shows).
            with contextlib.suppress(Exception):
                m.run.release()
            m.result = result
            m.status = str(m.result.get("status", m.status))
        except Exception as e:  # a fault of the runner: the run failed, the server goes on
            log.exception("run %s", m.run_id)
            m.status = "failed"
            m.result = m.result or {"status": "failed", "error": {"code": "internal",
                                                                   "message": str(e)}}
        finally:
            m.run.unsubscribe(queue)
            m.log.seal()
            m.ended_at = time.time()
            if m.record is not None and self.records is not None:
                # (the log is sealed: nothing appends to it while the thread reads it)
                try:
                    await asyncio.shield(asyncio.to_thread(self._write_full_record, m))
                except asyncio.CancelledError:
                    pass
            end = StreamEndMessage(run_id=m.run_id, status=m.status).model_dump()
            for q in list(m.listeners):
                q.offer(end)
            m.ended.set()
            self._record(m)
            self._forget_old()

    def _publish(self, m: ManagedRun, d: dict) -> None:
        m.log.append(d)
        if m.record is not None:
            m.record.see(d)
        t = d.get("type")
        if t == "run_paused":
            m.status = "paused"
        elif t == "run_resumed":
            m.status = "running"
        for q in list(m.listeners):
            q.offer(d)
        if self.scene is not None:
            try:
                self.scene.on_event(m.run_id, d)
            except Exception:
                log.exception("3D scene could not show event %s", t)

    def _forget_old(self) -> None:
        """Forget the oldest finished runs beyond :data:`KEEP_RUNS` (log, spill file, record)."""
        done = [r for r in self.runs.values() if r.ended.is_set()]
        for r in done[: max(0, len(done) - KEEP_RUNS)]:
            self.runs.pop(r.run_id, None)
            r.log.close()
            self._drop_record(r.run_id)

    def _drop_record(self, run_id: str) -> None:
        if self.records is not None and run_id:
            with contextlib.suppress(OSError):
                (self.records / f"{run_id}.json").unlink(missing_ok=True)
            records.drop_record(self.records, run_id)

    def get(self, run_id: str) -> ManagedRun:
        """A run by id; 404 if unknown."""
        m = self.runs.get(run_id)
        if m is None:
            raise api_error(404, f"no run with id {run_id!r}", code="unknown_run",
                            where="path.run_id")
        return m

    async def stop_all(self) -> None:
        """Stop every run still going (server shutdown)."""
        for m in list(self.runs.values()):
            if not m.ended.is_set():
                with contextlib.suppress(Exception):
                    m.run.stop()
                with contextlib.suppress(Exception):
                    await asyncio.wait_for(m.ended.wait(), 5)
            if m.pump and not m.pump.done():
                m.pump.cancel()
        for m in self.runs.values():
            m.log.close()
        if self._spill_dir is not None:
            shutil.rmtree(self._spill_dir, ignore_errors=True)
            self._spill_dir = None
        self.planner_pool.close()

    async def warm(self, cell_name: str) -> None:
        """Load the robot model of a cell and build its planner in the worker now, so the
        first run starts at once.

        A cell that cannot be loaded or built is logged in one line (its first run will
        report it in full).
        """
        from planner.cell import load_cell
        from planner.robot import shared_robot

        try:
            cell = await asyncio.to_thread(load_cell, cell_name, self.workspace)
            # the simulated worlds' robot model (this process), then the planner (its worker)
            await asyncio.to_thread(shared_robot, cell)
            seconds = await self.planner_pool.warm(cell)
            log.info("planner for cell %s ready in %.1f s", cell_name, seconds)
        except asyncio.CancelledError:
            raise
        except Exception as e:  # noqa: BLE001 - warming is only a head start
            log.warning("planner for cell %r not prepared: %s", cell_name,
                        " ".join(f"{type(e).__name__}: {e}".split()))

    async def warm_program(self, store: Any, name: str | None) -> None:
        """Build the planner of the cell that program ``name`` (of ``store``) names.

        Found from the program's data; a program that cannot be read, or names no cell by
        name, is logged in one line.
        """
        from app.store import NAME_RE

        if name is None:
            return
        try:
            program = store.get(name).program
        except (StoreError, OSError) as e:
            log.warning("planner not prepared: program %r cannot be read: %s", name, e)
            return
        cell = program.get("cell") if isinstance(program, dict) else None
        if not isinstance(cell, str) or not NAME_RE.match(cell):
            log.warning("planner not prepared: program %r names no cell by name (cell: %r)",
                        name, cell)
            return
        await self.warm(cell)


def _number(value: Any) -> float | None:
    """``value`` as a float when it is a number (fields of a run record), else None."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value)


def _alive_elsewhere(record: dict) -> bool:
    """Whether the run's record was written by another process that is still alive."""
    try:
        pid = int(record.get("pid", 0))
    except (TypeError, ValueError):
        return False
    if pid <= 0 or pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@router.post(
    "", response_model=RunInfo, status_code=201, summary="Start a run",
    responses={
        201: {"description": "Started; `Location` is the run's URL",
              "headers": {"Location": {"description": "`/api/runs/{run_id}`",
                                       "schema": {"type": "string"}}}},
        404: {"model": ErrorResponse, "description": "no stored program of that name"},
        422: {"model": ErrorResponse, "description": (
            "the request is not valid (`invalid_request`), the program does not compile "
            "(`compile_errors`, with `diagnostics`), the scene is unknown (`unknown_scene`) or "
            "does not serve the program's cell (`scene_not_for_cell`), both with `available`")},
        429: {"model": ErrorResponse, "description": "too many runs are going"}})
async def start_run(body: RunRequest, runs: Runs, store: Store, response: Response) -> RunInfo:
    """Start a program (posted, or stored by name) against the simulated cell."""
    program = body.program
    revision = None
    if program is None:
        if not body.program_name:
            raise api_error(422, "give `program` (a document) or `program_name`",
                            code="invalid_request", where="body")
        try:
            stored = store.get(body.program_name)
        except StoreError as e:
            raise api_error(e.status, str(e), where="body.program_name") from None
        program, revision = stored.program, stored.revision
    else:
        revision = _stored_revision(store, program)
    m = await runs.start(program, body, revision=revision)
    response.headers["Location"] = f"{router.prefix}/{m.run_id}"
    return m.info()


@router.get("", response_model=RunList, summary="List runs")
def list_runs(
        runs: Runs,
        limit: int = Query(LIST_DEFAULT, ge=1, le=LIST_MAX, description=(
            f"Most runs returned (default {LIST_DEFAULT}, at most {LIST_MAX}).")),
        offset: int = Query(0, ge=0, description="Runs skipped, newest first."),
) -> RunList:
    """Runs this server knows, newest first, going ones included: each as a summary (status,
    program, cell, times, counts); the result is at ``GET /api/runs/{id}``."""
    # by start time; runs of an older server's records (no start time) last, as kept
    order = sorted(enumerate(runs.runs.values()), reverse=True,
                   key=lambda im: (im[1].started_at or 0.0, im[0]))
    newest = [m for _, m in order]
    return RunList(runs=[m.summary() for m in newest[offset:offset + limit]],
                   total=len(newest), offset=offset, limit=limit)


@router.get("/{run_id}", response_model=RunInfo, summary="Run status")
def get_run(run_id: str, runs: Runs) -> RunInfo:
    """Status of a run (and its result once ended)."""
    return runs.get(run_id).info()


@router.get("/{run_id}/result", response_model=RunResult, summary="Run result",
            responses={409: {"model": ErrorResponse, "description": "the run is still going"}})
def get_result(run_id: str, runs: Runs) -> dict[str, Any]:
    """The run result (docs/language.md §8); 409 while the run is still going."""
    m = runs.get(run_id)
    if m.result is None:
        raise api_error(409, f"run {run_id} has not ended yet (status {m.status})",
                        code="run_going", where="path.run_id")
    return m.result


def _stored_revision(store: Any, program: dict) -> int | None:
    """The revision of the stored program that ``program`` is unchanged, if it is one (a
    program of the same name whose document has the same digest)."""
    from app.store import NAME_RE

    name = program.get("name") if isinstance(program, dict) else None
    if not isinstance(name, str) or not NAME_RE.match(name):
        return None
    try:
        stored = store.get(name)
    except (StoreError, OSError, ValueError):
        return None
    same = records.program_digest(stored.program) == records.program_digest(program)
    return stored.revision if same else None


@router.get(
    "/{run_id}/record", summary="The run's record, as one file",
    response_class=Response,
    responses={200: {"model": records.RunRecord, "content": {"application/json": {}},
                     "description": "The record (`Content-Disposition`: a file name)"},
               409: {"model": ErrorResponse, "description": "the run is still going"}})
async def get_record(run_id: str, runs: Runs) -> Response:
    """Everything the run did, as one JSON file (`app/records.py`, README *Record and
    replay*): program document with its revision and digest, cell, scene, seed, options,
    faults, every event with its time, snapshots of the variables, every plan with its
    trajectories (times and joint positions), every perception result and the run result.
    Kept on disk in the workspace, so it survives a restart; 409 while the run is going."""
    m = runs.get(run_id)
    if not m.ended.is_set():
        raise api_error(409, f"run {run_id} has not ended yet (status {m.status}); its "
                             "record is complete once it has", code="run_going",
                        where="path.run_id")
    data = await asyncio.to_thread(runs.record_bytes, m)
    if data is None:
        raise api_error(404, f"run {run_id} has no record (a run of an older server, "
                             "which kept none)", code="no_record", where="path.run_id")
    return Response(data, media_type="application/json", headers={
        "Content-Disposition": f'attachment; filename="run-{run_id}.json"'})


@router.get("/{run_id}/events", summary="Events so far, a page at a time")
async def get_events(
        run_id: str, runs: Runs,
        after: int | None = Query(None, ge=0, description=(
            "Return events with `seq` above this (0: from the start). Continue with the "
            "last event's `seq`; a page ending with `stream_end` is the last one.")),
        limit: int = Query(PAGE_DEFAULT, ge=1, le=PAGE_MAX, description=(
            f"Most items returned (default {PAGE_DEFAULT}, at most {PAGE_MAX}).")),
        since: int | None = Query(None, ge=0, description="Old name of `after`.",
                                  deprecated=True),
) -> list[dict[str, Any]]:
    """The run's kept events with ``seq > after``, oldest first, at most ``limit`` items.

    As on the WebSocket, the stream of an ended run ends with a ``stream_end`` message (it
    has no ``seq``): the page that holds the last event ends with it when there is room,
    else the next page is that message alone. A page without it is the end *so far*: the
    run is going.

    A run keeps the latest 5,000 events in memory and older ones in a spill file (16 MiB);
    events beyond are dropped, which shows as a gap in ``seq``. The WebSocket streams
    them live.
    """
    m = runs.get(run_id)
    start = after if after is not None else (since or 0)
    ended = m.ended.is_set()  # read before the page: an event logged after it is not missed
    page = m.log.page(start, limit)
    if ended and len(page) < limit:
        page.append(StreamEndMessage(run_id=m.run_id, status=m.status).model_dump())
    return page


def _control(name: str):
    async def control(run_id: str, runs: Runs) -> RunInfo:
        m = runs.get(run_id)
        if m.ended.is_set():
            raise api_error(409, f"run {run_id} has already ended ({m.status})",
                            code="run_ended", where="path.run_id")
        if name != "stop":
            # Run.pause/step before the interpreter exists (services still starting) would be
            # lost: wait for it briefly.
            for _ in range(200):
                if getattr(m.run, "interpreter", True) is not None or m.ended.is_set():
                    break
                await asyncio.sleep(0.05)
        r = getattr(m.run, name)()
        if asyncio.iscoroutine(r):
            await r
        if name == "stop":
            with contextlib.suppress(asyncio.TimeoutError):
                await asyncio.wait_for(m.ended.wait(), 5)
        await asyncio.sleep(0)
        return m.info()

    control.__name__ = f"{name}_run"
    control.__doc__ = f"{name.capitalize()} a run."
    return control


for _name in ("stop", "pause", "resume", "step"):
    router.add_api_route(f"/{{run_id}}/{_name}", _control(_name), methods=["POST"],
                         response_model=RunInfo, summary=f"{_name.capitalize()} a run",
                         responses={409: {"model": ErrorResponse,
                                          "description": "the run has already ended"}})


@router.put("/{run_id}/breakpoints", response_model=RunInfo,
            responses={404: {"model": ErrorResponse, "description": "no such run"},
                       409: {"model": ErrorResponse, "description": "the run has already ended"}})
async def set_breakpoints(run_id: str, body: BreakpointsRequest, runs: Runs) -> RunInfo:
    """Replace the nodes the run pauses before (docs/language.md §8 *Breakpoints*)."""
    m = runs.get(run_id)
    if m.ended.is_set():
        raise api_error(409, f"run {run_id} has already ended ({m.status})",
                        code="run_ended", where="path.run_id")
    m.run.set_breakpoints(body.breakpoints)
    return m.info()


@router.websocket("/{run_id}/events")
async def run_events(ws: WebSocket, run_id: str, since: int = 0) -> None:
    """Every kept event of the run with ``seq > since`` (0: from the start), then live
    ones, then stream_end. A client that reconnects passes the last ``seq`` it got.

    For a run this server does not know, the socket is accepted and closed at once with
    code 4404 (:data:`app.routers.streams.UNKNOWN_CLOSE`), reason ``unknown run: …``."""
    runs: RunManager = ws.app.state.runs
    m = runs.runs.get(run_id)
    if m is None:
        await refuse_unknown(ws, f"run: no run with id {run_id}")
        return
    await stream(ws, m, since, HelloMessage(stream="run").model_dump(),
                 lambda: StreamEndMessage(run_id=m.run_id, status=m.status).model_dump())
