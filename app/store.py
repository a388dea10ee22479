"""The program workspace: one JSON file per program, written atomically, with history.

Layout of a workspace folder::

    <workspace>/programs/<name>.json              the current version
    <workspace>/programs/.history/<name>/<rev>.json   earlier versions

Every program carries a revision number (``meta.revision`` is not used: the
store keeps it beside the file, in ``<name>.rev``) that grows by one per save.
A save naming a revision other than the current one is refused with
:class:`StaleRevision` so two editors cannot overwrite each other silently.

Names are validated (:func:`check_name`) so that nothing the client sends can
reach outside the workspace: no separators, no ``..``, no leading dot, no
control characters, and the resolved path must stay inside the folder.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

from planner.cell import samples_dir

NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_\-]{0,63}$")
"""A program name: letters, digits, ``_`` and ``-``, starting with a letter or digit, ≤ 64."""

MAX_HISTORY = 50
"""Earlier versions kept per program; the oldest are dropped beyond this."""


class StoreError(Exception):
    """A request the store refuses; ``status`` is the HTTP status that fits it."""

    status = 400


class BadName(StoreError):
    """The name is not a valid program name."""

    status = 400


class NotFound(StoreError):
    """No program (or version) of that name."""

    status = 404


class StaleRevision(StoreError):
    """The save names a revision that is no longer the current one."""

    status = 409

    def __init__(self, message: str, current: int):
        super().__init__(message)
        self.current = current


@dataclass
class Stored:
    """One program as stored: its name, revision and JSON document."""

    name: str
    revision: int
    program: dict


def default_workspace() -> Path:
    """``KILOBOT_WORKSPACE`` if set, else ``kilobot/`` in the user's data folder."""
    env = os.environ.get("KILOBOT_WORKSPACE")
    if env:
        return Path(env).expanduser()
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "kilobot"


def check_name(name: str) -> str:
    """Return ``name`` if it is a valid program name, else raise :class:`BadName`."""
    if not isinstance(name, str) or not NAME_RE.match(name):
        raise BadName(
            f"invalid program name {name!r}: use 1-64 letters, digits, '_' or '-', "
            "starting with a letter or digit"
        )
    return name


