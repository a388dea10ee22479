"""Helper process (not a test module): kill -9 a real ``kilobot serve`` mid-plan, report
how its planner worker ended.

It makes itself a *child subreaper* (Linux ``PR_SET_CHILD_SUBREAPER``): the orphaned
worker is re-parented to this process, which can then ``waitpid`` it — blocking until it
is gone, no polling — and read how it ended. Prints one JSON line.

Usage: ``python rel_orphan.py WORKSPACE PROGRAM.json``
"""

from __future__ import annotations

import ctypes
import json
import os
import re
import signal
import subprocess
import sys

import httpx
from websockets.sync.client import connect

PR_SET_CHILD_SUBREAPER = 36


def _children(pid: int) -> dict[int, str]:
    out = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                stat = open(f"/proc/{d}/stat").read()
                cmd = open(f"/proc/{d}/cmdline").read().replace("\0", " ")
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out[int(d)] = cmd
    return out


def main(workspace: str, program_file: str) -> None:
    assert ctypes.CDLL(None).prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) == 0
    server = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "serve", "--port", "0", "--no-3d", "--workspace",
         workspace], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"})
    for line in server.stdout:
        m = re.search(r"(127\.0\.0\.1:\d+)/", line)
        if m:
            break
    else:
        raise SystemExit(f"kilobot serve did not start ({server.wait()})")
    addr = m.group(1)
    program = json.loads(open(program_file, encoding="utf-8").read())
    # the server listens before it prints its URL: this waits for it, no polling
    r = httpx.post(f"http://{addr}/api/runs", json={"program": program}, timeout=300)
    assert r.status_code == 201, r.text
    rid = r.json()["run_id"]
    planning = False
    with connect(f"ws://{addr}/api/runs/{rid}/events", open_timeout=60) as ws:
        while True:
            ev = json.loads(ws.recv(timeout=300))
            if ev["type"] == "planning_started":
                planning = True
                break
            if ev["type"] in ("run_ended", "stream_end"):
                break
    workers = [c for c, cmd in _children(server.pid).items() if "spawn_main" in cmd]
    os.kill(server.pid, signal.SIGKILL)  # while the worker plans
    ended = {}
    while workers and not all(w in ended for w in workers):
        pid, status = os.waitpid(-1, 0)  # server, then the re-parented orphans
        ended[pid] = status
    print(json.dumps({"planning": planning, "workers": {
        str(w): {"signal": os.WTERMSIG(ended[w]) if os.WIFSIGNALED(ended[w]) else None,
                 "exit": os.WEXITSTATUS(ended[w]) if os.WIFEXITED(ended[w]) else None}
        for w in workers}}), flush=True)


if __name__ == "__main__":
    main(*sys.argv[1:3])
