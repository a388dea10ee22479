"""The full record of a run: written to the workspace, exported as one file by
``GET /api/runs/{id}/record``, kept over a server restart; and a recorded moment shown in the
3D view (``POST /api/replay/frame``)."""

from __future__ import annotations

import copy
import json
import os

import pytest

from app import records
from app.records import RecordBuilder, RecordOptions, RunRecord
from app.routers.runs import RunManager
from app.routers.schemas import ErrorResponse
from tests.apiclient import make_client
from tests.app.test_api_runs import program as counter_program
from tests.app.test_api_runs import wait_end
from tests.wait_helpers import until_sync

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def short_bin_picking(picks: int = 2) -> dict:
    """The shipped bin-picking program, stopping once ``picks`` parts are placed."""
    with open(os.path.join(ROOT, "samples", "programs", "bin_picking.json"), encoding="utf-8") as f:
        doc = json.load(f)
    doc["name"] = "short_bin_picking"
    main = next(r for r in doc["routines"] if r["name"] == "main")
    room = next(n for n in main["nodes"] if n["id"] == "room")
    room["params"]["condition"] = f"picked < {picks}"
    return doc


def record_of(client, rid: str) -> dict:
    r = client.get(f"/api/runs/{rid}/record")
    assert r.status_code == 200, r.text
    assert r.headers["content-type"].startswith("application/json")
    assert r.headers["content-disposition"] == f'attachment; filename="run-{rid}.json"'
    return r.json()


def test_a_run_leaves_its_full_record_and_exports_it_as_one_file(tmp_path):
    doc = short_bin_picking()
    with make_client(tmp_path) as client:
        r = client.post("/api/runs", json={"program": doc, "speed": 0, "seed": 3,
                                           "scene": "bin_parts"})
        assert r.status_code == 201, r.text
        rid = r.json()["run_id"]
        info = wait_end(client, rid)
        assert info["status"] == "finished", info["result"]
        rec = record_of(client, rid)
        on_disk = records.record_path(tmp_path / "ws" / "runs", rid)
        assert on_disk.is_file()
    RunRecord.model_validate(rec)
    res = info["result"]
    assert rec["format"] == "kilobot.run-record/1" and rec["run_id"] == rid
    assert rec["status"] == "finished" and rec["result"] == res
    # What was run, and how.
    assert rec["program"] == doc and rec["program_name"] == "short_bin_picking"
    assert rec["digest"] == records.program_digest(doc) and len(rec["digest"]) == 16
    assert rec["revision"] is None  # posted, never stored
    assert (rec["cell"], rec["scene"], rec["seed"]) == ("ur5_bin", "bin_parts", 3)
    assert rec["options"] == {"speed": 0.0, "preplan": True, "max_steps": None, "breakpoints": []}
    assert rec["faults"] == []
    # Every event with its time, in order, from the first node to the end.
    events = rec["events"]
    seqs = [e["seq"] for e in events]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
    assert all(isinstance(e["t"], float) for e in events)
    assert [e["t"] for e in events] == sorted(e["t"] for e in events)
    assert events[0]["seq"] == 1
    entered = [e for e in events if e["type"] == "node_entered"]
    assert (entered[0]["routine"], entered[0]["node"]) == ("main", "entry")
    assert events[-1]["type"] == "run_ended" and events[-1]["status"] == "finished"
    assert rec["events_emitted"] == info["events"]
    assert rec["events_left_out"] == rec["events_emitted"] - len(events)
    assert rec["duration_s"] == events[-1]["t"]
    # Plans with their trajectories (times and joint positions), once: not again in events.
    assert len(rec["plans"]) == len([e for e in events if e["type"] == "planning_finished"])
    used = res["plans"]
    assert len(used) >= 2 and len(rec["plans"]) >= len(used)
    ok = [p for p in rec["plans"] if p["ok"]]
    assert {(p["routine"], p["invocation"]) for p in used} <= {(p["routine"], p["invocation"])
                                                               for p in ok}
    for p in ok:
        assert p["trajectories"], p
        for tr in p["trajectories"]:
            assert tr["times"][0] == 0.0 and tr["times"] == sorted(tr["times"])
            assert len(tr["positions"]) == len(tr["times"])
            assert all(len(q) == len(tr["joint_names"]) == 6 for q in tr["positions"])
            assert tr["duration"] == tr["times"][-1] > 0
    assert all(e["trajectories"] == [] for e in events if e["type"] == "planning_finished")
    # Perception results: what the camera saw each time it looked.
    assert rec["perception"], "no perception result recorded"
    first = rec["perception"][0]
    assert first["variable"] == "camera_perception" and first["service"] == "camera"
    assert first["value"]["objects"] and "pose" in first["value"]["objects"][0]
    captured = [e for e in events if e["type"] == "variable_changed"
                and e["name"] == "camera_perception"]
    assert [p["seq"] for p in rec["perception"]] == [e["seq"] for e in captured]
    # Variable snapshots: the last one is the end of the run.
    last = rec["variables"][-1]
    assert last["seq"] <= events[-1]["seq"]
    assert last["values"]["picked"] == res["variables"]["picked"] == 2
    # Robot motion: its progress, thinned but with every motion's end.
    progress = [e for e in events if e["type"] == "robot_progress"]
    assert progress and any(e["fraction"] >= 1.0 for e in progress)


