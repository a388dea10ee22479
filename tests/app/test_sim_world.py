"""Scenes and the simulated world, in process: spawning, grasps, perception, devices."""

import math

import numpy as np
import pytest

from app.sim import Scene, SpawnError, World, list_scenes, load_scene
from interpreter.protocol import PerceptionResult
from planner.cell import Cell, CellError, SuctionTool, load_cell, samples_dir
from planner.geometry import inverse, rot_z, translation
from tests.robot_helpers import shipped_robot


def cell_of(scene) -> str:
    """The first shipped cell a scene serves (scenes name what they need, not a cell)."""
    return next(p.stem for p in sorted((samples_dir() / "cells").glob("*.yaml"))
                if not scene.check_cell(load_cell(p)))


def world(scene_name: str, seed=None) -> World:
    """The world of a shipped scene (its cell's robot: the session's, tests/robot_helpers.py)."""
    s = load_scene(scene_name)
    cell = cell_of(s)
    return World(load_cell(cell), s, seed=seed, robot=shipped_robot(cell))


def ports_of(tool):
    return [z.output for z in getattr(tool, "zones", [])] or list(tool.outputs)


# read at collection, before the suite's own empty workspace is set: the shipped scenes only
SHIPPED = sorted(p.stem for p in (samples_dir() / "scenes").glob("*.yaml"))


def test_the_required_scenes_are_shipped():
    assert {"bin_parts", "bin_mixed", "bin_tangled", "pallet_layers", "mixed_cases", "stations"} <= set(SHIPPED)


@pytest.mark.parametrize("name", SHIPPED)
def test_every_scene_loads_spawns_without_interpenetration_and_is_seen(name):
    w = world(name)
    assert w.objects
    assert w.interpenetrations() == []
    cap = w.capture()
    seen = sorted(o.id for o in cap.objects)
    if w.scene.occlusion:  # hidden ones are seen once the objects over them are gone
        assert seen and set(seen) < set(w.objects)
        for oid in seen:
            del w.objects[oid]
        cap = w.capture()
        assert cap.objects and not set(o.id for o in cap.objects) & set(seen)
        w = world(name)
    else:
        assert seen == sorted(w.objects)
    # objects rest on something: nothing floats more than the spawn clearance above its support
    for o in w.free_objects():
        if o.meta.get("leaning"):
            continue
        lo_z = o.T[2, 3] - float(np.abs(o.T[:3, :3])[2] @ _half(o))
        support = w._support_height(o.type.shape, o.T, below=lo_z + 1e-6, skip={o.id})
        assert lo_z - support == pytest.approx(0.001, abs=1e-6), o.id


def _half(o):
    s = o.type.shape
    return np.asarray(s.half_extents) if s.type == "box" else np.array([s.radius, s.radius, s.length / 2])


@pytest.mark.parametrize("name", SHIPPED)
def test_every_grasp_candidate_holds_its_object_in_the_sim(name):
    w = world(name)
    names = [t.name for t in w.cell.tools]
    for o in w.free_objects():
        assert o.type.grasps, o.id
        for g in o.type.grasps:
            ti = names.index(g.tool)
            for k in range(g.symmetry):
                T = o.T @ g.pose.matrix() @ rot_z(2 * math.pi * k / g.symmetry)
                held = set()
                for port in ports_of(w.cell.tools[ti]):
                    held |= set(w.would_hold(ti, port, T))
                assert o.id in held, (o.id, g.id, k)


def test_same_seed_same_world_other_seed_other_world():
    a, b, c = world("bin_parts"), world("bin_parts"), world("bin_parts", seed=99)
    ca, cb = a.capture(), b.capture()
    assert [o.model_dump() for o in ca.objects] == [o.model_dump() for o in cb.objects]
    assert not np.allclose(a.objects["part_a_0"].T, c.objects["part_a_0"].T)


