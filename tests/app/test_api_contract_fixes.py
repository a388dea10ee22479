"""The HTTP API's contract: scenes checked before a run is admitted, one error shape, the
OpenAPI document's errors and `Location`, unknown-run WebSockets, `stream_end` in event
pages, `speed`, the paged run list and the offline API docs (docs/api.md)."""

from __future__ import annotations

import re

import pytest
from starlette.testclient import WebSocketDenialResponse
from starlette.websockets import WebSocketDisconnect

from app.routers.schemas import ErrorResponse
from tests.apiclient import make_client
from tests.app.test_api_runs import program, wait_end


def start(client, **body) -> dict:
    """Start a run of the counter program (``body`` overrides the request); its info."""
    r = client.post("/api/runs", json={"program": program(), "time_scale": 0, **body})
    assert r.status_code == 201, r.text
    return r.json()


def going(client) -> str:
    """A run that goes on until it is stopped (1000 loops of a 0.2 s Wait at real time)."""
    return start(client, program=program(0.2, loops=1000), time_scale=None, speed=1)["run_id"]


def error(r, status: int, code: str, where: str | None = None) -> dict:
    """The ``detail`` of error answer ``r``, checked against ErrorResponse."""
    assert r.status_code == status, r.text
    detail = ErrorResponse.model_validate(r.json()).detail
    assert detail.code == code, r.text
    assert detail.message, r.text
    if where is not None:
        assert detail.where == where, r.text
    return r.json()["detail"]


# -- 1. the scene is checked before the run is admitted ------------------------------------


def test_an_unknown_scene_is_refused_naming_it_and_the_available_ones(client):
    d = error(client.post("/api/runs", json={"program": program(), "scene": "no_such_scene"}),
              422, "unknown_scene", "body.scene")
    assert "'no_such_scene'" in d["message"] and "bin_parts" in d["message"]
    assert "bin_parts" in d["available"] and "no_such_scene" not in d["available"]
    assert "/work" not in d["message"] and "/tmp" not in d["message"]  # no server paths
    assert client.get("/api/runs").json()["total"] == 0, "a refused run was admitted"


def test_a_scene_that_does_not_serve_the_cell_is_refused_with_those_that_do(client):
    d = error(client.post("/api/runs", json={"program": program(), "scene": "pallet_layers"}),
              422, "scene_not_for_cell", "body.scene")
    assert "'pallet_layers'" in d["message"] and "'ur5_bin'" in d["message"]
    assert "bin_parts" in d["available"] and "pallet_layers" not in d["available"]
    assert client.get("/api/runs").json()["total"] == 0
    info = start(client, scene="bin_parts")
    assert info["scene"] == "bin_parts"
    assert wait_end(client, info["run_id"])["status"] == "finished"


# -- 2. one error shape --------------------------------------------------------------------


def test_every_error_answer_has_the_one_shape(client):
    error(client.get("/api/runs/no-such-run"), 404, "unknown_run", "path.run_id")
    error(client.get("/api/no-such-route"), 404, "not_found")
    d = error(client.post("/api/runs", json={"program": program(), "seed": "x"}),
              422, "invalid_request", "body.seed")
    assert d["errors"][0]["loc"] == ["body", "seed"] and "body.seed" in d["message"]
    broken = program()
    broken["routines"][0]["nodes"][3]["params"]["condition"] = "i <"
    d = error(client.post("/api/runs", json={"program": broken}), 422, "compile_errors",
              "body.program")
    assert d["diagnostics"] and d["diagnostics"][0]["node"] == "check"
    save = {"program": program(), "revision": 0}
    assert client.put("/api/programs/p", json=save).status_code == 200
    d = error(client.put("/api/programs/p", json=save), 409, "conflict")
    assert d["current_revision"] == 1
    rid = start(client)["run_id"]
    wait_end(client, rid)
    error(client.post(f"/api/runs/{rid}/pause"), 409, "run_ended", "path.run_id")
    error(client.post("/api/programs/p/restore", content=b"x" * (3 << 20),
                      headers={"content-type": "application/json"}), 413,
          "too_large")


