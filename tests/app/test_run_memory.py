"""Bounded memory of runs: a finished run frees its world; events are a bounded, paged log;
old finished runs are forgotten."""

from __future__ import annotations

import gc
import weakref

from app.routers import runs as runs_mod
from app.routers import streams as streams_mod
from interpreter.events import EventLog
from tests.app.test_api_runs import program, wait_end
from tests.wait_helpers import until_sync


def _ev(seq: int) -> dict:
    return {"type": "log", "run_id": "r", "seq": seq, "t": seq / 10, "message": f"m{seq}"}


def _all_pages(log: EventLog, limit: int) -> list[dict]:
    out, after = [], 0
    while page := log.page(after, limit):
        assert len(page) <= limit
        out += page
        after = page[-1]["seq"]
    return out


def test_event_log_pages_across_memory_and_spill(tmp_path):
    line = len(b'{"type":"log","run_id":"r","seq":10,"t":1.0,"message":"m10"}\n')
    log = EventLog(tmp_path, "r1", memory=10, spill_bytes=40 * line)
    for s in range(1, 201):
        log.append(_ev(s))
    assert log.total == 200 and log.last_seq == 200
    assert log.in_memory == 10 and 30 <= log.spilled <= 40  # the file holds the beginning
    assert log.dropped == 200 - 10 - log.spilled
    assert log.path.exists() and log.path.stat().st_size <= 40 * line
    first = log.spilled  # seqs 1..first on disk, 191..200 in memory
    for limit in (1, 3, 7, 64, 1000):
        seqs = [e["seq"] for e in _all_pages(log, limit)]
        assert seqs == list(range(1, first + 1)) + list(range(191, 201))
    # a page across the boundary: the last three on disk, then the first three in memory
    assert [e["seq"] for e in log.page(first - 3, 6)] == [first - 2, first - 1, first,
                                                            191, 192, 193]
    # after= in the gap, or in memory, or past the end
    assert [e["seq"] for e in log.page(first + 5, 2)] == [191, 192]
    assert [e["seq"] for e in log.page(195, 100)] == [196, 197, 198, 199, 200]
    assert log.page(200, 10) == [] and log.page(0, 0) == []
    assert log.page(0, 1)[0] == _ev(1)  # read back from the file as written
    log.close()
    assert not log.path.exists() and len(log) == 0


def test_event_log_without_spill_folder_keeps_only_memory():
    log = EventLog(None, "r", memory=5)
    for s in range(1, 21):
        log.append(_ev(s))
    assert [e["seq"] for e in log.page(0, 100)] == [16, 17, 18, 19, 20]
    assert log.dropped == 15 and log.path is None


def test_finished_run_releases_world_and_interpreter_without_gc(client):
    """Without a garbage collection (disabled here): a run's world is freed when it ends."""
    gc.collect()
    gc.disable()
    try:
        r = client.post("/api/runs", json={"program": program(0.2, loops=5), "time_scale": 1})
        assert r.status_code == 201, r.text
        rid = r.json()["run_id"]
        # paused (once the services are up and it started: the world exists)
        assert client.post(f"/api/runs/{rid}/pause").status_code == 200
        until_sync(lambda: client.get(f"/api/runs/{rid}").json()["status"] == "paused",
                   "the run pauses")  # (no event announces it)
        run = client.app.state.runs.runs[rid].run
        world, interp = weakref.ref(run.world), weakref.ref(run.interpreter)
        assert world() is not None and interp() is not None
        assert client.post(f"/api/runs/{rid}/resume").status_code == 200
        info = wait_end(client, rid)
        assert info["status"] == "finished" and info["result"]["variables"]["i"] == 5
        assert world() is None, "the finished run's world is still alive"
        assert interp() is None, "the finished run's interpreter is still alive"
        assert run.world is None and run.interpreter is None
        # what a finished run keeps: its result and its events
        assert client.get(f"/api/runs/{rid}/events").json()[0]["node"] == "entry"
    finally:
        gc.enable()


