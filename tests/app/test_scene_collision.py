"""A plan-routine whose target is in collision: the plan failure carries the configuration and
the colliding pairs, and the 3D view draws the robot there as a red ghost with what it hits;
the next run clears it."""

from __future__ import annotations

import pytest

from tests.app.test_api_runs import wait_end
from tests.interpreter.progs import P, R
from tests.interpreter.test_failure_places import INTO_TABLE, unwired_main


def moving_to(joints: list[float]) -> dict:
    plan = R("plan", ["e:PlanRoutineEntry", ("d", "MoveJoint", {"target": joints}),
                      "x:RoutineExit"], ["e.next>d", "d.next>x"], kind="plan")
    return P(unwired_main(), plan)


def run(scene_client, program: dict) -> dict:
    r = scene_client.post("/api/runs", json={"program": program, "speed": 0})
    assert r.status_code == 201, r.text
    info = wait_end(scene_client, r.json()["run_id"])
    scene_client.app.state.scene.flush()
    return info


def test_a_target_in_collision_is_shown_in_3d(scene_client):
    info = run(scene_client, moving_to(INTO_TABLE))
    assert info["result"]["status"] == "failed"
    events = scene_client.get(f"/api/runs/{info['run_id']}/events?after=0&limit=1000").json()
    [failed] = [e for e in events if e["type"] == "planning_finished"]
    coll = failed["failure"]["collision"]
    assert coll["joints"] == pytest.approx(INTO_TABLE)
    assert {"body": "upper_arm_link", "other": "table"} in coll["pairs"]
    shown = scene_client.get("/api/scene/shown").json()
    assert shown["collision"]["joints"] == pytest.approx(INTO_TABLE)
    assert any(p["other"] == "table" for p in shown["collision"]["pairs"])
    # a run that plans clears it
    info = run(scene_client, moving_to([0.0, -1.57, 1.57, -1.57, -1.57, 0.3]))
    assert info["result"]["status"] == "finished", info["result"]["error"]
    assert scene_client.get("/api/scene/shown").json()["collision"] is None