def test_refusals_of_the_security_layer_have_the_one_shape(tmp_path):
    with make_client(tmp_path, token="s3cret-token-of-the-test") as c:
        error(c.get("/api/programs"), 401, "unauthorized")
        headers = {"authorization": "Bearer s3cret-token-of-the-test"}
        error(c.get("/api/programs", headers={**headers, "host": "evil.example"}), 421,
              "misdirected_request")
        error(c.post("/api/compile", json=program(),
                     headers={**headers, "origin": "http://evil.example"}), 403, "forbidden")


def test_the_openapi_document_describes_422_as_it_is_answered(client):
    doc = client.get("/openapi.json").json()
    for path, ops in doc["paths"].items():
        for method, op in ops.items():
            body = op["responses"].get("422", {}).get("content", {}).get("application/json", {})
            if body:
                assert body["schema"] == {"$ref": "#/components/schemas/ErrorResponse"}, (
                    method, path)
    assert "HTTPValidationError" not in str(doc["paths"])


# -- 3. 404/409 in the OpenAPI document, Location on 201 -----------------------------------


def test_run_routes_document_their_404_and_409_and_a_start_gives_its_location(client):
    paths = client.get("/openapi.json").json()["paths"]
    err = {"$ref": "#/components/schemas/ErrorResponse"}
    for path, method in (("/api/runs/{run_id}", "get"), ("/api/runs/{run_id}/result", "get"),
                         ("/api/runs/{run_id}/events", "get"), ("/api/runs/{run_id}/stop", "post"),
                         ("/api/runs/{run_id}/pause", "post")):
        assert paths[path][method]["responses"]["404"]["content"]["application/json"][
            "schema"] == err, path
    for path in ("/api/runs/{run_id}/result", "/api/runs/{run_id}/stop",
                 "/api/runs/{run_id}/pause", "/api/runs/{run_id}/resume",
                 "/api/runs/{run_id}/step"):
        method = "get" if path.endswith("result") else "post"
        assert "409" in paths[path][method]["responses"], path
    post = paths["/api/runs"]["post"]["responses"]
    assert "Location" in post["201"]["headers"] and {"404", "422", "429"} <= set(post)
    r = client.post("/api/runs", json={"program": program(), "time_scale": 0})
    assert r.status_code == 201
    assert r.headers["location"] == f"/api/runs/{r.json()['run_id']}"
    assert client.get(r.headers["location"]).json()["run_id"] == r.json()["run_id"]
    wait_end(client, r.json()["run_id"])


# -- 4. a WebSocket to an unknown run ------------------------------------------------------


def test_a_websocket_to_an_unknown_run_is_closed_4404_and_a_foreign_origin_stays_403(client):
    with client.websocket_connect("/api/runs/no-such-run/events") as ws:
        with pytest.raises(WebSocketDisconnect) as e:
            ws.receive_json()
    assert e.value.code == 4404 and e.value.reason.startswith("unknown run"), e.value
    with pytest.raises(WebSocketDenialResponse) as refused:
        with client.websocket_connect("/api/runs/no-such-run/events",
                                      headers={"origin": "http://evil.example"}):
            pass
    assert refused.value.status_code == 403


# -- 5. stream_end in the HTTP event pages -------------------------------------------------


def test_event_pages_end_with_stream_end_once_the_run_has_ended(client):
    rid = going(client)
    page = client.get(f"/api/runs/{rid}/events").json()
    assert all(e["type"] != "stream_end" for e in page), "a going run's stream has no end"
    assert client.post(f"/api/runs/{rid}/stop").status_code == 200
    wait_end(client, rid)
    with client.websocket_connect(f"/api/runs/{rid}/events") as ws:
        streamed = [ws.receive_json()]
        while streamed[-1]["type"] != "stream_end":
            streamed.append(ws.receive_json())
    page = client.get(f"/api/runs/{rid}/events").json()
    assert page == streamed[1:]  # (the WebSocket's first message is its hello)
    assert page[-1] == {"type": "stream_end", "run_id": rid, "status": "stopped"}
    # a page filled by events alone: the end is the next page, stream_end alone
    n = len(page) - 1
    full = client.get(f"/api/runs/{rid}/events", params={"limit": n}).json()
    assert len(full) == n and full[-1]["type"] != "stream_end"
    rest = client.get(f"/api/runs/{rid}/events", params={"after": full[-1]["seq"]}).json()
    assert rest == [page[-1]]


