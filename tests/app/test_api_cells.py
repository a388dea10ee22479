"""Cells and scenes the user writes: the search path through the API, scenes for any cell that
has what they need, and the server's warm-up found from data."""

from __future__ import annotations

import json
import logging
import os
import threading

import yaml

from app.main import AppConfig, create_app
from app.security import SecurityConfig
from planner.cell import samples_dir
from tests.apiclient import make_client

SHIPPED_CELLS = sorted(p.stem for p in (samples_dir() / "cells").glob("*.yaml"))


def user_cell(folder, name, **changes):
    """A copy of ur5_bin called ``name`` in ``folder/cells/``."""
    data = yaml.safe_load((samples_dir() / "cells" / "ur5_bin.yaml").read_text())
    data.update(name=name, **changes)
    (folder / "cells").mkdir(parents=True, exist_ok=True)
    p = folder / "cells" / f"{name}.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def user_scene(folder, name, **changes):
    """A copy of the bin_parts scene called ``name`` in ``folder/scenes/``."""
    data = yaml.safe_load((samples_dir() / "scenes" / "bin_parts.yaml").read_text())
    data.update(name=name, **changes)
    (folder / "scenes").mkdir(parents=True, exist_ok=True)
    p = folder / "scenes" / f"{name}.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def program(cell: str) -> dict:
    return {"format": "kilobot.program/1", "name": "p", "cell": cell, "routines": [{
        "name": "main", "nodes": [{"id": "entry", "type": "RoutineEntry"},
                                  {"id": "end", "type": "RoutineExit"}],
        "edges": [{"from": "entry", "port": "next", "to": "end"}]}]}


def test_workspace_cells_are_listed_with_their_source_and_compile(tmp_path):
    user_cell(tmp_path / "ws", "my_cell")
    (tmp_path / "ws" / "cells" / "broken.yaml").write_text("name: broken\n")
    with make_client(tmp_path) as c:
        cells = {x["name"]: x for x in c.get("/api/cells").json()}
        assert set(SHIPPED_CELLS) <= set(cells)
        assert cells["ur5_bin"]["source"] == "shipped" and cells["ur5_bin"]["error"] is None
        mine = cells["my_cell"]
        assert mine["source"] == "workspace" and mine["error"] is None
        assert mine["tools"] == ["suction"] and mine["frames"] == ["world", "table", "tray", "bin"]
        # a cell that does not load is listed with the reason, not hidden
        assert cells["broken"]["source"] == "workspace" and "robot" in cells["broken"]["error"]
        assert c.get("/api/cells/my_cell").json()["name"] == "my_cell"
        assert c.post("/api/compile", json=program("my_cell")).json() == {
            "ok": True, "diagnostics": []}
        # over HTTP a cell is named, never given as a path (also not into the workspace)
        r = c.post("/api/compile", json=program("cells/my_cell.yaml"))
        assert r.status_code == 422 and "name of a cell" in r.json()["detail"]["message"]
        assert c.get("/api/cells/..%2Fws%2Fcells%2Fmy_cell").status_code in (400, 404)


def test_kilobot_samples_adds_to_the_shipped_folder(tmp_path, monkeypatch):
    extra = tmp_path / "extra"
    user_cell(extra, "extra_cell")
    (tmp_path / "empty").mkdir()
    monkeypatch.setenv("KILOBOT_SAMPLES", f"{tmp_path / 'empty'}{os.pathsep}{extra}")
    with make_client(tmp_path) as c:
        cells = {x["name"]: x for x in c.get("/api/cells").json()}
        # the shipped cells stay (KILOBOT_SAMPLES used to replace them)
        assert set(SHIPPED_CELLS) | {"extra_cell"} <= set(cells)
        assert cells["extra_cell"]["source"] == str(extra)
        assert c.post("/api/compile", json=program("ur5_bin")).json()["ok"]
        assert c.post("/api/compile", json=program("extra_cell")).json()["ok"]


def test_a_name_used_twice_is_listed_with_the_reason_and_refused(tmp_path, monkeypatch):
    extra = tmp_path / "extra"
    user_cell(tmp_path / "ws", "twin")
    user_cell(extra, "twin")
    monkeypatch.setenv("KILOBOT_SAMPLES", str(extra))
    with make_client(tmp_path) as c:
        twins = [x for x in c.get("/api/cells").json() if x["name"] == "twin"]
        assert [t["source"] for t in twins] == ["workspace", str(extra)]
        assert all("also used by" in t["error"] for t in twins)
        r = c.post("/api/compile", json=program("twin")).json()
        assert not r["ok"] and r["diagnostics"][0]["code"] == "E_UNKNOWN_CELL"
        assert "ambiguous" in r["diagnostics"][0]["message"]


