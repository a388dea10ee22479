"""Program saves: kill -9 at random moments, corrupted files, concurrent editors.

A child process (``os.fork``) saves a program over and over, reporting each
save the store confirmed on a pipe; the parent kills it with SIGKILL at a
random moment, reopens the workspace as the server does at start, and checks
that every confirmed version is there, intact and under its own revision.
"""

from __future__ import annotations

import json
import os
import random
import signal
import threading
import time
from pathlib import Path

import pytest

from app.store import MAX_HISTORY, NotFound, ProgramStore, StaleRevision

pytestmark = pytest.mark.timeout(300)

NAME = "cell_program"


def doc_for(rev: int) -> dict:
    """The document saved as revision ``rev`` (its size varies, its content names ``rev``)."""
    rng = random.Random(rev)
    return {"format": "kilobot.program/1", "name": NAME, "cell": "ur5_bin",
            "variables": {"rev": rev, "pad": "x" * rng.choice([10, 1000, 20_000, 200_000])},
            "routines": [{"name": "main", "nodes": [], "edges": []}]}


def _child(root: Path, wfd: int) -> None:
    try:
        store = ProgramStore(root)
        rev = store.revision(NAME)
        while True:
            s = store.save(NAME, doc_for(rev + 1), rev)
            rev = s.revision
            os.write(wfd, f"{rev}\n".encode())
    finally:
        os._exit(0)


def kill_saver_once(root: Path, rng: random.Random) -> tuple[int, float]:
    """Fork a saving child, kill -9 it after a random delay; the last confirmed revision."""
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child
        os.close(r)
        _child(root, w)
    os.close(w)
    # mostly early (start-up, first saves), one in ten later (after a run of saves)
    delay = rng.uniform(0.0, 0.4) if rng.random() < 0.1 else rng.uniform(0.0, 0.06)
    time.sleep(delay)
    os.kill(pid, signal.SIGKILL)
    os.waitpid(pid, 0)
    data = b""
    while chunk := os.read(r, 65536):
        data += chunk
    os.close(r)
    acked = [int(x) for x in data.decode().split()]
    return (acked[-1] if acked else 0), delay


def check_workspace(root: Path, last_acked: int, first_kept: int) -> list[str]:
    """Problems found after a crash (empty list: none). Opens the store as a server start does."""
    problems = []
    store = ProgramStore(root)
    if last_acked == 0 and not store.exists(NAME):
        return problems
    try:
        cur = store.get(NAME)
    except Exception as e:  # noqa: BLE001 - any failure to read is a problem found
        return [f"current version unreadable: {e}"]
    if cur.revision < last_acked:
        problems.append(f"confirmed revision {last_acked} lost (current is {cur.revision})")
    if cur.program["variables"]["rev"] != cur.revision:
        problems.append(f"revision {cur.revision} holds the content of "
                        f"{cur.program['variables']['rev']}")
    # the history keeps MAX_HISTORY versions (after a rolled-back save, the current one too)
    lo = max(first_kept, cur.revision - MAX_HISTORY + 1)
    for rev in range(lo, min(last_acked, cur.revision) + 1):
        if rev < 1:
            continue
        try:
            v = store.get_version(NAME, rev)
        except NotFound:
            problems.append(f"confirmed revision {rev} not kept")
            continue
        if v.program != doc_for(rev):
            problems.append(f"kept revision {rev} differs from what was confirmed")
    leftovers = [p.name for p in (root / "programs").rglob("*.tmp")]
    if leftovers:
        problems.append(f"temporary files left after start: {leftovers[:3]}")
    return problems


def kill_saves(root: Path, trials: int, seed: int = 0) -> dict:
    """Run ``trials`` kill -9 trials; returns counts (used by benchmarks/soak.py too)."""
    rng = random.Random(seed)
    problems: list[str] = []
    confirmed = 0
    for _ in range(trials):
        before = ProgramStore(root).revision(NAME)
        acked, _delay = kill_saver_once(root, rng)
        if acked:
            confirmed += acked - before
        found = check_workspace(root, max(acked, before), max(1, before - 5))
        problems += found
    return {"trials": trials, "confirmed_saves": confirmed, "problems": problems}


def test_kill_9_during_saves_loses_and_corrupts_nothing(tmp_path):
    out = kill_saves(tmp_path / "ws", trials=200, seed=8)
    assert out["problems"] == []
    assert out["confirmed_saves"] >= 20  # kills landed at every stage, some saves went through