def test_pose_noise_comes_from_the_seed():
    a, b = world("bin_parts"), world("bin_parts")
    pa, pb = a.capture(), b.capture()
    true = a.objects[pa.objects[0].id].T[:3, 3]
    got = np.array(pa.objects[0].pose.position)
    assert 0 < np.linalg.norm(got - true) < 0.01  # bin_parts has 1 mm position noise
    assert pa.objects[0].pose == pb.objects[0].pose
    assert a.capture().objects[0].pose != pa.objects[0].pose  # each capture draws anew


def test_capture_sees_only_the_view_cone():
    w = world("stations")
    o = w.objects["block_0"]
    o.T = translation(2.5, 2.5, 0.0) @ o.T  # far outside the camera's field of view
    ids = [x.id for x in w.capture().objects]
    assert "block_0" not in ids and len(ids) == 3
    PerceptionResult.model_validate(w.capture().model_dump(mode="json"))


def occluding(scene_name: str) -> World:
    s = load_scene(scene_name)
    s = s.model_copy(update={"occlusion": True})
    cell = cell_of(s)
    return World(load_cell(cell), s, robot=shipped_robot(cell))


def test_occlusion_shows_only_the_top_pallet_layer_until_it_is_taken():
    w = occluding("pallet_layers")
    top = max(o.T[2, 3] for o in w.free_objects())
    layer = sorted(o.id for o in w.free_objects() if abs(o.T[2, 3] - top) < 1e-6)
    assert len(w.free_objects()) == 27 and len(layer) == 9
    assert sorted(x.id for x in w.capture().objects) == layer
    for oid in layer:  # the top layer taken away: the next one is seen
        del w.objects[oid]
    assert len(w.capture().objects) == 9
    plain = load_scene("stations")
    assert plain.occlusion is False  # off unless a scene asks for it


def test_occlusion_hides_a_part_under_another_and_not_one_beside_it():
    w = occluding("stations")
    a, b = w.objects["block_0"], w.objects["block_1"]
    assert {"block_0", "block_1"} <= {x.id for x in w.capture().objects}
    size = 2 * np.asarray(b.type.shape.half_extents)
    b.T = translation(0, 0, size[2] + 0.001) @ a.T  # block_1 on top of block_0
    seen = {x.id for x in w.capture().objects}
    assert "block_1" in seen and "block_0" not in seen
    b.T = translation(3 * size[0], 0, 0) @ a.T  # beside it instead
    assert {"block_0", "block_1"} <= {x.id for x in w.capture().objects}


def test_bin_mixed_objects_need_their_own_tool():
    w = world("bin_mixed")
    suction, jaw = 0, 1
    assert isinstance(w.cell.tools[suction], SuctionTool)
    for o in w.free_objects():
        g = o.type.grasps[0]
        T = o.T @ g.pose.matrix()
        if o.type.name == "plate":
            assert w.would_hold(suction, 1, T) == [o.id]
            for yaw in np.linspace(0, math.pi, 7):  # too wide for the jaw at any yaw
                assert o.id not in w.would_hold(jaw, 2, T @ rot_z(yaw))
        else:
            assert w.would_hold(jaw, 2, T) == [o.id]
            top = o.T @ translation(0, 0, o.type.shape.length / 2) @ np.diag([1.0, -1, -1, 1])
            assert o.id not in w.would_hold(suction, 1, top)  # the top is smaller than the cup


def test_tangled_parts_face_the_wall_until_shaken():
    w = world("bin_tangled")
    b = w.cell.bins[0]
    Tbi = inverse(b.pose.matrix())
    lx, ly, _ = b.inner_size
    leaning = [o for o in w.free_objects() if o.meta.get("leaning")]
    assert len(leaning) == 4
    for o in leaning:
        hz = o.type.shape.half_extents[2]
        # 3 cm out of the grasp face, along the suction approach, is already in or past a wall
        p = o.T @ np.array([0, 0, hz + 0.03, 1.0])
        q = Tbi @ p
        assert abs(q[0]) > lx / 2 or abs(q[1]) > ly / 2, o.id
        assert abs(o.T[2, 2]) < math.cos(math.radians(60))  # grasp face turned far from up
    moved = w.reshuffle_bin("bin")
    assert sorted(moved) == sorted(w.objects)
    assert w.interpenetrations() == []
    for o in w.free_objects():
        assert not o.meta.get("leaning") and o.T[2, 2] == pytest.approx(1.0)


