"""Teach, reachability and the 3D view's state, through the API (no browser).

* teach reads the robot where it is (home when no run goes), and an object target takes the
  object's pose — the TCP with the grasp undone — not the tool's orientation;
* reachability is the IK answer of the cell's robot, for a TCP pose, an object pose (by its
  grasp) and an offset (from its base);
* an offset is drawn from its base, and a drag writes the offset back;
* a new editor session sees the cell at rest; placed parts rest on what is under them.
"""

from __future__ import annotations

import numpy as np
import pytest

from planner.geometry import Pose

HOST = {"host": "127.0.0.1:8000"}
#: Above the bin, the tool pointing down.
OVER = {"position": [0.4, 0.1, 0.3], "orientation": [0.0, 1.0, 0.0, 0.0]}



def test_teach_takes_the_object_pose_not_the_tools(scene_client):
    t = scene_client.get("/api/scene/teach", params={"cell": "ur5_bin"}).json()
    assert t["source"] == "home" and t["run_id"] is None
    T_tcp = Pose.model_validate(t["tcp_pose"]).matrix()
    T_obj = Pose.model_validate(t["object_pose"]).matrix()
    # the suction cup points down; the part under it lies flat, its centre 1.5 cm lower
    assert T_tcp[2, 2] == pytest.approx(-1, abs=1e-3)
    assert T_obj[2, 2] == pytest.approx(1, abs=1e-3)
    assert T_obj[2, 3] == pytest.approx(T_tcp[2, 3] - 0.015, abs=1e-6)
    assert "grasp 'top'" in t["object_from"]
    # another type, another grasp: part_b's top face is 2 cm above its centre
    b = scene_client.get("/api/scene/teach", params={"cell": "ur5_bin", "object_type": "part_b"}).json()
    assert b["object_pose"]["position"][2] == pytest.approx(T_tcp[2, 3] - 0.02, abs=1e-6)
    # in a frame of the cell, naming it
    f = scene_client.get("/api/scene/teach", params={"cell": "ur5_bin", "frame": "tray"}).json()
    assert f["tcp_pose"]["frame"] == "tray" and f["object_pose"]["frame"] == "tray"
    # an unknown type or frame is named
    r = scene_client.get("/api/scene/teach", params={"cell": "ur5_bin", "object_type": "gear"})
    assert r.json()["object_pose"] is None and "'gear'" in r.json()["object_from"]
    r = scene_client.get("/api/scene/teach", params={"cell": "ur5_bin", "frame": "shelf"})
    assert r.status_code == 404 and "shelf" in r.json()["detail"]["message"]


def test_reach_is_the_robots_ik_answer(scene_client):
    def reach(**body):
        r = scene_client.post("/api/scene/reach", json={"cell": "ur5_bin", **body})
        assert r.status_code == 200, r.text
        return r.json()

    assert reach(value=OVER)["reachable"] is True
    far = reach(value={"position": [3.0, 0.0, 0.5], "orientation": [0, 1, 0, 0]})
    assert far["reachable"] is False and "out of reach" in far["message"]
    # an object pose is reached when the TCP holding it by its grasp is
    obj = reach(value={"position": [0.4, 0.1, 0.285], "orientation": [1, 0, 0, 0]},
                target="object")
    assert obj["reachable"] is True
    assert obj["tcp_pose"]["position"] == pytest.approx([0.4, 0.1, 0.3], abs=1e-6)
    # an offset from its base: 10 cm up from OVER is reachable, 3 m up is not
    rel = {"frame": "world", "base": [{"kind": "pose", "value": OVER}]}
    up = {"position": [0, 0, 0.1], "orientation": [1, 0, 0, 0]}
    assert reach(value=up, relative=rel)["tcp_pose"]["position"] == pytest.approx([0.4, 0.1, 0.4])
    sky = {"position": [0, 0, 3.0], "orientation": [1, 0, 0, 0]}
    assert reach(value=sky, relative=rel)["reachable"] is False
    # in the tool frame of a tool pointing down, +z goes down
    tool = {"frame": "tool", "base": [{"kind": "pose", "value": OVER}]}
    assert reach(value=up, relative=tool)["tcp_pose"]["position"] == pytest.approx([0.4, 0.1, 0.2])
    # a bad step is named
    r = scene_client.post("/api/scene/reach", json={"cell": "ur5_bin", "value": up, "relative": {
        "frame": "world", "base": [{"kind": "pose", "value": {"position": [0, 0, 0],
                                                             "frame": "shelf"}}]}})
    assert r.status_code == 422 and "base step 0" in r.json()["detail"]["message"]


