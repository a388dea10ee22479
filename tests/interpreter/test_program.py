"""Program files: load/save keeps editor-only fields and unknown keys."""

import json

import pytest

from interpreter.program import (
    ProgramError,
    load_program,
    parse_program,
    program_to_json,
    save_program,
)
from tests.interpreter.progs import main

DOC = {
    "format": "kilobot.program/1", "name": "p", "cell": "ur5_bin",
    "variables": {"x": None, "y": [1, {"z": None}]},
    "future_feature": {"keep": [1, 2]},
    "routines": [{
        "name": "main", "kind": "routine", "group_color": "red",
        "nodes": [
            {"id": "e", "type": "RoutineEntry", "position": [10.5, -3], "label": "Start",
             "comment": "begins here", "collapsed": True, "ui": {"w": 3}},
            {"id": "x", "type": "RoutineExit", "params": {"name": "done"}},
        ],
        "edges": [{"from": "e", "port": "next", "to": "x", "exception": False, "color": "b"}],
    }],
}


def test_round_trip_is_lossless(tmp_path):
    p = parse_program(DOC)
    assert program_to_json(p) == DOC
    f = tmp_path / "p.json"
    save_program(p, f)
    assert json.loads(f.read_text()) == DOC
    again = load_program(f)
    assert again.routines[0].nodes[0].label == "Start"
    assert again.routines[0].edges[0].from_ == "e"
    assert again.model_extra["future_feature"] == {"keep": [1, 2]}


def test_defaults_are_not_added_on_save():
    doc = main(["e:RoutineEntry", "x:RoutineExit"], ["e.next>x"])
    assert program_to_json(parse_program(doc)) == doc


def test_load_errors_name_the_file(tmp_path):
    f = tmp_path / "bad.json"
    f.write_text("{not json")
    with pytest.raises(ProgramError, match="bad.json: not JSON"):
        load_program(f)
    f.write_text("[]")
    with pytest.raises(ProgramError, match="bad.json: not a program"):
        load_program(f)
    with pytest.raises(ProgramError, match="cannot read"):
        load_program(tmp_path / "missing.json")