def test_conveyor_brings_one_box_at_a_time_and_carries_placed_ones_away():
    w = world("mixed_cases")
    seq = [t for t in load_scene("mixed_cases").spawns[0].sequence] * 2
    first = w.at_pick_spot("infeed")
    assert first == f"{seq[0]}_0" and len(w.objects) == 1
    r = w.conveyor_advance("infeed")
    assert r["arrived"] is None and r["carried_away"] == []  # the spot is still taken
    del w.objects[first]  # picked up and stacked elsewhere
    r = w.conveyor_advance("infeed")
    assert r["arrived"].startswith(seq[1]) and r["queued"] == len(seq) - 2
    w.objects[r["arrived"]].placed = True  # as if a robot had put it (back) on the belt
    r2 = w.conveyor_advance("infeed")
    assert r2["carried_away"] == [r["arrived"]] and r2["arrived"].startswith(seq[2])


def test_pallet_pattern_slots_follow_the_stack():
    w = world("mixed_cases")
    box = (0.39, 0.29, 0.25)
    empty = w.pallet_slots("pallet", box)
    assert len(empty["slots"]) == 4 and {s["layer"] for s in empty["slots"]} == {0}
    # put a box of that size in the first slot: that cell now offers layer 1
    from app.sim.scene import ObjectType

    otype = ObjectType.model_validate({"name": "tmp", "shape": {"type": "box", "half_extents": [b / 2 for b in box]}})
    s0 = empty["slots"][0]
    T = translation(*s0["pose"]["position"])
    T[2, 3] += 0.001
    w._add(otype, T)
    after = w.pallet_slots("pallet", box)
    cells = {(s["row"], s["col"]): s for s in after["slots"]}
    assert cells[(s0["row"], s0["col"])]["layer"] == 1
    assert cells[(s0["row"], s0["col"])]["pose"]["position"][2] == pytest.approx(T[2, 3] + box[2] + 0.0, abs=0.002)
    assert sum(s["layer"] == 0 for s in after["slots"]) == 3
    assert w.clear_pallet("pallet") and len(w.pallet_slots("pallet", box)["slots"]) == 4
    # the max stack height bounds the layers: 0.75 m fits 3 layers of 0.25 m, not 4
    for _layer in range(3):
        for s in w.pallet_slots("pallet", box)["slots"]:
            T = translation(*s["pose"]["position"])
            T[2, 3] += 0.001
            w._add(otype, T)
    assert w.pallet_slots("pallet", box)["slots"] == []


def test_zoned_suction_picks_two_boxes_with_two_zones():
    w = world("pallet_layers")
    tool = w.cell.tools[0]
    tops = sorted((o for o in w.free_objects() if o.meta.get("layer") == 2), key=lambda o: o.T[0, 3])
    a, b = tops[0], tops[3]  # neighbours along x in the top layer
    assert a.T[1, 3] == pytest.approx(b.T[1, 3]) and b.T[0, 3] - a.T[0, 3] == pytest.approx(0.255)
    mid = (a.T[:3, 3] + b.T[:3, 3]) / 2
    T = translation(mid[0], mid[1], a.T[2, 3] + 0.1) @ np.diag([1.0, -1, -1, 1])
    left, right = (z.output for z in tool.zones)
    assert w.would_hold(0, left, T) == [a.id]
    assert w.would_hold(0, right, T) == [b.id]


