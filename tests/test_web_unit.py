"""The web client's own unit tests (Vitest, `npm test` in web/) pass."""

import shutil
import subprocess
from pathlib import Path

import pytest

WEB = Path(__file__).resolve().parent.parent / "web"


def test_web_unit_tests_pass():
    if not (WEB / "node_modules" / ".bin" / "vitest").exists():
        pytest.skip("web/node_modules is not installed (run `npm ci` in web/): the web unit "
                    "tests cannot run")
    npx = shutil.which("npx")
    assert npx is not None, "web/node_modules is there but npx (Node.js) is not on PATH"
    r = subprocess.run([npx, "vitest", "run"], cwd=WEB, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stdout[-6000:] + r.stderr[-3000:]
