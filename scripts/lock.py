"""Write ``requirements.lock``: every Python package KiloBot and its tests install, pinned and hashed.

    .venv/bin/python scripts/lock.py              # keep the locked versions, (re)write the hashes
    .venv/bin/python scripts/lock.py --upgrade    # resolve afresh from pyproject.toml's ranges
    .venv/bin/python scripts/lock.py --runtime    # print the lock's runtime section (make install)

pip resolves ``.[test]`` (``pip install --dry-run --ignore-installed --report``, nothing
is installed). By default the versions of the current lock are constraints, so they
stay as they are and only a requirement the lock lacks (one added to pyproject.toml)
is resolved anew; ``--upgrade`` drops them and takes the newest releases the ranges of
``pyproject.toml`` admit. Each package is written ``name==version --hash=sha256:...``
with the hash of the file pip chose, so ``pip install --require-hashes`` refuses any
other file. Those files are the ones for CPython 3.11 on Linux x86_64 (where this runs,
and it refuses to run anywhere else): the lock is for that platform only.

The lock has two sections. ``runtime``: what ``.`` alone resolves to (KiloBot's own
requirements and theirs, what ``make install`` / ``make run`` installs); ``test``: what
the ``test`` extra adds (``make install-test``). ``--runtime`` prints the first, which
is how the Makefile installs it. ``scripts/audit.sh`` audits the whole lock;
``tests/test_lock.py`` notices a lock that no longer matches ``pyproject.toml``.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LOCK = ROOT / "requirements.lock"
PROJECT = "kilobot"
SECTIONS = ("runtime", "test")
# The platform the lock is for: the report's environment must say so.
PLATFORM = {"implementation_name": "cpython", "python_version": "3.11",
            "sys_platform": "linux", "platform_machine": "x86_64"}
LINE = re.compile(r"^(?P<name>[A-Za-z0-9][A-Za-z0-9._-]*)==(?P<version>\S+)"
                  r" --hash=sha256:(?P<sha256>[0-9a-f]{64})$")
SECTION = re.compile(r"^# \[(?P<section>\w+)\]")

Pins = dict[str, tuple[str, str]]  # name → (version, sha256)


def canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def read(path: Path = LOCK) -> dict[str, Pins]:
    """The lock's sections: section → name → (version, sha256). Raises on a line not of the format."""
    sections: dict[str, Pins] = {}
    current = None
    for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        line = line.strip()
        if m := SECTION.match(line):
            current = sections.setdefault(m["section"], {})
        elif line and not line.startswith("#"):
            m = LINE.match(line)
            if m is None or current is None:
                raise ValueError(f"{path.name}:{n}: not `name==version --hash=sha256:...`"
                                 f" under a section header: {line!r}")
            current[m["name"]] = (m["version"], m["sha256"])
    return sections


def versions(path: Path = LOCK) -> dict[str, str]:
    """name → version of each line of the lock, hashed or not (a line added by hand counts too)."""
    pins = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            name, _, rest = line.partition("==")
            pins[name.strip()] = rest.split()[0]
    return pins


def resolve(target: str, constraints: dict[str, str]) -> Pins:
    """What pip installs for ``target`` into an empty environment, under ``constraints``."""
    with tempfile.TemporaryDirectory() as tmp:
        report, pinned = Path(tmp) / "report.json", Path(tmp) / "constraints.txt"
        pinned.write_text("".join(f"{n}=={v}\n" for n, v in constraints.items()))
        subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--dry-run",
                        "--ignore-installed", "--report", str(report), "-c", str(pinned),
                        target], cwd=ROOT, check=True)
        doc = json.loads(report.read_text())
    env = {k: doc["environment"][k] for k in PLATFORM}
    if env != PLATFORM:
        sys.exit(f"lock.py: the lock is for {PLATFORM}, this is {env}")
    pins = {}
    for item in doc["install"]:
        name, version = item["metadata"]["name"], item["metadata"]["version"]
        if canonical(name) == PROJECT:
            continue
        hashes = item["download_info"].get("archive_info", {}).get("hashes", {})
        if "sha256" not in hashes:
            sys.exit(f"lock.py: pip gave no sha256 for {name}=={version}: {item['download_info']}")
        pins[name] = (version, hashes["sha256"])
    return pins


def lock(upgrade: bool) -> dict[str, Pins]:
    current = {} if upgrade or not LOCK.exists() else versions()
    everything = resolve(".[test]", current)
    # The same versions (and so the same files), restricted to what `.` alone needs.
    runtime = resolve(".", {n: v for n, (v, _) in everything.items()})
    for name, pin in runtime.items():
        if everything.get(name) != pin:
            sys.exit(f"lock.py: {name}: {pin} for `.` but {everything.get(name)} for `.[test]`")
    test = {n: p for n, p in everything.items() if n not in runtime}
    return {"runtime": runtime, "test": test}


def lines(pins: Pins) -> str:
    return "".join(f"{n}=={v} --hash=sha256:{h}\n"
                   for n, (v, h) in sorted(pins.items(), key=lambda p: p[0].lower()))


def text(sections: dict[str, Pins]) -> str:
    return (
        "# Every Python package of KiloBot and its tests, pinned and hashed: written by\n"
        "# scripts/lock.py from pyproject.toml. Do not edit. For CPython 3.11 on Linux x86_64\n"
        "# only: each hash is of the file pip picks there. Installed with\n"
        "# `pip install --require-hashes --no-deps` (see the Makefile).\n"
        "\n"
        "# [runtime] KiloBot's requirements and theirs: `make install` (`scripts/lock.py --runtime`)\n"
        + lines(sections["runtime"])
        + "\n# [test] what the test extra adds: `make install-test`\n"
        + lines(sections["test"])
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--upgrade", action="store_true",
                       help="resolve afresh from pyproject.toml's ranges (default: keep the locked versions)")
    group.add_argument("--runtime", action="store_true",
                       help="print the runtime section of the lock (what `make install` installs)")
    args = parser.parse_args()
    if args.runtime:
        sys.stdout.write(lines(read()["runtime"]))
        return 0
    sections = lock(args.upgrade)
    LOCK.write_text(text(sections), encoding="utf-8")
    print(f"{LOCK.name}: {len(sections['runtime'])} runtime + {len(sections['test'])} test packages")
    return 0


if __name__ == "__main__":
    sys.exit(main())