def test_torn_write_between_file_and_revision_is_rolled_back_at_start(tmp_path):
    """The window a kill can hit: new file written, revision not yet: the confirmed one stays."""
    store = ProgramStore(tmp_path / "ws")
    store.save(NAME, doc_for(1), 0)
    store.save(NAME, doc_for(2), 1)
    # a save of revision 3 killed after the program file was replaced, before its .rev:
    # the store had copied revision 2 to the history first
    f = store.dir / f"{NAME}.json"
    (store.dir / ".history" / NAME / "2.json").write_text(f.read_text())
    f.write_text(json.dumps(doc_for(3)))
    again = ProgramStore(tmp_path / "ws")
    cur = again.get(NAME)
    assert (cur.revision, cur.program) == (2, doc_for(2))
    assert again.get_version(NAME, 1).program == doc_for(1)
    s = again.save(NAME, doc_for(3), 2)
    assert s.revision == 3 and again.get_version(NAME, 2).program == doc_for(2)


def test_delete_killed_halfway_does_not_block_a_new_program_of_that_name(tmp_path):
    store = ProgramStore(tmp_path / "ws")
    store.save(NAME, doc_for(1), 0)
    store.save(NAME, doc_for(2), 1)
    f = store.dir / f"{NAME}.json"
    (store.dir / ".history" / NAME / "2.json").write_text(f.read_text())  # delete keeps it
    f.unlink()  # ...and is killed before the .rev goes
    again = ProgramStore(tmp_path / "ws")
    assert not again.exists(NAME) and again.revision(NAME) == 0
    s = again.save(NAME, doc_for(3), 0)
    # numbering goes on after the kept versions: nothing of the old life is overwritten
    assert s.revision == 3
    assert again.get_version(NAME, 2).program == doc_for(2)


def test_corrupted_program_at_start_is_moved_aside_and_last_good_version_offered(tmp_path):
    root = tmp_path / "ws"
    store = ProgramStore(root)
    for rev in range(1, 4):
        store.save(NAME, doc_for(rev), rev - 1)
    f = store.dir / f"{NAME}.json"
    f.write_bytes(f.read_bytes()[:57] + b"\x00\x00 torn")
    again = ProgramStore(root)
    assert [r["name"] for r in again.recovered] == [NAME]
    rec = again.recovered[0]
    moved = Path(rec["moved_to"])
    assert moved.exists() and moved.read_bytes().endswith(b" torn")  # kept, not deleted
    assert rec["restored_from"] == 2
    cur = again.get(NAME)
    assert cur.program == doc_for(2) and cur.revision == 4  # offered as a new revision
    assert NAME in again.names()
    # a corrupt file with no good version is moved aside too, never replaced by an empty one
    lone = store.dir / "lonely.json"
    lone.write_text("{ not json")
    third = ProgramStore(root)
    assert [(r["name"], r["restored_from"]) for r in third.recovered] == [("lonely", None)]
    assert not third.exists("lonely")
    assert Path(third.recovered[0]["moved_to"]).read_text() == "{ not json"


def test_concurrent_saves_from_two_editors_one_wins_the_other_gets_409(tmp_path):
    store = ProgramStore(tmp_path / "ws")
    store.save(NAME, doc_for(1), 0)
    for round_ in range(20):
        base = store.revision(NAME)
        barrier = threading.Barrier(4)
        results: list = []

        def editor(k: int, base=base, barrier=barrier, results=results) -> None:
            barrier.wait()
            try:
                results.append(store.save(NAME, {**doc_for(base + 1), "editor": k}, base))
            except StaleRevision as e:
                results.append(e)

        threads = [threading.Thread(target=editor, args=(k,)) for k in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        won = [r for r in results if not isinstance(r, Exception)]
        assert len(won) == 1, (round_, results)
        assert sum(isinstance(r, StaleRevision) for r in results) == 3
        assert store.get(NAME).program == won[0].program
        assert store.get_version(NAME, base).program["variables"]["rev"] == base


def test_concurrent_saves_over_http_the_stale_one_gets_409(tmp_path):
    from fastapi.testclient import TestClient

    from app.main import AppConfig, create_app
    from app.security import SecurityConfig

    cfg = AppConfig(workspace=tmp_path / "ws", scene3d=False, seed_samples=False,
                    security=SecurityConfig(extra_hosts={"testserver"}))
    with TestClient(create_app(cfg)) as c:
        body = {"program": doc_for(1), "revision": 0}
        assert c.put(f"/api/programs/{NAME}", json=body).status_code == 200
        a = c.put(f"/api/programs/{NAME}", json={"program": doc_for(2), "revision": 1})
        b = c.put(f"/api/programs/{NAME}", json={"program": doc_for(2), "revision": 1})
        assert a.status_code == 200 and b.status_code == 409
        assert b.json()["detail"]["current_revision"] == 2
        assert "changed elsewhere" in b.json()["detail"]["message"]
        assert c.get(f"/api/programs/{NAME}/history/1").json()["program"]["variables"]["rev"] == 1