def test_the_record_survives_a_restart_and_names_the_stored_revision(tmp_path):
    doc = counter_program(loops=4)
    with make_client(tmp_path) as client:
        saved = client.put("/api/programs/counter", json={"program": doc, "revision": 0})
        assert saved.status_code in (200, 201), saved.text
        revision = saved.json()["revision"]
        by_name = client.post("/api/runs", json={"program_name": "counter", "speed": 0})
        posted = client.post("/api/runs", json={"program": doc, "speed": 0})
        edited = client.post("/api/runs", json={"program": {**doc, "variables": {"i": 1}},
                                                "speed": 0,
                                                "faults": [{"node": "wait", "kind": "error"}]})
        rids = [r.json()["run_id"] for r in (by_name, posted, edited)]
        for rid in rids:
            wait_end(client, rid)
        before = {rid: record_of(client, rid) for rid in rids}
    # A new server over the same workspace: the records are there, unchanged.
    with make_client(tmp_path) as client:
        after = {rid: record_of(client, rid) for rid in rids}
        listed = {r["run_id"]: r["scene"] for r in client.get("/api/runs").json()["runs"]}
    assert after == before and set(rids) <= listed.keys()
    a, b, c = (after[rid] for rid in rids)
    assert a["revision"] == b["revision"] == revision  # stored, or posted unchanged
    assert c["revision"] is None and c["digest"] != a["digest"] == b["digest"]
    assert c["faults"] == [{"node": "wait", "kind": "error", "times": 1}]
    # A run that named no scene names the cell's default, in its record and in the run list.
    assert {r["scene"] for r in (a, b, c)} == {"bin_parts"}
    assert {listed[rid] for rid in rids} == {"bin_parts"}
    assert [e["node"] for e in a["events"] if e["type"] == "node_entered"][-2:] == ["log", "end"]
    assert a["result"]["variables"]["i"] == 4


def test_a_run_of_a_stopped_server_keeps_its_record_marked_aborted(tmp_path):
    folder = tmp_path / "runs"
    folder.mkdir()
    builder = RecordBuilder(run_id="r1", program_name="counter", program=counter_program(),
                            revision=2, cell="ur5_bin", scene=None, seed=0,
                            options=RecordOptions(speed=1.0), faults=[], started_at=100.0)
    builder.see({"type": "node_entered", "run_id": "r1", "seq": 1, "t": 0.0,
                 "routine": "main", "node": "entry", "step": 0})
    records.write_record(folder, builder.build([], status="running", result=None,
                                               ended_at=None, emitted=0))
    (folder / "r1.json").write_text(json.dumps({
        "run_id": "r1", "program": "counter", "cell": "ur5_bin", "status": "running",
        "started_at": 100.0, "saved_at": 101.0, "pid": os.getpid()}))
    mgr = RunManager(None, records=folder, workspace=tmp_path)
    try:
        data = mgr.record_bytes(mgr.get("r1"))
    finally:
        mgr.planner_pool.close()
    assert data is not None
    rec = json.loads(data)
    assert rec["status"] == "aborted" and rec["result"]["error"]["code"] == "E_ABORTED"
    assert rec["program"] == counter_program() and rec["revision"] == 2


def test_record_of_an_unknown_run_is_404_and_of_a_going_run_409(client):
    r = client.get("/api/runs/nosuchrun/record")
    assert r.status_code == 404
    d = ErrorResponse.model_validate(r.json()).detail
    assert d.code == "unknown_run" and "'nosuchrun'" in d.message and d.where == "path.run_id"
    rid = client.post("/api/runs", json={"program": counter_program(0.2, loops=1000),
                                         "speed": 1}).json()["run_id"]
    try:
        r = client.get(f"/api/runs/{rid}/record")
        assert r.status_code == 409, r.text
        assert r.json()["detail"]["code"] == "run_going"
    finally:
        client.post(f"/api/runs/{rid}/stop")
    wait_end(client, rid)
    assert record_of(client, rid)["status"] == "stopped"


def test_record_and_replay_frame_are_in_the_openapi_document(client):
    doc = client.get("/openapi.json").json()
    op = doc["paths"]["/api/runs/{run_id}/record"]["get"]
    assert set(op["responses"]) >= {"200", "404", "409"}
    schema = op["responses"]["200"]["content"]["application/json"]["schema"]
    assert schema == {"$ref": "#/components/schemas/RunRecord"}
    assert "plans" in doc["components"]["schemas"]["RunRecord"]["properties"]
    frame = doc["paths"]["/api/replay/frame"]["post"]
    assert set(frame["responses"]) >= {"200", "409", "422", "503"}


