"""Mixed-case palletising: every case on the pallet, none overlapping, each supported, dense."""

import pytest

from app.sim import load_scene
from tests.samples.helpers import pallet_report, run_sample, warm_sphere_cache

SCENE = "mixed_cases"


@pytest.fixture(scope="module", autouse=True)
def _warm():
    warm_sphere_cache(SCENE)


@pytest.mark.parametrize("preplan", [False, True], ids=["no_preplan", "preplan"])
def test_every_case_is_stacked_densely_and_supported(pool, preplan):
    o = run_sample("mixed_case_palletizing", preplan=preplan, scene=SCENE, pool=pool)
    assert o.result["status"] == "finished", o.result["error"]
    arrived = sum(len(s.sequence) * s.repeat for s in load_scene(SCENE).spawns)
    sizes = {tuple(t.dimensions()) for t in load_scene(SCENE).object_types}
    assert len(sizes) >= 3
    assert o.result["variables"]["cases"] == arrived
    rep = pallet_report(o.world)
    assert len(rep["boxes"]) == arrived  # every case ended on the pallet…
    assert not o.world.conveyor_queue["infeed"] and o.world.at_pick_spot("infeed") is None
    assert rep["overlaps"] == []  # …none inside another…
    assert min(rep["support"].values()) >= 0.7  # …each on the pallet or on ≥ 70 % boxes
    print(f"\nmixed-case palletising ({'pre-planning' if preplan else 'no pre-planning'}): "
          f"{len(rep['boxes'])} cases, stack {rep['height']:.3f} m, volume use "
          f"{rep['bounding_utilisation']:.1%} of the stack's bounding box, "
          f"{rep['utilisation']:.1%} of pallet × height")
    assert rep["bounding_utilisation"] >= 0.75
    # the world and the program agree on where the cases went
    placed = {p["id"] for p in o.world.snapshot()["objects"] if p["placed"]}
    assert placed == set(rep["boxes"])
