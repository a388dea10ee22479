"""Multi-pick depalletising: the pallet is emptied, faster with one- or two-box picks."""

import pytest

from tests.samples.helpers import load_program, node, run_sample, warm_sphere_cache

SCENE = "pallet_layers"
BOXES = 27


@pytest.fixture(scope="module", autouse=True)
def _warm():
    warm_sphere_cache(SCENE)


def _check_emptied(o) -> float:
    """Assert the pallet was emptied onto the belt; returns boxes per hour of robot time."""
    assert o.result["status"] == "finished", o.result["error"]
    w = o.world
    assert w.pallet_objects("pallet") == []
    assert o.result["variables"]["boxes"] == BOXES
    assert w.carried_away["outfeed"] + len(w.on_conveyor("outfeed")) == BOXES
    # the zones switched on were exactly the ones holding a box
    for port, value, attached, _ in o.outputs:
        if value:
            assert len(attached) == 1, (port, attached)
    return BOXES / o.result["robot"]["motion_s"] * 3600


@pytest.mark.parametrize("preplan", [False, True], ids=["no_preplan", "preplan"])
def test_pallet_is_emptied_with_multi_picks(pool, preplan):
    o = run_sample("multi_pick_depalletizing", preplan=preplan, scene=SCENE, pool=pool)
    bph = _check_emptied(o)
    picks = o.result["variables"]["picks"]
    doubles = sum(1 for _, steps in o.plans for n, s in steps
                  if n == "pick" and len(s.objects) == 2)
    assert doubles >= 1 and picks == BOXES - doubles
    print(f"\nmulti-pick depalletising ({'pre-planning' if preplan else 'no pre-planning'}): "
          f"{BOXES} boxes in {picks} picks ({doubles} double), {bph:.0f} boxes/h of robot time")


def test_multi_picks_beat_single_picks(pool):
    multi = run_sample("multi_pick_depalletizing", preplan=False, scene=SCENE, pool=pool)
    prog = load_program("multi_pick_depalletizing")
    node(prog, "unload", "pick")["params"]["filters"]["max_objects"] = 1
    single = run_sample(prog, preplan=False, scene=SCENE, pool=pool)
    m, s = _check_emptied(multi), _check_emptied(single)
    assert single.result["variables"]["picks"] == BOXES
    print(f"\nboxes per hour: multi-pick {m:.0f}, single picks {s:.0f} ({m / s:.2f}×)")
    assert m > 1.2 * s
