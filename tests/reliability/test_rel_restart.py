"""Server restart during a run: afterwards the run shows as aborted, never as running.

A real ``kilobot serve`` process is killed with SIGKILL while a run is going,
then started again on the same workspace.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

import httpx
import pytest
from rel_helpers import program

pytestmark = pytest.mark.timeout(180)

LONG = program([{"id": "wait", "type": "Wait", "params": {"seconds": 120}}], name="long")


def _serve(workspace) -> tuple[subprocess.Popen, str]:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    p = subprocess.Popen([sys.executable, "-m", "app.cli", "serve", "--port", "0", "--no-3d",
                          "--workspace", str(workspace)],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        line = p.stdout.readline()
        m = re.search(r"(http://127\.0\.0\.1:\d+)/", line)
        if m:
            url = m.group(1)
            while time.monotonic() < deadline:
                try:
                    if httpx.get(f"{url}/api/health", timeout=2).status_code == 200:
                        return p, url
                except httpx.HTTPError:
                    time.sleep(0.1)
        if not line and p.poll() is not None:
            break
    p.kill()
    raise AssertionError(f"kilobot serve did not start: {p.stdout.read()}")


def _wait_status(url: str, run_id: str, want: set[str], timeout: float = 30) -> dict:
    deadline = time.monotonic() + timeout
    while True:
        info = httpx.get(f"{url}/api/runs/{run_id}", timeout=30).json()
        if info["status"] in want or time.monotonic() > deadline:
            return info
        time.sleep(0.1)


def test_run_of_a_killed_server_shows_as_aborted_after_restart(tmp_path):
    ws = tmp_path / "ws"
    p, url = _serve(ws)
    try:
        r = httpx.post(f"{url}/api/runs", json={"program": LONG, "time_scale": 1.0}, timeout=60)
        assert r.status_code == 201, r.text
        rid = r.json()["run_id"]
        assert _wait_status(url, rid, {"running"})["status"] == "running"
        os.kill(p.pid, signal.SIGKILL)
        p.wait(30)
        p, url = _serve(ws)
        info = httpx.get(f"{url}/api/runs/{rid}", timeout=30).json()
        assert info["status"] == "aborted", info
        assert info["result"]["error"]["code"] == "E_ABORTED"
        assert rid in [x["run_id"] for x in httpx.get(f"{url}/api/runs", timeout=30).json()["runs"]]
        # it never comes back by itself, and cannot be resumed
        time.sleep(0.5)
        assert httpx.get(f"{url}/api/runs/{rid}", timeout=30).json()["status"] == "aborted"
        assert httpx.post(f"{url}/api/runs/{rid}/resume", timeout=30).status_code == 409
        # a clean stop of the server stops its runs: never "running" after the next start
        r = httpx.post(f"{url}/api/runs", json={"program": LONG, "time_scale": 1.0}, timeout=60)
        rid2 = r.json()["run_id"]
        assert _wait_status(url, rid2, {"running"})["status"] == "running"
        p.send_signal(signal.SIGINT)
        p.wait(30)
        p, url = _serve(ws)
        status = httpx.get(f"{url}/api/runs/{rid2}", timeout=30).json()["status"]
        assert status in ("stopped", "aborted"), status
    finally:
        p.kill()
        p.wait(30)


def _children(pid: int) -> dict[int, str]:
    """Live child processes of ``pid``: pid → command line."""
    out = {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            stat = open(f"/proc/{d}/stat").read()
            cmd = open(f"/proc/{d}/cmdline").read().replace("\0", " ")
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[1]) == pid and fields[0] != "Z":
            out[int(d)] = cmd
    return out


def _alive(pid: int) -> bool:
    try:
        return open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_planner_worker_of_a_killed_server_exits(tmp_path):
    p, _url = _serve(tmp_path / "ws")
    try:
        deadline = time.monotonic() + 60
        workers: list[int] = []
        while not workers and time.monotonic() < deadline:  # the server warms its planner
            workers = [c for c, cmd in _children(p.pid).items() if "spawn_main" in cmd]
            time.sleep(0.2)
        assert workers, "the server started no planner worker"
    finally:
        p.kill()
        p.wait()
    # (a process that is not a child cannot be waited for: polled, with a safety deadline)
    deadline = time.monotonic() + 60
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    left = [w for w in workers if _alive(w)]
    for w in left:
        os.kill(w, signal.SIGKILL)
    assert not left, f"planner worker(s) {left} outlived the killed server"


def _long_plan(tmp_path):
    """bin_picking whose placing pose is inside the bin: the planner tries every candidate
    pose before it gives up, so killing at ``planning_started`` kills mid-plan."""
    import json

    from planner.cell import samples_dir

    doc = json.loads((samples_dir() / "programs" / "bin_picking.json").read_text("utf-8"))
    doc["name"] = "long_plan"
    doc["variables"]["inside_bin"] = {"position": [0.3, -0.3, 0.0],
                                      "orientation": [1, 0, 0, 0]}
    for r in doc["routines"]:
        for n in r["nodes"]:
            if n["id"] == "over":
                n["params"]["target_var"] = "inside_bin"
    path = tmp_path / "long_plan.json"
    path.write_text(json.dumps(doc), "utf-8")
    return path


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="subreaper is Linux only")
def test_planner_worker_is_killed_with_its_server_while_it_plans(tmp_path):
    # The worker must not go on planning (or wait for its next job) once its server is
    # gone: the kernel kills it at once (SIGKILL on parent death), whatever Python in the
    # worker is doing. A worker that noticed only later would exit with status 0.
    import json

    helper = os.path.join(os.path.dirname(__file__), "rel_orphan.py")
    out = subprocess.run([sys.executable, helper, str(tmp_path / "ws"),
                          str(_long_plan(tmp_path))], capture_output=True, text=True,
                         timeout=170, cwd=os.path.dirname(os.path.dirname(
                             os.path.dirname(os.path.abspath(__file__)))))
    assert out.returncode == 0, out.stdout + out.stderr
    report = json.loads(out.stdout.strip().splitlines()[-1])
    assert report["planning"], report
    assert report["workers"], report
    for w, how in report["workers"].items():
        assert how == {"signal": signal.SIGKILL, "exit": None}, (w, how)
