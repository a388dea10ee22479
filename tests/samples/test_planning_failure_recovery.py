"""Recovery from planning failure: shake the bin, look again, retry; arrange the parts."""

import numpy as np
import pytest

from app.sim import load_scene
from tests.samples.helpers import load_program, node, run_sample, warm_sphere_cache

SCENE = "bin_tangled"
PARTS = 14


@pytest.fixture(scope="module", autouse=True)
def _warm():
    warm_sphere_cache(SCENE)


def _grid(program) -> list[np.ndarray]:
    """The tray places of the program, in counter order."""
    r = next(r for r in program["routines"] if r["name"] == "pick_and_arrange")
    slots = sorted((n for n in r["nodes"] if n["type"] == "MoveToObjectPose"),
                   key=lambda n: int(n["id"].rsplit("_", 1)[1]))
    return [np.array(n["params"]["target"]["part_a"]["position"]) for n in slots]


@pytest.mark.parametrize("preplan", [False, True], ids=["no_preplan", "preplan"])
def test_shaking_frees_the_leaning_parts_and_all_are_arranged(pool, preplan):
    o = run_sample("planning_failure_recovery", preplan=preplan, scene=SCENE, pool=pool)
    assert o.result["status"] == "finished", o.result["error"]
    v = o.result["variables"]
    assert v["placed"] == PARTS
    # the planner failed on the leaning parts, and the program shook the bin
    failures = [p for p in o.result["plans"] if p["result"] != "ok"]
    assert failures and v["shakes_total"] >= 1
    shaken = [e for e in o.events_of("node_left") if e["node"] == "shake"]
    assert len(shaken) == v["shakes_total"] and all(e["port"] == "ok" for e in shaken)
    # every part lies flat in its own place of the grid, in counter order
    grid = _grid(load_program("planning_failure_recovery"))
    parts = [x for x in o.world.snapshot()["objects"] if x["placed"]]
    assert len(parts) == PARTS
    used = set()
    for x in parts:
        p = np.array(x["pose"]["position"])
        k = int(np.argmin([np.linalg.norm(p[:2] - g[:2]) for g in grid]))
        assert np.linalg.norm(p[:2] - grid[k][:2]) < 0.01, (x["id"], p)
        used.add(k)
    assert used == set(range(PARTS))
    print(f"\nfailure recovery ({'pre-planning' if preplan else 'no pre-planning'}): "
          f"{PARTS} parts arranged, {len(failures)} planning failures, "
          f"{v['shakes_total']} shakes")


def test_default_scene_of_the_cell_is_arranged_too(pool):
    """Without a scene the run uses the cell's first one (twenty parts of two kinds)."""
    o = run_sample("planning_failure_recovery", preplan=False, pool=pool)
    assert o.result["status"] == "finished", o.result["error"]
    parts = [x for x in o.world.snapshot()["objects"] if x["placed"]]
    assert o.result["variables"]["placed"] == len(parts) == len(o.world.objects)
    assert {x["type"] for x in parts} == {"part_a", "part_b"}
    assert o.world.interpenetrations() == []


def test_stops_with_a_clear_reason_after_the_retry_limit(pool):
    prog = load_program("planning_failure_recovery")
    prog["variables"]["max_shakes"] = 0  # no shaking allowed: the leaning parts stay
    o = run_sample(prog, preplan=True, scene=SCENE, pool=pool)
    assert o.result["status"] == "failed"
    err = o.result["error"]
    assert err["node"] == "give_up" and "max_shakes" in err["message"]
    assert node(prog, "main", "give_up")["params"]["message"] in err["message"]
    assert 0 < o.result["variables"]["placed"] < PARTS
    # nothing could pick the leaning parts; they (and maybe parts next to them) are left
    leaning = [x for x in o.world.free_objects() if x.meta.get("leaning")]
    assert len(leaning) == load_scene(SCENE).spawns[0].leaning
    in_bin = [x for x in o.world.free_objects() if not x.placed]
    assert len(in_bin) == PARTS - o.result["variables"]["placed"]
    assert not [e for e in o.events_of("node_entered") if e["node"] == "shake"]
