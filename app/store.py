"""The program workspace: one JSON file per program, written atomically, with history.

Layout of a workspace folder::

    <workspace>/programs/<name>.json              the current version
    <workspace>/programs/.history/<name>/<rev>.json   earlier versions
    <workspace>/cells/<name>.yaml                 cells the user wrote (read, never written)
    <workspace>/scenes/<name>.yaml                scenes the user wrote (read, never written)

Cells and scenes are found by :func:`planner.cell.resolve_sample`, which
searches the shipped samples, the workspace and ``KILOBOT_SAMPLES``.

Every program carries a revision number (``meta.revision`` is not used: the
store keeps it beside the file, in ``<name>.rev``) that grows by one per save.
A save naming a revision other than the current one is refused with
:class:`StaleRevision` so two editors cannot overwrite each other silently.

A save is committed when its ``.rev`` record (revision and a digest of the file)
is written. When the server starts (:class:`ProgramStore` is opened) it finishes
what a crash left: temporary files are removed, a program file whose digest does
not match its record (a save cut short) is rolled back to the last committed
version, and a file that is not valid JSON is moved to ``programs/.corrupt/``
and its last good version restored as a new revision (listed in
``ProgramStore.recovered``). Saves and deletes hold a file lock, so two editors
(threads or processes) saving at once cannot both win.

Names are validated (:func:`check_name`) so that nothing the client sends can
reach outside the workspace: no separators, no ``..``, no leading dot, no
control characters, and the resolved path must stay inside the folder.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import logging
import math
import os
import re
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from planner.cell import sample_roots

log = logging.getLogger(__name__)

NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_\-]{0,63}$")
"""A program name: letters, digits, ``_`` and ``-``, starting with a letter or digit, ≤ 64."""

DEFAULT_PROGRAM = "bin_picking"
"""The program the IDE opens when its address names none (when stored; else the first)."""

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


class BadDocument(StoreError):
    """The document cannot be stored as JSON: too deep, a lone surrogate, NaN or Infinity."""

    status = 422


class StorageFull(StoreError):
    """The disk (or the user's quota) is full: nothing was changed."""

    status = 507


MAX_DEPTH = 64
"""Deepest nesting of lists and objects accepted in a program document (the document
itself uses 6 levels down to a node's parameters). Deeper documents are refused before
anything is written: they cannot be answered as JSON nor run."""


def _where(path: tuple, doc: object) -> str:
    """``routine 'main', node 'w': routines[0].nodes[1].params.x`` for a path into ``doc``."""
    shown = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in path).lstrip(".")
    shown = shown.encode("utf-8", "backslashreplace").decode("utf-8")
    if len(shown) > 120:
        shown = shown[:60] + "…" + shown[-40:]
    try:
        if path[0] == "routines" and path[2] == "nodes":
            routine = doc["routines"][path[1]]
            node = routine["nodes"][path[3]]
            return (f"routine {str(routine.get('name'))[:64]!r}, node "
                    f"{str(node.get('id'))[:64]!r}: {shown}")
    except (IndexError, KeyError, TypeError, AttributeError):
        pass
    return shown or "the document"


def check_document(doc: object, max_depth: int = MAX_DEPTH) -> None:
    """Refuse (:class:`BadDocument`, naming the place) what JSON cannot hold safely.

    Nesting deeper than ``max_depth``, strings or keys with a lone surrogate (not
    encodable as UTF-8), and NaN / Infinity (not JSON). Walks without recursion.
    """
    stack: list[tuple[object, tuple, int]] = [(doc, (), 1)]
    while stack:
        value, path, depth = stack.pop()
        if isinstance(value, dict | list):
            if depth > max_depth:
                raise BadDocument(f"{_where(path, doc)}: nested more than {max_depth} levels "
                                  "deep (the limit of a program document)")
            items = value.items() if isinstance(value, dict) else enumerate(value)
            for k, v in items:
                if isinstance(k, str):
                    _check_text(k, (*path, k), doc)
                stack.append((v, (*path, k), depth + 1))
        elif isinstance(value, str):
            _check_text(value, path, doc)
        elif isinstance(value, float) and not math.isfinite(value):
            raise BadDocument(f"{_where(path, doc)}: {value} is not a JSON number")


