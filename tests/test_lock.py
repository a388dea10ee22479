"""``requirements.lock`` (written by scripts/lock.py) matches pyproject.toml, is installed, and
is what ``scripts/audit.sh`` audits.

Checked offline, from the metadata of the installed packages: every requirement of
the project and of each locked package is pinned in the lock at a version its range
admits, the lock pins nothing that nothing requires, and ``make`` installed exactly
the locked versions.
"""

from __future__ import annotations

import importlib.metadata as md
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parent.parent
FIX = "stale: run `.venv/bin/python scripts/lock.py`, then `make install-test`"


def locked() -> dict[str, str]:
    pins = {}
    for line in (ROOT / "requirements.lock").read_text(encoding="utf-8").splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            name, _, version = line.partition("==")
            pins[canonicalize_name(name)] = version
    return pins


def project_requirements() -> list[Requirement]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    return [Requirement(r) for r in project["dependencies"]
            + project["optional-dependencies"]["test"]]


def applies(req: Requirement, extras: set[str]) -> bool:
    if req.marker is None:
        return True
    return any(req.marker.evaluate({"extra": e}) for e in extras | {""})


def walk(pins: dict[str, str]) -> tuple[set[str], list[str]]:
    """Packages reached from the project's requirements, and what the lock gets wrong."""
    problems, seen = [], set()
    todo = [(r, "pyproject.toml") for r in project_requirements()]
    while todo:
        req, by = todo.pop()
        name = canonicalize_name(req.name)
        if name not in pins:
            problems.append(f"{req} (required by {by}) is not in the lock")
            continue
        if not req.specifier.contains(pins[name], prereleases=True):
            problems.append(f"{name}=={pins[name]} does not satisfy {req} (required by {by})")
        key = (name, frozenset(req.extras))
        if key in seen:
            continue
        seen.add(key)
        for dep in md.distribution(name).requires or []:
            r = Requirement(dep)
            if applies(r, set(req.extras)):
                todo.append((r, name))
    return {n for n, _ in seen}, problems


def test_lock_pins_every_requirement_in_range():
    reached, problems = walk(locked())
    assert not problems, f"requirements.lock is {FIX}:\n" + "\n".join(problems)


def test_lock_pins_nothing_unused():
    pins = locked()
    reached, _ = walk(pins)
    unused = sorted(set(pins) - reached - {"pip"})  # pip: the environment's own installer
    assert not unused, f"requirements.lock is {FIX}: nothing requires {unused}"


def test_installed_versions_are_the_locked_ones():
    pins = locked()
    wrong = []
    for name, version in pins.items():
        try:
            have = md.version(name)
        except md.PackageNotFoundError:
            have = None
        if have != version:
            wrong.append(f"{name}: locked {version}, installed {have}")
    assert not wrong, "the environment is not the lock's: run `make install-test`\n" + "\n".join(wrong)


def test_audit_reads_every_locked_package():
    """scripts/audit.sh (dry run: no advisory service asked) audits exactly the lock."""
    r = subprocess.run(["bash", str(ROOT / "scripts" / "audit.sh"), "--dry-run"], cwd=ROOT,
                       capture_output=True, text=True, timeout=120,
                       env={**os.environ, "PYTHON": sys.executable})
    assert r.returncode == 0, r.stdout + r.stderr
    m = re.search(r"would have audited (\d+) packages", r.stdout + r.stderr)
    assert m and int(m.group(1)) == len(locked()), r.stdout + r.stderr
    assert "web/package-lock.json" in r.stdout
