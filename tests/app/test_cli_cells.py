"""`kilobot cells` lists the shipped cells."""

import json

from app.cli import main
from planner.cell import list_cells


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