def test_robot_progress_is_thinned_keeping_each_motion_s_start_and_end():
    b = RecordBuilder(run_id="r", program_name="p", program=None, revision=None, cell=None,
                      scene=None, seed=None, options=RecordOptions(), faults=[],
                      started_at=None)
    events = []
    for k in range(101):  # one motion reported every 5 ms for 0.5 s
        events.append({"type": "robot_progress", "run_id": "r", "seq": k + 1, "t": 1 + k * 0.005,
                       "routine": "main", "node": "move", "elapsed": k * 0.005,
                       "fraction": k / 100, "positions": [k / 100] * 6})
    for ev in events:
        b.see(ev)
    rec = b.build(copy.deepcopy(events), status="finished", result=None, ended_at=None,
                  emitted=len(events))
    kept = [e["seq"] for e in rec["events"]]
    assert kept[0] == 1 and kept[-1] == 101  # start and end of the motion
    gaps = [rec["events"][i + 1]["t"] - rec["events"][i]["t"] for i in range(len(kept) - 1)]
    assert min(gaps[:-1]) >= records.PROGRESS_EVERY_S - 1e-9
    assert 9 <= len(kept) <= 13
    assert rec["events_left_out"] == 101 - len(kept)


def test_a_recorded_moment_is_shown_in_the_3d_view(tmp_path):
    q = [0.1, -1.2, 1.4, -1.6, -1.5, 0.2]
    frame = {"run_id": "abc", "cell": "ur5_bin", "t": 1.5, "positions": q,
             "variables": {"camera_perception": {"objects": [{
                 "id": "part_a_0", "pose": {"position": [0.5, 0.0, 0.1],
                                            "orientation": [1, 0, 0, 0]},
                 "shape": {"type": "box", "half_extents": [0.04, 0.03, 0.015]}}]}},
             "trajectories": [{"node": "move", "joint_names": ["j"] * 6, "duration": 1.0,
                               "times": [0.0, 1.0], "positions": [q, [0.0] * 6]}]}
    with make_client(tmp_path, scene3d=True) as client:
        r = client.post("/api/replay/frame", json=frame)
        assert r.status_code == 200, r.text
        scene = client.app.state.scene
        assert scene.run_id == "replay:abc"
        joints = client.get("/api/scene/joints").json()
        assert joints["positions"] == pytest.approx(q) and joints["source"] == "run"
        assert scene._paths == 1
        # Another moment: the robot moves, the paths of a moment without a plan are gone.
        r = client.post("/api/replay/frame", json={**frame, "positions": [0.0] * 6,
                                                    "trajectories": []})
        assert r.status_code == 200, r.text
        assert client.get("/api/scene/joints").json()["positions"] == pytest.approx([0.0] * 6)
        assert scene._paths == 0
        bad = client.post("/api/replay/frame", json={**frame, "cell": "../etc"})
        assert bad.status_code == 422
    with make_client(tmp_path / "no3d") as client:
        r = client.post("/api/replay/frame", json=frame)
        assert r.status_code == 503 and r.json()["detail"]["code"] == "no_3d_view"


def test_a_replay_leaves_the_3d_view_to_a_going_run(tmp_path):
    """While a run goes, the 3D view is that run's: a replay moment is refused, naming it,
    and the view goes on following the run; once it has ended, the replay is shown."""
    frame = {"run_id": "old", "cell": "ur5_bin", "t": 0.5, "positions": [0.0] * 6,
             "variables": {}, "trajectories": []}
    with make_client(tmp_path, scene3d=True) as client:
        r = client.post("/api/runs", json={"program": counter_program(wait_s=600, loops=1),
                                           "speed": 1})
        assert r.status_code == 201, r.text
        rid = r.json()["run_id"]
        until_sync(lambda: client.get(f"/api/runs/{rid}").json()["status"] == "running",
                   what="the run to go")
        scene = client.app.state.scene
        refused = client.post("/api/replay/frame", json=frame)
        assert refused.status_code == 409, refused.text
        detail = refused.json()["detail"]
        assert detail["code"] == "view_in_use" and detail["run_id"] == rid
        assert rid in detail["message"] and "counter" in detail["message"]
        assert scene.run_id == rid
        assert client.post(f"/api/runs/{rid}/stop").status_code == 200
        wait_end(client, rid)
        until_sync(lambda: client.post("/api/replay/frame", json=frame).status_code == 200,
                   what="the replay to be shown once the run has ended")
        assert scene.run_id == "replay:old"


def test_the_digest_is_the_document_s_however_its_keys_and_numbers_are_written():
    doc = short_bin_picking()
    shake = next(n for n in doc["routines"][0]["nodes"] if n["id"] == "shake")
    assert shake["params"]["request"]["seconds"] == 1.0
    as_browser_writes_it = json.loads(json.dumps(doc).replace('"seconds": 1.0', '"seconds": 1'))
    assert json.dumps(as_browser_writes_it) != json.dumps(doc)  # written otherwise
    reordered = dict(reversed(list(as_browser_writes_it.items())))
    assert records.program_digest(reordered) == records.program_digest(doc)
    shake["params"]["request"]["seconds"] = 1.5
    assert records.program_digest(doc) != records.program_digest(reordered)
