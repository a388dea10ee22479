"""The worked custom-robot example of docs/cells.md (docs/src/custom_robot.md) stays true.

Runs its commands on the shipped files under docs/examples/custom_robot/, from the
repository root with KILOBOT_SAMPLES naming that folder as the docs do: the robot
check, the SRDF it writes, the UR layout, the listing, the documented errors, the
program check and a run that picks and places.
"""

import json
import shutil
from pathlib import Path

import pytest
import yaml

from app.cli import main

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = "docs/examples/custom_robot"
CELL = f"{EXAMPLE}/cells/ur5e_bin.yaml"
PROGRAM = f"{EXAMPLE}/programs/ur5e_bin_picking.json"
DOCS = (ROOT / "docs" / "cells.md").read_text(encoding="utf-8")
ROW = "ur5e_bin               ur5e.urdf        file       suction (suction)"
LISTED = f"ur5e_bin               ur5e.urdf        {EXAMPLE} suction (suction)"


@pytest.fixture(autouse=True)
def _as_in_the_docs(monkeypatch):
    monkeypatch.chdir(ROOT)
    monkeypatch.setenv("KILOBOT_SAMPLES", EXAMPLE)


def test_the_example_section_is_in_the_cell_docs():
    assert "\n## A worked custom-robot example\n" in DOCS


def test_the_cell_checks_clean(capsys):
    assert main(["cells", CELL]) == 0
    out, err = capsys.readouterr()
    assert out.splitlines() == [ROW] and ROW in DOCS
    assert err == ""  # the cell gives its SRDF: no warning about computed pairs


def test_the_shipped_srdf_is_what_write_srdf_writes(tmp_path, capsys):
    out = tmp_path / "ur5e.srdf"
    assert main(["cells", CELL, "--write-srdf", str(out)]) == 0
    shipped = ROOT / EXAMPLE / "robot" / "ur5e.srdf"
    assert out.read_text(encoding="utf-8") == shipped.read_text(encoding="utf-8")
    assert f"wrote 11 disabled pairs to {out} (10 pairs checked; " in capsys.readouterr().out
    for line in shipped.read_text(encoding="utf-8").splitlines()[2:]:
        if "Never" in line:
            assert line in DOCS  # the docs list every Never pair to review


def test_the_arm_gets_the_closed_form_ik_with_the_e_series_dh():
    from planner.cell import load_cell
    from planner.ik import ur_params
    from planner.robot import load_robot

    r = load_robot(load_cell(CELL))
    p = ur_params(r)
    got = [round(v, 4) for v in (p.d1, p.a2, p.a3, p.d4, p.d5, p.d6)]
    assert r.kind == "ur" and got == [0.1625, -0.425, -0.3922, 0.1333, 0.0997, 0.0996]
    assert f"ur {got}" in DOCS


def test_the_cell_is_listed_from_kilobot_samples(capsys, monkeypatch):
    assert main(["cells"]) == 0
    assert LISTED in capsys.readouterr().out.splitlines() and LISTED in DOCS
    assert main(["cells", "--json"]) == 0
    rows = {c["name"]: c for c in json.loads(capsys.readouterr().out)["cells"]}
    assert rows["ur5e_bin"]["file"] == CELL and f'"file": "{CELL}"' in DOCS
    assert rows["ur5e_bin"]["source"] == EXAMPLE and f'"source": "{EXAMPLE}"' in DOCS
    monkeypatch.delenv("KILOBOT_SAMPLES")
    assert main(["cells", "ur5e_bin"]) == 1
    assert "no cell named 'ur5e_bin'" in capsys.readouterr().err


@pytest.mark.parametrize("change,documented", [
    ({"flange_frame": "ee_link"}, "robot.flange_frame: no frame 'ee_link' in the URDF (links: "
     "base_link, base, base_link_inertia, shoulder_link, upper_arm_link, forearm_link, "
     "wrist_1_link, wrist_2_link, wrist_3_link, flange, tool0)"),
    ({"home": [0.0, -1.57, 3.5, -1.57, -1.57, 0.0]},
     "robot.home.2: 3.5 is outside elbow_joint's limits [-3.14, 3.14]"),
], ids=["flange", "home"])
def test_the_documented_mistakes_give_the_documented_errors(change, documented, tmp_path,
                                                           capsys):
    copy = tmp_path / "custom_robot"
    shutil.copytree(ROOT / EXAMPLE, copy)
    cell = copy / "cells" / "ur5e_bin.yaml"
    data = yaml.safe_load(cell.read_text(encoding="utf-8"))
    data["robot"].update(change)
    cell.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    assert main(["cells", str(cell)]) == 1
    assert capsys.readouterr().err.splitlines() == [f"{cell}: {documented}"]
    assert f"{CELL}: {documented}" in DOCS


def test_the_program_checks_ok(capsys):
    assert main(["check", PROGRAM]) == 0
    line = f"{PROGRAM}: ok (0 error(s), 0 warning(s))"
    assert capsys.readouterr().out.splitlines() == [line] and line in DOCS


def test_the_first_run_picks_and_places(capsys):
    code = main(["run", PROGRAM, "--scene", "ur5e_bin_parts", "--time-scale", "0",
                 "--max-steps", "150", "--json"])
    result = json.loads(capsys.readouterr().out)
    assert code == 0, result["error"]
    assert result["status"] == "finished" and result["error"] is None
    assert result["objects"] == {"picked": 4, "placed": 4}
    assert result["variables"]["placed"] == 4 and result["variables"]["failures"] == 0
    assert result["plans"] and all(p["result"] == "ok" for p in result["plans"])
