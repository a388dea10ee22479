"""``requirements.lock`` (written by scripts/lock.py) matches pyproject.toml, is hashed, is
installed, and is what ``scripts/audit.sh`` audits.

Checked offline, from the lock and the metadata of the installed packages: every line
is ``name==version --hash=sha256:...``; every requirement of the project and of each
locked package is pinned in the lock at a version its range admits, the lock pins
nothing that nothing requires; its runtime section (what ``make install`` installs) is
exactly what the project's own requirements reach, its test section the rest; and
``make`` installed exactly the locked versions.
"""

from __future__ import annotations

import importlib.metadata as md
import importlib.util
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


def _lock_module():
    spec = importlib.util.spec_from_file_location("lock", ROOT / "scripts" / "lock.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


lock = _lock_module()


def sections() -> dict[str, dict[str, str]]:
    """section → canonical name → version (lock.read raises on a line without its hash)."""
    return {s: {canonicalize_name(n): v for n, (v, _) in pins.items()}
            for s, pins in lock.read(ROOT / "requirements.lock").items()}


def locked() -> dict[str, str]:
    return {n: v for pins in sections().values() for n, v in pins.items()}


def project_requirements(test: bool = True) -> list[Requirement]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    return [Requirement(r) for r in project["dependencies"]
            + (project["optional-dependencies"]["test"] if test else [])]


def applies(req: Requirement, extras: set[str]) -> bool:
    if req.marker is None:
        return True
    return any(req.marker.evaluate({"extra": e}) for e in extras | {""})


def walk(pins: dict[str, str], test: bool = True) -> tuple[set[str], list[str]]:
    """Packages reached from the project's requirements (with the test extra's or not),
    and what the lock gets wrong."""
    problems, seen = [], set()
    todo = [(r, "pyproject.toml") for r in project_requirements(test)]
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


def test_every_line_is_pinned_and_hashed():
    """Each package line is `name==version --hash=sha256:<64 hex>`, under a section header."""
    text = (ROOT / "requirements.lock").read_text(encoding="utf-8")
    bad = [line for line in text.splitlines()
           if line.strip() and not line.startswith("#") and not lock.LINE.match(line)]
    assert not bad, f"requirements.lock has lines without a sha256 hash ({FIX}):\n" + "\n".join(bad)
    assert "CPython 3.11 on Linux x86_64" in text.split("\n\n")[0]
    got = sections()
    assert list(got) == ["runtime", "test"], f"requirements.lock sections {list(got)} ({FIX})"
    both = sorted(set(got["runtime"]) & set(got["test"]))
    assert not both, f"in both sections of requirements.lock: {both} ({FIX})"
    assert sum(map(len, got.values())) == sum(1 for line in text.splitlines()
                                               if lock.LINE.match(line)), "a package is locked twice"


def test_runtime_section_is_what_the_project_alone_needs():
    """`make install` installs the runtime section (`--no-deps`): it must be exactly the
    closure of pyproject's `dependencies`, with nothing of the test extra."""
    got = sections()
    reached, problems = walk(got["runtime"], test=False)
    assert not problems, f"the runtime section of requirements.lock is {FIX}:\n" + "\n".join(problems)
    extra = sorted(set(got["runtime"]) - reached)
    assert not extra, f"the runtime section of requirements.lock is {FIX}: the project alone needs none of {extra}"
    for tool in ("pytest", "playwright", "schemathesis", "hypothesis", "ruff", "pip-audit"):
        assert tool in got["test"], f"{tool} is not in the test section of requirements.lock ({FIX})"


def test_makefile_installs_the_runtime_section():
    """What `scripts/lock.py --runtime` prints (the Makefile's `make install` input) is the
    runtime section, hashes and all."""
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "lock.py"), "--runtime"],
                       capture_output=True, text=True, timeout=60, check=True)
    printed = [lock.LINE.match(line) for line in r.stdout.splitlines()]
    assert all(printed), r.stdout
    assert {canonicalize_name(m["name"]): m["version"] for m in printed} == sections()["runtime"]
    in_lock = set((ROOT / "requirements.lock").read_text(encoding="utf-8").splitlines())
    assert set(r.stdout.splitlines()) <= in_lock, "lock.py --runtime printed lines not in the lock"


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