def atomic_write(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` so a crash leaves either the old or the new file.

    Temp file in the same folder, fsync, ``os.replace``, then fsync of the folder
    so the rename itself is durable.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    dfd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dfd)
    finally:
        os.close(dfd)


class ProgramStore:
    """Programs in a workspace folder (see the module doc)."""

    def __init__(self, root: Path):
        self.root = Path(root).expanduser().resolve()
        self.dir = self.root / "programs"
        self.dir.mkdir(parents=True, exist_ok=True)

    # ------------------------------------------------------------------ paths

    def _inside(self, p: Path) -> Path:
        """``p`` if it resolves inside the programs folder (symlinks followed), else BadName."""
        resolved = p.resolve()
        if resolved.parent != self.dir and self.dir not in resolved.parents:
            raise BadName(f"program path {p.name!r} leads outside the workspace")
        return p

    def _file(self, name: str) -> Path:
        return self._inside(self.dir / f"{check_name(name)}.json")

    def _rev_file(self, name: str) -> Path:
        return self._inside(self.dir / f"{check_name(name)}.rev")

    def _history_dir(self, name: str) -> Path:
        return self.dir / ".history" / check_name(name)

    # ------------------------------------------------------------------ reading

    def names(self) -> list[str]:
        """Names of the stored programs, sorted."""
        return sorted(
            p.stem for p in self.dir.glob("*.json")
            if NAME_RE.match(p.stem) and not p.is_symlink()
        )

    def exists(self, name: str) -> bool:
        """Whether a program of that name is stored."""
        return self._file(name).exists()

    def revision(self, name: str) -> int:
        """Current revision of a stored program (0 when it does not exist)."""
        rf = self._rev_file(name)
        if not rf.exists():
            return 1 if self._file(name).exists() else 0
        try:
            return int(rf.read_text(encoding="utf-8").strip() or "0")
        except ValueError:
            return 1

    def get(self, name: str) -> Stored:
        """The current version of a program; :class:`NotFound` if there is none."""
        f = self._file(name)
        if f.is_symlink():
            raise BadName(f"program {name!r} is a symbolic link; refused")
        if not f.exists():
            raise NotFound(f"no program named {name!r}")
        try:
            data = json.loads(f.read_text(encoding="utf-8"))
        except json.JSONDecodeError as e:
            raise StoreError(f"stored program {name!r} is not valid JSON: {e}") from None
        return Stored(name, self.revision(name), data)

    def history(self, name: str) -> list[dict]:
        """Earlier versions of a program, newest first: ``[{"revision", "saved_at"}]``."""
        if not self.exists(name):
            raise NotFound(f"no program named {name!r}")
        d = self._history_dir(name)
        if not d.exists():
            return []
        out = []
        for p in d.glob("*.json"):
            if p.stem.isdigit():
                out.append({"revision": int(p.stem), "saved_at": p.stat().st_mtime})
        return sorted(out, key=lambda r: -r["revision"])

    def get_version(self, name: str, revision: int) -> Stored:
        """An earlier version of a program; :class:`NotFound` if it was not kept."""
        if revision == self.revision(name) and self.exists(name):
            return self.get(name)
        p = self._history_dir(name) / f"{int(revision)}.json"
        if not p.exists():
            raise NotFound(f"program {name!r} has no kept version {revision}")
        return Stored(name, int(revision), json.loads(p.read_text(encoding="utf-8")))

    # ------------------------------------------------------------------ writing

    def save(self, name: str, program: dict, base_revision: int | None) -> Stored:
        """Store a new version; returns it with its new revision.

        ``base_revision`` is the revision the client started from: 0 (or None)
        to create a new program, the current revision to overwrite it. Anything
        else raises :class:`StaleRevision`.
        """
        f = self._file(name)
        if f.is_symlink():
            raise BadName(f"program {name!r} is a symbolic link; refused")
        current = self.revision(name)
        base = 0 if base_revision is None else int(base_revision)
        if base != current:
            if current == 0:
                raise StaleRevision(
                    f"program {name!r} does not exist (any more); save it with revision 0",
                    current)
            raise StaleRevision(
                f"program {name!r} was changed elsewhere: you edited revision {base}, "
                f"the stored one is {current}; reload it or save under another name", current)
        if current > 0 and f.exists():
            hist = self._history_dir(name)
            atomic_write(hist / f"{current}.json", f.read_text(encoding="utf-8"))
            self._prune(hist)
        new = current + 1
        atomic_write(f, json.dumps(program, indent=2, ensure_ascii=False) + "\n")
        atomic_write(self._rev_file(name), f"{new}\n")
        return Stored(name, new, program)

    def restore(self, name: str, revision: int, base_revision: int) -> Stored:
        """Make an earlier version the current one (as a new revision)."""
        old = self.get_version(name, revision)
        return self.save(name, old.program, base_revision)

    def delete(self, name: str) -> None:
        """Remove a program (its history is kept so a save of the same name can follow)."""
        f = self._file(name)
        if not f.exists() and not f.is_symlink():
            raise NotFound(f"no program named {name!r}")
        current = self.revision(name)
        if f.exists() and not f.is_symlink():
            hist = self._history_dir(name)
            atomic_write(hist / f"{current}.json", f.read_text(encoding="utf-8"))
        f.unlink()
        rf = self._rev_file(name)
        if rf.exists():
            rf.unlink()

    def _prune(self, hist: Path) -> None:
        revs = sorted(int(p.stem) for p in hist.glob("*.json") if p.stem.isdigit())
        for r in revs[:-MAX_HISTORY]:
            (hist / f"{r}.json").unlink(missing_ok=True)

    # ------------------------------------------------------------------ seeding

    def seed_samples(self, folder: Path | None = None) -> list[str]:
        """Copy the shipped sample programs into the workspace; returns the names added.

        Each sample is copied once: ``.seeded`` lists the names already copied,
        so a sample the user deleted does not come back, while a sample shipped
        by a newer version does appear.
        """
        marker = self.root / ".seeded"
        done = set(marker.read_text(encoding="utf-8").split()) if marker.exists() else set()
        src = folder or samples_dir() / "programs"
        added = []
        if src.is_dir():
            for p in sorted(src.glob("*.json")):
                if not NAME_RE.match(p.stem) or p.stem in done or self.exists(p.stem):
                    continue
                try:
                    data = json.loads(p.read_text(encoding="utf-8"))
                except json.JSONDecodeError:
                    continue
                self.save(p.stem, data, 0)
                added.append(p.stem)
        if added or not marker.exists():
            atomic_write(marker, "".join(f"{n}\n" for n in sorted(done | set(added))))
        return added
