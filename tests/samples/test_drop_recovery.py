"""The paper's recovery pattern: a part dropped after the pick is picked again.

The shipped ``bin_picking`` checks, after the lift, that the suction still holds
(``DetectObjectFalling``); when it does not, it switches the suction off and leaves its
plan-routine through ``dropped``, and the main routine captures again. That path used to be
dead: the dropped part stayed in ``picked_objects`` (built-in, read-only), so the retry's
plan found "no grasp candidates" (``already_holding: 1``). Here the simulated suction
loses parts on the lift (``slip_probability``), and every part still ends on the tray.
"""

from __future__ import annotations

import pytest
from helpers import run_sample

from app.sim import load_scene


@pytest.fixture(params=[True, False], ids=["preplan", "no-preplan"])
def preplan(request):
    return request.param


def test_bin_picking_picks_a_dropped_part_again_and_places_every_part(pool, preplan):
    scene = load_scene("bin_parts").model_copy(update={"slip_probability": 0.25})
    o = run_sample("bin_picking", preplan=preplan, scene=scene, pool=pool)
    assert o.result["status"] == "finished", o.result["error"]
    dropped = [e for e in o.events_of("node_left") if e["node"] == "pick"
               and e["port"] == "dropped"]
    assert dropped, "no part slipped: the check proves nothing"
    parts = o.world.snapshot()["objects"]
    on_tray = [x for x in parts if x["placed"]]
    assert len(on_tray) == len(parts) == o.result["variables"]["picked"]
    assert o.result["objects"]["placed"] == len(parts)
    # no plan failed for a part believed held (the program's own retries may shake the bin
    # for a part that fell against a wall)
    for p in o.result["plans"]:
        why = str(p.get("failure") or "")
        assert "already_holding" not in why and "duplicate object id" not in why, why
    print(f"\ndrop recovery ({'pre-planning' if preplan else 'no pre-planning'}): "
          f"{len(dropped)} drops, {len(on_tray)} parts placed")


def test_a_drop_empties_what_the_program_believes_the_tool_holds(pool):
    scene = load_scene("bin_parts").model_copy(update={"slip_probability": 1.0})
    o = run_sample("bin_picking", preplan=False, scene=scene, pool=pool, max_steps=60)
    held = [e for e in o.events_of("variable_changed") if e["name"] == "picked_objects"]
    # picked on the grasp, emptied on the drop: never a part still believed held
    assert [len(e["value"]) for e in held[:2]] == [1, 0], held[:2]
    assert o.result["objects"]["placed"] == 0  # every part slips: none reaches the tray