def test_scene_errors_name_the_field(tmp_path):
    bad = tmp_path / "s.yaml"
    bad.write_text("name: s\ncell: ur5_bin\nobject_types: [{name: p, shape: {type: box, half_extents: [0.1, 0.1, -1]}}]\n")
    with pytest.raises(CellError, match="object_types.0.shape"):
        load_scene(bad)
    bad.write_text("name: s\ncell: ur5_bin\nobject_types: [{name: p, shape: {type: box, half_extents: [0.1, 0.1, 0.1]}}]\n"
                   "spawns: [{kind: bin, bin: bin, objects: [{type: q, count: 1}]}]\n")
    with pytest.raises(CellError, match="unknown object type 'q'"):
        load_scene(bad)
    with pytest.raises(CellError, match="no scene named"):
        load_scene("no_such_scene")


def test_scene_for_a_cell_without_what_it_needs_or_overfull_bin_is_refused():
    s = load_scene("bin_parts")
    with pytest.raises(SpawnError, match="cell 'ur5_stations' has no bin 'bin'"):
        World(load_cell("ur5_stations"), s)
    data = s.model_dump()
    data["object_types"].append({"name": "slab", "shape": {"type": "box", "half_extents": [0.3, 0.3, 0.01]}})
    full = Scene.model_validate({**data, "spawns": [
        {"kind": "bin", "bin": "bin", "objects": [{"type": "slab", "count": 1}]}]})
    with pytest.raises(SpawnError, match="no free place"):
        World(load_cell("ur5_bin"), full, robot=shipped_robot("ur5_bin"))


def _joints_at(w, T_tcp, tool):
    from planner.ik import ik

    sols = ik(w.robot, T_tcp, tool, seed=w.joints)
    return sols[0] if sols else None


def test_jaw_pick_and_release_onto_the_tray():
    w = world("bin_mixed")
    jaw = 1
    for o in w.free_objects():
        if o.type.name != "peg":
            continue
        T = o.T @ o.type.grasps[0].pose.matrix()
        q = _joints_at(w, T, jaw)
        if q is not None:
            break
    else:
        pytest.fail("no reachable peg")
    w.joints = q
    assert w.set_output(2, True)["attached"] == [o.id]
    assert w.holding(2) and not w.holding(1)
    tray = next(x for x in w.cell.obstacles if x.name == "tray")
    top = tray.pose.position[2] + tray.shape.half_extents[2]
    above_tray = translation(*tray.pose.position[:2], top + 0.2) @ np.diag([1.0, -1, -1, 1])
    w.joints = _joints_at(w, above_tray, jaw)
    held = w.object_pose(o)
    assert held[2, 3] > top + 0.1
    r = w.set_output(2, False)
    assert r["released"] == [o.id] and not w.holding(2)
    assert o.T[:2, 3] == pytest.approx(held[:2, 3], abs=1e-9)
    assert o.T[2, 3] == pytest.approx(top + o.type.shape.length / 2 + 0.001, abs=1e-6)
    assert abs(o.T[2, 2]) == pytest.approx(1.0, abs=1e-6) and o.placed


def test_an_object_released_past_an_edge_falls_off_it():
    w = world("bin_mixed")
    tray = next(x for x in w.cell.obstacles if x.name == "tray")
    table = next(x for x in w.cell.obstacles if x.name == "table")
    tray_top = tray.pose.position[2] + tray.shape.half_extents[2]
    table_top = table.pose.position[2] + table.shape.half_extents[2]
    edge = tray.pose.position[0] + tray.shape.half_extents[0]  # the tray's +x edge
    o = next(x for x in w.free_objects() if x.type.name == "plate")
    h = o.type.shape.half_extents
    y = tray.pose.position[1]

    def released_at(x):
        return w._settle(o, translation(x, y, tray_top + 0.1))

    # centre over the tray, part of it overhanging: it stays on the tray
    T = released_at(edge - 0.01)
    assert T[2, 3] == pytest.approx(tray_top + h[2] + 0.001) and T[0, 3] == edge - 0.01
    # centre past the edge: it slides off and lies on the table, clear of the tray
    T = released_at(edge + 0.01)
    assert T[2, 3] == pytest.approx(table_top + h[2] + 0.001)
    assert T[0, 3] - h[0] >= edge
    # bridging two supports stands: a long box across the tray and a block beside it
    w.objects["block"] = type(o)(id="block", type=o.type, T=translation(edge + 0.3, y, tray_top - h[2]))
    long = o.type.model_copy(update={"shape": o.type.shape.model_copy(
        update={"half_extents": (0.25, h[1], h[2])})})
    w.objects["long"] = type(o)(id="long", type=long, T=np.eye(4))
    T = w._settle(w.objects["long"], translation(edge + 0.15, y, tray_top + 0.1))
    assert T[2, 3] == pytest.approx(tray_top + h[2] + 0.001) and T[0, 3] == edge + 0.15


