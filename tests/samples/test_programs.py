"""Every sample opens without diagnostics, and its cell and scene fit together."""

import json

import numpy as np
import pytest

from app.sim import load_scene
from app.sim.world import World
from interpreter.compiler import compile_program
from planner.cell import load_cell
from planner.collision import CollisionWorld
from tests.samples.helpers import load_program

SAMPLES = {
    "mixed_case_palletizing": "mixed_cases",
    "multi_pick_depalletizing": "pallet_layers",
    "planning_failure_recovery": "bin_tangled",
    "dual_use_gripper": "bin_mixed",
    "motion_planning_stations": "stations",
}


@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_sample_compiles_without_any_diagnostic(name):
    prog = load_program(name)
    res = compile_program(prog)
    assert res.ok and res.diagnostics == [], [str(d) for d in res.diagnostics]
    assert any(r["kind"] == "plan" for r in prog["routines"])
    # saved the way the editor saves: positions on every node, round trip unchanged
    assert all("position" in n for r in prog["routines"] for n in r["nodes"])
    assert json.loads(json.dumps(prog)) == prog


@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_scene_fits_the_cell_and_home_is_free(name, shipped_robot):
    prog = load_program(name)
    cell = load_cell(prog["cell"])
    scene = load_scene(SAMPLES[name])
    assert scene.check_cell(cell) == []
    robot = shipped_robot(prog["cell"])  # the session's (tests/conftest.py)
    world = World(cell, scene, robot=robot)
    assert world.interpenetrations() == []
    # the robot starts where it may be: home collides with nothing (spheres and meshes)
    cw = CollisionWorld(robot)
    assert cw.config_free(np.asarray(robot.home)), cw.collisions(np.asarray(robot.home))
    assert not cw.mesh_model().in_collision(np.asarray(robot.home))


def test_conveyor_advance_is_predicted_by_the_shadow():
    """What the belt carries away leaves placed_objects when simulated, as when executed."""
    from interpreter.nodes.services import predict_gone
    from interpreter.variables import AVAILABLE_UPON_EXECUTION, static_env

    cell = load_cell("ur10_depalletizing")
    belt = cell.conveyors[0].pose.position
    on = {"id": "a", "pose": {"position": [belt[0], belt[1], belt[2] + 0.1]}}
    off = {"id": "b", "pose": {"position": [0.85, 0.0, 0.0]}}
    v = {"static_env": static_env(cell), "placed_objects": [on, off]}
    predict_gone("conveyor", "status", v)
    assert v["placed_objects"] == [on, off]
    predict_gone("conveyor", "advance", v)
    assert v["placed_objects"] == [off]
    v = {"static_env": static_env(load_cell("ur10_palletizing")), "placed_objects": [off]}
    predict_gone("pallet_pattern", "reset", v)
    assert v["placed_objects"] is AVAILABLE_UPON_EXECUTION
