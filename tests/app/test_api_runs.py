"""Runs over HTTP: start, events over the WebSocket, pause / step / resume / stop, result."""

from __future__ import annotations

import time


def program(wait_s: float = 0.0, loops: int = 3) -> dict:
    return {
        "format": "kilobot.program/1", "name": "counter", "cell": "ur5_bin",
        "variables": {"i": 0},
        "routines": [{
            "name": "main", "kind": "routine",
            "nodes": [
                {"id": "entry", "type": "RoutineEntry"},
                {"id": "inc", "type": "IncreaseCounter", "params": {"counter_var": "i"}},
                {"id": "wait", "type": "Wait", "params": {"seconds": wait_s}},
                {"id": "check", "type": "Branch", "params": {"condition": f"i < {loops}"}},
                {"id": "log", "type": "Log", "params": {"message": "done after {i}"}},
                {"id": "end", "type": "RoutineExit"},
            ],
            "edges": [
                {"from": "entry", "port": "next", "to": "inc"},
                {"from": "inc", "port": "next", "to": "wait"},
                {"from": "wait", "port": "next", "to": "check"},
                {"from": "check", "port": "true", "to": "inc"},
                {"from": "check", "port": "false", "to": "log"},
                {"from": "log", "port": "next", "to": "end"},
            ],
        }],
    }


def wait_end(client, rid):
    """The run's info once it has ended: waits for ``stream_end`` on its event stream (sent
    once the result is set); the stream starts after the events the run already has."""
    info = client.get(f"/api/runs/{rid}").json()
    if info["result"] is None:
        with client.websocket_connect(f"/api/runs/{rid}/events?since={info['events']}") as ws:
            assert ws.receive_json()["type"] == "hello"
            while ws.receive_json()["type"] != "stream_end":
                pass
        info = client.get(f"/api/runs/{rid}").json()
    assert info["result"] is not None, f"run {rid} streamed its end without a result: {info}"
    return info


def test_run_streams_events_in_order_and_finishes(client):
    r = client.post("/api/runs", json={"program": program(), "time_scale": 0})
    assert r.status_code == 201, r.text
    rid = r.json()["run_id"]
    with client.websocket_connect(f"/api/runs/{rid}/events") as ws:
        hello = ws.receive_json()
        assert hello == {"type": "hello", "protocol": 1, "stream": "run"}
        events = []
        while True:
            ev = ws.receive_json()
            events.append(ev)
            if ev["type"] == "stream_end":
                break
    entered = [e["node"] for e in events if e["type"] == "node_entered"]
    assert entered[:5] == ["entry", "inc", "wait", "check", "inc"]
    assert entered[-2:] == ["log", "end"]
    seqs = [e["seq"] for e in events if "seq" in e]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
    ended = [e for e in events if e["type"] == "run_ended"]
    assert ended and ended[0]["status"] == "finished"
    assert events[-1] == {"type": "stream_end", "run_id": rid, "status": "finished"}
    info = wait_end(client, rid)
    assert info["status"] == "finished"
    res = client.get(f"/api/runs/{rid}/result").json()
    assert res["status"] == "finished" and res["variables"]["i"] == 3
    # A late subscriber gets the whole history again.
    with client.websocket_connect(f"/api/runs/{rid}/events") as ws:
        ws.receive_json()
        first = ws.receive_json()
        assert first["type"] == "node_entered" and first["node"] == "entry"
    assert client.get(f"/api/runs/{rid}/events?since=0").json()[0]["node"] == "entry"
    assert rid in [x["run_id"] for x in client.get("/api/runs").json()["runs"]]
    assert client.post(f"/api/runs/{rid}/pause").status_code == 409


def test_stored_program_pause_step_resume_stop(client):
    client.put("/api/programs/counter", json={"program": program(0.2, loops=1000), "revision": 0})
    r = client.post("/api/runs", json={"program_name": "counter", "time_scale": 1})
    assert r.status_code == 201, r.text
    rid = r.json()["run_id"]
    # Pausing at once (while the simulated services still start) is not lost.
    assert client.post(f"/api/runs/{rid}/pause").status_code == 200
    # run_paused: the node in progress (if any) has left, the run waits before the next one
    with client.websocket_connect(f"/api/runs/{rid}/events") as ws:
        assert ws.receive_json()["type"] == "hello"
        while (ev := ws.receive_json())["type"] != "run_paused":
            assert ev["type"] != "stream_end", "the run ended instead of pausing"
    assert ev["reason"] == "pause" and client.get(f"/api/runs/{rid}").json()["status"] == "paused"
    n = client.get(f"/api/runs/{rid}").json()["events"]
    time.sleep(0.5)  # time passes (a 0.2 s Wait would have run twice): nothing may happen
    assert client.get(f"/api/runs/{rid}").json()["events"] == n, "a paused run emits nothing"
    assert client.post(f"/api/runs/{rid}/step").status_code == 200
    assert client.post(f"/api/runs/{rid}/resume").status_code == 200
    assert client.get(f"/api/runs/{rid}/result").status_code == 409
    r = client.post(f"/api/runs/{rid}/stop")
    assert r.status_code == 200
    info = wait_end(client, rid)
    assert info["status"] == "stopped"


def test_failed_run_names_the_node(client):
    p = program()
    p["routines"][0]["nodes"][3]["params"]["condition"] = "i < missing_var"
    p["variables"]["missing_var"] = None
    r = client.post("/api/runs", json={"program": p, "time_scale": 0})
    assert r.status_code == 201, r.text
    info = wait_end(client, r.json()["run_id"])
    assert info["status"] == "failed"
    err = info["result"]["error"]
    assert err["node"] == "check" and err["routine"] == "main" and err["message"]
