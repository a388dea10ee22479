"""Pallet packing: in bounds, no overlap, support of at least 70 %, below the max height."""

import math
import random

import numpy as np
import pytest

from planner import pallet as P
from planner.cell import load_cell


@pytest.fixture()
def empty():
    return P.new_state(load_cell("ur10_palletizing").pallets[0])


def _pack(state, boxes):
    placed = 0
    for i, d in enumerate(boxes):
        slots = P.candidate_slots(state, d)
        if slots:
            state = P.place_box(state, slots[0], f"b{i}", "case")
            placed += 1
    return state, placed


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_mixed_cases_pack_validly(empty, seed):
    rnd = random.Random(seed)
    sizes = [(0.3, 0.2, 0.15), (0.4, 0.3, 0.2), (0.2, 0.2, 0.1), (0.25, 0.15, 0.12)]
    state, placed = _pack(empty, [rnd.choice(sizes) for _ in range(40)])
    assert placed >= 10
    assert P.violations(state) == []
    lx, ly = state["size"]
    for b in state["boxes"]:
        c, d = np.array(b["center"]), np.array(b["dimensions"])
        assert np.all(c[:2] - d[:2] / 2 >= [-lx / 2 - 1e-9, -ly / 2 - 1e-9])
        assert np.all(c[:2] + d[:2] / 2 <= [lx / 2 + 1e-9, ly / 2 + 1e-9])
        assert c[2] + d[2] / 2 <= state["max_height"] + 1e-9
    assert P.utilisation(state) > 0.6


def test_identical_cases_fill_the_first_layer_before_stacking(empty):
    state, placed = _pack(empty, [(0.2, 0.15, 0.1)] * 16)
    assert placed == 16
    zs = sorted(b["center"][2] for b in state["boxes"])
    # 0.8 x 0.6 holds exactly 16 such cases in one layer
    assert all(abs(z - 0.05) < 1e-9 for z in zs)
    assert P.utilisation(state) == pytest.approx(1.0)
    # the 17th goes on top, fully supported
    s = P.candidate_slots(state, (0.2, 0.15, 0.1))[0]
    assert s.corner[2] == pytest.approx(0.1) and s.support == pytest.approx(1.0)


def test_rotation_by_90_degrees_when_only_that_fits():
    state = {"pallet": "p", "size": [0.3, 0.6], "max_height": 1.0, "boxes": [],
             "pattern": "extreme_points"}
    slots = P.candidate_slots(state, (0.5, 0.25, 0.1))
    assert slots and all(s.yaw == pytest.approx(math.pi / 2) for s in slots)
    assert slots[0].dimensions == (0.25, 0.5, 0.1)
    assert P.candidate_slots(state, (0.5, 0.25, 0.1), allow_rotation=False) == []


def test_support_below_70_percent_is_refused():
    state = {"pallet": "p", "size": [1.0, 1.0], "max_height": 2.0, "pattern": "extreme_points",
             "boxes": [{"id": "a", "dimensions": [0.2, 1.0, 0.3], "center": [-0.4, 0.0, 0.15]}]}
    state["free_slots"] = P._extreme_points(state)
    for s in P.candidate_slots(state, (0.4, 1.0, 0.1)):
        # the 0.4-wide box cannot rest on top of the 0.2-wide one (50 % support)
        assert s.corner[2] == pytest.approx(0.0)


def test_max_height_is_respected():
    state = {"pallet": "p", "size": [0.4, 0.4], "max_height": 0.25, "boxes": [],
             "pattern": "extreme_points"}
    state, placed = _pack(state, [(0.4, 0.4, 0.1)] * 5)
    assert placed == 2
    assert P.candidate_slots(state, (0.4, 0.4, 0.1)) == []


def test_world_pose_of_a_slot(empty):
    s = P.candidate_slots(empty, (0.2, 0.1, 0.1))[0]
    T = P.slot_world_pose(empty, s)
    # first slot: bottom-left-back corner of the pallet, box centre half a box up
    np.testing.assert_allclose(T[:3, 3], [0.0 - 0.4 + 0.1, 0.8 - 0.3 + 0.05, -0.46 + 0.05],
                               atol=1e-9)
    j = s.to_json(empty)
    assert j["pallet"] == "pallet" and j["pose"]["position"] == pytest.approx(T[:3, 3].tolist())


def test_fixed_pattern_slots_in_order():
    pattern = {"type": "fixed", "slots": [
        {"center": [-0.2, 0.0, 0.05], "yaw": 0.0},
        {"center": [0.2, 0.0, 0.05], "yaw": 0.0},
    ]}
    state = {"pallet": "p", "size": [0.8, 0.6], "max_height": 1.0, "boxes": [],
             "pattern": pattern}
    s = P.candidate_slots(state, (0.3, 0.2, 0.1))
    assert [x.center for x in s] == [pytest.approx((-0.2, 0.0, 0.05)),
                                     pytest.approx((0.2, 0, 0.05))]
    state = P.place_box(state, s[0], "b0")
    assert [x.center for x in P.candidate_slots(state, (0.3, 0.2, 0.1))] == [
        pytest.approx((0.2, 0.0, 0.05))]


def test_bad_states_name_the_field():
    with pytest.raises(P.PalletError, match="size"):
        P.check_state({"size": [0.0, 1.0], "max_height": 1.0, "boxes": []})
    with pytest.raises(P.PalletError, match=r"boxes\.0\.center"):
        P.check_state({"size": [1.0, 1.0], "max_height": 1.0,
                       "boxes": [{"dimensions": [1, 1, 1]}]})
    with pytest.raises(P.PalletError, match="pattern"):
        P.check_state({"size": [1.0, 1.0], "max_height": 1.0, "boxes": [], "pattern": "zigzag"})
