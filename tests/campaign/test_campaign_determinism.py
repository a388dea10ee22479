"""The same run twice gives the same result and the same trajectories, whatever the process
ran before (OMPL's random numbers are seeded per search), and ``kilobot run`` with the run's
scene file and seed replays it exactly."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import yaml

from app.campaign.engine import prepare
from app.campaign.runner import run_job
from app.campaign.spec import Campaign
from tests.campaign.conftest import small_campaign

SAME = ("status", "error", "steps", "parts", "placed", "remaining", "motion_s", "plans",
        "plan_failures", "trajectories", "trajectory_digest", "variables")
"""Record fields that must repeat exactly (times measured on the clock are not among them)."""


def _plan(**change):
    return prepare(Campaign.model_validate(small_campaign(**change)))


def test_rrtconnect_is_seeded_per_search():
    """Two searches with the same seed find the same path, with other searches between."""
    from planner.motion import _rrtconnect

    class Wall:  # a wall across joint 0 with a gap at the far end of joint 1
        def config_free(self, q):
            return not (abs(q[0]) < 0.2 and q[1] < 1.0)

        def path_free(self, P, resolution):
            P = np.asarray(P)
            n = max(2, int(np.abs(P[-1] - P[0]).max() / resolution) + 1)
            return all(self.config_free(P[0] + (P[-1] - P[0]) * t) for t in np.linspace(0, 1, n))

    class Robot:
        dof = 2

    lo, hi = np.array([-1.5, -1.5]), np.array([1.5, 1.5])
    q0, q1 = np.array([-1.0, 0.0]), np.array([1.0, 0.0])
    a, _ = _rrtconnect(Wall(), Robot(), q0, q1, 5.0, 0.02, 7, lo, hi)
    b, _ = _rrtconnect(Wall(), Robot(), q0, q1, 5.0, 0.02, 8, lo, hi)
    _rrtconnect(Wall(), Robot(), q1, q0, 5.0, 0.02, 9, lo, hi)
    c, _ = _rrtconnect(Wall(), Robot(), q0, q1, 5.0, 0.02, 7, lo, hi)
    assert a is not None and b is not None
    assert np.array_equal(a, c)
    assert not (a.shape == b.shape and np.array_equal(a, b))  # the seed does matter


@pytest.mark.parametrize("program, scene, vary", [
    ("bin_picking", "bin_parts", None),
    # planned transfers over the screen: RRTConnect (the direct line is blocked)
    ("motion_planning_stations", "stations",
     {"parts": [{"spawn": 0, "count": {"int": [1, 2]}}],
      "pose_noise_position": {"uniform": [0, 0.002]}}),
])
def test_the_same_run_twice_gives_the_same_result_and_trajectories(program, scene, vary):
    change = {"program": program, "scene": scene, "cell": None}
    if vary is not None:
        change["vary"] = vary
    plan = _plan(**change)
    first = run_job(plan.job(0))
    run_job(plan.job(1))  # something else in between, in the same process
    again = run_job(plan.job(0))
    assert first["status"] == "finished", first["error"]
    assert first["trajectories"] > 0
    assert {k: first[k] for k in SAME} == {k: again[k] for k in SAME}


def test_kilobot_run_replays_a_run_exactly(tmp_path):
    from app.campaign.engine import write_scene

    plan = _plan()
    rec = run_job(plan.job(2))
    scene_file = write_scene(plan, tmp_path, 2)
    cmd = plan.replay_command(2, scene_file, rec["seed"])
    assert f"--seed {rec['seed']}" in cmd and "--time-scale 0" in cmd
    argv = cmd.split()
    assert argv[:2] == ["kilobot", "run"]
    out = subprocess.run([sys.executable, "-m", "app.cli", *argv[1:]], capture_output=True,
                         text=True, timeout=600)
    result = json.loads(out.stdout)
    assert result["status"] == rec["status"]
    assert result["steps"] == rec["steps"]
    assert result["error"] == rec["error"]
    assert result["objects"]["placed"] == rec["placed"]
    speed = yaml.safe_load(scene_file.read_text())["robot_speed"]
    assert result["robot"]["motion_s"] / speed == pytest.approx(rec["motion_s"], abs=1e-5)
    assert result["robot"]["trajectories"] == rec["trajectories"]
    assert {k: v for k, v in result["variables"].items() if k in rec["variables"]} == \
        rec["variables"]
