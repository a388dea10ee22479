"""Security rules of the server: loopback host names, tokens, same-origin WebSockets."""

from __future__ import annotations

import subprocess
import sys

import pytest
from fastapi.testclient import TestClient
from starlette.testclient import WebSocketDenialResponse

from app.main import AppConfig, create_app
from app.security import SecurityConfig, is_loopback


def client_for(tmp_path, base_url="http://127.0.0.1:8000", **sec) -> TestClient:
    cfg = AppConfig(workspace=tmp_path / "ws", scene3d=False, seed_samples=False,
                    security=SecurityConfig(**sec))
    return TestClient(create_app(cfg), base_url=base_url)


def test_loopback_detection():
    for h in ("127.0.0.1", "127.4.5.6", "localhost", "::1", "[::1]"):
        assert is_loopback(h), h
    for h in ("0.0.0.0", "192.168.1.4", "example.org", "::"):
        assert not is_loopback(h), h


def test_non_loopback_host_without_token_is_refused():
    with pytest.raises(ValueError, match="--token"):
        create_app(AppConfig(scene3d=False, security=SecurityConfig(host="0.0.0.0")))
    r = subprocess.run([sys.executable, "-m", "app.cli", "serve", "--host", "0.0.0.0",
                        "--port", "0"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--token" in r.stderr


def test_foreign_host_header_is_refused_on_loopback(tmp_path):
    with client_for(tmp_path) as c:
        assert c.get("/api/programs").status_code == 200
        assert c.get("/api/programs", headers={"host": "localhost:8000"}).status_code == 200
        r = c.get("/api/programs", headers={"host": "evil.example:8000"})
        assert r.status_code == 421 and "localhost" in r.json()["detail"]["message"]


def test_websocket_with_foreign_origin_is_refused_before_accept(tmp_path):
    with client_for(tmp_path) as c:
        host = {"host": "127.0.0.1:8000"}
        with c.websocket_connect("/api/scene/events",
                                 headers={**host, "origin": "http://127.0.0.1:8000"}) as ws:
            assert ws.receive_json()["type"] == "hello"
        for origin in ("http://evil.example", "http://127.0.0.1:9999", "null"):
            with pytest.raises(WebSocketDenialResponse) as e:
                with c.websocket_connect("/api/scene/events", headers={**host, "origin": origin}):
                    pass
            assert e.value.status_code == 403, origin
            assert b"refused" in e.value.content


def test_state_changing_request_with_foreign_origin_is_refused(tmp_path):
    with client_for(tmp_path) as c:
        body = {"program": {"format": "kilobot.program/1", "routines": []}, "revision": 0}
        r = c.put("/api/programs/x", json=body, headers={"origin": "http://evil.example"})
        assert r.status_code == 403 and "origin" in r.json()["detail"]["message"]
        r = c.put("/api/programs/x", json=body, headers={"origin": "http://127.0.0.1:8000"})
        assert r.status_code == 200
        # Reading is allowed from anywhere the host check lets through (no side effects).
        assert c.get("/api/programs", headers={"origin": "http://evil.example"}).status_code == 200


def test_token_is_required_when_configured(tmp_path):
    with client_for(tmp_path, base_url="http://10.1.2.3:8000", host="10.1.2.3",
                    token="s3cret") as c:
        r = c.get("/api/programs")
        assert r.status_code == 401 and "token" in r.json()["detail"]["message"]
        assert c.get("/api/programs", headers={"x-kilobot-token": "wrong"}).status_code == 401
        assert c.get("/api/programs", headers={"x-kilobot-token": "s3cret"}).status_code == 200
        assert c.get("/api/programs",
                     headers={"authorization": "Bearer s3cret"}).status_code == 200
        # First browser visit: ?token= sets the cookie, later requests carry it.
        r = c.get("/api/health?token=s3cret")
        assert r.status_code == 200 and "kilobot_token=s3cret" in r.headers["set-cookie"]
        assert c.get("/api/programs").status_code == 200
        c.cookies.clear()
        host = {"host": "10.1.2.3:8000"}
        with pytest.raises(WebSocketDenialResponse) as e:
            with c.websocket_connect("/api/scene/events", headers=host):
                pass
        assert e.value.status_code == 401
        with c.websocket_connect("/api/scene/events?token=s3cret", headers=host) as ws:
            assert ws.receive_json()["type"] == "hello"
