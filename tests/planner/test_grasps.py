"""Grasp candidates: objects × grasps × symmetries × tools, filters, ordering, multi-pick groups."""

import copy
import math

import numpy as np
import pytest

from planner.cell import load_cell
from planner.geometry import Pose, inverse, rot_z
from planner.grasps import (
    PerceptionError,
    generate_candidates,
    synthetic_bin_perception,
)


@pytest.fixture(scope="module")
def bin_cell():
    return load_cell("ur5_bin")


def _box(oid, typ, pos, half, yaw=0.0, grasps=None, mass=1.0):
    T = np.eye(4)
    T[:3, 3] = pos
    T = T @ rot_z(yaw)
    down = {"position": [0, 0, half[2]], "orientation": [0.0, 1.0, 0.0, 0.0]}
    return {
        "id": oid, "type": typ, "dimensions": [2 * h for h in half],
        "shape": {"type": "box", "half_extents": list(half)},
        "pose": Pose.from_matrix(T).model_dump(mode="json"),
        "symmetry": {"axis": "z", "order": 2}, "mass": mass,
        "grasps": grasps if grasps is not None else [{"id": "top", "tool": "zoned_suction",
                                                      "pose": down, "symmetry": 2}],
        "meta": {},
    }


def test_all_candidates_of_a_bin(bin_cell):
    p = synthetic_bin_perception(bin_cell, 20, 16)
    cands, counts = generate_candidates(p, bin_cell.tools)
    assert len(cands) == 20 * 16 and counts.filtered == {}
    # the TCP of a candidate is the grasp pose composed with the object pose
    c = cands[0]
    o = c.objects[0]
    g = next(g for g in o["grasps"] if g["id"] == c.grasp)
    T = Pose.model_validate(o["pose"]).matrix() @ Pose.model_validate(g["pose"]).matrix()
    np.testing.assert_allclose(c.T_world_tcp, T, atol=1e-9)
    np.testing.assert_allclose(c.T_world_tcp @ c.T_tcp_obj[0],
                               Pose.model_validate(o["pose"]).matrix(), atol=1e-9)
    assert c.outputs == [1]


def test_ordering_top_most_then_vertical(bin_cell):
    p = synthetic_bin_perception(bin_cell, 6, 16)
    # lift one object by 5 cm: all its candidates come before the others' vertical ones
    p["objects"][3]["pose"]["position"][2] += 0.05
    cands, _ = generate_candidates(p, bin_cell.tools)
    assert cands[0].ids == [p["objects"][3]["id"]]
    first = [c for c in cands if c.ids == cands[0].ids]
    # among one object's grasps, a straight-down approach scores above a tilted one
    assert -first[0].T_world_tcp[2, 2] == pytest.approx(1.0)
    assert -first[-1].T_world_tcp[2, 2] < 0.99
    scores = [c.score for c in cands]
    assert scores == sorted(scores, reverse=True)


def test_filters_types_tool_tilt(bin_cell):
    p = synthetic_bin_perception(bin_cell, 10, 16)
    cands, counts = generate_candidates(p, bin_cell.tools, types=["part_a"])
    assert {c.objects[0]["type"] for c in cands} == {"part_a"}
    assert counts.filtered["type_filter"] == 5
    cands, counts = generate_candidates(p, bin_cell.tools, max_tilt=0.1)
    assert len(cands) == 10 * 8 and counts.filtered["tilt"] == 10 * 8
    with pytest.raises(PerceptionError, match="jaw"):
        generate_candidates(p, bin_cell.tools, tool="jaw")


def test_grasp_symmetry_and_tools():
    cell = load_cell("ur5_dual_tool")
    o = _box("a", "part", (0.5, 0.0, 0.02), (0.02, 0.02, 0.02), grasps=[
        {"id": "top", "pose": {"position": [0, 0, 0.02], "orientation": [0, 1, 0, 0]},
         "symmetry": 4},
        {"id": "jaw", "tool": "jaw", "pose": {"position": [0, 0, 0.0],
                                              "orientation": [0, 1, 0, 0]}, "symmetry": 2},
    ])
    p = {"frame": "world", "timestamp": 0.0, "objects": [o]}
    cands, _ = generate_candidates(p, cell.tools)
    # "top" has no tool: both tools × 4 symmetries; "jaw": 1 tool × 2
    assert len(cands) == 2 * 4 + 2
    tops = [c for c in cands if c.grasp == "top" and c.tool == 0]
    assert sorted(c.symmetry for c in tops) == [0, 1, 2, 3]
    R0 = next(c for c in tops if c.symmetry == 0).T_world_tcp
    R1 = next(c for c in tops if c.symmetry == 1).T_world_tcp
    np.testing.assert_allclose(inverse(R0) @ R1, rot_z(math.pi / 2), atol=1e-9)
    only_jaw, counts = generate_candidates(p, cell.tools, tool="jaw")
    assert {c.tool for c in only_jaw} == {1} and counts.filtered["tool_filter"] == 4


