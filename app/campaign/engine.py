"""Running a campaign on Ray: every run one task, results appended as they arrive.

    plan = prepare(load_campaign("bin_picking"))
    summary = execute(plan, out=Path("out"), workers=2)          # local Ray
    summary = execute(plan, out=Path("out"), address="auto")     # a running cluster

Ray runs on this machine by default (``ray.init(num_cpus=workers)``, no dashboard, quiet
logs) or joins a cluster at ``address`` (``auto``, ``host:port`` or ``ray://…``). The
driver keeps at most a few tasks per CPU in flight and only counters in memory: each
finished run is one line appended to ``<out>/results.jsonl`` (flushed at once), and the
report is made from that file at the end. So memory stays flat however many runs there
are, and a campaign stopped at any point resumes from ``--out``: the runs already in the
file are not run again (a results folder is only resumed by the same campaign: the same
:meth:`app.campaign.spec.Campaign.digest`).

A task whose worker dies (the process killed, its node gone) is run once more and its
record marked ``retried``; if the second attempt is lost too the run is recorded with
status ``lost`` — so every run is accounted for exactly once. The concrete scene of every
failing run is written to ``<out>/scenes/run-<index>.yaml``: the report's replay command
runs it with ``kilobot run``.
"""

from __future__ import annotations

import json
import logging
import os
import shlex
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from app.campaign.spec import Campaign, CampaignError
from app.campaign.variation import RunVariation, check_variation, derive, scene_document

log = logging.getLogger(__name__)

RESULTS = "results.jsonl"
"""The append-only results file of a results folder: one JSON record per line."""

IN_FLIGHT_PER_CPU = 2
"""Tasks submitted ahead per CPU of the cluster (enough to keep every worker busy)."""

WAIT_S = 0.5
"""Longest the driver waits for a result before checking for a stop request."""

WORKER_ENV = {"KILOBOT_OVERRUN_SLACK_S": "5", "KILOBOT_HEARTBEAT_TIMEOUT_S": "5"}
"""Environment of the runs (when this process starts or joins Ray), unless the driver's own
environment sets these: a campaign keeps every CPU busy, and a run's result must not depend
on how busy the machine is (a robot confirming a time-scale-0 motion late, a service
connection answering a ping late). A replay with ``kilobot run`` on a quiet machine needs
neither."""


@dataclass
class CampaignPlan:
    """A campaign with everything it refers to resolved and checked."""

    campaign: Campaign
    program_path: Path
    program: dict[str, Any]
    scene: Any  # app.sim.Scene: the base scene
    cell: str

    def variation(self, index: int) -> RunVariation:
        """Run ``index``'s concrete scene and values."""
        return derive(self.campaign, self.scene, index)

    def job(self, index: int, attempt: int = 1) -> dict[str, Any]:
        """The task data of run ``index`` (see :func:`app.campaign.runner.run_job`)."""
        v = self.variation(index)
        return {"index": index, "seed": v.seed, "attempt": attempt, "program": self.program,
                "base_dir": str(self.program_path.parent), "scene": scene_document(v.scene),
                "values": v.values, "options": self.campaign.run.model_dump(mode="json")}

    def replay_command(self, index: int, scene_file: Path, seed: int) -> str:
        """The ``kilobot run`` command that replays run ``index`` from its scene file."""
        r = self.campaign.run
        parts = ["kilobot", "run", _shown(self.program_path), "--scene", _shown(scene_file),
                 "--seed", str(seed), "--time-scale", f"{r.time_scale:g}"]
        if not r.preplan:
            parts.append("--no-preplan")
        if r.max_steps is not None:
            parts += ["--max-steps", str(r.max_steps)]
        return " ".join(shlex.quote(p) for p in parts) + " --json"


def _shown(p: Path) -> str:
    """``p`` relative to the working directory when it is under it, else absolute."""
    p = p.resolve()
    try:
        return str(p.relative_to(Path.cwd()))
    except ValueError:
        return str(p)


