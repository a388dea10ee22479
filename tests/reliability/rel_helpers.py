"""Shared pieces of the reliability tests: programs, a misbehaving service, a cuttable proxy.

* :func:`program` builds a program document from a chain of nodes;
* :class:`RogueService` is a real WebSocket service endpoint (the service protocol)
  whose every method can be told to answer, fail, never answer, answer garbage,
  answer twice or drop the connection;
* :class:`CutProxy` forwards TCP between a client and a server until it is told to
  swallow every byte (a pulled cable: no close, no error, silence);
* :func:`served` starts a real ``kilobot serve`` process; :func:`burst` has many clients
  start runs on it at once while another asks for the catalog.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import httpx
from websockets.asyncio.server import serve

from interpreter.compiler import compile_program

ROOT = Path(__file__).resolve().parents[2]
CELL = "ur5_bin"
HOME = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]
JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
          "wrist_2_joint", "wrist_3_joint"]


def program(chain: list[dict], *, extra_nodes: list[dict] = (), extra_edges: list[dict] = (),
            variables: dict | None = None, name: str = "rel") -> dict:
    """A ``main`` routine: entry → chain[0] → … → exit, each node left through ``next_port``.

    Each chain item is a node dict plus an optional ``"_port"`` (default ``next``) naming
    the port wired to the next node.
    """
    nodes = [{"id": "entry", "type": "RoutineEntry"}]
    edges = []
    prev, port = "entry", "next"
    for n in chain:
        n = dict(n)
        p = n.pop("_port", "next")
        nodes.append(n)
        edges.append({"from": prev, "port": port, "to": n["id"]})
        prev, port = n["id"], p
    nodes.append({"id": "exit", "type": "RoutineExit", "params": {"name": "done"}})
    edges.append({"from": prev, "port": port, "to": "exit"})
    nodes += list(extra_nodes)
    edges += list(extra_edges)
    return {"format": "kilobot.program/1", "name": name, "cell": CELL,
            "variables": variables or {},
            "routines": [{"name": "main", "kind": "routine", "nodes": nodes, "edges": edges}]}


def compiled(doc: dict):
    """The backend program of ``doc``; fails the test with the diagnostics if it has errors."""
    r = compile_program(doc)
    assert r.ok, [str(d) for d in r.diagnostics]
    return r.program


def trajectory(start: list[float], duration: float, delta: float = 0.3, n: int = 11) -> dict:
    """A slow straight joint-space trajectory from ``start`` (joint 0 turns by ``delta``)."""
    pts = []
    for i in range(n):
        s = i / (n - 1)
        q = list(start)
        q[0] = start[0] + s * delta
        pts.append({"t": s * duration, "positions": q})
    return {"joint_names": JOINTS, "points": pts}


def move_node(node_id: str, traj: dict, timeout_s: float = 60.0, port: str = "ok") -> dict:
    """A CallService node executing ``traj`` on the robot."""
    return {"id": node_id, "type": "CallService", "_port": port,
            "params": {"srv_id": "robot", "method": "execute_trajectory", "request": traj,
                       "timeout_s": timeout_s}}


def call_node(node_id: str, srv: str, method: str, request: dict | None = None,
              timeout_s: float = 5.0, save: str | None = None, port: str = "ok") -> dict:
    """A CallService node."""
    params: dict[str, Any] = {"srv_id": srv, "method": method, "request": request or {},
                              "timeout_s": timeout_s}
    if save:
        params["response_save_var"] = save
    return {"id": node_id, "type": "CallService", "_port": port, "params": params}


async def drain(q) -> list[dict]:
    """Every event left in a run's queue, as dicts."""
    out = []
    while True:
        try:
            ev = q.get_nowait()
        except asyncio.QueueEmpty:
            return out
        if ev is None:
            return out
        out.append(ev.model_dump(mode="json") if hasattr(ev, "model_dump") else dict(ev))


def check_event_stream(events: list[dict]) -> None:
    """Events are numbered 1, 2, 3… without a gap, and the last one is ``run_ended``."""
    seqs = [e["seq"] for e in events]
    assert seqs == list(range(1, len(seqs) + 1)), seqs
    assert events and events[-1]["type"] == "run_ended", [e["type"] for e in events][-3:]
    assert sum(e["type"] == "run_ended" for e in events) == 1


def other_tasks() -> set[asyncio.Task]:
    """Tasks of the loop still pending, except the caller's."""
    me = asyncio.current_task()
    return {t for t in asyncio.all_tasks() if t is not me and not t.done()}