def test_an_offset_is_drawn_from_its_base_and_written_back_as_an_offset(scene_client):
    up = {"position": [0.0, 0.0, 0.1], "orientation": [1.0, 0.0, 0.0, 0.0]}
    sel = {"cell": "ur5_bin", "routine": "pp", "node": "lift", "param": "offset",
           "kind": "pose", "value": up,
           "relative": {"frame": "world", "base": [{"kind": "pose", "value": OVER}]}}
    r = scene_client.post("/api/scene/select", json=sel).json()
    assert r["gizmo"] is True and r["relative"] is True
    assert r["pose"]["position"] == pytest.approx([0.4, 0.1, 0.4])
    assert r["scale"] >= 0.2
    with scene_client.websocket_connect("/api/scene/events", headers=HOST) as ws:
        assert ws.receive_json()["type"] == "hello"
        ws.receive_json()  # scene_status
        assert scene_client.post("/api/scene/gizmo", json={
            "position": [0.45, 0.1, 0.35], "orientation": [0.0, 1.0, 0.0, 0.0]}).status_code == 200
        msg = ws.receive_json()
    assert msg["param"] == "offset"
    assert msg["value"]["position"] == pytest.approx([0.05, 0.0, 0.05])
    assert np.allclose(msg["value"]["orientation"], [1, 0, 0, 0], atol=1e-9)
    # a target given by a variable: the edit names the variable
    scene_client.post("/api/scene/select", json={
        "cell": "ur5_bin", "routine": "pp", "node": "put", "param": "target", "kind": "pose",
        "value": OVER, "variable": "place_above"})
    with scene_client.websocket_connect("/api/scene/events", headers=HOST) as ws:
        ws.receive_json()
        ws.receive_json()
        scene_client.post("/api/scene/gizmo", json=OVER)
        assert ws.receive_json()["variable"] == "place_above"


def test_a_new_session_sees_the_cell_at_rest_and_placed_parts_rest_on_the_tray(scene_client):
    scene = scene_client.app.state.scene
    scene.follow_run("r1", "ur5_bin")
    scene.on_event("r1", {"type": "robot_progress", "positions": [0.4, -1.4, 1.5, -1.7, -1.57, 0]})
    # let go 8 cm above the tray (its top at z = 0.10), then a second part over the first
    part = {"type": "part_b", "shape": {"type": "box", "half_extents": [0.03, 0.03, 0.02]}}
    scene.on_event("r1", {"type": "variable_changed", "name": "placed_objects", "value": [
        {**part, "id": "part_b_1", "pose": {"position": [0.05, 0.55, 0.2]}},
        {**part, "id": "part_b_2", "pose": {"position": [0.06, 0.55, 0.2]}}]})
    scene.flush()
    placed = scene_client.get("/api/scene/shown").json()["placed"]
    assert [p["id"] for p in placed] == ["part_b_1", "part_b_2"]
    assert placed[0]["position"][2] - 0.02 == pytest.approx(0.10, abs=0.003)
    assert placed[1]["position"][2] - 0.02 == pytest.approx(0.14, abs=0.003)  # on the first
    # no run goes on the server: a new editor session sees the cell at rest
    with scene_client.websocket_connect("/api/scene/events?session=new&cell=ur5_bin",
                                  headers=HOST) as ws:
        assert ws.receive_json()["type"] == "hello"
    s = scene_client.get("/api/scene/shown").json()
    assert (s["run_id"], s["robot"], s["paths"], s["placed"]) == (None, "home", 0, [])
    assert s["objects_by_kind"] == {"scene": 20}
    # the earlier run's late events are not drawn; a reconnect is no new session
    scene.on_event("r1", {"type": "robot_progress", "positions": [0.0] * 6})
    scene.flush()
    with scene_client.websocket_connect("/api/scene/events", headers=HOST) as ws:
        ws.receive_json()
    assert scene_client.get("/api/scene/shown").json()["robot"] == "home"