def prepare(campaign: Campaign, workspace: Path | None = None) -> CampaignPlan:
    """Resolve and check what ``campaign`` names: the program (it must compile), its cell,
    the base scene (it must serve the cell) and the variation (it must fit the scene).
    Raises :class:`CampaignError` naming the field."""
    from app.sim import default_scene, load_scene
    from interpreter.compiler import compile_program, read_program_json
    from interpreter.program import ProgramError
    from planner.cell import CellError, resolve_sample

    src = campaign.source or campaign.name
    base = campaign.base_dir()

    def find(value: str, kind: str) -> Path:
        """A path relative to the campaign file; else a name, first in the campaign file's
        own sample folder (``samples/campaigns/x.yaml`` → ``samples/programs/``), then (for
        a program) in the workspace's program store, then on the search path."""
        p = Path(value)
        if not p.is_absolute() and (base / p).exists():
            return base / p
        roots = [base.parent] if campaign.source else []
        if workspace is not None and kind == "programs":
            roots.append(Path(workspace))
        for root in roots:
            for suffix in (".json", ".yaml", ".yml"):
                if p.suffix == "" and (root / kind / f"{value}{suffix}").is_file():
                    return root / kind / f"{value}{suffix}"
        return resolve_sample(value, kind, workspace)

    try:
        program_path = find(campaign.program, "programs")
        doc = read_program_json(program_path)
    except (CellError, ProgramError) as e:
        raise CampaignError(f"{src}: program: {e}") from None
    compiled = compile_program(doc, base_dir=program_path.parent, workspace=workspace)
    if not compiled.ok or compiled.program is None:
        error = compiled.errors[0] if compiled.errors else "no program"
        raise CampaignError(f"{src}: program: {program_path} does not compile "
                            f"({len(compiled.errors)} error(s); first: {error})")
    cell = compiled.program.cell
    if campaign.cell is not None and campaign.cell != cell.name:
        raise CampaignError(f"{src}: cell: the program names cell {cell.name!r}, not "
                            f"{campaign.cell!r}")
    try:
        scene = (load_scene(find(campaign.scene, "scenes")) if campaign.scene
                 else default_scene(cell, workspace))
    except CellError as e:
        raise CampaignError(f"{src}: scene: {e}") from None
    if scene is None:
        raise CampaignError(f"{src}: scene: no scene serves cell {cell.name!r}; name one")
    problems = scene.check_cell(cell)
    if problems:
        raise CampaignError(f"{src}: scene: {scene.name!r} does not serve cell "
                            f"{cell.name!r}: " + "; ".join(problems))
    check_variation(campaign, scene)
    plan = CampaignPlan(campaign, program_path, doc, scene, cell.name)
    first = plan.variation(0).scene  # the variation applied once: its ranges fit the scene
    problems = first.check_cell(cell)
    if problems:
        raise CampaignError(f"{src}: vary: the varied scene does not serve cell "
                            f"{cell.name!r}: " + "; ".join(problems))
    return plan


# -- the results folder ----------------------------------------------------------------------


def read_results(out: Path) -> dict[int, dict[str, Any]]:
    """The records of ``<out>/results.jsonl`` by run index (the first record of an index
    counts; a torn last line, from a driver killed mid-write, is skipped)."""
    found: dict[int, dict[str, Any]] = {}
    path = out / RESULTS
    if not path.exists():
        return found
    with path.open(encoding="utf-8") as f:
        for line in f:
            try:
                rec = json.loads(line)
            except ValueError:
                continue
            if isinstance(rec, dict) and isinstance(rec.get("index"), int):
                found.setdefault(rec["index"], rec)
    return found


