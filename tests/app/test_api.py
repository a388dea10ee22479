"""The HTTP API with the real app: programs, catalog, compile, cells and scenes, bad input."""

from __future__ import annotations

import json
import os

import pytest

from planner.cell import samples_dir
from tests.apiclient import make_client

PROGRAM = {
    "format": "kilobot.program/1",
    "name": "hello",
    "cell": "ur5_bin",
    "variables": {"n": 0},
    "routines": [{
        "name": "main", "kind": "routine",
        "nodes": [{"id": "entry", "type": "RoutineEntry", "position": [0, 0]},
                  {"id": "end", "type": "RoutineExit", "position": [0, 100]}],
        "edges": [{"from": "entry", "port": "next", "to": "end"}],
    }],
}


def save(client, name, program=PROGRAM, revision=0):
    return client.put(f"/api/programs/{name}", json={"program": program, "revision": revision})


# --------------------------------------------------------------------------- programs


def test_program_lifecycle_with_history_and_restore(client):
    assert client.get("/api/programs").json()["programs"] == []
    r = save(client, "hello")
    assert r.status_code == 200, r.text
    assert r.json()["revision"] == 1
    changed = {**PROGRAM, "variables": {"n": 5}}
    r = save(client, "hello", changed, revision=1)
    assert r.json()["revision"] == 2
    assert client.get("/api/programs").json()["programs"] == [{"name": "hello", "revision": 2}]
    got = client.get("/api/programs/hello").json()
    assert got["program"]["variables"] == {"n": 5} and got["revision"] == 2
    hist = client.get("/api/programs/hello/history").json()
    assert [v["revision"] for v in hist["versions"]] == [1]
    old = client.get("/api/programs/hello/history/1").json()
    assert old["program"]["variables"] == {"n": 0}
    r = client.post("/api/programs/hello/restore", json={"revision": 1, "base_revision": 2})
    assert r.status_code == 200 and r.json()["revision"] == 3
    assert client.get("/api/programs/hello").json()["program"]["variables"] == {"n": 0}
    assert client.delete("/api/programs/hello").status_code == 204
    assert client.get("/api/programs/hello").status_code == 404
    # The workspace keeps no temporary files behind.
    ws = client.app.state.store.dir
    assert not [p for p in ws.iterdir() if p.name.endswith(".tmp")]


def test_stale_revision_is_refused_with_409(client):
    save(client, "hello")
    save(client, "hello", revision=1)
    r = save(client, "hello", revision=1)
    assert r.status_code == 409
    d = r.json()["detail"]
    assert d["current_revision"] == 2 and "changed elsewhere" in d["message"]
    # Creating over an existing program is also stale.
    assert save(client, "hello", revision=0).status_code == 409
    r = client.post("/api/programs/hello/restore", json={"revision": 1, "base_revision": 1})
    assert r.status_code == 409


def test_saved_file_is_the_program_json(client):
    save(client, "hello")
    path = client.app.state.store.dir / "hello.json"
    assert json.loads(path.read_text())["routines"][0]["name"] == "main"


def test_unknown_program_and_version_are_404(client):
    for url in ("/api/programs/nope", "/api/programs/nope/history"):
        r = client.get(url)
        assert r.status_code == 404 and "nope" in r.json()["detail"]["message"]
    assert client.delete("/api/programs/nope").status_code == 404
    save(client, "hello")
    r = client.get("/api/programs/hello/history/7")
    assert r.status_code == 404 and "no kept version 7" in r.json()["detail"]["message"]


@pytest.mark.parametrize("name", [
    "..", "...", ".hidden", "a.b", "a%2Fb", "%2e%2e", "..%2F..%2Fetc", "a%5Cb", "%2Ftmp%2Fx",
    "a%00b", "x" * 65, "with space",
])
def test_traversal_and_bad_names_are_refused(client, name):
    r = client.put(f"/api/programs/{name}", json={"program": PROGRAM, "revision": 0})
    assert r.status_code in (400, 404, 405), (name, r.status_code)
    if r.status_code == 400:
        assert "invalid program name" in r.json()["detail"]["message"]
    assert client.get(f"/api/programs/{name}").status_code in (400, 404, 405)
    # Nothing was written outside (or inside) the workspace.
    assert client.app.state.store.names() == []


def test_absolute_and_dotted_paths_do_not_reach_a_route(client):
    for url in ("/api/programs//etc/passwd", "/api/programs/../../etc/passwd",
                "/api/programs/%2e%2e/%2e%2e/etc/passwd"):
        r = client.get(url)
        assert r.status_code in (400, 404), url
        assert "root:" not in r.text


def test_symlinked_program_is_refused(client, tmp_path):
    outside = tmp_path / "secret.json"
    outside.write_text(json.dumps(PROGRAM))
    link = client.app.state.store.dir / "evil.json"
    os.symlink(outside, link)
    r = client.get("/api/programs/evil")
    assert r.status_code == 400
    assert "outside the workspace" in r.json()["detail"]["message"] or "symbolic link" in r.json()["detail"]["message"]
    r = save(client, "evil")
    assert r.status_code == 400
    assert json.loads(outside.read_text()) == PROGRAM
    assert "evil" not in client.app.state.store.names()


def test_malformed_json_and_wrong_documents_are_422(client):
    r = client.put("/api/programs/x", content=b"{not json", headers={"content-type": "application/json"})
    assert r.status_code == 422 and "JSON" in r.json()["detail"]["message"]
    r = client.put("/api/programs/x", json={"program": {"routines": []}, "revision": 0})
    assert r.status_code == 422 and "format" in r.json()["detail"]["message"]
    r = client.put("/api/programs/x", json={"program": PROGRAM, "revision": -1})
    assert r.status_code == 422 and "revision" in r.json()["detail"]["message"]
    r = client.put("/api/programs/x", json=[1, 2])
    assert r.status_code == 422
    r = client.post("/api/compile", content=b"[", headers={"content-type": "application/json"})
    assert r.status_code == 422


