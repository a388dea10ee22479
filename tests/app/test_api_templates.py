"""``GET /api/templates``: the shipped applications New offers, and their documents."""

from __future__ import annotations

import json

from interpreter.compiler import compile_program
from planner.cell import samples_dir
from tests.apiclient import make_client


def test_templates_list_the_shipped_applications_each_runnable(tmp_path):
    listed = json.loads((samples_dir() / "templates.json").read_text())["templates"]
    with make_client(tmp_path) as c:
        got = c.get("/api/templates").json()["templates"]
        assert [t["name"] for t in got] == [t["program"] for t in listed]
        for t in got:
            assert t["error"] is None, t
            doc = c.get(f"/api/templates/{t['name']}").json()
            assert doc["name"] == t["name"]
            assert doc["program"]["cell"] == t["cell"]
            # a one-line description: the first sentence of the program's own, without
            # the name it starts with (the title says it)
            first = t["description"].rstrip(".")
            assert first[0].isupper() and not first.startswith(t["title"] + ":"), t
            assert first[1:] in doc["program"]["description"], t
            assert "\n" not in t["description"]
            # it opens without a diagnostic, so Run works at once
            r = compile_program(doc["program"])
            assert r.ok and r.diagnostics == [], (t["name"], [str(d) for d in r.diagnostics])
        scenes = {t["name"]: t["scene"] for t in got}
        assert scenes["tray_pick_place"] == scenes["bin_picking"] == "bin_parts"
        assert scenes["mixed_case_palletizing"] == "mixed_cases"


def test_an_unknown_template_is_404_naming_the_templates(tmp_path):
    with make_client(tmp_path) as c:
        r = c.get("/api/templates/no_such")
        assert r.status_code == 404
        detail = r.json()["detail"]
        assert "no template 'no_such'" in detail["message"] and "bin_picking" in detail["message"]
        assert "tray_pick_place" in detail["available"]
        assert c.get("/api/templates/..%2Fcells").status_code == 404


def test_the_template_is_the_shipped_program_not_the_workspace_copy(tmp_path):
    with make_client(tmp_path, seed=True) as c:
        stored = c.get("/api/programs/bin_picking").json()
        changed = {**stored["program"], "description": "edited in the workspace"}
        assert c.put("/api/programs/bin_picking", json={
            "program": changed, "revision": stored["revision"]}).status_code == 200
        doc = c.get("/api/templates/bin_picking").json()["program"]
        assert doc["description"] != "edited in the workspace"