def _check_text(text: str, path: tuple, doc: object) -> None:
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        raise BadDocument(f"{_where(path, doc)}: text with a lone surrogate (not valid "
                          "Unicode; cannot be stored as UTF-8)") from None


def _full(e: OSError) -> bool:
    return e.errno in (errno.ENOSPC, errno.EDQUOT)


@dataclass
class Stored:
    """One program as stored: its name, revision and JSON document."""

    name: str
    revision: int
    program: dict


def check_name(name: str) -> str:
    """Return ``name`` if it is a valid program name, else raise :class:`BadName`."""
    if not isinstance(name, str) or not NAME_RE.match(name):
        raise BadName(
            f"invalid program name {name!r}: use 1-64 letters, digits, '_' or '-', "
            "starting with a letter or digit"
        )
    return name


def atomic_write(path: Path, text: str | bytes) -> None:
    """Write ``text`` (UTF-8, or bytes as they are) to ``path`` so a crash leaves either the
    old or the new file.

    Temp file in the same folder, fsync, ``os.replace``, then fsync of the folder
    so the rename itself is durable.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    data = text.encode("utf-8") if isinstance(text, str) else text
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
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


def _digest(data: bytes) -> str:
    """Short digest of a program file, kept in its ``.rev`` record."""
    return hashlib.sha256(data).hexdigest()[:16]


class ProgramStore:
    """Programs in a workspace folder (see the module doc)."""

    def __init__(self, root: Path):
        self.root = Path(root).expanduser().resolve()
        self.dir = self.root / "programs"
        self.dir.mkdir(parents=True, exist_ok=True)
        #: Programs repaired at start: ``{"name", "moved_to", "restored_from", "revision"}``.
        self.recovered: list[dict] = []
        with self._locked():
            self._recover()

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
        d = self.dir / ".history" / check_name(name)
        if d.is_symlink() or (self.dir / ".history").is_symlink():
            raise BadName(f"history of program {name!r} is a symbolic link; refused")
        return d

    # ------------------------------------------------------------------ reading

    def names(self) -> list[str]:
        """Names of the stored programs, sorted."""
        return sorted(
            p.stem for p in self.dir.glob("*.json")
            if NAME_RE.match(p.stem) and not p.is_symlink()
        )

    def default_program(self) -> str | None:
        """The program the IDE opens first: :data:`DEFAULT_PROGRAM`, else the first stored."""
        names = self.names()
        return DEFAULT_PROGRAM if DEFAULT_PROGRAM in names else (names[0] if names else None)

    def exists(self, name: str) -> bool:
        """Whether a program of that name is stored."""
        return self._file(name).exists()

    def revision(self, name: str) -> int:
        """Current revision of a stored program (0 when it does not exist)."""
        if not self._file(name).exists():
            return 0
        rf = self._rev_file(name)
        if not rf.exists():
            return 1
        return self._record(name)[0] or 1

    def _record(self, name: str) -> tuple[int, str | None]:
        """The ``.rev`` record: (revision, digest of the file or None); (0, None) if absent."""
        try:
            parts = self._rev_file(name).read_text(encoding="utf-8").split()
            return int(parts[0]), (parts[1] if len(parts) > 1 else None)
        except (FileNotFoundError, IndexError, ValueError):
            return 0, None

    def _last_kept(self, name: str) -> int:
        d = self._history_dir(name)
        return max((int(p.stem) for p in d.glob("*.json") if p.stem.isdigit()), default=0)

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
        except RecursionError:
            raise BadDocument(f"stored program {name!r} is nested too deeply to be read "
                              f"(limit {MAX_DEPTH} levels)") from None
        try:
            check_document(data)
        except BadDocument as e:
            raise BadDocument(f"stored program {name!r} cannot be served: {e}") from None
        return Stored(name, self.revision(name), data)

    def history(self, name: str) -> list[dict]:
        """Earlier versions of a program, newest first: ``[{"revision", "saved_at", "size"}]``."""
        if not self.exists(name):
            raise NotFound(f"no program named {name!r}")
        d = self._history_dir(name)
        if not d.exists():
            return []
        out = []
        current = self.revision(name)
        for p in d.glob("*.json"):
            if p.stem.isdigit() and int(p.stem) != current:
                st = p.stat()
                out.append({"revision": int(p.stem), "saved_at": st.st_mtime, "size": st.st_size})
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
        with self._locked():
            return self._save(name, program, base_revision)

    def _save(self, name: str, program: dict, base_revision: int | None) -> Stored:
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
        check_document(program)
        text = json.dumps(program, indent=2, ensure_ascii=False, allow_nan=False) + "\n"
        kept = None
        try:
            if current > 0 and f.exists():
                hist = self._history_dir(name)
                kept = hist / f"{current}.json"
                atomic_write(kept, f.read_text(encoding="utf-8"))
                self._prune(hist)
            # numbers go on after every version kept or recorded, so none is ever reused
            new = max(current, self._last_kept(name), self._record(name)[0]) + 1
            atomic_write(f, text)
            try:
                atomic_write(self._rev_file(name), f"{new} {_digest(text.encode('utf-8'))}\n")
            except OSError:
                self._undo_file(f, kept if current > 0 else None)
                raise
        except OSError as e:
            if _full(e):
                raise StorageFull(f"program {name!r} was not saved: the disk is full "
                                  f"({e.strerror}); the stored revision {current} is "
                                  "unchanged") from None
            raise
        return Stored(name, new, program)

    @staticmethod
    def _undo_file(f: Path, kept: Path | None) -> None:
        """Put back the committed file after a save failed before its record was written.

        A hard link of the kept copy needs no data space, so this works on a full disk;
        whatever still fails is rolled back when the store next opens (the digest differs).
        """
        try:
            if kept is None:
                f.unlink(missing_ok=True)
                return
            tmp = f.with_name(f".{f.name}.undo.tmp")
            tmp.unlink(missing_ok=True)
            os.link(kept, tmp)
            os.replace(tmp, f)
        except OSError as e:
            log.error("program %s: failed save not undone (%s); rolled back at next start",
                      f.stem, e)

    def restore(self, name: str, revision: int, base_revision: int) -> Stored:
        """Make an earlier version the current one (as a new revision)."""
        old = self.get_version(name, revision)
        return self.save(name, old.program, base_revision)

    def delete(self, name: str) -> None:
        """Remove a program (its history is kept so a save of the same name can follow)."""
        with self._locked():
            self._delete(name)

    def _delete(self, name: str) -> None:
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

    @contextlib.contextmanager
    def _locked(self):
        """Hold the workspace's save lock (between threads and processes alike)."""
        with open(self.dir / ".lock", "a") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(lock, fcntl.LOCK_UN)

    def _recover(self) -> None:
        """Finish what a crash left (see the module doc)."""
        for tmp in [*self.dir.glob(".*.tmp"), *self.dir.glob(".history/*/.*.tmp")]:
            tmp.unlink(missing_ok=True)
        for p in sorted(self.dir.glob("*.json")):
            if not NAME_RE.match(p.stem) or p.is_symlink():
                continue
            try:
                self._recover_one(p)
            except (OSError, StoreError) as e:  # one bad program must not stop the server
                log.error("program %s could not be checked at start: %s", p.stem, e)
        for rf in self.dir.glob("*.rev"):
            if NAME_RE.match(rf.stem) and not (self.dir / f"{rf.stem}.json").exists():
                rf.unlink(missing_ok=True)  # a delete cut short

    def _recover_one(self, p: Path) -> None:
        """Repair one program file after a crash (set aside, roll back or commit)."""
        name = p.stem
        data = p.read_bytes()
        try:
            json.loads(data.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError):
            self._set_aside(name, p)
            return
        rev, digest = self._record(name)
        if digest is None:  # no record yet (copied in, or a first save cut short): commit it
            atomic_write(self._rev_file(name), f"{rev or 1} {_digest(data)}\n")
            return
        if digest == _digest(data):
            return
        kept = self._history_dir(name) / f"{rev}.json"
        if rev and kept.exists():  # a save cut short: back to the committed version
            log.warning("program %s: unfinished save rolled back to revision %d", name, rev)
            atomic_write(p, kept.read_text(encoding="utf-8"))
        else:  # the file is whole (written atomically): commit it
            atomic_write(self._rev_file(name), f"{rev + 1} {_digest(data)}\n")

    def _set_aside(self, name: str, p: Path) -> None:
        """Move a corrupted program file aside and restore its newest good version."""
        aside_dir = self.dir / ".corrupt"
        aside_dir.mkdir(exist_ok=True)
        stamp = time.strftime("%Y%m%dT%H%M%S")
        aside = aside_dir / f"{name}.{stamp}.json"
        k = 1
        while aside.exists():
            k += 1
            aside = aside_dir / f"{name}.{stamp}-{k}.json"
        os.replace(p, aside)
        good, program = None, None
        hist = self._history_dir(name)
        for r in sorted((int(q.stem) for q in hist.glob("*.json") if q.stem.isdigit()),
                        reverse=True):
            try:
                program = json.loads((hist / f"{r}.json").read_text(encoding="utf-8"))
            except (UnicodeDecodeError, json.JSONDecodeError):
                continue
            good = r
            break
        entry = {"name": name, "moved_to": str(aside), "restored_from": good, "revision": None}
        if good is not None:
            entry["revision"] = self._save(name, program, 0).revision
        self.recovered.append(entry)
        log.warning("program %s was corrupted: moved to %s; %s", name, aside,
                    f"revision {good} restored as {entry['revision']}" if good is not None
                    else "no earlier version to restore")

    def _prune(self, hist: Path) -> None:
        revs = sorted(int(p.stem) for p in hist.glob("*.json") if p.stem.isdigit())
        for r in revs[:-MAX_HISTORY]:
            (hist / f"{r}.json").unlink(missing_ok=True)

    # ------------------------------------------------------------------ seeding

    def seed_samples(self, folder: Path | None = None) -> list[str]:
        """Copy the sample programs into the workspace; returns the names added.

        The samples are the ``programs/`` of the shipped samples and of every
        ``KILOBOT_SAMPLES`` folder (or only ``folder``). Each sample is copied
        once: ``.seeded`` lists the names already copied, so a sample the user
        deleted does not come back, while a sample shipped by a newer version
        does appear. Of two samples with one name, the first on the path is copied.
        """
        marker = self.root / ".seeded"
        done = set(marker.read_text(encoding="utf-8").split()) if marker.exists() else set()
        sources = [folder] if folder is not None else [
            d / "programs" for label, d in sample_roots(self.root) if label != "workspace"]
        added = []
        for src in sources:
            if not src.is_dir():
                continue
            for p in sorted(src.glob("*.json")):
                if not NAME_RE.match(p.stem) or p.stem in done or self.exists(p.stem):
                    continue
                try:
                    data = json.loads(p.read_text(encoding="utf-8"))
                except json.JSONDecodeError:
                    continue
                self.save(p.stem, data, 0)
                added.append(p.stem)
                done.add(p.stem)
        if added or not marker.exists():
            atomic_write(marker, "".join(f"{n}\n" for n in sorted(done)))
        return added
