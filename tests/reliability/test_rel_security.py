"""Who may talk to the IDE server, and what a request can reach.

Every route of the real app is enumerated (HTTP and WebSocket, the 3D view's
included), so a route added later is covered without editing this file.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import threading

import pytest
from fastapi.testclient import TestClient
from starlette.testclient import WebSocketDenialResponse

from app.main import AppConfig, create_app
from app.security import SecurityConfig
from app.store import BadName, ProgramStore, check_name
from tests.wait_helpers import until_sync

pytestmark = pytest.mark.timeout(120)

TOKEN = "s3cret-token-for-tests"
PROGRAM = {"format": "kilobot.program/1", "name": "p", "cell": "ur5_bin", "variables": {},
           "routines": [{"name": "main", "nodes": [
               {"id": "entry", "type": "RoutineEntry"}, {"id": "end", "type": "RoutineExit"}],
               "edges": [{"from": "entry", "port": "next", "to": "end"}]}]}


def walk_routes(routes, prefix=""):
    """(kind, path, methods) of every route of the app, included routers expanded."""
    for r in routes:
        if type(r).__name__ == "_IncludedRouter":
            yield from walk_routes(r.original_router.routes, prefix + r.include_context.prefix)
        elif hasattr(r, "original_router"):
            yield from walk_routes(r.original_router.routes, prefix)
        elif type(r).__name__ == "Mount":
            yield "http", prefix + (r.path or "/"), {"GET"}
        else:
            kind = "ws" if "WebSocket" in type(r).__name__ else "http"
            yield kind, prefix + r.path, set(getattr(r, "methods", None) or {"GET"})


def concrete(path: str) -> str:
    return (path.replace("{name}", "hello").replace("{revision}", "1")
            .replace("{run_id}", "abc123"))


def make_app(tmp_path, **sec):
    cfg = AppConfig(workspace=tmp_path / "ws", scene3d=False, seed_samples=False,
                    security=SecurityConfig(**sec))
    return create_app(cfg)


@pytest.fixture
def token_app(tmp_path):
    return make_app(tmp_path, host="0.0.0.0", token=TOKEN)


def all_routes(app) -> list[tuple[str, str, str]]:
    out = []
    for kind, path, methods in walk_routes(app.routes):
        for m in sorted(methods - {"HEAD"}):
            out.append((kind, m, concrete(path)))
    return out


# --------------------------------------------------------------------------- binding


def test_loopback_only_by_default():
    assert SecurityConfig().host == "127.0.0.1"
    from app.commands import serve

    parser = argparse.ArgumentParser()
    serve.register(parser.add_subparsers())
    args = parser.parse_args(["serve"])
    assert args.host == "127.0.0.1"
    for host in ("0.0.0.0", "::", "192.168.1.20", "example.org"):
        with pytest.raises(ValueError, match="token"):
            SecurityConfig(host=host).check()
        SecurityConfig(host=host, token=TOKEN).check()


# --------------------------------------------------------------------------- token


def test_every_route_and_websocket_refuses_requests_without_the_token(token_app):
    routes = all_routes(token_app)
    kinds = {k for k, _, _ in routes}
    assert kinds == {"http", "ws"} and len(routes) >= 30
    assert ("ws", "GET", "/viser") in routes and ("ws", "GET", "/api/scene/events") in routes
    host = {"host": "192.168.1.20:8000"}
    with TestClient(token_app, base_url="http://192.168.1.20:8000") as c:
        for kind, method, path in routes:
            for bad in ({}, {"x-kilobot-token": "wrong"}, {"authorization": "Bearer wrong"},
                        {"cookie": "kilobot_token=wrong"}, {"x-kilobot-token": TOKEN[:-1]}):
                if kind == "http":
                    r = c.request(method, path, headers={**host, **bad})
                    assert r.status_code == 401, (method, path, bad, r.status_code)
                    assert "token" in r.json()["detail"]["message"]
                else:
                    with pytest.raises(WebSocketDenialResponse) as e:
                        with c.websocket_connect(path, headers={**host, **bad}):
                            pass
                    assert e.value.status_code == 401, (path, bad)
            # ...and the right token gets past the door (whatever the route then answers)
            if kind == "http":
                r = c.request(method, path, headers={**host, "x-kilobot-token": TOKEN})
                assert r.status_code != 401, (method, path)


def test_query_token_sets_a_strict_http_only_cookie_that_then_suffices(token_app):
    with TestClient(token_app, base_url="http://192.168.1.20:8000") as c:
        r = c.get(f"/api/health?token={TOKEN}")
        assert r.status_code == 200
        cookie = r.headers["set-cookie"]
        assert "HttpOnly" in cookie and "SameSite=Strict" in cookie
        assert c.get("/api/programs").status_code == 200  # the cookie jar carries it
        with c.websocket_connect("/api/scene/events",
                                 headers={"cookie": f"kilobot_token={TOKEN}"}) as ws:
            assert ws.receive_json()["type"] == "hello"


# --------------------------------------------------------------------------- Host and Origin

FOREIGN_HOSTS = ["evil.example", "evil.example:8000", "localhost.evil.example",
                 "127.0.0.1.nip.io", "127.0.0.1.evil.example:8000", "0.0.0.0:8000",
                 "192.168.1.20:8000", "10.0.0.1", "[::ffff:10.0.0.1]:8000", "",
                 "localhost@evil.example", "127.1:8000"]


def test_non_local_host_headers_are_refused_on_every_http_route(tmp_path):
    app = make_app(tmp_path)
    with TestClient(app, base_url="http://127.0.0.1:8000") as c:
        for kind, method, path in all_routes(app):
            if kind != "http":
                continue
            for h in FOREIGN_HOSTS:
                r = c.request(method, path, headers={"host": h})
                assert r.status_code == 421, (method, path, h, r.status_code)
        for h in ("127.0.0.1:8000", "localhost:8000", "[::1]:8000", "LOCALHOST:8000"):
            assert c.get("/api/health", headers={"host": h}).status_code == 200, h


def test_websocket_handshakes_with_foreign_origin_or_host_are_refused_before_accept(tmp_path):
    app = make_app(tmp_path)
    ws_paths = [p for k, _, p in all_routes(app) if k == "ws"]
    assert len(ws_paths) >= 4
    host = {"host": "127.0.0.1:8000"}
    origins = ["http://evil.example", "http://127.0.0.1:9999", "null", "file://",
               "http://127.0.0.1:8000.evil.example", "http://evil.example/http://127.0.0.1:8000",
               "http://localhost:8000"]  # another name of this server is another origin
    with TestClient(app, base_url="http://127.0.0.1:8000") as c:
        for path in ws_paths:
            for origin in origins:
                with pytest.raises(WebSocketDenialResponse) as e:
                    with c.websocket_connect(path, headers={**host, "origin": origin}):
                        pass
                assert e.value.status_code == 403, (path, origin)
            for h in FOREIGN_HOSTS[:4]:
                with pytest.raises(WebSocketDenialResponse) as e:
                    with c.websocket_connect(path, headers={"host": h}):
                        pass
                assert e.value.status_code == 421, (path, h)


def test_state_changing_requests_from_a_foreign_origin_are_refused(tmp_path):
    app = make_app(tmp_path)
    with TestClient(app, base_url="http://127.0.0.1:8000") as c:
        for method, path in (("PUT", "/api/programs/p"), ("POST", "/api/runs"),
                             ("DELETE", "/api/programs/p"), ("POST", "/api/compile"),
                             ("POST", "/api/scene/select")):
            r = c.request(method, path, json={"program": PROGRAM, "revision": 0},
                          headers={"origin": "http://evil.example"})
            assert r.status_code == 403, (method, path)
        assert not ProgramStore(tmp_path / "ws").names()


# --------------------------------------------------------------------------- traversal

TRAVERSAL = ["..", "../x", "..%2Fx", "%2e%2e", "%2e%2e%2fx", "..%5Cx", "..\\x", "/etc/passwd",
             "%2Fetc%2Fpasswd", "C:%5Cx", ".hidden", "x%00y", "x\x00y", "x/../../y",
             "%252e%252e%252f", "\u2025", "．．", "x\ny", "con", "a" * 65, "-x", "", " ",
             "x.json", "x.rev", ".history", "~", "~root", "$HOME", "${HOME}", "x;y", "*"]


@pytest.mark.parametrize("name", TRAVERSAL)
def test_traversal_names_never_reach_outside_the_workspace(tmp_path, name):
    outside = tmp_path / "outside"
    outside.mkdir()
    app = make_app(tmp_path)
    with TestClient(app, base_url="http://127.0.0.1:8000") as c:
        for method, path, body in (
                ("PUT", f"/api/programs/{name}", {"program": PROGRAM, "revision": 0}),
                ("GET", f"/api/programs/{name}", None),
                ("DELETE", f"/api/programs/{name}", None),
                ("GET", f"/api/programs/{name}/history", None),
                ("POST", f"/api/programs/{name}/restore", {"revision": 1, "base_revision": 0}),
                ("GET", f"/api/cells/{name}", None), ("GET", f"/api/scenes/{name}", None)):
            try:
                r = c.request(method, path, json=body)
            except Exception as e:  # noqa: BLE001 - the client itself may refuse the URL
                assert "URL" in type(e).__name__ or "Invalid" in str(e) or "\x00" in name, e
                continue
            assert r.status_code in (200, 204, 400, 404, 405, 409, 421, 422), (method, path,
                                                                           r.status_code)
            if name not in ("con", "-x") and r.status_code == 200 and method == "PUT":
                pytest.fail(f"saved under {name!r}")
    assert list(outside.iterdir()) == []
    programs = tmp_path / "ws" / "programs"
    stray = [p.name for p in programs.iterdir() if p.suffix == ".json" and p.stem not in ("con",)]
    assert stray == [] or all(check_name(p[:-5]) for p in stray)


def test_check_name_refuses_every_traversal_form():
    for name in TRAVERSAL:
        if name in ("con",):
            continue
        with pytest.raises(BadName):
            check_name(name)


def test_symlinks_inside_the_workspace_cannot_lead_outside(tmp_path):
    outside = tmp_path / "outside"
    outside.mkdir()
    secret = outside / "secret.json"
    secret.write_text(json.dumps({"password": "hunter2"}))
    store = ProgramStore(tmp_path / "ws")
    os.symlink(secret, store.dir / "leak.json")
    assert "leak" not in store.names()
    with pytest.raises(BadName):
        store.get("leak")
    with pytest.raises(BadName):
        store.save("leak", PROGRAM, 1)
    assert json.loads(secret.read_text()) == {"password": "hunter2"}
    # a history folder pointing outside: saves must not write through it
    (store.dir / ".history").mkdir(exist_ok=True)
    os.symlink(outside, store.dir / ".history" / "victim", target_is_directory=True)
    with pytest.raises(BadName):
        store.save("victim", PROGRAM, 0)
    assert sorted(p.name for p in outside.iterdir()) == ["secret.json"]


@pytest.mark.parametrize("ref", ["{secret}", "../../outside/secret", "/etc/hostname",
                                 "../cells/ur5_bin"])
def test_programs_from_the_api_cannot_name_files_as_cell_or_scene(tmp_path, ref):
    outside = tmp_path / "outside"
    outside.mkdir()
    secret = outside / "secret.json"
    secret.write_text(json.dumps({"password": "hunter2", "name": "x"}))
    ref = ref.format(secret=secret)
    app = make_app(tmp_path)
    with TestClient(app, base_url="http://127.0.0.1:8000") as c:
        r = c.post("/api/compile", json={**PROGRAM, "cell": ref})
        assert "hunter2" not in r.text
        assert r.status_code == 422 or not r.json()["ok"], r.text
        assert "name of a cell" in r.text
        r = c.post("/api/runs", json={"program": PROGRAM, "scene": ref})
        assert r.status_code == 422 and "hunter2" not in r.text, r.text
        assert "name of a scene" in r.text


# --------------------------------------------------------------------------- size limits


def test_request_bodies_over_the_limit_get_413_declared_or_streamed(tmp_path):
    app = make_app(tmp_path, max_body=64 * 1024)
    big = json.dumps({"program": {**PROGRAM, "pad": "x" * 100_000}, "revision": 0})
    with TestClient(app, base_url="http://127.0.0.1:8000") as c:
        r = c.put("/api/programs/big", content=big, headers={"content-type": "application/json"})
        assert r.status_code == 413 and "too large" in r.json()["detail"]["message"]

        def chunks():  # no content-length: the limit is counted while reading
            for i in range(0, len(big), 8192):
                yield big[i:i + 8192].encode()

        r = c.put("/api/programs/big", content=chunks(),
                  headers={"content-type": "application/json"})
        assert r.status_code == 413
        small = json.dumps({"program": PROGRAM, "revision": 0})
        assert c.put("/api/programs/small", content=small,
                     headers={"content-type": "application/json"}).status_code == 200
    assert ProgramStore(tmp_path / "ws").names() == ["small"]


def _serve(app, max_size: int):
    import uvicorn

    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    config = uvicorn.Config(app, log_level="error", ws_max_size=max_size, lifespan="on")
    server = uvicorn.Server(config)
    t = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    t.start()
    until_sync(lambda: server.started or not t.is_alive(), "uvicorn starts")
    assert server.started, "uvicorn ended without starting"
    return server, t, port


async def test_websocket_messages_over_the_limit_close_with_1009(tmp_path):
    """Through real uvicorn configured as `kilobot serve` configures it."""
    from websockets.asyncio.client import connect
    from websockets.exceptions import ConnectionClosed

    limit = 64 * 1024
    app = make_app(tmp_path, max_body=limit)
    server, thread, port = _serve(app, limit)
    try:
        async with connect(f"ws://127.0.0.1:{port}/api/scene/events") as ws:
            hello = json.loads(await ws.recv())
            assert hello["type"] == "hello"
            await ws.send("x" * (limit + 1))
            with pytest.raises(ConnectionClosed) as e:
                for _ in range(10):
                    await ws.recv()
            assert e.value.rcvd is not None and e.value.rcvd.code == 1009
        async with connect(f"ws://127.0.0.1:{port}/api/scene/events") as ws:
            assert json.loads(await ws.recv())["type"] == "hello"
            await ws.send(json.dumps({"type": "ping"}))  # under the limit: the stream goes on
    finally:
        server.should_exit = True
        thread.join(10)

