"""docs/language.md §1: the program file."""

import copy
import json

from app.cli import main as cli
from interpreter.compiler import compile_file, compile_program
from interpreter.program import load_program, program_to_json, save_program
from planner.cell import samples_dir
from tests.conformance.helpers import FIXTURES, diags, find, main, ok, program, routine, run, write

EXAMPLE = FIXTURES / "language_example.json"


def test_example_program_loads_and_checks():
    prog = load_program(EXAMPLE)
    assert prog.name == "bin_picking" and prog.cell == "ur5_bin"
    assert prog.variables == {"picked": 0, "max_picks": 20}
    assert prog.routine("main").kind == "routine"
    r = compile_file(EXAMPLE)
    assert r.ok and r.program is not None, [str(d) for d in r.diagnostics]
    assert cli(["check", str(EXAMPLE)]) == 0


def test_example_check_json_is_ok(capsys):
    assert cli(["check", str(EXAMPLE), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == {"ok": True, "diagnostics": []}


def test_unknown_top_level_keys_survive_load_and_save(tmp_path):
    data = json.loads(EXAMPLE.read_text())
    data["x_future"] = {"nested": [1, 2]}
    data["routines"][0]["x_routine_note"] = "kept"
    data["routines"][0]["nodes"][1]["x_node_note"] = 3
    data["routines"][0]["edges"][0]["x_edge_note"] = True
    src = write(tmp_path, data, "in.json")
    out = tmp_path / "out.json"
    save_program(load_program(src), out)
    back = json.loads(out.read_text())
    assert back["x_future"] == {"nested": [1, 2]}
    assert back["routines"][0]["x_routine_note"] == "kept"
    assert back["routines"][0]["nodes"][1]["x_node_note"] == 3
    assert back["routines"][0]["edges"][0]["x_edge_note"] is True
    assert back["routines"][0]["nodes"][1]["label"] == "Take image"
    assert back["routines"][0]["nodes"][0]["position"] == [0, 0]
    assert compile_file(out).ok
    # the loaded program equals the file it was read from
    assert program_to_json(load_program(src)) == data


def _counting(extra: dict) -> dict:
    nodes = [{"id": "e", "type": "RoutineEntry", **extra},
             {"id": "s", "type": "SetVariable", "params": {"var": "n", "value": "n + 2"}, **extra},
             {"id": "b", "type": "Branch", "params": {"condition": "n > 3"}, **extra},
             {"id": "x", "type": "RoutineExit", **extra}]
    return program({"name": "main", "kind": "routine", "nodes": nodes,
                    "edges": [{"from": "e", "port": "next", "to": "s"},
                              {"from": "s", "port": "next", "to": "b"},
                              {"from": "b", "port": "false", "to": "s"},
                              {"from": "b", "port": "true", "to": "x"}]},
                   variables={"n": 0})


def test_editor_only_fields_never_change_behaviour():
    plain = _counting({})
    decorated = _counting({"position": [12.5, -3], "label": "a label", "comment": "why",
                           "collapsed": True})
    assert [str(d) for d in diags(plain)] == [str(d) for d in diags(decorated)]
    a, b = run(plain), run(decorated)
    assert a["status"] == b["status"] == "finished"
    assert a["variables"] == b["variables"] == {"n": 4}
    assert a["steps"] == b["steps"]


def test_cell_by_name_or_by_path(tmp_path):
    prog = main(["e:RoutineEntry", "x:RoutineExit"], ["e.next>x"])
    assert compile_program(prog).ok
    cell_file = samples_dir() / "cells" / "ur5_bin.yaml"
    by_abs = copy.deepcopy(prog)
    by_abs["cell"] = str(cell_file)
    assert compile_program(by_abs).ok
    # a relative path is resolved from the program file's folder
    (tmp_path / "cells").mkdir()
    (tmp_path / "cells" / "mine.yaml").write_text(cell_file.read_text())
    by_rel = copy.deepcopy(prog)
    by_rel["cell"] = "cells/mine.yaml"
    r = compile_file(write(tmp_path, by_rel))
    assert r.ok, [str(d) for d in r.diagnostics]
    missing = copy.deepcopy(prog)
    missing["cell"] = "no_such_cell"
    assert not compile_program(missing).ok


def test_cell_by_name_from_the_workspace_or_kilobot_samples(tmp_path, monkeypatch):
    """§1 `cell`: a name is looked up in the shipped cells, the workspace's `cells/` and the
    `cells/` of every KILOBOT_SAMPLES folder; a name two files have is refused."""
    text = (samples_dir() / "cells" / "ur5_bin.yaml").read_text()
    ws, extra = tmp_path / "ws", tmp_path / "extra"
    for folder, name in ((ws, "mine"), (extra, "theirs"), (extra, "mine")):
        (folder / "cells").mkdir(parents=True, exist_ok=True)
        (folder / "cells" / f"{name}.yaml").write_text(text.replace("name: ur5_bin",
                                                                    f"name: {name}"))
    prog = main(["e:RoutineEntry", "x:RoutineExit"], ["e.next>x"])
    monkeypatch.setenv("KILOBOT_WORKSPACE", str(ws))
    monkeypatch.setenv("KILOBOT_SAMPLES", str(extra))
    assert compile_program({**prog, "cell": "ur5_bin"}).ok
    assert compile_program({**prog, "cell": "theirs"}).ok
    (d,) = compile_program({**prog, "cell": "mine"}).diagnostics
    assert d.code == "E_UNKNOWN_CELL" and "ambiguous" in d.message
    assert str(ws / "cells" / "mine.yaml") in d.message
    assert str(extra / "cells" / "mine.yaml") in d.message
    assert compile_program({**prog, "cell": "mine"}, workspace=tmp_path / "other").ok


def test_several_edges_into_one_node():
    prog = main(["e:RoutineEntry", ("b", "Branch", {"condition": "True"}),
                 ("a", "SetVariable", {"var": "v", "value": "1"}), "x:RoutineExit"],
                ["e.next>b", "b.true>a", "b.false>x", "a.next>x"])
    ok(prog)
    assert run(prog)["variables"] == {"v": 1}


def test_at_most_one_edge_per_out_port():
    prog = main(["e:RoutineEntry", "x:RoutineExit", "y:RoutineExit"], ["e.next>x", "e.next>y"])
    (d,) = find(prog, "E_PORT_TWICE")
    assert (d.routine, d.node, d.port) == ("main", "e", "next")


def test_exception_edges_are_accepted_and_taken():
    prog = main(["e:RoutineEntry", ("c", "CallService", {"srv_id": "camera", "method": "nope"}),
                 ("f", "SetVariable", {"var": "r", "value": "'error'"}), "x:RoutineExit"],
                ["e.next>c", "c.ok>x", "c.error!>f", "f.next>x"])
    ok(prog)
    res = run(prog)
    assert res["status"] == "finished" and res["variables"] == {"r": "error"}


def test_at_least_one_routine_named_main():
    find(program(), "E_NO_MAIN")
    find(program(routine("other", ["e:RoutineEntry", "x:RoutineExit"], ["e.next>x"])),
         "E_NO_MAIN")


def test_kind_is_routine_or_plan():
    prog = main(["e:RoutineEntry", "x:RoutineExit"], ["e.next>x"])
    prog["routines"][0]["kind"] = "macro"
    assert not compile_program(prog).ok


def test_omitted_params_take_defaults():
    prog = main(["e:RoutineEntry", ("i", "IncreaseCounter", {"counter_var": "n"}),
                 "x:RoutineExit"], ["e.next>i", "i.next>x"], variables={"n": 5})
    assert run(prog)["variables"] == {"n": 6}


def test_unknown_node_type_is_an_error():
    prog = main(["e:RoutineEntry", "q:Teleport", "x:RoutineExit"], ["e.next>q", "q.next>x"])
    (d,) = find(prog, "E_UNKNOWN_NODE_TYPE")
    assert (d.routine, d.node) == ("main", "q")


def test_edge_stays_in_its_routine():
    sub = routine("sub", ["e:RoutineEntry", "x:RoutineExit"], ["e.next>x"])
    prog = program(routine("main", ["e:RoutineEntry", ("i", "RoutineInvoke", {"routine": "sub"}),
                                    "x:RoutineExit"], ["e.next>i", "i.done>x", "i.done>sub"]), sub)
    assert not compile_program(prog).ok


def test_a_program_built_in_python_saves_with_its_format(tmp_path):
    from interpreter.program import Program

    prog = Program(cell="ur5_bin", routines=[routine("main", [
        {"id": "e", "type": "RoutineEntry"}, {"id": "x", "type": "RoutineExit"}],
        ["e.next>x"])])
    assert compile_program(prog).ok
    save_program(prog, tmp_path / "p.json")
    assert json.loads((tmp_path / "p.json").read_text())["format"] == "kilobot.program/1"
    assert cli(["check", str(tmp_path / "p.json")]) == 0


def test_a_malformed_editor_only_field_does_not_stop_the_program():
    prog = _counting({})
    prog["routines"][0]["nodes"][1].update({"position": [1, 2, 3], "label": 5})
    r = compile_program(prog)
    assert r.ok and {d.severity for d in r.diagnostics} == {"warning"}
    assert {(d.routine, d.node) for d in r.diagnostics} == {("main", "s")}
    assert run(prog)["variables"] == {"n": 4}


def test_run_with_a_cell_path_relative_to_the_program(tmp_path, capsys):
    (tmp_path / "cells").mkdir()
    src = samples_dir() / "cells" / "ur5_bin.yaml"
    (tmp_path / "cells" / "mine.yaml").write_text(src.read_text())
    prog = main(["e:RoutineEntry", ("s", "SetVariable", {"var": "c",
                                                         "value": "static_env['cell']"}),
                 "x:RoutineExit"], ["e.next>s", "s.next>x"])
    prog["cell"] = "cells/mine.yaml"
    path = write(tmp_path, prog)
    assert cli(["run", path, "--json", "--time-scale", "0"]) == 0
    assert json.loads(capsys.readouterr().out)["status"] == "finished"