def test_payload_filter(bin_cell):
    p = synthetic_bin_perception(bin_cell, 2, 4)
    p["objects"][0]["mass"] = 50.0
    cands, counts = generate_candidates(p, bin_cell.tools)
    assert {c.ids[0] for c in cands} == {p["objects"][1]["id"]}
    assert counts.filtered["payload"] == 4


def test_multi_pick_adjacent_level_boxes_under_zones():
    cell = load_cell("ur10_depalletizing")
    half = (0.12, 0.12, 0.1)
    objs = [
        _box("box_0", "case", (0.72, 0.0, -0.22), half),
        _box("box_1", "case", (0.965, 0.0, -0.22), half),  # 1 cm gap to box_0
        _box("box_2", "case", (0.72, 0.3, -0.17), half),   # 5 cm higher: not level
    ]
    p = {"frame": "world", "timestamp": 0.0, "objects": objs}
    cands, _ = generate_candidates(p, cell.tools, min_objects=1, max_objects=2)
    multi = [c for c in cands if len(c.objects) == 2]
    assert multi and cands[0] is multi[0]  # groups first
    assert {tuple(sorted(c.ids)) for c in multi} == {("box_0", "box_1")}
    tool = cell.tools[0]
    for c in multi:
        assert c.outputs == [1, 2] and c.zones == ["left", "right"]
        assert -c.T_world_tcp[2, 2] == pytest.approx(1.0)
        for T_to in c.T_tcp_obj:
            # every box centre is under its own zone and its top face touches the TCP
            x, y = T_to[:2, 3]
            zone = tool.zones[0] if x < 0 else tool.zones[1]
            assert abs(x - zone.offset[0]) <= zone.size[0] / 2
            assert abs(y - zone.offset[1]) <= zone.size[1] / 2
            assert T_to[2, 3] == pytest.approx(half[2])
    assert {c.symmetry for c in multi} == {0, 1}
    # single picks with the zoned tool switch only the zones over the box
    singles = [c for c in cands if len(c.objects) == 1]
    assert singles and all(set(c.outputs) <= {1, 2} for c in singles)
    only_two, _ = generate_candidates(p, cell.tools, min_objects=2, max_objects=2)
    assert all(len(c.objects) == 2 for c in only_two) and only_two


def test_multi_pick_needs_aligned_boxes():
    cell = load_cell("ur10_depalletizing")
    half = (0.12, 0.12, 0.1)
    objs = [_box("box_0", "case", (0.72, 0.0, -0.22), half),
            _box("box_1", "case", (0.965, 0.0, -0.22), half, yaw=0.4)]
    cands, _ = generate_candidates({"frame": "world", "objects": objs}, cell.tools,
                                   max_objects=2)
    assert all(len(c.objects) == 1 for c in cands)


def test_multi_pick_needs_boxes_close_enough():
    cell = load_cell("ur10_depalletizing")
    half = (0.12, 0.12, 0.1)
    objs = [_box("box_0", "case", (0.7, 0.0, -0.22), half),
            _box("box_1", "case", (1.2, 0.0, -0.22), half)]
    cands, _ = generate_candidates({"frame": "world", "objects": objs}, cell.tools,
                                   max_objects=2)
    assert all(len(c.objects) == 1 for c in cands)


def test_malformed_perception_names_the_field(bin_cell):
    p = synthetic_bin_perception(bin_cell, 3, 2)
    bad = copy.deepcopy(p)
    bad["objects"][1]["grasps"][1]["pose"]["orientation"] = [2.0, 0, 0, 0]
    where = r"camera_perception\.objects\[1\]\.grasps\[1\]\.pose"
    with pytest.raises(PerceptionError, match=where):
        generate_candidates(bad, bin_cell.tools, where="camera_perception")
    bad = copy.deepcopy(p)
    del bad["objects"][2]["shape"]
    with pytest.raises(PerceptionError, match=r"objects\[2\]: missing 'shape'"):
        generate_candidates(bad, bin_cell.tools)
    bad = copy.deepcopy(p)
    bad["objects"][0]["id"] = bad["objects"][1]["id"]
    with pytest.raises(PerceptionError, match="duplicate"):
        generate_candidates(bad, bin_cell.tools)