def test_payload_limit_and_idle_ports():
    w = world("bin_parts")
    o = w.free_objects()[0]
    o.type = o.type.model_copy(update={"mass": 5.0})  # ur5_bin's cup holds 3 kg
    T = o.T @ o.type.grasps[0].pose.matrix()
    assert w.would_hold(0, 1, T) == []
    assert w.set_output(7, True) == {"port": 7, "value": True, "attached": [], "released": []}
    assert w.holding(7) is False


@pytest.mark.parametrize("name", SHIPPED)
def test_captures_are_what_the_planner_reads(name):
    from planner.grasps import check_perception, parse_perception

    w = world(name)
    cap = w.capture().model_dump(mode="json")
    check_perception(cap)
    parsed = parse_perception(cap)
    assert len(parsed.objects) == len(cap["objects"])


# --------------------------------------------------------------------------- scenes and cells


def test_a_scene_names_what_it_needs_not_a_cell():
    s = load_scene("bin_mixed")
    assert s.cell is None
    assert s.needs() == {"bin": ["bin"], "pallet": [], "conveyor": [], "obstacle": [],
                         "tool": ["jaw", "suction"]}
    assert s.check_cell(load_cell("ur5_dual_tool")) == []
    problems = s.check_cell(load_cell("ur5_bin"))
    assert len(problems) == 1 and "tool 'jaw'" in problems[0]
    assert load_scene("stations").needs()["obstacle"] == ["station_a"]
    assert load_scene("mixed_cases").needs()["conveyor"] == ["infeed"]


def test_default_scene_is_the_first_that_serves_the_cell():
    from app.sim import default_scene

    expected = {"ur5_bin": "bin_parts", "ur5_dual_tool": "bin_mixed", "panda_table": "tray_pegs",
                "ur10_palletizing": "mixed_cases", "ur10_depalletizing": "pallet_layers",
                "ur5_stations": "stations"}
    for cell, scene in expected.items():
        assert default_scene(load_cell(cell)).name == scene, cell


def test_a_user_cell_gets_the_scenes_it_has_the_objects_for(tmp_path):
    import yaml

    from app.sim import default_scene

    ws = tmp_path / "ws"
    data = yaml.safe_load((samples_dir() / "cells" / "ur5_bin.yaml").read_text())
    (ws / "cells").mkdir(parents=True)
    (ws / "cells" / "my_cell.yaml").write_text(yaml.safe_dump({**data, "name": "my_cell"}))
    mine = load_cell("my_cell", ws)
    assert default_scene(mine, ws).name == "bin_parts"
    # a scene that names the cell (the old `cell` field, still read) is its default
    scene = yaml.safe_load((samples_dir() / "scenes" / "bin_tangled.yaml").read_text())
    (ws / "scenes").mkdir()
    (ws / "scenes" / "my_tangle.yaml").write_text(yaml.safe_dump(
        {**scene, "name": "my_tangle", "cell": "my_cell"}))
    assert (ws / "scenes" / "my_tangle.yaml") in list_scenes(ws)
    assert default_scene(mine, ws).name == "my_tangle"
    assert default_scene(load_cell("ur5_bin"), ws).name == "bin_parts"
    # a cell without a bin has no bin scene
    nobin = Cell.model_validate({**data, "name": "no_bin", "bins": [], "devices": []})
    assert default_scene(nobin, ws) is None
    w = World(mine, load_scene("my_tangle", ws), robot=shipped_robot("ur5_bin"))
    assert w.objects