# -- 6. speed ------------------------------------------------------------------------------


@pytest.mark.parametrize(("given", "time_scale", "speed"), [
    ({"speed": 2}, 0.5, 2.0), ({"speed": 0}, 0.0, 0.0), ({"speed": 0.5}, 2.0, 0.5),
    ({"time_scale": 0.5}, 0.5, 2.0), ({"time_scale": 0}, 0.0, 0.0), ({}, 1.0, 1.0)])
def test_speed_is_simulated_seconds_per_wall_second_and_time_scale_its_inverse(
        client, given, time_scale, speed):
    r = client.post("/api/runs", json={"program": program(), **given})
    assert r.status_code == 201, r.text
    rid = r.json()["run_id"]
    assert client.app.state.runs.runs[rid].run.time_scale == time_scale
    assert r.json()["speed"] == speed
    wait_end(client, rid)


def test_speed_and_time_scale_together_or_a_speed_too_slow_are_refused(client):
    d = error(client.post("/api/runs", json={"program": program(), "speed": 2,
                                              "time_scale": 0.5}), 422, "invalid_request", "body")
    assert "`speed` or `time_scale`, not both" in d["message"]
    d = error(client.post("/api/runs", json={"program": program(), "speed": 0.001}),
              422, "invalid_request", "body")
    assert "at least 0.01" in d["message"]
    error(client.post("/api/runs", json={"program": program(), "speed": -1}), 422,
          "invalid_request", "body.speed")
    assert client.get("/api/runs").json()["total"] == 0


# -- 7. the run list: paged, newest first, summaries ---------------------------------------


def test_the_run_list_is_paged_newest_first_and_holds_summaries_of_going_runs_too(client):
    ended = []
    for _ in range(3):
        ended.append(start(client)["run_id"])
        wait_end(client, ended[-1])
    live = going(client)
    newest = [live, *reversed(ended)]
    first = client.get("/api/runs", params={"limit": 2}).json()
    assert (first["total"], first["offset"], first["limit"]) == (4, 0, 2)
    assert [x["run_id"] for x in first["runs"]] == newest[:2]
    second = client.get("/api/runs", params={"limit": 2, "offset": 2}).json()
    assert [x["run_id"] for x in second["runs"]] == newest[2:]
    assert client.get("/api/runs").json()["limit"] == 50
    top = first["runs"][0]
    assert top["status"] in ("starting", "running") and top["ended_at"] is None
    assert top["counts"] is None and top["started_at"] is not None
    done = first["runs"][1]
    assert "result" not in done and done["status"] == "finished"
    assert (done["program"], done["cell"], done["error_code"]) == ("counter", "ur5_bin", None)
    assert done["counts"] == {"steps": done["counts"]["steps"], "plans": 0, "picked": 0,
                              "placed": 0} and done["counts"]["steps"] > 0
    assert done["started_at"] <= done["ended_at"]
    assert client.get(f"/api/runs/{done['run_id']}").json()["result"]["status"] == "finished"
    error(client.get("/api/runs", params={"limit": 0}), 422, "invalid_request", "query.limit")
    assert client.post(f"/api/runs/{live}/stop").status_code == 200
    wait_end(client, live)


# -- 8. the API docs work offline ----------------------------------------------------------


def test_the_api_docs_load_every_file_from_this_server(client):
    for path in ("/docs", "/redoc"):
        page = client.get(path)
        assert page.status_code == 200, path
        assert not re.findall(r"(?:src|href)=\"(?:https?:)?//", page.text), page.text
        refs = re.findall(r"(?:src|href)=\"([^\"]+)\"", page.text)
        assert refs, page.text
        for ref in refs:
            assert client.get(ref).status_code == 200, ref
        assert "openapi.json" in page.text
