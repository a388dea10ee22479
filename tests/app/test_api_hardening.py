"""Smaller doors: Host syntax, the token in the address bar and the process list, framing
and Content-Security-Policy, API docs without a CDN, what `make run` installs."""

from __future__ import annotations

import argparse
import base64
import hashlib
import os
import re
import subprocess
import sys
from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient

from app.main import AppConfig, create_app
from app.security import SecurityConfig

ROOT = Path(__file__).resolve().parents[2]
TOKEN = "s3cret-token"


def _client(tmp_path, base_url="http://127.0.0.1:8000", **sec) -> TestClient:
    cfg = AppConfig(workspace=tmp_path / "ws", scene3d=False, seed_samples=False,
                    security=SecurityConfig(**sec))
    return TestClient(create_app(cfg), base_url=base_url)


def test_host_headers_with_anything_after_the_address_are_refused(tmp_path):
    with _client(tmp_path) as c:
        for h in ("[::1]evil", "[::1]evil.example", "[::1]:8000evil", "[::1]@evil.example",
                  "[::1]:8000/x", "[::1", "localhost:8000 evil", "127.0.0.1:80:80",
                  "localhost:", "127.0.0.1:abc", "[::1]:123456", "[127.0.0.1]"):
            r = c.get("/api/health", headers={"host": h})
            assert r.status_code == 421, (h, r.status_code)
        for h in ("[::1]", "[::1]:8000", "localhost", "127.0.0.1:8000", "LocalHost:1"):
            assert c.get("/api/health", headers={"host": h}).status_code == 200, h


def test_a_browser_visit_with_the_token_sets_the_cookie_and_drops_the_token(tmp_path):
    with _client(tmp_path, base_url="http://10.1.2.3:8000", host="10.1.2.3",
                 token=TOKEN) as c:
        r = c.get(f"/api/programs?x=1&token={TOKEN}&y=a%20b", follow_redirects=False,
                  headers={"accept": "text/html,application/xhtml+xml,*/*;q=0.8"})
        assert r.status_code == 303, r.text
        assert r.headers["location"] == "/api/programs?x=1&y=a+b"
        assert TOKEN not in r.headers["location"]
        cookie = r.headers["set-cookie"]
        assert f"kilobot_token={TOKEN}" in cookie and "HttpOnly" in cookie
        assert "SameSite=Strict" in cookie and r.headers["cache-control"] == "no-store"
        r = c.get(r.headers["location"])  # the cookie jar carries the token now
        assert r.status_code == 200
        c.cookies.clear()
        # the same address opened by a browser navigation (Sec-Fetch-Mode) is redirected too
        r = c.get(f"/?token={TOKEN}", follow_redirects=False,
                  headers={"sec-fetch-mode": "navigate"})
        assert r.status_code == 303 and r.headers["location"] == "/"
        # a wrong token is refused, not redirected
        c.cookies.clear()
        r = c.get("/?token=wrong", follow_redirects=False, headers={"accept": "text/html"})
        assert r.status_code == 401
        # API clients and scripts asking for JSON keep the direct answer
        r = c.get(f"/api/health?token={TOKEN}", headers={"accept": "application/json"})
        assert r.status_code == 200 and "set-cookie" in r.headers


def test_every_answer_forbids_framing_by_other_sites_and_sets_a_csp(tmp_path):
    with _client(tmp_path) as c:
        for path in ("/api/health", "/api/programs/nope", "/", "/docs", "/redoc",
                     "/openapi.json", "/docs-assets/swagger-ui.css"):
            r = c.get(path)
            assert r.headers["x-frame-options"] == "DENY", path
            csp = r.headers["content-security-policy"]
            assert "frame-ancestors 'none'" in csp and "default-src 'self'" in csp, path
            assert "http" not in csp, (path, csp)  # no other site anywhere
            assert r.headers["x-content-type-options"] == "nosniff"
            assert r.headers["referrer-policy"] == "no-referrer"
        r = c.get("/api/health", headers={"host": "evil.example"})  # refusals too
        assert r.status_code == 421 and r.headers["x-frame-options"] == "DENY"
        # the 3D view page is framed by the editor (same origin only)
        r = c.get("/viser/")
        assert r.headers["x-frame-options"] == "SAMEORIGIN"
        assert "frame-ancestors 'self'" in r.headers["content-security-policy"]


