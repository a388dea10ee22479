"""Snippets: saved by name in the workspace, listed, read back and deleted; a snippet whose edges
leave it, with an entry node, an unknown type or a duplicate id is refused, naming the place."""

from __future__ import annotations

from app.routers.schemas import ErrorResponse

BODY = {
    "description": "wait, then log",
    "nodes": [{"id": "w", "type": "Wait", "params": {"seconds": 0.1}, "position": [0, 0]},
              {"id": "l", "type": "Log", "params": {"message": "hi"}, "position": [0, 120]}],
    "edges": [{"from": "w", "port": "next", "to": "l"}],
}


def where(r, status: int) -> str:
    assert r.status_code == status, r.text
    return ErrorResponse.model_validate(r.json()).detail.where


def test_save_list_get_and_delete(client, tmp_path):
    assert client.get("/api/snippets").json() == {"snippets": []}
    r = client.put("/api/snippets/wait_log", json=BODY)
    assert r.status_code == 201 and r.headers["location"] == "/api/snippets/wait_log"
    assert r.json() == {"name": "wait_log", "description": "wait, then log", "nodes": 2,
                        "types": ["Log", "Wait"]}
    assert client.put("/api/snippets/wait_log", json=BODY).status_code == 200  # replaced
    [info] = client.get("/api/snippets").json()["snippets"]
    assert info["name"] == "wait_log"
    doc = client.get("/api/snippets/wait_log").json()
    assert [n["id"] for n in doc["nodes"]] == ["w", "l"]
    assert doc["edges"] == [{"from": "w", "port": "next", "to": "l", "exception": False}]
    assert client.delete("/api/snippets/wait_log").status_code == 204
    assert where(client.get("/api/snippets/wait_log"), 404) == "path.name"
    assert where(client.delete("/api/snippets/wait_log"), 404) == "path.name"


def test_bad_snippets_are_refused_naming_the_place(client):
    bad_edge = {**BODY, "edges": [{"from": "w", "port": "next", "to": "elsewhere"}]}
    assert where(client.put("/api/snippets/s", json=bad_edge), 422) == "body.edges.0.to"
    entry = {**BODY, "nodes": [{"id": "e", "type": "RoutineEntry"}], "edges": []}
    assert where(client.put("/api/snippets/s", json=entry), 422) == "body.nodes.0.type"
    unknown = {**BODY, "nodes": [*BODY["nodes"], {"id": "x", "type": "NoSuchNode"}]}
    assert where(client.put("/api/snippets/s", json=unknown), 422) == "body.nodes.2.type"
    twice = {**BODY, "nodes": [*BODY["nodes"], {"id": "w", "type": "Wait"}]}
    assert where(client.put("/api/snippets/s", json=twice), 422) == "body.nodes.2.id"
    assert client.put("/api/snippets/.hidden", json=BODY).status_code == 422
    assert client.put("/api/snippets/s", json={**BODY, "nodes": []}).status_code == 422
    assert client.get("/api/snippets").json() == {"snippets": []}