def _open_folder(plan: CampaignPlan, out: Path, runs: int) -> None:
    """Make ``out`` the campaign's results folder, or check it is this campaign's."""
    out.mkdir(parents=True, exist_ok=True)
    meta = out / "campaign.json"
    digest = plan.campaign.digest()
    if meta.exists():
        try:
            old = json.loads(meta.read_text(encoding="utf-8"))
        except ValueError:
            old = {}
        if old.get("digest") != digest:
            raise CampaignError(
                f"{out}: holds the results of another campaign ({old.get('name')!r}, digest "
                f"{old.get('digest')}; this one is {digest}): give another --out")
    from app.store import atomic_write

    atomic_write(meta, json.dumps({
        "name": plan.campaign.name, "digest": digest, "runs": runs,
        "program": str(plan.program_path), "cell": plan.cell, "scene": plan.scene.name,
        "campaign": plan.campaign.model_dump(mode="json", exclude={"source"})}, indent=2))


def write_scene(plan: CampaignPlan, out: Path, index: int) -> Path:
    """Write run ``index``'s concrete scene to ``<out>/scenes/run-<index>.yaml``."""
    v = plan.variation(index)
    d = out / "scenes"
    d.mkdir(exist_ok=True)
    path = d / f"run-{index}.yaml"
    from app.store import atomic_write

    atomic_write(path, yaml.safe_dump(scene_document(v.scene), sort_keys=False))
    return path


# -- running ---------------------------------------------------------------------------------


@dataclass
class Progress:
    """Where a campaign is."""

    total: int
    done: int = 0
    succeeded: int = 0
    failed: int = 0
    retried: int = 0
    lost: int = 0
    resumed: int = 0
    """Runs found already done in the results folder."""
    started: float = field(default_factory=time.monotonic)
    ran: int = 0
    """Runs finished by this execution (the ETA is made from them)."""

    def eta_s(self) -> float | None:
        """Seconds until every run is done, at this execution's pace so far."""
        if self.ran == 0:
            return None
        rate = self.ran / max(1e-9, time.monotonic() - self.started)
        return (self.total - self.done) / rate

    def as_dict(self) -> dict[str, Any]:
        eta = self.eta_s()
        return {"total": self.total, "done": self.done, "succeeded": self.succeeded,
                "failed": self.failed, "retried": self.retried, "lost": self.lost,
                "resumed": self.resumed, "eta_s": round(eta, 1) if eta is not None else None,
                "elapsed_s": round(time.monotonic() - self.started, 3)}


def succeeded(campaign: Campaign, rec: dict[str, Any]) -> bool:
    """Whether a run record counts as a success under the campaign's expectation."""
    if rec.get("status") != "finished":
        return False
    return campaign.expect.success == "finished" or int(rec.get("remaining") or 0) == 0


def connect(address: str | None, workers: int | None) -> bool:
    """Start or join Ray unless this process is connected already; True if it connected now
    (and so should :func:`ray.shutdown` at the end)."""
    import ray

    if ray.is_initialized():
        return False
    env = {k: os.environ.get(k, v) for k, v in WORKER_ENV.items()}
    kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                              "logging_level": logging.WARNING, "configure_logging": True,
                              "runtime_env": {"env_vars": env}}
    if address is None:
        kwargs["num_cpus"] = workers or os.cpu_count() or 1
    elif workers is not None:
        log.info("--workers is for a local Ray; the cluster at %s has its own", address)
    ray.init(address=address, **kwargs)
    return True


