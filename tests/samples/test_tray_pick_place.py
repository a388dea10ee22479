"""tray_pick_place (the template *Pick and place on a tray*): one part after another from the
bin onto the next free slot of the tray pattern (4 rows of 5) — no counter, no expression — until
the bin is empty, with and without pre-planning."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import run_sample

from planner.cell import load_cell


@pytest.mark.parametrize("preplan", [True, False], ids=["preplan", "no-preplan"])
def test_every_part_lies_in_its_own_slot_of_the_tray(pool, preplan):
    o = run_sample("tray_pick_place", preplan=preplan, pool=pool)
    assert o.result["status"] == "finished", o.result["error"]
    state = o.result["variables"]["tray_state"]
    parts = o.world.snapshot()["objects"]
    assert o.result["objects"]["placed"] == len(parts) == 20
    assert sorted(t["slot"] for t in state["taken"]) == list(range(1, 21))
    assert state["free"] == 0
    T_tray = load_cell("ur5_bin").frames()["tray"].matrix()
    where = {p["id"]: np.asarray(p["pose"]["position"]) for p in parts}
    for t in state["taken"]:
        (oid,) = t["objects"]
        slot = np.asarray(t["pose"]["position"])
        assert np.linalg.norm(where[oid][:2] - slot[:2]) < 0.01, (oid, where[oid], slot)
        z = (np.linalg.inv(T_tray) @ np.append(where[oid], 1.0))[2]
        assert 0.05 < z < 0.08, (oid, z)  # on the tray's top, not above it
    print(f"\ntray_pick_place ({'pre-planning' if preplan else 'no pre-planning'}): "
          f"{len(state['taken'])} parts in slots {[t['slot'] for t in state['taken']]}")
