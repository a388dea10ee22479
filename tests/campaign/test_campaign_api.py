"""Campaigns over HTTP: ``POST /api/campaigns``, ``GET /api/campaigns/{id}``, the events over
WebSocket, one run with its scene and the replay request, the admission limit."""

from __future__ import annotations

import pytest

from tests.campaign.conftest import small_campaign


@pytest.fixture
def api(tmp_path, ray_local):
    """The HTTP API of a fresh app whose campaigns run on the session's local Ray."""
    from tests.apiclient import make_client

    with make_client(tmp_path, seed=True) as c:
        yield c


def _message(r) -> str:
    """The error message of an answer (`detail` a text, or a mapping with `message`)."""
    d = r.json()["detail"]
    return d["message"] if isinstance(d, dict) else str(d)


def test_a_bad_campaign_is_refused_naming_the_field(api):
    r = api.post("/api/campaigns", json={"campaign": {**small_campaign(), "runs": 0}})
    assert r.status_code == 422 and "campaign: runs:" in _message(r), r.text
    r = api.post("/api/campaigns", json={"campaign": small_campaign(program="../x.json")})
    assert r.status_code == 422 and "`program` must be the name" in _message(r), r.text
    r = api.post("/api/campaigns", json={"campaign_name": "no_such_campaign"})
    assert r.status_code == 422, r.text
    assert "no campaign named 'no_such_campaign'" in _message(r), r.text
    r = api.post("/api/campaigns", json={})
    assert r.status_code == 422, r.text
    assert api.get("/api/campaigns/nope").status_code == 404


def test_a_campaign_runs_and_streams_its_events(api):
    r = api.post("/api/campaigns", json={"campaign": small_campaign(runs=3, seed=13)})
    assert r.status_code == 201, r.text
    info = r.json()
    cid = info["campaign_id"]
    assert info["status"] == "running" and info["progress"]["total"] == 3
    # one at a time: a second is refused while the first goes
    busy = api.post("/api/campaigns", json={"campaign": small_campaign(runs=1)})
    assert busy.status_code == 429 and busy.headers["retry-after"]

    seen = []
    with api.websocket_connect(f"/api/campaigns/{cid}/events") as ws:
        assert ws.receive_json()["type"] == "hello"
        while True:
            m = ws.receive_json()
            seen.append(m)
            if m["type"] == "stream_end":
                break
    kinds = [m["type"] for m in seen]
    assert kinds[0] == "campaign_started" and kinds[-2:] == ["campaign_ended", "stream_end"]
    finished = [m for m in seen if m["type"] == "run_finished"]
    assert sorted(m["index"] for m in finished) == [0, 1, 2]
    seqs = [m["seq"] for m in seen if "seq" in m]
    assert seqs == list(range(1, len(seqs) + 1))

    done = api.get(f"/api/campaigns/{cid}").json()
    assert done["status"] == "finished" and done["progress"]["done"] == 3
    rep = done["report"]
    assert rep["runs"]["done"] == 3 and rep["headline"].startswith("small: ")
    page = api.get(f"/api/campaigns/{cid}/report.html")
    assert page.status_code == 200 and "<svg" in page.text
    # reconnecting with since= replays only what came after
    with api.websocket_connect(f"/api/campaigns/{cid}/events?since={seqs[-2]}") as ws:
        ws.receive_json()
        assert ws.receive_json()["seq"] == seqs[-1]
        assert ws.receive_json()["type"] == "stream_end"

    run = api.get(f"/api/campaigns/{cid}/runs/1").json()
    assert run["record"]["index"] == 1 and run["scene"]["spawns"]
    assert run["replay_request"]["seed"] == run["record"]["seed"]
    assert api.get(f"/api/campaigns/{cid}/runs/7").status_code == 404
    assert [c["campaign_id"] for c in api.get("/api/campaigns").json()["campaigns"]] == [cid]


def test_a_failing_run_can_be_opened_with_its_scene_and_seed(api):
    # parts that cannot be reached at all: a bin far too full to lay out fails every run
    doc = small_campaign(runs=1, seed=17)
    doc["vary"]["parts"][0]["count"] = {"fixed": 400}
    cid = api.post("/api/campaigns", json={"campaign": doc}).json()["campaign_id"]
    with api.websocket_connect(f"/api/campaigns/{cid}/events") as ws:
        msgs = []
        while (m := ws.receive_json())["type"] != "stream_end":
            msgs.append(m)
    fail = next(m for m in msgs if m["type"] == "run_finished")
    assert not fail["ok"] and fail["error"]["code"] == "E_SCENE"
    assert fail["scene_name"] == f"c{cid}-run-0"
    run = api.get(f"/api/campaigns/{cid}/runs/0").json()
    assert run["replay_request"]["scene"] == f"c{cid}-run-0"
    scenes = {s["name"] for s in api.get("/api/scenes").json()}
    assert f"c{cid}-run-0" in scenes


def test_the_campaign_files_are_listed_and_read_as_documents_a_start_takes(api):
    files = {f["name"]: f for f in api.get("/api/campaigns/files").json()}
    assert files["bin_picking"]["program"] == "bin_picking" and files["bin_picking"]["runs"]
    assert all(f["error"] is None for f in files.values()), files
    doc = api.get("/api/campaigns/files/bin_picking").json()
    assert doc["program"] == "bin_picking" and "source" not in doc and doc["vary"]["parts"]
    r = api.post("/api/campaigns", json={"campaign": {**doc, "runs": 1}})  # as it was read
    assert r.status_code == 201, r.text
    r = api.get("/api/campaigns/files/no_such")
    assert r.status_code == 404 and "no campaign named 'no_such'" in _message(r)
    assert api.get("/api/campaigns/files/..%2Fx").status_code in (404, 422)
