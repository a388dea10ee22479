"""The report: Wilson interval, figures, failure groups with replay commands, the varied
values that go with failure, a self-contained page."""

from __future__ import annotations

import re

import pytest

from app.campaign.report import build_report, correlations, html_page, quantile, wilson
from app.campaign.spec import Campaign
from tests.campaign.conftest import small_campaign


def test_wilson_interval():
    lo, hi = wilson(95, 100)
    assert lo == pytest.approx(0.8882, abs=1e-4) and hi == pytest.approx(0.9785, abs=1e-4)
    lo, hi = wilson(10, 10)
    assert hi == pytest.approx(1.0) and lo == pytest.approx(0.7225, abs=1e-4)
    assert wilson(0, 0) == (0.0, 1.0)
    assert quantile([1, 2, 3, 4], 0.5) == 2.5 and quantile([], 0.5) is None


def _records(n: int = 200) -> list[dict]:
    """Runs that fail exactly when parts > 18 and noise > 4 mm (and a few at random)."""
    import numpy as np

    rng = np.random.default_rng(0)
    out = []
    for i in range(n):
        parts, noise, speed = int(rng.integers(8, 25)), float(rng.uniform(0, 0.008)), \
            float(rng.choice([0.5, 1.0]))
        bad = (parts > 18 and noise > 0.004) or i % 50 == 7
        out.append({
            "index": i, "seed": 1000 + i, "ok": not bad,
            "status": "failed" if bad and i % 2 else "finished",
            "error": ({"code": "E_PLAN", "routine": "pick_place", "node": "grasp",
                       "message": f"no grasp ({i})"} if bad and i % 2 else None),
            "remaining": 2 if bad and not i % 2 else 0, "parts": parts,
            "placed": parts - (2 if bad and not i % 2 else 0),
            "last_plan_failure": {"routine": "pick_place", "node": "over"},
            "cycle_s": 4.0 + speed, "picks_per_hour": 3600 / (4.0 + speed),
            "planning_s": 0.3, "waiting_s": 0.3, "wall_s": 1.0,
            "values": {"parts.0": float(parts), "pose_noise_position": noise,
                       "robot_speed": speed},
            "replay": f"kilobot run p.json --scene s/run-{i}.yaml --seed {1000 + i}"})
    return out


def test_failures_are_grouped_by_node_and_reason_with_replays():
    c = Campaign.model_validate(small_campaign(runs=200))
    rep = build_report(c, _records())
    groups = {(g["node"], g["code"]): g for g in rep["failures"]}
    assert set(groups) == {("pick_place/grasp", "E_PLAN"), ("pick_place/over", "E_PARTS_LEFT")}
    total = sum(g["count"] for g in rep["failures"])
    assert total == rep["runs"]["failed"] == 200 - rep["runs"]["succeeded"]
    g = groups[("pick_place/grasp", "E_PLAN")]
    assert len(g["replays"]) == 3 and g["replays"][0]["command"].startswith("kilobot run")
    assert g["runs"] == sorted(g["runs"])
    lo, hi = rep["success"]["ci95"]
    assert lo < rep["success"]["rate"] < hi
    assert rep["cycle_s"]["median"] in (4.5, 5.0, 4.75)
    assert rep["expectation"]["met"] is (lo >= 0.5)


def test_the_values_that_go_with_failure_are_found():
    corr = correlations(_records())
    first = corr["values"][0]
    assert first["value"] in ("parts.0", "pose_noise_position") and first["op"] == ">"
    assert corr["pair"] is not None
    assert set(corr["pair"]["values"]) == {"parts.0", "pose_noise_position"}
    text = corr["pair"]["text"]
    assert "parts.0 > 18" in text, text
    mm = float(re.search(r"pose_noise_position > ([\d.]+) mm", text).group(1))
    assert 3.0 <= mm <= 4.2, text
    assert corr["pair"]["rate"] > 0.8 and corr["pair"]["rate_otherwise"] < 0.1
    speed = next((v for v in corr["values"] if v["value"] == "robot_speed"), None)
    assert speed is None or speed["gap"] < first["gap"] / 3


def test_the_page_is_self_contained():
    c = Campaign.model_validate(small_campaign(runs=200))
    page = html_page(build_report(c, _records()))
    assert page.count("<svg") >= 3
    assert "<script" not in page
    assert not re.search(r"(src|href)=\"(https?:)?//", page)
    assert "kilobot run p.json --scene s/run-" in page
