"""Cell files: every shipped cell loads; bad cells are refused naming the field."""

import json

import pytest

from planner.cell import Cell, CellError, list_cells, load_cell


@pytest.mark.parametrize("path", list_cells(), ids=lambda p: p.stem)
def test_shipped_cell_loads(path):
    cell = load_cell(path)
    assert cell.name == path.stem
    assert cell.tools
    names = [o.name for o in cell.all_obstacles()]
    assert len(names) == len(set(names))


def test_shipped_cells_cover_the_applications():
    kinds = {load_cell(p).robot.model for p in list_cells()}
    assert {"ur5", "ur10", "panda"} <= kinds
    dual = [c for c in map(load_cell, list_cells()) if len(c.tools) > 1]
    assert dual, "a dual-tool cell is shipped"
    zoned = [t for c in map(load_cell, list_cells()) for t in c.tools if getattr(t, "zones", None)]
    assert zoned, "a zoned suction tool for multi-pick is shipped"


def _write(tmp_path, data):
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(data))
    return p


def _good():
    return json.loads(Cell.model_validate(load_cell("ur5_bin").model_dump()).model_dump_json())


def test_bad_field_is_named(tmp_path):
    data = _good()
    data["tools"][0]["size"] = [0.04, -1]
    data["tools"][0]["size"] = "wide"
    with pytest.raises(CellError) as e:
        load_cell(_write(tmp_path, data))
    assert "tools.0" in str(e.value) and "size" in str(e.value)
    assert "bad.json" in str(e.value)


def test_unknown_robot_and_unknown_key(tmp_path):
    data = _good()
    data["robot"]["model"] = "ur99"
    data["tabel"] = {}
    with pytest.raises(CellError) as e:
        load_cell(_write(tmp_path, data))
    msg = str(e.value)
    assert "ur99" in msg and "tabel" in msg


def test_non_unit_quaternion(tmp_path):
    data = _good()
    data["camera"]["pose"]["orientation"] = [1, 1, 0, 0]
    with pytest.raises(CellError, match="camera.pose.orientation"):
        load_cell(_write(tmp_path, data))


def test_duplicate_names_and_bad_device_target(tmp_path):
    data = _good()
    data["obstacles"].append(dict(data["obstacles"][0]))
    data["devices"].append({"id": "vib2", "kind": "vibrator", "target": "nowhere"})
    with pytest.raises(CellError) as e:
        load_cell(_write(tmp_path, data))
    assert "duplicate" in str(e.value) and "nowhere" in str(e.value)


def test_unreadable_and_malformed(tmp_path):
    with pytest.raises(CellError, match="no cell named"):
        load_cell("does_not_exist")
    p = tmp_path / "broken.yaml"
    p.write_text("robot: [unclosed")
    with pytest.raises(CellError, match="not valid YAML"):
        load_cell(p)