def test_api_docs_load_nothing_from_another_site(tmp_path):
    with _client(tmp_path) as c:
        for path, needs in (("/docs", "swagger-ui-bundle.js"), ("/redoc", "redoc.standalone.js")):
            r = c.get(path)
            assert r.status_code == 200, path
            refs = re.findall(r'(?:src|href)="([^"]+)"', r.text)
            assert refs and all(u.startswith("/docs-assets/") for u in refs), refs
            assert any(u.endswith(needs) for u in refs)
            for u in refs:
                assert c.get(u).status_code == 200, u
            assert "fonts.googleapis" not in r.text and "cdn" not in r.text.lower()
            # the only inline script (Swagger UI's start-up) is admitted by its hash
            csp = r.headers["content-security-policy"]
            for script in re.findall(r"<script>(.*?)</script>", r.text, flags=re.S):
                digest = base64.b64encode(hashlib.sha256(script.encode()).digest()).decode()
                assert f"'sha256-{digest}'" in csp
            assert "'unsafe-inline'" not in csp.split("script-src", 1)[1].split(";")[0]


def _args(argv):
    from app.commands import serve

    parser = argparse.ArgumentParser()
    serve.register(parser.add_subparsers())
    return parser.parse_args(["serve", *argv])


def test_token_from_a_file_or_the_environment_and_a_warning_for_the_command_line(
        tmp_path, monkeypatch, capsys):
    from app.commands.serve import _token

    monkeypatch.delenv("KILOBOT_TOKEN", raising=False)
    f = tmp_path / "token"
    f.write_text(f"{TOKEN}\n")
    assert _token(_args(["--token-file", str(f)])) == TOKEN
    assert capsys.readouterr().err == ""
    monkeypatch.setenv("KILOBOT_TOKEN", "from-env")
    assert _token(_args([])) == "from-env"
    assert _token(_args(["--token", "auto"])) == "auto"
    assert capsys.readouterr().err == ""
    assert _token(_args(["--token", TOKEN])) == TOKEN
    assert "process list" in capsys.readouterr().err
    (tmp_path / "empty").write_text("\n")
    with pytest.raises(ValueError, match="empty"):
        _token(_args(["--token-file", str(tmp_path / "empty")]))
    with pytest.raises(OSError, match="cannot read"):
        _token(_args(["--token-file", str(tmp_path / "missing")]))


def test_a_real_server_takes_its_token_from_a_file_and_never_shows_it_in_ps(tmp_path):
    f = tmp_path / "token"
    f.write_text(TOKEN)
    env = {k: v for k, v in os.environ.items() if k != "KILOBOT_TOKEN"}
    p = subprocess.Popen([sys.executable, "-m", "app.cli", "serve", "--port", "0", "--no-3d",
                          "--workspace", str(tmp_path / "ws"), "--token-file", str(f)],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         env={**env, "PYTHONUNBUFFERED": "1"}, cwd=ROOT)
    try:
        for line in p.stdout:
            m = re.search(r"(http://127\.0\.0\.1:\d+)/", line)
            if m:
                break
        else:
            pytest.fail(f"kilobot serve did not start ({p.wait()})")
        url = m.group(1)
        assert "warning" not in line
        cmdline = Path(f"/proc/{p.pid}/cmdline").read_bytes()
        assert TOKEN.encode() not in cmdline
        # the server listens before it prints: these wait for it, no polling
        assert httpx.get(f"{url}/api/health", timeout=60).status_code == 401
        r = httpx.get(f"{url}/api/health", headers={"x-kilobot-token": TOKEN}, timeout=60)
        assert r.status_code == 200
    finally:
        p.kill()
        p.wait(10)


def _make_dry_run(target: str) -> str:
    out = subprocess.run(["make", "-n", "-B", target], cwd=ROOT, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    return out.stdout


@pytest.mark.skipif(subprocess.run(["which", "make"], capture_output=True).returncode,
                    reason="no make")
def test_make_run_does_not_install_the_test_tools():
    run = _make_dry_run("run")
    pips = [line for line in run.splitlines() if "pip install" in line and "requirements" in line]
    assert pips and all("[test]" not in line and "-r requirements.lock" not in line
                        for line in pips), pips
    assert "pytest" not in run
    test = _make_dry_run("test")
    assert "'.[test]'" in test and "-r requirements.lock" in test
