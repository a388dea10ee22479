"""`kilobot check` and `kilobot run` behave as docs/language.md §8 says."""

import json
import re

import pytest

from app.cli import main
from planner.cell import samples_dir
from tests.interpreter.progs import main as program
from tests.planner.test_robot import UR3, robot_cell

SAMPLES = sorted((samples_dir() / "programs").glob("*.json"))


def write(tmp_path, data, name="p.json"):
    f = tmp_path / name
    f.write_text(data if isinstance(data, str) else json.dumps(data))
    return str(f)


@pytest.mark.parametrize("path", SAMPLES, ids=lambda p: p.stem)
def test_check_accepts_every_sample(path, capsys):
    assert main(["check", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out == {"ok": True, "diagnostics": []}


def test_check_exit_codes(tmp_path, capsys):
    good = write(tmp_path, program(["e:RoutineEntry", "x:RoutineExit"], ["e.next>x"]))
    assert main(["check", good]) == 0
    assert "ok" in capsys.readouterr().out

    bad = write(tmp_path, program(["e:RoutineEntry", ("b", "Branch", {"condition": "1 +"})],
                                  ["e.next>b"]), "bad.json")
    assert main(["check", bad, "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["ok"] is False
    got = {(d["code"], d["routine"], d["node"]) for d in out["diagnostics"]}
    assert ("E_BAD_EXPRESSION", "main", "b") in got
    assert all(set(d) == {"severity", "code", "routine", "node", "port", "message"}
               for d in out["diagnostics"])
    assert main(["check", bad]) == 1
    assert "E_BAD_EXPRESSION" in capsys.readouterr().out

    assert main(["check", write(tmp_path, "{nope", "nojson.json")]) == 2
    assert main(["check", str(tmp_path / "missing.json")]) == 2
    # JSON, but not a program: that is a diagnostic (E_FORMAT), exit 1
    assert main(["check", write(tmp_path, "[1]", "list.json"), "--json"]) == 1
    capsys.readouterr()


def test_warnings_do_not_fail_check(tmp_path, capsys):
    p = write(tmp_path, program(["e:RoutineEntry", ("l", "Log", {"message": "{ghost}"}),
                                 "x:RoutineExit"], ["e.next>l", "l.next>x"]))
    assert main(["check", p, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["ok"] and out["diagnostics"][0]["code"] == "W_READ_BEFORE_WRITE"


def test_run_json_result(capsys):
    path = samples_dir() / "programs" / "counter_loop.json"
    assert main(["run", str(path), "--json", "--time-scale", "0", "--seed", "3"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "finished" and out["error"] is None
    assert out["plans"] == [] and out["variables"] == {"count": 5, "limit": 5, "total": 15}
    assert set(out["robot"]) == {"motion_s", "trajectories"}
    assert set(out["objects"]) == {"picked", "placed"}


def test_run_text_output(capsys):
    path = samples_dir() / "programs" / "repeat_routines.json"
    assert main(["run", str(path), "--time-scale", "0", "--no-preplan"]) == 0
    assert "finished" in capsys.readouterr().out


def test_run_failures_exit_1(tmp_path, capsys):
    stop = write(tmp_path, program(["e:RoutineEntry", ("s", "Stop", {"status": "failed",
                                                                     "message": "no"})],
                                   ["e.next>s"]))
    assert main(["run", stop, "--json", "--time-scale", "0"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "failed"
    assert (out["error"]["code"], out["error"]["node"]) == ("E_STOP", "s")

    loop = write(tmp_path, program(["e:RoutineEntry", ("i", "IncreaseCounter",
                                                       {"counter_var": "n"})],
                                   ["e.next>i", "i.next>i"], variables={"n": 0}), "loop.json")
    assert main(["run", loop, "--json", "--time-scale", "0", "--max-steps", "20"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["error"]["code"] == "E_STEP_LIMIT" and out["steps"] == 20

    broken = write(tmp_path, program(["e:RoutineEntry"], ["e.next>ghost"]), "broken.json")
    assert main(["run", broken, "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "failed" and out["error"]["code"] == "E_COMPILE"
    assert main(["run", write(tmp_path, "{", "x.json")]) == 2
    capsys.readouterr()


def test_run_rejects_bad_options(tmp_path, capsys):
    path = str(samples_dir() / "programs" / "counter_loop.json")
    for bad in (["--max-steps", "0"], ["--time-scale", "-1"], ["--seed", "x"]):
        with pytest.raises(SystemExit) as e:
            main(["run", path, *bad])
        assert e.value.code == 2, bad  # a usage error, before anything runs
        out, err = capsys.readouterr()
        assert f"error: argument {bad[0]}:" in err and out == "", (bad, out, err)


# --------------------------------------------------------------------------- the program's cell

EMPTY = (["e:RoutineEntry", "x:RoutineExit"], ["e.next>x"])
KEYS = {"severity", "code", "routine", "node", "port", "message"}


@pytest.mark.parametrize("robot,expect", [
    ({**UR3, "flange_frame": "tool9"}, r"robot\.flange_frame: no frame 'tool9'"),
    ({**UR3, "home": [0.0] * 5}, r"robot\.home: expected 6 values"),
    ({**UR3, "home": [0.0, 0.0, 3.5, 0.0, 0.0, 0.0]},
     r"robot\.home\.2: 3\.5 is outside elbow_joint's limits"),
    ({**UR3, "urdf": "nowhere.urdf"}, r"robot\.urdf: file not found: .*nowhere\.urdf"),
], ids=["flange", "home_length", "home_limits", "urdf"])
def test_check_loads_the_cell_robot(robot, expect, tmp_path, capsys):
    cell = robot_cell(tmp_path, robot)
    p = write(tmp_path, program(*EMPTY, cell="cell.yaml"))
    assert main(["check", p, "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"ok", "diagnostics"} and out["ok"] is False
    assert all(set(d) == KEYS for d in out["diagnostics"])
    cells = [d for d in out["diagnostics"] if d["code"] == "E_CELL"]
    assert len(cells) == 1 and cells[0]["severity"] == "error"
    assert cells[0]["message"].startswith(f"{cell}: ")
    assert re.search(expect, cells[0]["message"])
    assert main(["check", p]) == 1
    assert "error E_CELL: " in capsys.readouterr().out


def test_check_reports_cell_problems_beside_program_errors(tmp_path, capsys):
    tools = [{"name": "t", "kind": "suction", "size": [0.04, 0.04],
              "geometry": [{"shape": {"type": "mesh", "path": "cup.stl"}}]}]
    robot_cell(tmp_path, {**UR3, "home": [0.0, 0.0, 3.5, 0.0, 0.0, 0.0]}, tools=tools)
    p = write(tmp_path, program(["e:RoutineEntry", ("b", "Branch", {"condition": "1 +"})],
                                ["e.next>b"], cell="cell.yaml"))
    assert main(["check", p, "--json"]) == 1
    codes = [(d["code"], d["message"].split(": ")[1] if d["code"] == "E_CELL" else d["node"])
             for d in json.loads(capsys.readouterr().out)["diagnostics"]]
    assert ("E_BAD_EXPRESSION", "b") in codes
    assert ("E_CELL", "robot.home.2") in codes
    assert ("E_CELL", "tools.0.geometry.0.shape.path") in codes


def test_check_warns_when_self_collision_pairs_are_computed(tmp_path, capsys):
    robot_cell(tmp_path, UR3)
    p = write(tmp_path, program(*EMPTY, cell="cell.yaml"))
    assert main(["check", p, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["ok"] is True
    assert [d["code"] for d in out["diagnostics"]] == ["W_CELL"]
    assert "not read from an SRDF" in out["diagnostics"][0]["message"]
