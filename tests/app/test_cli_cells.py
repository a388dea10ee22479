"""`kilobot cells` lists the cells: shipped, the workspace's and KILOBOT_SAMPLES'."""

import json
import re

import pytest

from app.cli import main
from planner.acm import ComputedPairsWarning
from planner.cell import list_cells, load_cell
from planner.robot import load_robot
from tests.planner.test_robot import UR3, robot_cell


def test_cells_json(capsys):
    assert main(["cells", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {c["name"] for c in out["cells"]} == {p.stem for p in list_cells()}
    ur5 = next(c for c in out["cells"] if c["name"] == "ur5_bin")
    assert ur5["robot"] == "ur5" and ur5["tools"][0]["kind"] == "suction"


def test_cells_text_and_bad_cell(capsys, tmp_path):
    assert main(["cells"]) == 0
    assert "ur5_dual_tool" in capsys.readouterr().out
    bad = tmp_path / "x.yaml"
    bad.write_text("name: x\n")
    assert main(["cells", str(bad)]) == 1
    assert "robot" in capsys.readouterr().err


def test_cells_lists_the_workspace_cells_too(capsys, tmp_path, monkeypatch):
    import yaml

    from planner.cell import samples_dir

    data = yaml.safe_load((samples_dir() / "cells" / "ur5_bin.yaml").read_text())
    (tmp_path / "cells").mkdir()
    (tmp_path / "cells" / "my_cell.yaml").write_text(yaml.safe_dump({**data, "name": "my_cell"}))
    monkeypatch.setenv("KILOBOT_WORKSPACE", str(tmp_path))
    assert main(["cells", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    mine = next(c for c in out["cells"] if c["name"] == "my_cell")
    assert mine["file"] == str(tmp_path / "cells" / "my_cell.yaml")
    assert mine["source"] == "workspace"
    assert next(c for c in out["cells"] if c["name"] == "ur5_bin")["source"] == "shipped"
    assert main(["cells"]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("my_cell "))
    assert line.split()[1:3] == ["ur5", "workspace"]
    assert main(["cells", "my_cell"]) == 0


def test_cells_refuses_a_name_two_files_share(capsys, tmp_path, monkeypatch):
    from planner.cell import samples_dir

    (tmp_path / "cells").mkdir()
    (tmp_path / "cells" / "ur5_bin.yaml").write_text(
        (samples_dir() / "cells" / "ur5_bin.yaml").read_text())
    monkeypatch.setenv("KILOBOT_WORKSPACE", str(tmp_path))
    assert main(["cells"]) == 1
    err = capsys.readouterr().err
    assert "ur5_bin" in err and "also used by" in err


# --------------------------------------------------------------------------- one cell, loaded


@pytest.mark.parametrize("robot,tools,expect", [
    ({**UR3, "flange_frame": "tool9"}, None, r"robot\.flange_frame: no frame 'tool9'"),
    ({**UR3, "home": [0.0] * 5}, None, r"robot\.home: expected 6 values"),
    ({**UR3, "home": [0.0, 0.0, 3.5, 0.0, 0.0, 0.0]}, None,
     r"robot\.home\.2: 3\.5 is outside elbow_joint's limits \[-3\.14, 3\.14\]"),
    ({**UR3, "urdf": "nowhere.urdf"}, None, r"robot\.urdf: file not found: .*nowhere\.urdf"),
    ({**UR3, "srdf": "nowhere.srdf"}, None, r"robot\.srdf: file not found: .*nowhere\.srdf"),
    (UR3, [{"name": "t", "kind": "suction", "size": [0.04, 0.04],
            "geometry": [{"shape": {"type": "mesh", "path": "cup.stl"}}]}],
     r"tools\.0\.geometry\.0\.shape\.path: mesh file not found: cup\.stl \(searched: "),
], ids=["flange", "home_length", "home_limits", "urdf", "srdf", "tool_mesh"])
def test_cells_file_loads_the_robot_and_names_each_problem(robot, tools, expect, tmp_path,
                                                            capsys):
    cell = robot_cell(tmp_path, robot, tools=tools)
    assert main(["cells", str(cell)]) == 1
    err = capsys.readouterr().err
    assert re.search(expect, err), err
    assert err.splitlines()[-1].startswith(f"{cell}: ")


def test_cells_file_reports_every_problem_in_json(tmp_path, capsys):
    cell = robot_cell(tmp_path, {**UR3, "home": [0.0] * 7, "srdf": "x.srdf",
                                 "acceleration_limits": [1.0] * 3})
    assert main(["cells", str(cell), "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    fields = [e.split(": ")[1] for e in out["errors"]]
    assert fields == ["robot.srdf", "robot.home", "robot.acceleration_limits"]
    assert out["cells"][0]["name"] == "cell"


def test_write_srdf_round_trips(tmp_path, capsys):
    cell = robot_cell(tmp_path, UR3, name="ur3")
    out = tmp_path / "ur3.srdf"
    assert main(["cells", str(cell), "--write-srdf", str(out)]) == 0
    cap = capsys.readouterr()
    assert "warning: " in cap.err and "computed from its meshes, not read from an SRDF" in cap.err
    assert "set `srdf: ur3.srdf`" in cap.out
    text = out.read_text()
    assert re.search(r'<disable_collisions link1="base_link" link2="shoulder_link" '
                     r'reason="Adjacent"/>', text)
    assert re.search(r'reason="Never"/>', text)

    reviewed = robot_cell(tmp_path, {**UR3, "srdf": "ur3.srdf"}, name="ur3_reviewed")
    assert main(["cells", str(reviewed), "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["errors"] == [] and got["warnings"] == []
    with pytest.warns(ComputedPairsWarning):
        computed = load_robot(load_cell(cell))
    from_srdf = load_robot(load_cell(reviewed))
    assert from_srdf.self_collision is None

    def pairs(r):
        return sorted((p.first, p.second) for p in r.collision_model.collisionPairs)

    assert pairs(from_srdf) == pairs(computed) and len(pairs(computed)) > 10


def test_write_srdf_needs_a_cell(capsys):
    assert main(["cells", "--write-srdf", "x.srdf"]) == 2
    assert "needs a CELL" in capsys.readouterr().err
