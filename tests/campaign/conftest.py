"""Fixtures of the campaign tests: one local Ray for the whole session, small campaigns.

Ray's start-up takes seconds on this machine, so the tests that run campaigns on the
default (local) path share one ``ray.init`` (:func:`ray_local`); the engine joins a Ray
this process is already connected to. Its temporary files and its auth token go under a
temporary folder, never the user's home.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import pytest
import yaml

#: What the runs of the tests get (as the engine gives the runs of a campaign it starts).
WORKER_ENV = {"KILOBOT_OVERRUN_SLACK_S": "5", "KILOBOT_HEARTBEAT_TIMEOUT_S": "5"}


@pytest.fixture(scope="session")
def ray_home(tmp_path_factory) -> Path:
    """A home folder for Ray (its auth token) shared by the session's Ray processes."""
    return tmp_path_factory.mktemp("ray_home")


@pytest.fixture(scope="session")
def ray_local(ray_home, _own_workspace):
    """A local Ray of 2 CPUs for the session (the engine's default path joins it)."""
    import ray

    saved = {k: os.environ.get(k) for k in ("HOME", *WORKER_ENV)}
    os.environ.update({"HOME": str(ray_home), **WORKER_ENV})
    temp = tempfile.mkdtemp(prefix="kbray-")  # Ray's socket paths must stay under 108 bytes
    try:
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
                 logging_level="WARNING", _temp_dir=temp)
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    yield ray
    ray.shutdown()
    shutil.rmtree(temp, ignore_errors=True)


def small_campaign(runs: int = 4, seed: int = 5, **extra) -> dict:
    """A campaign of bin picking with 2–3 parts per run (quick runs), some variation."""
    doc = {
        "name": "small",
        "program": "bin_picking",
        "cell": "ur5_bin",
        "scene": "bin_parts",
        "runs": runs,
        "seed": seed,
        "run": {"time_scale": 0, "preplan": False, "max_steps": 2000, "timeout_s": 240},
        "vary": {
            "parts": [{"spawn": 0, "count": {"int": [2, 3]}, "mix": {"part_a": 1, "part_b": 1}}],
            "pose_noise_position": {"uniform": [0.0, 0.002]},
            "robot_speed": {"choice": [0.5, 1.0]},
        },
        "expect": {"success": "all_placed", "min_success_rate": 0.5,
                   "statement": "most runs place every part"},
    }
    doc.update(extra)
    return doc


@pytest.fixture
def campaign_file(tmp_path):
    """``campaign_file(**fields)``: write a small campaign file; returns its path."""

    def write(**fields) -> Path:
        path = tmp_path / f"{fields.get('name', 'small')}.yaml"
        path.write_text(yaml.safe_dump(small_campaign(**fields)), encoding="utf-8")
        return path

    return write
