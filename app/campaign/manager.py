"""The campaigns of one server process: started over HTTP, run in a thread on Ray.

A campaign's results folder is ``<workspace>/campaigns/<id>/`` (the results file, the
failing runs' scenes, the report). The scene of each failing run (the first
:data:`SCENES_PER_CAMPAIGN`) is also written to the workspace's ``scenes/`` as
``c<id>-run-<index>.yaml`` (scene name ``c<id>-run-<index>``), so the IDE can open the
run with its scene and seed: ``POST /api/runs`` with that scene name and seed replays it.

At most :data:`MAX_CAMPAIGNS` campaigns go at once (a campaign keeps every CPU busy);
more are refused with 429. Ray: a local one started per campaign, or the cluster at
``KILOBOT_RAY_ADDRESS`` when set.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import secrets
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel

from app.campaign.engine import CampaignPlan, Progress, execute, read_results
from app.campaign.messages import (
    CampaignEnded,
    CampaignInfo,
    CampaignProgress,
    CampaignProgressed,
    CampaignStarted,
    RunFinished,
)
from app.campaign.report import build_report, html_page
from app.campaign.variation import scene_document
from interpreter.events import EventLog, EventQueue

MAX_CAMPAIGNS = 1
"""Campaigns going at once on one server."""

KEEP_CAMPAIGNS = 20
"""Ended campaigns remembered (their events and report); older ones are forgotten here
(their folders stay in the workspace)."""

SCENES_PER_CAMPAIGN = 50
"""Failing runs per campaign whose scene is written to the workspace's ``scenes/``."""

_TYPES: dict[str, type[BaseModel]] = {"campaign_started": CampaignStarted, "run_finished": RunFinished,
          "campaign_progress": CampaignProgressed, "campaign_ended": CampaignEnded}


@dataclass
class ManagedCampaign:
    """A campaign and what the server keeps of it."""

    campaign_id: str
    plan: CampaignPlan
    out: Path
    total: int
    status: str = "starting"
    progress: dict[str, Any] = field(default_factory=dict)
    log: EventLog = field(default_factory=EventLog)
    listeners: set[EventQueue] = field(default_factory=set)
    report: dict[str, Any] | None = None
    error: str | None = None
    stop: threading.Event = field(default_factory=threading.Event)
    ended: asyncio.Event = field(default_factory=asyncio.Event)
    scenes: dict[int, str] = field(default_factory=dict)
    seq: int = 0

    def info(self) -> CampaignInfo:
        """The campaign's public state."""
        p = self.progress or {"total": self.total}
        return CampaignInfo(
            campaign_id=self.campaign_id, name=self.plan.campaign.name,
            program=self.plan.program_path.stem, cell=self.plan.cell, scene=self.plan.scene.name,
            status=self.status,
            progress=CampaignProgress.model_validate(p), events=self.seq, error=self.error,
            report=self.report)


