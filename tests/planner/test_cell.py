"""Cell files: every shipped cell loads; bad cells are refused naming the field."""

import json

import pytest

from planner.cell import Cell, CellError, list_cells, load_cell, samples_dir

# the shipped cells, read at collection (before the suite's own empty workspace is set: the
# workspace cells of whoever runs the tests are not the shipped ones)
SHIPPED = sorted((samples_dir() / "cells").glob("*.yaml"))


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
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


# --------------------------------------------------------------------------- search path


def _user_cell(folder, name, **changes):
    """A copy of ur5_bin called ``name`` in ``folder/cells/``; returns its path."""
    import yaml

    from planner.cell import samples_dir

    data = yaml.safe_load((samples_dir() / "cells" / "ur5_bin.yaml").read_text())
    data.update(name=name, **changes)
    (folder / "cells").mkdir(parents=True, exist_ok=True)
    p = folder / "cells" / f"{name}.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def test_workspace_and_kilobot_samples_add_to_the_shipped_cells(tmp_path, monkeypatch):
    from planner.cell import resolve_sample, sample_files, samples_dir

    ws, extra1, extra2 = tmp_path / "ws", tmp_path / "e1", tmp_path / "e2"
    mine = _user_cell(ws, "my_cell")
    theirs = _user_cell(extra2, "their_cell")
    extra1.mkdir()  # a folder without cells/ is fine
    monkeypatch.setenv("KILOBOT_SAMPLES", f"{extra1}{__import__('os').pathsep}{extra2}")
    files = sample_files("cells", ws)
    sources = {f.name: f.source for f in files}
    assert sources["ur5_bin"] == "shipped" and sources["my_cell"] == "workspace"
    assert sources["their_cell"] == str(extra2)
    # shipped first, then the workspace, then KILOBOT_SAMPLES in its order
    assert [f.source for f in files][-2:] == ["workspace", str(extra2)]
    assert resolve_sample("my_cell", "cells", ws) == mine
    assert resolve_sample("their_cell", "cells", ws) == theirs
    assert resolve_sample("ur5_bin", "cells", ws) == samples_dir() / "cells" / "ur5_bin.yaml"
    assert load_cell("my_cell", ws).name == "my_cell"
    assert {p.stem for p in list_cells(ws)} >= {"ur5_bin", "my_cell", "their_cell"}
    # the workspace defaults to KILOBOT_WORKSPACE
    monkeypatch.setenv("KILOBOT_WORKSPACE", str(ws))
    assert load_cell("my_cell").source == str(mine)


def test_a_name_on_the_path_twice_is_refused_naming_both(tmp_path, monkeypatch):
    from planner.cell import duplicate_of, sample_files

    ws, extra = tmp_path / "ws", tmp_path / "extra"
    a = _user_cell(ws, "twin")
    b = _user_cell(extra, "twin")
    shadow = _user_cell(ws, "ur5_bin")
    monkeypatch.setenv("KILOBOT_SAMPLES", str(extra))
    with pytest.raises(CellError, match="ambiguous") as e:
        load_cell("twin", ws)
    assert str(a) in str(e.value) and str(b) in str(e.value) and "rename" in str(e.value)
    # no shadowing: a workspace cell with a shipped name makes the name ambiguous
    with pytest.raises(CellError, match="ambiguous") as e:
        load_cell("ur5_bin", ws)
    assert str(shadow) in str(e.value) and "shipped" in str(e.value)
    # by path, each file still loads
    assert load_cell(a, ws).source == str(a)
    files = sample_files("cells", ws)
    twin = next(f for f in files if f.path == a)
    assert str(b) in duplicate_of(twin, files)
    assert duplicate_of(next(f for f in files if f.name == "panda_table"), files) is None


def test_a_missing_name_lists_where_it_looked(tmp_path):
    with pytest.raises(CellError) as e:
        load_cell("nowhere", tmp_path / "ws")
    assert str(tmp_path / "ws" / "cells") in str(e.value)


def test_named_frames_of_a_cell():
    cell = load_cell("ur5_bin")
    frames = cell.frames()
    assert list(frames) == ["world", "table", "tray", "bin"]
    assert frames["tray"] == cell.obstacles[1].pose and frames["bin"] == cell.bins[0].pose
    assert load_cell("ur10_palletizing").frames().keys() >= {"pallet", "infeed", "pedestal"}


def test_world_is_not_a_name_for_a_cell_object(tmp_path):
    data = _good()
    data["obstacles"][1]["name"] = "world"
    with pytest.raises(CellError, match="world"):
        load_cell(_write(tmp_path, data))
