"""``kilobot bench``: a tiny problem file, JSON and text output, bad input."""

import json

import pytest

from app.cli import main
from app.commands.bench import scripts

ROBOT = {"urdf": "ur_description/urdf/ur5_robot.urdf", "srdf": "ur_description/srdf/ur5.srdf",
         "package_dirs": []}
# p_free: nothing in the way; p_wall: a wall between start and goal; p_bad: start in a box
PROBLEMS = [
    {"name": "p_free", "obstacles": [], "start": [0, -1.57, 1.57, 0, 0, 0],
     "goal": [1.0, -1.2, 1.4, 0, 0.5, 0]},
    {"name": "p_wall",
     "obstacles": [{"type": "box", "half_extents": [0.08, 0.08, 0.1],
                    "pose": {"position": [0.6, 0.11, 0.38], "orientation": [1, 0, 0, 0]}},
                   {"type": "sphere", "radius": 0.05, "position": [-0.5, -0.4, 0.6]},
                   {"type": "cylinder", "radius": 0.04, "length": 0.3,
                    "pose": {"position": [-0.4, 0.4, 0.2], "orientation": [1, 0, 0, 0]}}],
     "start": [-0.9, -1.3, 1.4, -1.67, -1.57, 0.0], "goal": [0.9, -1.3, 1.4, -1.67, -1.57, 0.0]},
    {"name": "p_bad",
     "obstacles": [{"type": "sphere", "radius": 0.3, "position": [0.0, 0.0, 0.1]}],
     "start": [0, -1.57, 1.57, 0, 0, 0], "goal": [1.0, -1.2, 1.4, 0, 0.5, 0]},
]


@pytest.fixture
def problem_file(tmp_path):
    f = tmp_path / "tiny.json"
    f.write_text(json.dumps({"robot": ROBOT, "problems": PROBLEMS}))
    return f


def test_bench_motion_json(problem_file, capsys):
    assert main(["bench", "motion", str(problem_file), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) == {"problems", "solved", "median_planning_s"}
    assert [p["name"] for p in doc["problems"]] == ["p_free", "p_wall", "p_bad"]
    for p in doc["problems"]:
        assert set(p) == {"name", "solved", "planning_s", "path_length", "waypoints"}
    by = {p["name"]: p for p in doc["problems"]}
    assert by["p_free"]["solved"] and by["p_free"]["waypoints"] == 2
    assert by["p_wall"]["solved"] and by["p_wall"]["waypoints"] >= 3
    assert not by["p_bad"]["solved"] and by["p_bad"]["path_length"] is None
    assert doc["solved"] == 2
    assert doc["median_planning_s"] > 0


def test_bench_motion_text(problem_file, capsys):
    assert main(["bench", "motion", str(problem_file)]) == 0
    out = capsys.readouterr().out
    assert "p_wall" in out and "solved" in out and "FAILED" in out
    assert "start in collision" in out
    assert "solved 2/3; median planning" in out


def test_bench_motion_bad_file(tmp_path, capsys):
    f = tmp_path / "bad.json"
    f.write_text(json.dumps({"robot": ROBOT, "problems": [{"name": "x", "start": [0] * 6}]}))
    assert main(["bench", "motion", str(f)]) == 2
    err = capsys.readouterr().err
    assert "bad.json" in err and "goal" in err
    f.write_text(json.dumps({"robot": ROBOT, "problems": [dict(PROBLEMS[0], start=[0] * 5)]}))
    assert main(["bench", "motion", str(f)]) == 2
    assert "problems[0] (p_free).start" in capsys.readouterr().err
    assert main(["bench", "motion", str(tmp_path / "missing.json")]) == 2


def test_bench_scripts(capsys):
    assert {"ik", "motion"} <= set(scripts())
    assert main(["bench", "no_such_benchmark"]) == 2
    assert "no benchmark" in capsys.readouterr().err