class RogueService:
    """A service endpoint (robot, camera, devices) whose methods misbehave on request.

    ``modes[method]``: ``ok`` (default), ``error``, ``never``, ``garbage`` (unparsable
    frames, then nothing), ``twice`` (the answer sent two times), ``close`` (drops the
    connection), ``late:<s>`` (answers after s seconds), ``huge`` (a frame over the
    size limit), ``slow:<f>`` (``execute_trajectory`` takes f times as long as it should,
    reporting its progress all along), ``stall:<n>`` (it reports progress n times, then
    nothing more). ``calls`` lists ``(service, method)`` of every request received.
    The robot part keeps joints: ``execute_trajectory`` in mode ``ok`` moves them to
    the last point after ``duration × time_scale`` seconds.
    """

    def __init__(self, time_scale: float = 0.0):
        self.modes: dict[str, str] = {}
        self.calls: list[tuple[str, str]] = []
        self.joints = list(HOME)
        self.time_scale = time_scale
        self.server = None
        self.url = ""
        self.bad_frames = 0

    async def __aenter__(self) -> RogueService:
        self.server = await serve(self._handle, "127.0.0.1", 0, max_size=None,
                                  compression=None)
        port = next(iter(self.server.sockets)).getsockname()[1]
        self.url = f"ws://127.0.0.1:{port}"
        return self

    async def __aexit__(self, *exc) -> None:
        self.server.close()
        await self.server.wait_closed()

    def result(self, service: str, method: str, params: dict) -> dict:
        if method in ("get_joints", "get_state"):
            return {"joint_names": JOINTS, "positions": list(self.joints)}
        if method == "stop":
            return {"stopped": True}
        if method == "capture":
            return {"frame": "world", "timestamp": 0.0, "objects": []}
        return {"service": service, "method": method}

    async def _answer(self, ws, req: dict) -> None:
        rid, service, method = req.get("id"), req.get("service"), req.get("method")
        self.calls.append((service, method))
        mode = self.modes.get(method, "ok")
        frame = {"id": rid, "ts": 0.0}
        if mode == "never":
            await asyncio.Event().wait()
        if mode.startswith("late:"):
            await asyncio.sleep(float(mode[5:]))
        if mode == "close":
            await ws.close()
            return
        if mode == "garbage":
            for junk in ("{not json", json.dumps([rid]), json.dumps({"id": rid}),
                         json.dumps({"id": rid, "result": 3}), b"\x00\xff"):
                await ws.send(junk)
            return
        if mode == "huge":
            await ws.send(json.dumps({**frame, "result": {"blob": "x" * (17 * 1024 * 1024)}}))
            return
        if mode == "error":
            await ws.send(json.dumps({**frame, "error": {"code": "refused",
                                                          "message": f"{method} refused"}}))
            return
        if method == "execute_trajectory":
            pts = req["params"]["points"]
            if mode.startswith(("slow:", "stall:")):
                await self._progress(ws, rid, pts[-1]["t"], mode)
            else:
                await asyncio.sleep(pts[-1]["t"] * self.time_scale)
            self.joints = list(pts[-1]["positions"])
        out = json.dumps({**frame, "result": self.result(service, method, req.get("params", {}))})
        await ws.send(out)
        if mode == "twice":
            await ws.send(out)

    async def _progress(self, ws, rid: str, duration: float, mode: str) -> None:
        """Progress notifications along a trajectory (modes ``slow`` and ``stall``)."""
        kind, _, arg = mode.partition(":")
        wall = duration * self.time_scale * (float(arg) if kind == "slow" else 1.0)
        steps = max(1, int(wall / 0.05))
        for i in range(1, steps + 1):
            if kind == "stall" and i > int(arg):
                await asyncio.Event().wait()
            await asyncio.sleep(wall / steps)
            t = duration * i / steps / (float(arg) if kind == "slow" else 1.0)
            await ws.send(json.dumps({"id": rid, "ts": 0.0, "progress": {
                "t": t, "fraction": t / duration if duration else 1.0}}))

    async def _handle(self, ws) -> None:
        tasks: set[asyncio.Task] = set()
        try:
            async for text in ws:
                try:
                    req = json.loads(text)
                except (ValueError, TypeError):
                    self.bad_frames += 1
                    continue
                t = asyncio.create_task(self._answer(ws, req))
                tasks.add(t)
                t.add_done_callback(tasks.discard)
        except Exception:  # noqa: BLE001 - the peer went away
            pass
        finally:
            for t in list(tasks):
                t.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)


