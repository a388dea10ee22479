"""End-to-end fixtures: a real `kilobot serve` on a free port and headless Debian Chromium.

The browser is the system Chromium (``apt-get install chromium``, done by
``make test``), launched by Playwright through ``executable_path`` — no browser
download. WebGL runs on SwiftShader (a few frames per second), so waits are
generous; no test asserts a wall-clock time.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = os.environ.get("KILOBOT_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--enable-unsafe-swiftshader",
         "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """A `kilobot serve` subprocess."""

    def __init__(self, url: str, proc: subprocess.Popen, workspace: Path):
        self.url = url
        self.proc = proc
        self.workspace = workspace

    def api(self, method: str, path: str, body=None):
        """Call the API (JSON in, JSON out)."""
        data = None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(self.url + path.lstrip("/"), data=data, method=method,
                                     headers={"content-type": "application/json"})
        with urllib.request.urlopen(req, timeout=30) as r:
            text = r.read()
        return json.loads(text) if text else None


@pytest.fixture(scope="session")
def server(tmp_path_factory):
    if not (ROOT / "web" / "dist" / "index.html").exists():
        pytest.fail("web/dist is not built: run `make web` (npm ci && npm run build in web/)")
    ws = tmp_path_factory.mktemp("workspace")
    port = _free_port()
    log = open(ws.parent / "serve.log", "w")  # noqa: SIM115 - closed at teardown
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "serve", "--port", str(port), "--workspace", str(ws)],
        cwd=ROOT, stdout=log, stderr=subprocess.STDOUT,
        # The browser shares the machine with the server: allow late confirmations of the
        # simulated robot (the overrun rule itself is tested in tests/reliability).
        env={**os.environ, "KILOBOT_OVERRUN_SLACK_S": "5", "KILOBOT_HEARTBEAT_TIMEOUT_S": "5"})
    url = f"http://127.0.0.1:{port}/"
    deadline = time.monotonic() + 90
    while True:
        try:
            with urllib.request.urlopen(url + "api/health", timeout=2) as r:
                if r.status == 200:
                    break
        except OSError:
            pass
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            log.close()
            pytest.fail("kilobot serve did not start:\n" + (ws.parent / "serve.log").read_text())
        time.sleep(0.3)
    yield Server(url, proc, ws)
    proc.terminate()
    try:
        proc.wait(15)
    except subprocess.TimeoutExpired:
        proc.kill()
    log.close()


@pytest.fixture(scope="module")
def browser():
    # Module scope: Playwright's sync API keeps an event loop running in this thread until
    # it stops, which would break every asyncio test that pytest runs after the e2e module.
    if not Path(CHROMIUM).exists():
        pytest.fail(f"Chromium not found at {CHROMIUM}: apt-get install -y chromium fonts-liberation")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS, headless=True)
        yield b
        b.close()


@pytest.fixture
def page(browser, server):
    ctx = browser.new_context(viewport={"width": 1500, "height": 900})
    pg = ctx.new_page()
    pg.set_default_timeout(30_000)
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    yield pg
    ctx.close()
    assert not errors, f"errors in the page: {errors}"