def execute(plan: CampaignPlan, out: Path, *, runs: int | None = None,
            address: str | None = None, workers: int | None = None,
            on_event: Callable[[dict[str, Any]], None] | None = None,
            stop: threading.Event | None = None) -> Progress:
    """Run every run of ``plan`` not yet in ``out``; returns the final :class:`Progress`.

    ``runs`` overrides the campaign's count. ``on_event`` gets ``campaign_started``, one
    ``run_finished`` per run and ``campaign_progress`` dicts (from this thread). ``stop``:
    when set, no more runs are started, the ones in flight are cancelled and not recorded
    (they run again on resume), and the call returns.
    """
    import ray

    total = runs if runs is not None else plan.campaign.runs
    _open_folder(plan, out, total)
    done = {i: r for i, r in read_results(out).items() if i < total}
    prog = Progress(total=total, done=len(done), resumed=len(done))
    for r in done.values():
        prog.succeeded += succeeded(plan.campaign, r)
        prog.failed += not succeeded(plan.campaign, r)
        prog.retried += bool(r.get("retried"))
        prog.lost += r.get("status") == "lost"
    emit = on_event or (lambda _d: None)
    emit({"type": "campaign_started", "name": plan.campaign.name, "runs": total,
          "resumed": len(done), "digest": plan.campaign.digest()})
    todo = [i for i in range(total) if i not in done]
    if not todo:
        return prog
    owner = connect(address, workers)
    try:
        from app.campaign.runner import run_job

        task = ray.remote(run_job).options(max_retries=0, num_cpus=1)
        cpus = int(ray.cluster_resources().get("CPU", 1)) or 1
        limit = max(2, IN_FLIGHT_PER_CPU * cpus)
        pending: dict[Any, tuple[int, int]] = {}  # ref → (index, attempt)
        queue = list(reversed(todo))
        with (out / RESULTS).open("a", encoding="utf-8") as results:
            while queue or pending:
                if stop is not None and stop.is_set():
                    for ref in pending:
                        ray.cancel(ref, force=True)
                    break
                while queue and len(pending) < limit:
                    i = queue.pop()
                    pending[task.remote(plan.job(i))] = (i, 1)
                ready, _ = ray.wait(list(pending), num_returns=1, timeout=WAIT_S)
                for ref in ready:
                    i, attempt = pending.pop(ref)
                    try:
                        rec = ray.get(ref)
                    except (ray.exceptions.RayTaskError, ray.exceptions.RayError) as e:
                        if attempt == 1:  # the worker died (or the task could not run): once more
                            log.warning("run %d lost on attempt 1 (%s): running it again", i,
                                        type(e).__name__)
                            pending[task.remote(plan.job(i, attempt=2))] = (i, 2)
                            continue
                        rec = _lost(plan, i, e)
                    rec["retried"] = attempt > 1
                    rec["ok"] = succeeded(plan.campaign, rec)
                    if not rec["ok"]:
                        scene_file = write_scene(plan, out, i)
                        rec["scene_file"] = str(scene_file)
                        rec["replay"] = plan.replay_command(i, scene_file, rec["seed"])
                    results.write(json.dumps(rec, separators=(",", ":")) + "\n")
                    results.flush()
                    prog.done += 1
                    prog.ran += 1
                    prog.succeeded += rec["ok"]
                    prog.failed += not rec["ok"]
                    prog.retried += rec["retried"]
                    prog.lost += rec["status"] == "lost"
                    emit({"type": "run_finished", **_brief(rec)})
                    emit({"type": "campaign_progress", **prog.as_dict()})
    finally:
        if owner:
            ray.shutdown()
    return prog


def _lost(plan: CampaignPlan, index: int, err: Exception) -> dict[str, Any]:
    v = plan.variation(index)
    return {"index": index, "seed": v.seed, "attempt": 2, "values": v.values, "status": "lost",
            "error": {"code": "E_WORKER_LOST", "routine": None, "node": None,
                      "message": f"the run's worker was lost twice: {type(err).__name__}: "
                                 + " ".join(str(err).split())[:300]},
            "steps": 0, "parts": 0, "placed": 0, "remaining": 0, "motion_s": 0.0,
            "planning_s": 0.0, "waiting_s": 0.0, "plans": 0, "plan_failures": 0,
            "last_plan_failure": None, "cycle_s": None, "picks_per_hour": None,
            "trajectories": 0, "trajectory_digest": None, "variables": {}, "wall_s": 0.0,
            "worker": None}


def _brief(rec: dict[str, Any]) -> dict[str, Any]:
    """What a ``run_finished`` event carries of a record."""
    keys = ("index", "seed", "ok", "status", "error", "attempt", "retried", "parts", "placed",
            "remaining", "cycle_s", "planning_s", "waiting_s", "wall_s", "values", "replay",
            "scene_file")
    return {k: rec.get(k) for k in keys}


def check_runs(value: int | None) -> None:
    """Refuse a run count below 1 (``--runs``)."""
    if value is not None and value < 1:
        raise CampaignError("--runs: must be at least 1")
