"""Write ``requirements.lock``: every Python package KiloBot and its tests install, pinned.

    .venv/bin/python scripts/lock.py

pip resolves ``.[test]`` from scratch (``pip install --dry-run --ignore-installed
--report``, nothing is installed) against the ranges of ``pyproject.toml``, and the
resolved versions are written one ``name==version`` a line. ``make`` installs from
the lock, so a fresh clone gets these very versions; ``scripts/audit.sh`` audits
them. Run this after changing a dependency range, or to take newer releases.
``tests/test_lock.py`` notices a lock that no longer matches ``pyproject.toml``.

The resolution is for the platform it runs on (CPython 3.11, Linux x86_64 here).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LOCK = ROOT / "requirements.lock"
PROJECT = "kilobot"


def resolve() -> dict[str, str]:
    """Package name → version pip installs for ``.[test]`` into an empty environment."""
    with tempfile.TemporaryDirectory() as tmp:
        report = Path(tmp) / "report.json"
        subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--dry-run",
                        "--ignore-installed", "--report", str(report), ".[test]"],
                       cwd=ROOT, check=True)
        doc = json.loads(report.read_text())
    pins = {i["metadata"]["name"]: i["metadata"]["version"] for i in doc["install"]}
    pins.pop(PROJECT, None)
    return pins


def text(pins: dict[str, str]) -> str:
    head = ("# Every Python package of KiloBot and its tests, pinned: written by\n"
            "# scripts/lock.py from pyproject.toml (CPython 3.11, Linux x86_64). Do not edit.\n")
    return head + "".join(f"{n}=={v}\n" for n, v in sorted(pins.items(), key=lambda p: p[0].lower()))


def main() -> int:
    pins = resolve()
    LOCK.write_text(text(pins), encoding="utf-8")
    print(f"{LOCK.name}: {len(pins)} packages")
    return 0


if __name__ == "__main__":
    sys.exit(main())
