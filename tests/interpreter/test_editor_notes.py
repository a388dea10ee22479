"""A routine's editor-only notes and groups: kept on load and save, never behaviour; a malformed
one is a W_EDITOR_FIELD warning naming the list, not an error."""

from __future__ import annotations

import copy

from interpreter.compiler import compile_program
from interpreter.program import Program


def program(**decor) -> dict:
    return {"format": "kilobot.program/1", "name": "n", "cell": "ur5_bin", "routines": [{
        "name": "main",
        "nodes": [{"id": "entry", "type": "RoutineEntry"}, {"id": "end", "type": "RoutineExit"}],
        "edges": [{"from": "entry", "port": "next", "to": "end"}], **decor}]}


NOTES = [{"id": "n1", "text": "pick the big ones first", "position": [300, 40], "size": [180, 90]}]
GROUPS = [{"id": "g1", "label": "Start", "nodes": ["entry", "end"]}]


def test_notes_and_groups_round_trip_without_diagnostics():
    doc = program(notes=NOTES, groups=GROUPS)
    r = compile_program(copy.deepcopy(doc))
    assert r.ok and r.diagnostics == []
    saved = Program.model_validate(doc).model_dump(by_alias=True, exclude_none=True)
    assert saved["routines"][0]["notes"][0]["text"] == "pick the big ones first"
    assert saved["routines"][0]["groups"] == GROUPS


def test_a_malformed_note_or_group_is_a_warning_naming_it():
    for key, bad in (("notes", [{"id": "n1", "position": "here"}]),
                     ("groups", [{"label": "no id"}])):
        r = compile_program(program(**{key: bad}))
        assert r.ok, r.diagnostics
        [d] = r.diagnostics
        assert (d.severity, d.code, d.routine) == ("warning", "W_EDITOR_FIELD", "main")
        assert d.message.startswith(f"{key}: 0.")