def test_looping_run_keeps_a_bounded_paged_event_log(client):
    manager = client.app.state.runs
    manager.log_memory, manager.log_spill_bytes = 300, 60_000
    r = client.post("/api/runs", json={"program": program(0.0, loops=10**9), "time_scale": 0})
    assert r.status_code == 201, r.text
    rid = r.json()["run_id"]
    m = manager.runs[rid]
    # far more events than kept: the stream after seq 2999 gives its first once there are 3000
    # (a later one when the 3000th is already in the log's dropped middle)
    with client.websocket_connect(f"/api/runs/{rid}/events?since=2999") as ws:
        assert ws.receive_json()["type"] == "hello"
        assert ws.receive_json()["seq"] >= 3000
    # the WebSocket replays from the log and follows live events
    with client.websocket_connect(f"/api/runs/{rid}/events") as ws:
        assert ws.receive_json()["type"] == "hello"
        got = [ws.receive_json() for _ in range(50)]
    assert got[0]["seq"] == 1 and [e["seq"] for e in got] == list(range(1, 51))
    assert client.post(f"/api/runs/{rid}/stop").status_code == 200
    info = wait_end(client, rid)
    assert info["status"] == "stopped" and info["events"] == m.log.total >= 3000
    log = m.log
    assert log.in_memory == 300 and log.spilled > 0 and log.dropped > 0
    assert log.path.stat().st_size <= 60_000
    events, after, end = [], 0, None
    while end is None:  # the last page of an ended run ends with stream_end
        page = client.get(f"/api/runs/{rid}/events", params={"after": after, "limit": 97}).json()
        assert page and len(page) <= 97
        if page[-1]["type"] == "stream_end":
            end = page.pop()
        events += page
        after = page[-1]["seq"] if page else after
    assert end == {"type": "stream_end", "run_id": rid, "status": "stopped"}
    seqs = [e["seq"] for e in events]
    assert len(events) == len(log) == log.in_memory + log.spilled
    assert seqs[0] == 1 and seqs == sorted(set(seqs))
    assert seqs[:log.spilled] == list(range(1, log.spilled + 1))  # the beginning, on disk
    assert seqs[-1] == log.last_seq and events[-1]["type"] == "run_ended"
    # a page across the spill/memory boundary
    b = log.spilled
    page = client.get(f"/api/runs/{rid}/events", params={"after": b - 2, "limit": 4}).json()
    assert [e["seq"] for e in page] == seqs[b - 2:b + 2]
    # default and largest page size
    assert len(client.get(f"/api/runs/{rid}/events").json()) == min(runs_mod.PAGE_DEFAULT,
                                                                      len(events) + 1)
    too_many = client.get(f"/api/runs/{rid}/events", params={"limit": runs_mod.PAGE_MAX + 1})
    assert too_many.status_code == 422
    # reconnecting with ?since= gets what came after, then stream_end
    since = seqs[-5]
    with client.websocket_connect(f"/api/runs/{rid}/events?since={since}") as ws:
        assert ws.receive_json()["type"] == "hello"
        rest = [ws.receive_json() for _ in range(5)]
    assert [e.get("seq") for e in rest[:4]] == seqs[-4:]
    assert rest[4] == {"type": "stream_end", "run_id": rid, "status": "stopped"}


def test_sequential_runs_keep_a_bounded_number_of_objects(client, monkeypatch):
    """Beyond KEEP_RUNS finished runs, each new run leaves (almost) no object behind.

    Objects are counted after a full collection (the cyclic leftovers of a run — a few
    hundred small websockets and asyncio objects — are then gone, as they are at the
    next automatic collection). A kept world alone is some 10,000 objects."""
    from app.runner import Run
    from app.sim.world import World

    monkeypatch.setattr(runs_mod, "KEEP_RUNS", 2)
    manager = client.app.state.runs
    ids: set[str] = set()

    def one_run() -> None:
        r = client.post("/api/runs", json={"program": program(0.0, loops=5), "time_scale": 0})
        assert r.status_code == 201, r.text
        ids.add(r.json()["run_id"])
        assert wait_end(client, r.json()["run_id"])["status"] == "finished"

    def census() -> tuple[int, int, int]:
        gc.collect()
        objs = gc.get_objects()
        return (len(objs), sum(isinstance(o, World) for o in objs),
                sum(isinstance(o, Run) and o.id in ids for o in objs))

    # what this test's runs leave, not what other tests of the process (or a failed one's
    # traceback) may keep: worlds are counted from before the first run on
    _, worlds_before, _ = census()
    for _ in range(4):
        one_run()
    n0, worlds, kept = census()
    assert worlds - worlds_before == 0 and kept <= 3
    for _ in range(6):
        one_run()
    n1, worlds, kept = census()
    assert worlds - worlds_before == 0 and kept <= 3 and len(manager.runs) <= 3
    assert n1 - n0 < 6 * 300, f"{(n1 - n0) / 6:.0f} objects left per run"
    records = list((client.app.state.store.root / "runs").glob("*.json"))
    assert len(records) <= 3


def test_a_lagging_websocket_catches_up_from_the_log(client, monkeypatch):
    """A client whose queue overflows (here: a queue of one event) gets every event anyway,
    in order and without a gap, read back from the run's log."""
    monkeypatch.setattr(streams_mod, "LISTENER_QUEUE", 1)
    # a loop with a 1 ms Wait: several events between two turns of the WebSocket's task
    r = client.post("/api/runs", json={"program": program(0.001, loops=10**9),
                                       "time_scale": 1})
    assert r.status_code == 201, r.text
    rid = r.json()["run_id"]
    with client.websocket_connect(f"/api/runs/{rid}/events") as ws:
        assert ws.receive_json()["type"] == "hello"
        got = [ws.receive_json()["seq"] for _ in range(2000)]
        assert client.post(f"/api/runs/{rid}/stop").status_code == 200
        rest = []
        while (d := ws.receive_json())["type"] != "stream_end":
            rest.append(d["seq"])
    seqs = got + rest
    assert seqs == list(range(1, len(seqs) + 1))
    assert client.app.state.runs.runs[rid].log.dropped == 0
