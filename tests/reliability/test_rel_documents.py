"""Documents the store cannot hold safely are refused before anything is written.

Deep nesting, lone surrogates and NaN / Infinity get 422 naming the place (routine and
node when inside one); a full disk gets 507 with a JSON message and leaves the stored
program as it was (a real, tiny tmpfs is filled when the tests run as root).
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import shutil
import subprocess

import pytest
from fastapi.testclient import TestClient
from rel_helpers import program

from app.main import AppConfig, create_app
from app.security import SecurityConfig
from app.store import MAX_DEPTH


def _client(workspace) -> TestClient:
    cfg = AppConfig(workspace=workspace, scene3d=False, seed_samples=False,
                    security=SecurityConfig())
    return TestClient(create_app(cfg), base_url="http://127.0.0.1:8000",
                      raise_server_exceptions=False)


def _nest(n: int):
    v: object = 1
    for _ in range(n):
        v = [v]
    return v


def _put(c, name, doc, revision=0):
    # json.dumps writes NaN and lone surrogates as a browser's JSON.stringify would not,
    # but a hand-made request can: send the bytes as they are.
    body = json.dumps({"program": doc, "revision": revision})
    return c.put(f"/api/programs/{name}", content=body,
                 headers={"content-type": "application/json"})


BAD = {
    "deep variable": ({"deep": _nest(254)}, None, "nested more than"),
    "lone surrogate": ({"s": "a\ud800b"}, None, "lone surrogate"),
    "NaN": ({"x": float("nan")}, None, "not a JSON number"),
    "Infinity": ({"x": float("inf")}, None, "not a JSON number"),
    "deep node parameter": ({}, {"id": "w", "type": "SetVariable",
                                 "params": {"var": "x", "value": "1", "extra": _nest(254)}},
                            "nested more than"),
    "surrogate key": ({"\udc80": 1}, None, "lone surrogate"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_documents_are_refused_before_they_are_committed(tmp_path, case):
    variables, node, why = BAD[case]
    doc = program([node] if node else [], variables={"x": 0, **variables}, name="p")
    with _client(tmp_path / "ws") as c:
        assert _put(c, "p", program([], name="p")).status_code == 200
        r = _put(c, "p", doc, revision=1)
        assert r.status_code == 422, r.text
        detail = r.json()["detail"]["message"]
        assert why in detail, detail
        if node:
            assert "node 'w'" in detail and "routine 'main'" in detail, detail
        else:
            assert detail.startswith("variables."), detail
        # nothing was committed: the stored version is the first one and it still reads
        r = c.get("/api/programs/p")
        assert r.status_code == 200 and r.json()["revision"] == 1, r.text
        assert r.json()["program"]["variables"] == {}
        text = (tmp_path / "ws" / "programs" / "p.json").read_text("utf-8")
        assert "NaN" not in text and "Infinity" not in text
        # the same document posted to compile or run fails naming the place, never 500
        for path, body in (("/api/compile", doc), ("/api/runs", {"program": doc})):
            r = c.post(path, content=json.dumps(body),
                       headers={"content-type": "application/json"})
            assert r.status_code == 422 and why in r.text, (path, r.text)
            if node:
                assert "node 'w'" in r.text


def test_nesting_limit_is_stated_and_documents_within_it_are_stored(tmp_path):
    # the document and its variables object take 2 levels, the variable's lists the rest
    ok = program([], variables={"v": _nest(MAX_DEPTH - 2)}, name="p")
    with _client(tmp_path / "ws") as c:
        assert _put(c, "p", ok).status_code == 200
        assert c.get("/api/programs/p").status_code == 200
        deeper = program([], variables={"v": _nest(MAX_DEPTH - 1)}, name="p")
        r = _put(c, "p", deeper, revision=1)
        assert r.status_code == 422 and f"{MAX_DEPTH} levels" in r.json()["detail"]["message"]
        # a file written deeper by an older version is answered with the reason, not 500
        (tmp_path / "ws" / "programs" / "p.json").write_text(json.dumps(
            program([], variables={"v": _nest(254)}, name="p")), "utf-8")
        r = c.get("/api/programs/p")
        assert r.status_code == 422 and "cannot be served" in r.json()["detail"]["message"], r.text


def test_unparsable_and_absurdly_deep_bodies_are_answered_as_json(tmp_path):
    with _client(tmp_path / "ws") as c:
        for body in ('{"program": {', '{"program": ' + "[" * 100_000 + "]" * 100_000 + "}"):
            r = c.put("/api/programs/p", content=body,
                      headers={"content-type": "application/json"})
            assert 400 <= r.status_code < 500, r.status_code
            assert r.headers["content-type"].startswith("application/json")
            assert r.json()["detail"]


@contextlib.contextmanager
def _tiny_disk(path):
    """A real 64 KiB tmpfs at ``path`` (root only), else None."""
    path.mkdir()
    mount = shutil.which("mount")
    mounted = os.geteuid() == 0 and mount is not None and subprocess.run(
        [mount, "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(path)],
        capture_output=True).returncode == 0
    try:
        yield path if mounted else None
    finally:
        if mounted:
            subprocess.run([shutil.which("umount") or "umount", "-l", str(path)], check=False)


def _fill(folder) -> object:
    """Fill the tmpfs at ``folder`` up to its last byte; returns the filler file."""
    filler = folder / "filler"
    fd = os.open(filler, os.O_WRONLY | os.O_CREAT)
    try:
        while True:
            try:
                os.write(fd, b"\0" * 512)
            except OSError as e:
                assert e.errno == errno.ENOSPC
                break
    finally:
        os.close(fd)
    return filler


def test_a_full_disk_answers_507_as_json_and_keeps_the_stored_program(tmp_path, monkeypatch):
    with _tiny_disk(tmp_path / "disk") as disk:
        if disk is None:  # not root: the one write function fails as a full disk would
            ws = tmp_path / "ws"
        else:
            ws = disk / "ws"
        first = program([], variables={"note": "first"}, name="p")
        bigger = program([], variables={"note": "x" * 20_000}, name="p")
        with _client(ws) as c:
            assert _put(c, "p", first).status_code == 200
            before = (ws / "programs" / "p.json").read_bytes()
            if disk is None:
                import app.store

                def full(*_a, **_k):
                    raise OSError(errno.ENOSPC, "No space left on device")

                monkeypatch.setattr(app.store, "atomic_write", full)
                filler = None
            else:
                filler = _fill(disk)
            for doc, rev in ((bigger, 1), ({**bigger, "name": "q"}, 0)):
                r = _put(c, doc["name"], doc, revision=rev)
                assert r.status_code == 507, r.text
                assert r.headers["content-type"].startswith("application/json")
                assert "disk is full" in r.json()["detail"]["message"]
            assert (ws / "programs" / "p.json").read_bytes() == before
            r = c.get("/api/programs/p")
            assert r.status_code == 200 and r.json()["revision"] == 1
            assert c.get("/api/programs/q").status_code == 404
            leftovers = [p.name for p in (ws / "programs").rglob("*.tmp")]
            assert leftovers == []
            if filler is not None:  # space again: the save goes through
                filler.unlink()
                r = _put(c, "p", bigger, revision=1)
                assert r.status_code == 200 and r.json()["revision"] == 2, r.text


def test_a_run_that_builds_a_too_deep_value_fails_naming_the_node(tmp_path):
    doc = json.loads(open("samples/programs/counter_loop.json", encoding="utf-8").read())
    doc["variables"] = {"count": 0, "limit": 300, "total": []}
    for n in doc["routines"][0]["nodes"]:
        if n["id"] == "sum":
            n["params"]["value"] = "[total]"  # one level deeper every round
        if n["type"] == "Log":
            n["params"]["message"] = "round {count}"
    with _client(tmp_path / "ws") as c:
        r = c.post("/api/runs", json={"program": doc, "max_steps": 100_000})
        assert r.status_code == 201, r.text
        rid = r.json()["run_id"]
        with c.websocket_connect(f"/api/runs/{rid}/events",
                                headers={"host": "127.0.0.1:8000"}) as ws:
            while (m := ws.receive_json())["type"] != "run_ended":
                pass
        assert m["status"] == "failed", m
        err = m["error"]
        assert (err["code"], err["routine"], err["node"]) == ("E_EXPRESSION", "main", "sum"), err
        assert "nested more than" in err["message"]
        r = c.get(f"/api/runs/{rid}")
        assert r.status_code == 200 and r.json()["result"]["error"]["node"] == "sum"
