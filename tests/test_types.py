"""mypy finds no type error in ``planner/``, ``interpreter/`` and ``app/``.

The configuration (which files, how strict, which libraries have no type information)
is ``[tool.mypy]`` of pyproject.toml; mypy's cache goes under the system temp dir.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.timeout(600)
def test_mypy_finds_no_errors() -> None:
    cache = Path(tempfile.gettempdir()) / "kilobot-mypy-cache"
    proc = subprocess.run(
        [sys.executable, "-m", "mypy", "--config-file", str(ROOT / "pyproject.toml"),
         "--cache-dir", str(cache), "--no-color-output"],

        cwd=ROOT, capture_output=True, text=True, timeout=590,
    )
    output = (proc.stdout + proc.stderr).strip()
    assert proc.returncode == 0, f"mypy (exit {proc.returncode}):\n{output}"