def test_oversized_body_is_413(tmp_path):
    with make_client(tmp_path, max_body=10_000) as c:
        big = {**PROGRAM, "variables": {"blob": "x" * 20_000}}
        r = c.put("/api/programs/big", json={"program": big, "revision": 0})
        assert r.status_code == 413 and "too large" in r.json()["detail"]["message"]
        # Without a Content-Length (chunked), the limit still holds.
        def chunks():
            yield b'{"program": {"format": "kilobot.program/1", "x": "'
            for _ in range(30):
                yield b"y" * 1000
            yield b'"}, "revision": 0}'
        r = c.put("/api/programs/big", content=chunks(), headers={"content-type": "application/json"})
        assert r.status_code == 413
        assert c.app.state.store.names() == []


def test_samples_are_seeded_once(tmp_path, monkeypatch):
    samples = tmp_path / "samples"
    (samples / "programs").mkdir(parents=True)
    (samples / "programs" / "demo.json").write_text(json.dumps(PROGRAM))
    monkeypatch.setenv("KILOBOT_SAMPLES", str(samples))
    shipped = sorted(p.stem for p in (samples_dir() / "programs").glob("*.json"))
    with make_client(tmp_path, seed=True) as c:
        # KILOBOT_SAMPLES adds its programs to the shipped ones
        names = [p["name"] for p in c.get("/api/programs").json()["programs"]]
        assert names == sorted([*shipped, "demo"])
        c.delete("/api/programs/demo")
    with make_client(tmp_path, seed=True) as c:  # a deleted sample does not come back
        assert [p["name"] for p in c.get("/api/programs").json()["programs"]] == shipped


# --------------------------------------------------------------------------- catalog, compile


def test_catalog_comes_from_the_registry(client):
    from app.routers.schemas import PROTOCOL_VERSION
    from interpreter.registry import catalog

    r = client.get("/api/catalog")
    assert r.status_code == 200
    assert r.json() == json.loads(json.dumps({**catalog(), "protocol": PROTOCOL_VERSION}))
    types = {t["type"] for t in r.json()["node_types"]}
    assert {"RoutineEntry", "Branch", "Wait"} <= types


def test_compile_reports_diagnostics_with_node_and_port(client):
    r = client.post("/api/compile", json=PROGRAM)
    assert r.status_code == 200 and r.json() == {"ok": True, "diagnostics": []}
    bad = json.loads(json.dumps(PROGRAM))
    bad["routines"][0]["nodes"].append({"id": "w", "type": "Wait", "params": {"seconds": 1}})
    bad["routines"][0]["edges"][0]["to"] = "w"
    r = client.post("/api/compile", json=bad).json()
    assert not r["ok"]
    d = [x for x in r["diagnostics"] if x["code"] == "E_UNWIRED_PORT"]
    assert d and d[0]["routine"] == "main" and d[0]["node"] == "w" and d[0]["port"] == "next"
    r = client.post("/api/compile", json={"format": "nope"}).json()
    assert not r["ok"] and r["diagnostics"][0]["code"] == "E_FORMAT"


# --------------------------------------------------------------------------- cells, scenes


def test_cells_and_scenes(client):
    cells = client.get("/api/cells").json()
    assert "ur5_bin" in [c["name"] for c in cells]
    c = client.get("/api/cells/ur5_bin").json()
    assert c["name"] == "ur5_bin" and c["robot"]["model"] == "ur5" and "source" not in c
    r = client.get("/api/cells/nope")
    assert r.status_code == 404 and "nope" in r.json()["detail"]["message"]
    assert client.get("/api/cells/..%2Fcells%2Fur5_bin").status_code in (400, 404)
    scenes = client.get("/api/scenes").json()
    assert scenes, "the shipped scenes are listed"
    assert {s["name"]: s["object_types"] for s in scenes}["bin_parts"] == ["part_a", "part_b"]
    one = scenes[0]["name"]
    assert client.get(f"/api/scenes/{one}").json()["name"] == one
    assert client.get("/api/scenes/nope").status_code == 404


def test_openapi_describes_every_resource(client):
    paths = client.get("/openapi.json").json()["paths"]
    for p in ("/api/programs", "/api/programs/{name}", "/api/programs/{name}/history",
              "/api/programs/{name}/restore", "/api/catalog", "/api/compile", "/api/cells",
              "/api/scenes", "/api/runs", "/api/runs/{run_id}", "/api/runs/{run_id}/stop",
              "/api/runs/{run_id}/pause", "/api/runs/{run_id}/step", "/api/runs/{run_id}/resume",
              "/api/runs/{run_id}/result", "/api/scene/select", "/api/scene/joints"):
        assert p in paths, p


def test_run_of_a_program_with_errors_is_422_with_diagnostics(client):
    bad = {**PROGRAM, "routines": []}
    r = client.post("/api/runs", json={"program": bad})
    assert r.status_code in (422, 503)
    if r.status_code == 422:
        assert r.json()["detail"]["diagnostics"]
    assert client.post("/api/runs", json={}).status_code == 422
    assert client.post("/api/runs", json={"program_name": "nope"}).status_code == 404
    assert client.get("/api/runs/nope").status_code == 404
    assert client.post("/api/runs/nope/stop").status_code == 404


def test_3d_view_off_answers_503(client):
    assert client.get("/viser/").status_code == 503
    assert client.post("/api/scene/select", json={"cell": "ur5_bin"}).status_code == 503