class CutProxy:
    """A TCP forwarder in front of ``target`` (host, port) that can be cut silently."""

    def __init__(self, target_url: str):
        hostport = target_url.split("://", 1)[1]
        host, port = hostport.rsplit(":", 1)
        self.target = (host, int(port))
        self.cut = asyncio.Event()
        self.server = None
        self.url = ""
        self._writers: list[asyncio.StreamWriter] = []
        self._tasks: set[asyncio.Task] = set()

    async def __aenter__(self) -> CutProxy:
        self.server = await asyncio.start_server(self._client, "127.0.0.1", 0)
        port = self.server.sockets[0].getsockname()[1]
        self.url = f"ws://127.0.0.1:{port}"
        return self

    async def __aexit__(self, *exc) -> None:
        await self.close_all()
        self.server.close()
        await self.server.wait_closed()

    async def close_all(self) -> None:
        """Close both sides of every forwarded connection (the peer sees it end)."""
        for w in self._writers:
            w.close()
        for t in list(self._tasks):
            t.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)

    async def _pipe(self, r: asyncio.StreamReader, w: asyncio.StreamWriter) -> None:
        try:
            while True:
                data = await r.read(65536)
                if not data:
                    break
                if self.cut.is_set():
                    continue  # swallowed: the cable is cut, nothing arrives, nothing closes
                w.write(data)
                await w.drain()
        except (ConnectionError, asyncio.CancelledError):
            pass

    async def _client(self, cr: asyncio.StreamReader, cw: asyncio.StreamWriter) -> None:
        sr, sw = await asyncio.open_connection(*self.target)
        self._writers += [cw, sw]
        for a, b in ((cr, sw), (sr, cw)):
            t = asyncio.create_task(self._pipe(a, b))
            self._tasks.add(t)
            t.add_done_callback(self._tasks.discard)


# --------------------------------------------------------------------------- a real server


@contextlib.contextmanager
def served(workspace: Path, *args: str, host: str = "127.0.0.1", token: str | None = None):
    """A real ``kilobot serve`` on a free port (more command-line ``args`` given as they are);
    yields ``(process, url)`` once it prints that it is ready, and terminates it after."""
    cmd = [sys.executable, "-m", "app.cli", "serve", "--port", "0", "--host", host,
           "--workspace", str(workspace), *args]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    if token:
        env["KILOBOT_TOKEN"] = token
    p = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                         text=True, env=env)
    reader = None
    try:
        url, seen = None, []
        for line in p.stdout:  # the URL line, then "ready" once the app serves
            seen.append(line)
            m = re.search(r"(http://127\.0\.0\.1:\d+)/", line)
            url = m.group(1) if m else url
            if line.startswith("KiloBot IDE: ready"):
                break
        assert url and seen and seen[-1].startswith("KiloBot IDE: ready"), (
            f"kilobot serve did not start: {''.join(seen)}")
        # keep reading what the server prints, so that a full pipe never blocks it
        reader = threading.Thread(target=lambda: seen.extend(p.stdout), daemon=True)
        reader.start()
        yield p, url
    finally:
        p.terminate()
        try:
            p.wait(20)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(10)
        if reader is not None:
            reader.join(10)
        p.stdout.close()


async def burst(url: str, programs: list[dict], *, token: str | None = None,
                time_scale: float = 0.0, end_within_s: float = 900.0) -> dict:
    """``len(programs)`` clients post a run each, all at once, while one more client asks
    for ``/api/catalog`` over and over until every admitted run has ended.

    Returns the answer of each start (``starts``: status code and detail), the end status
    and error of each admitted run (``ends``), and the catalog's answer times in seconds
    (``catalog_s``, a run-free request served during the burst; ``catalog_at_s``: when each
    was asked, from the start of the burst).
    """
    headers = {"x-kilobot-token": token} if token else {}
    limits = httpx.Limits(max_connections=len(programs) + 4)
    timeout = httpx.Timeout(end_within_s)
    async with httpx.AsyncClient(base_url=url, headers=headers, limits=limits,
                                 timeout=timeout) as client:
        done = asyncio.Event()
        catalog_s: list[float] = []
        catalog_at: list[float] = []
        t_start = time.perf_counter()

        async def poll_catalog():
            while not done.is_set():
                t = time.perf_counter()
                r = await client.get("/api/catalog")
                r.raise_for_status()
                catalog_s.append(time.perf_counter() - t)
                catalog_at.append(t - t_start)
                await asyncio.sleep(0.01)

        async def one(doc: dict):
            r = await client.post("/api/runs", json={"program": doc, "time_scale": time_scale})
            start = {"status_code": r.status_code, "detail": None if r.status_code == 201
                     else r.json().get("detail"), "retry_after": r.headers.get("retry-after")}
            if r.status_code != 201:
                return start, None
            rid = r.json()["run_id"]
            while True:  # until the run has ended (bounded by the client's timeout)
                info = (await client.get(f"/api/runs/{rid}")).json()
                if info["result"] is not None:
                    return start, {"run_id": rid, "program": doc.get("name"),
                                   "status": info["result"]["status"],
                                   "error": info["result"].get("error")}
                await asyncio.sleep(0.1)

        poller = asyncio.create_task(poll_catalog())
        try:
            got = await asyncio.wait_for(asyncio.gather(*(one(d) for d in programs)),
                                         end_within_s)
        finally:
            done.set()
            await poller
    return {"starts": [s for s, _ in got], "ends": [e for _, e in got if e is not None],
            "catalog_s": catalog_s, "catalog_at_s": catalog_at}
