"""A real cluster: a Ray head and a separate worker process (``ray start``), a campaign run
through ``--address``, the worker killed mid-way: every run is accounted for exactly once,
the ones the dead worker had are run again and marked ``retried``."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
import yaml

from tests.campaign.conftest import WORKER_ENV, small_campaign

RAY = str(Path(sys.executable).with_name("ray"))

STARTED = "Ray runtime started"
"""What ``ray start`` prints once its node is up."""

SAFETY_S = 240
"""Longest any one step may take before the test gives up (a safety limit, not a measure)."""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for(what, describe: str, proc: subprocess.Popen | None = None, log: Path | None = None):
    """Poll ``what()`` until it returns something true; fail when ``proc`` ends first, or
    after :data:`SAFETY_S`."""
    deadline = time.monotonic() + SAFETY_S
    while time.monotonic() < deadline:
        got = what()
        if got:
            return got
        if proc is not None and proc.poll() is not None:
            pytest.fail(f"{describe} ended ({proc.returncode}):\n"
                        + (log.read_text()[-3000:] if log else ""))
        time.sleep(0.05)
    pytest.fail(f"gave up waiting for {describe}")


def _start(args: list[str], log: Path, env: dict) -> subprocess.Popen:
    """``ray start … --block`` in its own process group (killed as a whole later)."""
    f = log.open("w")
    return subprocess.Popen([RAY, "start", *args, "--disable-usage-stats", "--block"],
                            stdout=f, stderr=subprocess.STDOUT, env=env,
                            start_new_session=True)


def _kill(p: subprocess.Popen) -> None:
    try:
        os.killpg(p.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    p.wait()


def _group(p: subprocess.Popen) -> set[int]:
    out = subprocess.run(["ps", "-o", "pid=", "-g", str(p.pid)], capture_output=True, text=True)
    return {int(x) for x in out.stdout.split()}


@pytest.fixture
def cluster(tmp_path, ray_home):
    """A head (1 CPU) and a worker node (1 CPU) on loopback; both killed at the end."""
    env = {**os.environ, "HOME": str(ray_home), **WORKER_ENV,
           # notice a dead node within about a second
           "RAY_health_check_period_ms": "300", "RAY_health_check_timeout_ms": "300",
           "RAY_health_check_failure_threshold": "3"}
    port = _free_port()
    procs: list[subprocess.Popen] = []
    # Ray's socket paths must stay under 108 bytes: a short folder, not pytest's
    temp = Path(tempfile.mkdtemp(prefix="kbray-"))
    try:
        head_log = tmp_path / "head.log"
        procs.append(_start(["--head", "--node-ip-address", "127.0.0.1", "--port", str(port),
                             "--num-cpus", "1", "--include-dashboard", "false",
                             "--temp-dir", str(temp)], head_log, env))
        _wait_for(lambda: STARTED in head_log.read_text(), "the Ray head", procs[0], head_log)
        worker_log = tmp_path / "worker.log"
        procs.append(_start(["--address", f"127.0.0.1:{port}", "--node-ip-address",
                             "127.0.0.1", "--num-cpus", "1"], worker_log, env))
        _wait_for(lambda: STARTED in worker_log.read_text(), "the Ray worker node", procs[1],
                  worker_log)
        yield {"address": f"127.0.0.1:{port}", "env": env, "head": procs[0],
               "worker": procs[1]}
    finally:
        for p in reversed(procs):
            _kill(p)
        shutil.rmtree(temp, ignore_errors=True)


def test_a_worker_killed_mid_campaign_loses_no_run(cluster, tmp_path):
    runs = 8
    doc = small_campaign(runs=runs, seed=31)
    doc["vary"]["parts"][0]["count"] = {"int": [8, 10]}  # runs long enough to be cut
    f = tmp_path / "c.yaml"
    f.write_text(yaml.safe_dump(doc))
    out = tmp_path / "out"
    results = out / "results.jsonl"
    cli = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "campaign", str(f), "--address", cluster["address"],
         "--out", str(out), "--json"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=cluster["env"])
    try:
        worker_pids = _group(cluster["worker"])

        def worker_busy() -> bool:
            """A worker process of the worker node is executing a run now (Ray titles it
            ``ray::run_job`` while it does, ``ray::IDLE`` otherwise)."""
            worker_pids.update(_group(cluster["worker"]))
            for pid in worker_pids:
                try:
                    title = Path(f"/proc/{pid}/cmdline").read_bytes()
                except OSError:
                    continue
                if title.startswith(b"ray::run_job"):
                    return True
            return False

        _wait_for(worker_busy, "a run on the worker node", cli)
        _kill(cluster["worker"])
        stdout, stderr = cli.communicate(timeout=SAFETY_S * 2)
    finally:
        if cli.poll() is None:
            cli.kill()
            cli.wait()
    assert cli.returncode in (0, 1) and stdout.strip(), stderr[-3000:]
    report = json.loads(stdout)
    recs = [json.loads(x) for x in results.read_text().splitlines()]
    indices = [r["index"] for r in recs]
    assert sorted(indices) == list(range(runs)), indices  # each run exactly once
    retried = [r for r in recs if r["retried"]]
    assert retried, "no run was in flight on the killed worker"
    for r in retried:
        assert r["attempt"] == 2
        assert r["worker"] is None or r["worker"]["pid"] not in worker_pids  # run elsewhere
    assert report["runs"]["done"] == runs
    assert report["runs"]["retried"] == len(retried)
    assert report["runs"]["lost"] == sum(1 for r in recs if r["status"] == "lost") == 0
