"""The 3D view through the app: viser page and WebSocket proxy, selection, gizmo, teach."""

from __future__ import annotations

import pytest
from starlette.testclient import WebSocketDenialResponse

from tests.apiclient import make_client

HOST = {"host": "127.0.0.1:8000"}
POSE = {"position": [0.4, 0.1, 0.3], "orientation": [0.0, 1.0, 0.0, 0.0]}


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    with make_client(tmp_path_factory.mktemp("app"), scene3d=True) as c:
        yield c


def test_viser_client_page_and_proxied_websocket(client):
    r = client.get("/viser/")
    assert r.status_code == 200 and "<html" in r.text.lower()
    r = client.get("/viser", follow_redirects=False)
    assert r.status_code == 307 and r.headers["location"] == "viser/"
    import viser

    proto = f"viser-v{viser.__version__}"
    with client.websocket_connect("/viser", subprotocols=[proto], headers=HOST) as ws:
        assert ws.accepted_subprotocol == proto
        first = ws.receive_bytes()  # viser's msgpack scene messages come through the proxy
        assert len(first) > 0
    with pytest.raises(WebSocketDenialResponse) as e:
        with client.websocket_connect("/viser", subprotocols=[proto],
                                      headers={**HOST, "origin": "http://evil.example"}):
            pass
    assert e.value.status_code == 403


def test_cell_is_shown_with_the_robot(client):
    j = client.get("/api/scene/joints?cell=ur5_bin").json()
    assert j["source"] == "home" and len(j["positions"]) == 6
    assert j["joint_names"][0] == "shoulder_pan_joint"
    scene = client.app.state.scene
    assert scene.cell.name == "ur5_bin"
    assert len(scene._links) >= 6  # one mesh per robot link (and tool shapes)
    # FK of the shown robot: the TCP pose reported equals the planner's.
    import numpy as np

    T = scene.robot.fk_tcp(np.array(j["positions"]), 0)
    assert np.allclose(T[:3, 3], j["tcp_pose"]["position"])


def test_gizmo_drag_sends_param_edited_to_the_editor(client):
    sel = {"cell": "ur5_bin", "routine": "main", "node": "place", "param": "target",
           "kind": "pose", "value": POSE}
    r = client.post("/api/scene/select", json=sel).json()
    assert r["gizmo"] is True and r["pose"]["position"] == POSE["position"]
    with client.websocket_connect("/api/scene/events", headers=HOST) as ws:
        assert ws.receive_json()["type"] == "hello"
        status = ws.receive_json()
        assert status["type"] == "scene_status" and status["cell"] == "ur5_bin"
        moved = {"position": [0.5, 0.2, 0.35], "orientation": [0.0, 1.0, 0.0, 0.0]}
        r = client.post("/api/scene/gizmo", json=moved)
        assert r.status_code == 200
        msg = ws.receive_json()
        assert msg == {"type": "param_edited", "routine": "main", "node": "place",
                       "param": "target",
                       "value": {"position": [0.5, 0.2, 0.35],
                                 "orientation": [0.0, 1.0, 0.0, 0.0]}}
    # A bad pose is refused with the field named.
    r = client.post("/api/scene/gizmo", json={"position": [0, 0, 0], "orientation": [2, 0, 0, 0]})
    assert r.status_code == 422 and "orientation" in r.json()["detail"]
    # Deselecting removes the gizmo; moving it then is a conflict.
    client.post("/api/scene/select", json={"cell": "ur5_bin", "node": None})
    r = client.post("/api/scene/gizmo", json=POSE)
    assert r.status_code == 409 and "no node is selected" in r.json()["detail"]


def test_joint_target_shows_the_tcp_and_run_events_move_the_robot(client):
    scene = client.app.state.scene
    q = [0.1, -1.2, 1.4, -1.6, -1.5, 0.2]
    r = client.post("/api/scene/select", json={"cell": "ur5_bin", "routine": "main",
                                               "node": "home", "param": "target",
                                               "kind": "joints", "value": q}).json()
    assert r["gizmo"] is True
    scene.follow_run("r1", "ur5_bin")
    scene.on_event("r1", {"type": "robot_progress", "positions": q})
    scene.flush()
    j = client.get("/api/scene/joints").json()
    assert j["source"] == "run" and j["positions"] == pytest.approx(q)
    # Events of another run do not move the robot.
    scene.on_event("other", {"type": "robot_progress", "positions": [0.0] * 6})
    scene.flush()
    assert client.get("/api/scene/joints").json()["positions"] == pytest.approx(q)
    # Perceived objects and planned paths are drawn without error.
    scene.on_event("r1", {"type": "variable_changed", "name": "camera_perception", "value": {
        "objects": [{"id": "part_a_0", "shape": {"type": "box", "half_extents": [0.04, 0.03, 0.015]},
                     "pose": POSE}]}})
    traj = {"joint_names": j["joint_names"],
            "points": [{"t": 0.0, "positions": q}, {"t": 1.0, "positions": [0.0] * 6}]}
    scene.on_event("r1", {"type": "planning_finished", "result": {"trajectory": traj}})
    scene.flush()
    assert scene._paths == 1
    # An attached object follows the TCP as the robot moves.
    T_tcp_obj = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0.02], [0, 0, 0, 1]]
    scene.on_event("r1", {"type": "variable_changed", "name": "picked_objects", "value": [
        {"id": "part_a_0", "tool": 0, "T_tcp_obj": T_tcp_obj,
         "shape": {"type": "box", "half_extents": [0.04, 0.03, 0.015]}}]})
    q2 = [0.4, -1.0, 1.2, -1.7, -1.5, 0.0]
    scene.on_event("r1", {"type": "robot_progress", "positions": q2})
    scene.flush()
    (h,) = scene._attached_handles
    import numpy as np

    want = scene.robot.fk_tcp(np.array(q2), 0) @ np.array(T_tcp_obj, dtype=float)
    assert np.allclose(h.position, want[:3, 3], atol=1e-6)


def test_dragging_a_joint_target_solves_ik_near_the_old_joints(client):
    import numpy as np

    scene = client.app.state.scene
    q0 = [0.1, -1.2, 1.4, -1.6, -1.5, 0.2]
    q1 = np.array([0.3, -1.1, 1.3, -1.7, -1.5, 0.1])
    client.post("/api/scene/select", json={"cell": "ur5_bin", "routine": "main", "node": "mj",
                                           "param": "target", "kind": "joints", "value": q0})
    want = scene.robot.fk_tcp(q1, 0)
    from planner.geometry import Pose

    pose = Pose.from_matrix(want).model_dump(mode="json")
    msg = client.post("/api/scene/gizmo", json=pose).json()
    assert msg["type"] == "param_edited" and msg["node"] == "mj"
    q = np.array(msg["value"])
    assert np.allclose(scene.robot.fk_tcp(q, 0)[:3, 3], want[:3, 3], atol=1e-4)
    assert np.allclose(q, q1, atol=1e-3)  # the branch nearest the old joints
    # Out of reach: nothing is sent.
    far = {"position": [5.0, 0.0, 0.0], "orientation": [1.0, 0.0, 0.0, 0.0]}
    assert client.post("/api/scene/gizmo", json=far).json() == {"unreachable": True}
    # Showing the target does not change what "teach" reports.
    assert client.get("/api/scene/joints").json()["positions"] != pytest.approx(list(q))
