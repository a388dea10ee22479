"""Geometric motion planner: transfers over the screen, checked on the meshes, shortcut."""

import inspect

import numpy as np
import pytest

from planner.collision import CollisionWorld, _densify
from planner.geometry import inverse
from planner.motion import path_length
from planner.solve import Planner
from tests.samples.helpers import run_sample, warm_sphere_cache

SCENE = "stations"
BLOCKS = 4
#: Joint step between the configurations the independent check looks at, radians.
FINE = 0.005
#: TCP travel over which a carried block may touch the station it leaves or is put on, m:
#: the planner's contact window (``Planner(contact_distance=…)``, 0.1 m by default). The
#: check below measures the straight distance to the path's start or end, never more
#: than the travel, so it is at least as strict as the planner's rule.
CONTACT = inspect.signature(Planner.__init__).parameters["contact_distance"].default


@pytest.fixture(scope="module", autouse=True)
def _warm():
    warm_sphere_cache(SCENE)


def _positions(traj: dict) -> np.ndarray:
    return np.array([p["positions"] for p in traj["points"]], dtype=float)


@pytest.mark.parametrize("preplan", [False, True], ids=["no_preplan", "preplan"])
def test_transfers_are_collision_free_on_the_meshes_and_shortcut(pool, preplan, shipped_robot):
    o = run_sample("motion_planning_stations", preplan=preplan, scene=SCENE, pool=pool)
    assert o.result["status"] == "finished", o.result["error"]
    assert o.result["variables"]["moved"] == BLOCKS
    world = o.world
    robot = shipped_robot(world.cell.name)
    station_b = next(ob for ob in world.cell.obstacles if ob.name == "station_b")
    Tb_inv = inverse(station_b.pose.matrix())
    on_b = [x for x in world.free_objects()
            if np.all(np.abs((Tb_inv @ np.append(x.T[:3, 3], 1))[:2]) < 0.12)]
    assert len(on_b) == BLOCKS

    # the independent fine check: coal on the robot's meshes, the tool and (while one is
    # carried) the block, against the cell's static geometry, every FINE rad
    block = world.scene.object_type("block")
    grasp = block.grasps[0].pose.matrix()
    empty = CollisionWorld(robot).mesh_model()
    carry_world = CollisionWorld(robot)
    carry_world.attach({"id": "block", "shape": block.shape.model_dump(mode="json")}, 0,
                       inverse(grasp))
    carrying = carry_world.mesh_model()
    carried = {"lift"} | {f"slot_{k}" for k in range(BLOCKS)}
    assert len(o.executed) == 4 * BLOCKS
    contacts = 0
    for ex in o.executed:
        model = carrying if ex["node"] in carried else empty
        Q, _ = _densify(_positions(ex["trajectory"]), FINE)
        tcp = np.array([robot.fk_tcp(q, 0)[:3, 3] for q in Q])
        from_start = np.linalg.norm(tcp - tcp[0], axis=1)
        to_end = np.linalg.norm(tcp - tcp[-1], axis=1)
        for q, d0, d1 in zip(Q, from_start, to_end, strict=True):
            for pair in model.colliding_pairs(q):
                # the planner's contact windows: the carried block may still touch station A
                # over the first CONTACT of the lift and touch station B over the last
                # CONTACT of the put-down; anything else is a collision
                ok = (pair == ("block", "station_a") and d0 <= CONTACT) or (
                    pair == ("block", "station_b") and d1 <= CONTACT)
                assert ok, (ex["node"], pair, round(float(d0), 3), round(float(d1), 3))
                contacts += 1

    # a straight joint line would hit the screen; the planned ones went round it, and
    # shortcutting made every sampled path shorter
    steps = [s for _, st in o.plans for n, s in st if n.startswith("slot_")]
    assert len(steps) == BLOCKS
    sampled = [s for s in steps if s.motion.get("method") == "rrtconnect"]
    assert sampled, [s.motion for s in steps]
    static = CollisionWorld(robot)
    gains = []
    for s in sampled:
        q = _positions(s.trajectory.to_wire())
        assert not static.segment_free(q[0], q[-1], 0.02)  # the joint line is blocked
        before, after = s.motion["length_before"], s.motion["length_after"]
        assert after < before
        assert path_length(q) == pytest.approx(after, rel=0.05, abs=1e-3)
        gains.append(1 - after / before)
    print(f"\nstations ({'pre-planning' if preplan else 'no pre-planning'}): "
          f"{len(sampled)}/{len(steps)} transfers sampled (RRTConnect); shortcutting cut the "
          f"path by {np.mean(gains):.0%} on average; "
          f"{len(o.executed)} trajectories checked on the meshes every {FINE} rad "
          f"({contacts} configurations with the block touching a station within "
          f"{CONTACT * 100:.0f} cm of its pick or place)")