def test_scenes_list_what_they_need_and_the_cells_that_have_it(tmp_path):
    ws = tmp_path / "ws"
    user_cell(ws, "my_cell")
    user_cell(ws, "no_bin", bins=[], devices=[])
    user_scene(ws, "my_parts", description="my parts")
    with make_client(tmp_path) as c:
        scenes = {s["name"]: s for s in c.get("/api/scenes").json()}
        parts = scenes["bin_parts"]
        assert parts["source"] == "shipped" and parts["cell"] is None
        assert parts["needs"] == {"bin": ["bin"], "tool": ["suction"]}
        # every cell with a bin called `bin` and a suction tool, the user's too
        assert {"ur5_bin", "ur5_dual_tool", "my_cell"} <= set(parts["cells"])
        assert "no_bin" not in parts["cells"] and "panda_table" not in parts["cells"]
        # bin_mixed needs the jaw too: only the dual-tool cell has both
        assert scenes["bin_mixed"]["cells"] == ["ur5_dual_tool"]
        assert scenes["tray_pegs"]["cells"] == ["panda_table"]
        mine = scenes["my_parts"]
        assert mine["source"] == "workspace" and "my_cell" in mine["cells"]
        assert c.get("/api/scenes/my_parts").json()["description"] == "my parts"
        assert c.get("/api/scenes/nope").status_code == 404


def test_program_list_names_the_program_the_ide_opens(tmp_path):
    with make_client(tmp_path) as c:
        assert c.get("/api/programs").json()["default"] is None
        for name in ("b", "a"):
            c.put(f"/api/programs/{name}", json={"program": program("ur5_bin"), "revision": 0})
        assert c.get("/api/programs").json()["default"] == "a"
        c.put("/api/programs/bin_picking", json={"program": program("ur5_bin"), "revision": 0})
        assert c.get("/api/programs").json()["default"] == "bin_picking"


def _warming_client(tmp_path, doc):
    ws = tmp_path / "ws"
    (ws / "programs").mkdir(parents=True)
    (ws / "programs" / "bin_picking.json").write_text(json.dumps(doc))
    return create_app(AppConfig(workspace=ws, scene3d=False, seed_samples=False,
                                warm_default=True,
                                security=SecurityConfig(extra_hosts={"testserver"})))


def _wait_for(caplog, text, timeout_s=60):
    """The captured log records containing ``text``, once there is one: waits for the
    record itself (a handler after caplog's on the root logger; the timeout is a safety net)."""
    logged = threading.Event()

    class Seen(logging.Handler):
        def emit(self, record):
            if text in record.getMessage():
                logged.set()

    seen = Seen()
    root = logging.getLogger()
    root.addHandler(seen)  # after caplog's: a record it sets for is captured already
    try:
        if not any(text in r.getMessage() for r in caplog.records):
            assert logged.wait(timeout_s), f"no log record with {text!r} in {timeout_s} s"
    finally:
        root.removeHandler(seen)
    return [r for r in caplog.records if text in r.getMessage()]


def test_warm_up_follows_the_default_program_and_a_missing_cell_is_one_line(tmp_path, caplog):
    from fastapi.testclient import TestClient

    caplog.set_level(logging.INFO, logger="app")
    app = _warming_client(tmp_path, program("gone_cell"))
    with TestClient(app):
        hits = _wait_for(caplog, "gone_cell")
    assert len(hits) == 1, [r.getMessage() for r in caplog.records]
    rec = hits[0]
    assert rec.levelno == logging.WARNING and rec.exc_info is None
    assert "\n" not in rec.getMessage() and "no cell named 'gone_cell'" in rec.getMessage()


def test_warm_up_of_a_program_without_a_named_cell_is_one_line(tmp_path, caplog):
    from fastapi.testclient import TestClient

    caplog.set_level(logging.INFO, logger="app")
    app = _warming_client(tmp_path, {**program("x"), "cell": "../../etc/cell.yaml"})
    with TestClient(app):
        hits = _wait_for(caplog, "names no cell by name")
    assert len(hits) == 1 and hits[0].exc_info is None
    assert "\n" not in hits[0].getMessage() and "../../etc/cell.yaml" in hits[0].getMessage()