class CampaignManager:
    """Campaigns of this server: start, follow, stop."""

    def __init__(self, workspace: Path, max_campaigns: int = MAX_CAMPAIGNS,
                 address: str | None = None):
        self.workspace = workspace
        self.max_campaigns = max_campaigns
        self.address = address if address is not None else (
            os.environ.get("KILOBOT_RAY_ADDRESS") or None)
        self.campaigns: dict[str, ManagedCampaign] = {}

    def active(self) -> int:
        """Campaigns not ended."""
        return sum(1 for c in self.campaigns.values() if not c.ended.is_set())

    def get(self, campaign_id: str) -> ManagedCampaign | None:
        """A campaign by id, or None."""
        return self.campaigns.get(campaign_id)

    async def start(self, plan: CampaignPlan, runs: int | None, workers: int | None
                    ) -> ManagedCampaign:
        """Start ``plan`` in a thread; the caller checked admission (:meth:`active`)."""
        cid = secrets.token_hex(6)
        total = runs if runs is not None else plan.campaign.runs
        m = ManagedCampaign(cid, plan, self.workspace / "campaigns" / cid, total)
        self.campaigns[cid] = m
        self._forget_old()
        loop = asyncio.get_running_loop()

        def post(fn: Any, *args: Any) -> None:
            # Once the server has stopped (its loop closed) nobody is left to tell: the runs'
            # results and the report are on disk, where a resumed campaign reads them.
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(fn, *args)

        def on_event(d: dict[str, Any]) -> None:
            post(self._publish, m, d)

        def work() -> None:
            status, error = "finished", None
            try:
                prog: Progress = execute(plan, m.out, runs=total, address=self.address,
                                         workers=workers, on_event=on_event, stop=m.stop)
                if m.stop.is_set() and prog.done < total:
                    status = "stopped"
            except SystemExit as e:  # Ray shut down under it: the server is stopping
                status, error = "stopped", f"the server stopped during the campaign ({e})"
            except Exception as e:  # noqa: BLE001 - the campaign failed, the server goes on
                status, error = "failed", f"{type(e).__name__}: {e}"
            report = None
            with contextlib.suppress(Exception):
                records = [r for i, r in read_results(m.out).items() if i < total]
                report = build_report(plan.campaign, records, total)
                import json

                from app.store import atomic_write

                atomic_write(m.out / "report.json", json.dumps(report, indent=2))
                atomic_write(m.out / "report.html", html_page(report))
            post(self._end, m, status, error, report)

        m.status = "running"
        threading.Thread(target=work, name=f"campaign-{cid}", daemon=True).start()
        return m

    def _publish(self, m: ManagedCampaign, d: dict[str, Any]) -> None:
        t = d.get("type")
        if t == "campaign_progress":
            m.progress = {k: v for k, v in d.items() if k != "type"}
        if t == "run_finished" and not d.get("ok") and len(m.scenes) < SCENES_PER_CAMPAIGN:
            d = {**d, "scene_name": self._export_scene(m, int(d["index"]))}
        m.seq += 1
        model: type[BaseModel] = _TYPES[str(t)]
        msg = model.model_validate({**d, "seq": m.seq, "campaign_id": m.campaign_id})
        out = msg.model_dump(mode="json")
        m.log.append(out)
        for q in list(m.listeners):
            q.offer(out)  # type: ignore[arg-type]  # the queue carries plain dicts here

    def _export_scene(self, m: ManagedCampaign, index: int) -> str | None:
        from app.store import atomic_write

        name = f"c{m.campaign_id}-run-{index}"
        doc = {**scene_document(m.plan.variation(index).scene), "name": name}
        try:
            d = self.workspace / "scenes"
            d.mkdir(parents=True, exist_ok=True)
            atomic_write(d / f"{name}.yaml", yaml.safe_dump(doc, sort_keys=False))
        except OSError:
            return None
        m.scenes[index] = name
        return name

    def _end(self, m: ManagedCampaign, status: str, error: str | None,
             report: dict[str, Any] | None) -> None:
        m.status, m.error, m.report = status, error, report
        self._publish(m, {"type": "campaign_ended", "status": status, "error": error,
                          "headline": report["headline"] if report else None})
        m.log.seal()
        end = {"type": "stream_end", "campaign_id": m.campaign_id, "status": status}
        for q in list(m.listeners):
            q.offer(end)  # type: ignore[arg-type]  # the queue carries plain dicts here
        m.ended.set()

    def run_of(self, m: ManagedCampaign, index: int) -> dict[str, Any] | None:
        """Run ``index``'s record, concrete scene and replay request (None: not done yet)."""
        rec = read_results(m.out).get(index)
        if rec is None:
            return None
        name = m.scenes.get(index)
        body = {"program_name": m.plan.program_path.stem, "scene": name, "seed": rec["seed"],
                "time_scale": 1.0, "preplan": m.plan.campaign.run.preplan,
                "max_steps": m.plan.campaign.run.max_steps}
        return {"record": rec, "scene": scene_document(m.plan.variation(index).scene),
                "scene_name": name, "replay_request": body}

    def _forget_old(self) -> None:
        done = [c for c in self.campaigns.values() if c.ended.is_set()]
        for c in done[: max(0, len(done) - KEEP_CAMPAIGNS)]:
            self.campaigns.pop(c.campaign_id, None)
            c.log.close()

    async def stop_all(self) -> None:
        """Ask every campaign to stop and wait a moment for them."""
        for m in self.campaigns.values():
            m.stop.set()
        for m in self.campaigns.values():
            with contextlib.suppress(asyncio.TimeoutError):
                await asyncio.wait_for(m.ended.wait(), 10)
