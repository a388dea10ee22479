"""What validation campaigns found in the shipped bin_picking, each handled by the program.

- a camera error used to end the run (`cap` left by an unwired `error`): it now takes the
  retry path (count the failure, shake the bin, capture again);
- one image that missed the last parts used to end the program with parts left: an empty
  image is now looked at once more before the bin counts as empty;
- more parts than the tray's 20 slots used to be placed on top of placed ones: the program
  now stops placing when the tray is full.
"""

from __future__ import annotations

from helpers import run_sample

from app.sim import load_scene


def test_a_camera_error_takes_the_retry_path_and_every_part_is_placed(pool):
    o = run_sample("bin_picking", preplan=True, pool=pool,
                   faults=[{"node": "cap", "kind": "error"}])
    assert o.result["status"] == "finished", o.result["error"]
    assert o.result["faults"][0]["fired"] == 1
    taken = {(t["node"], t["port"]) for t in o.result["exception_paths"]["taken"]}
    assert ("cap", "error") in taken
    parts = o.world.snapshot()["objects"]
    assert o.result["objects"]["placed"] == len(parts) == 20


def test_an_empty_image_is_looked_at_again_before_the_bin_counts_as_empty(pool):
    scene = load_scene("bin_parts").model_copy(update={"miss_probability": 1.0})
    o = run_sample("bin_picking", preplan=False, scene=scene, pool=pool)
    assert o.result["status"] == "finished", o.result["error"]
    captures = [e for e in o.events_of("node_entered") if e["node"] == "cap"]
    assert len(captures) == 2 and o.result["variables"]["empty_looks"] == 2
    assert o.result["objects"]["placed"] == 0


def test_a_full_tray_ends_the_program_instead_of_stacking_parts(pool):
    base = load_scene("bin_parts")
    spawn = base.spawns[0]
    more = spawn.model_copy(update={"objects": [c.model_copy(update={"count": 14})
                                                for c in spawn.objects]})
    scene = base.model_copy(update={"spawns": [more]})
    o = run_sample("bin_picking", preplan=True, scene=scene, pool=pool)
    assert o.result["status"] == "finished", o.result["error"]
    assert o.result["objects"]["placed"] == 20 and o.result["variables"]["picked"] == 20
    logs = [e["message"] for e in o.events_of("log")]
    assert any("the tray is full: 20 parts placed" in m for m in logs), logs
