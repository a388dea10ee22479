"""Each shipped campaign runs: its first run, in this process, carries the program out on a
varied scene (it may fail the expectation — that is what a campaign reports — but not
because the variation made a scene the program cannot start on)."""

from __future__ import annotations

import pytest

from app.campaign.engine import prepare, succeeded
from app.campaign.runner import run_job
from app.campaign.spec import load_campaign
from planner.cell import samples_dir

CAMPAIGNS = sorted(p.stem for p in (samples_dir() / "campaigns").glob("*.yaml"))


@pytest.mark.parametrize("name", CAMPAIGNS)
def test_a_shipped_campaign_runs(name):
    plan = prepare(load_campaign(name))
    rec = run_job(plan.job(0))
    err = rec["error"] or {}
    assert err.get("code") not in ("E_INTERNAL", "E_SCENE", "E_CAMPAIGN_TIMEOUT"), err
    assert rec["steps"] > 0 and rec["trajectories"] > 0 and rec["placed"] > 0, rec
    assert rec["parts"] >= rec["placed"]
    assert isinstance(succeeded(plan.campaign, rec), bool)
