"""The 3D view through the app: viser page and WebSocket proxy, selection, gizmo, teach."""

from __future__ import annotations

import pytest
from starlette.testclient import WebSocketDenialResponse

HOST = {"host": "127.0.0.1:8000"}
POSE = {"position": [0.4, 0.1, 0.3], "orientation": [0.0, 1.0, 0.0, 0.0]}



def test_viser_client_page_and_proxied_websocket(scene_client):
    r = scene_client.get("/viser/")
    assert r.status_code == 200 and "<html" in r.text.lower()
    r = scene_client.get("/viser", follow_redirects=False)
    assert r.status_code == 307 and r.headers["location"] == "viser/"
    import viser

    proto = f"viser-v{viser.__version__}"
    with scene_client.websocket_connect("/viser", subprotocols=[proto], headers=HOST) as ws:
        assert ws.accepted_subprotocol == proto
        first = ws.receive_bytes()  # viser's msgpack scene messages come through the proxy
        assert len(first) > 0
    with pytest.raises(WebSocketDenialResponse) as e:
        with scene_client.websocket_connect("/viser", subprotocols=[proto],
                                      headers={**HOST, "origin": "http://evil.example"}):
            pass
    assert e.value.status_code == 403


def test_cell_is_shown_with_the_robot(scene_client):
    j = scene_client.get("/api/scene/joints?cell=ur5_bin").json()
    assert j["source"] == "home" and len(j["positions"]) == 6
    assert j["joint_names"][0] == "shoulder_pan_joint"
    scene = scene_client.app.state.scene
    assert scene.cell.name == "ur5_bin"
    assert len(scene._links) >= 6  # one mesh per robot link (and tool shapes)
    # FK of the shown robot: the TCP pose reported equals the planner's.
    import numpy as np

    T = scene.robot.fk_tcp(np.array(j["positions"]), 0)
    assert np.allclose(T[:3, 3], j["tcp_pose"]["position"])


def test_gizmo_drag_sends_param_edited_to_the_editor(scene_client):
    sel = {"cell": "ur5_bin", "routine": "main", "node": "place", "param": "target",
           "kind": "pose", "value": POSE}
    r = scene_client.post("/api/scene/select", json=sel).json()
    assert r["gizmo"] is True and r["pose"]["position"] == POSE["position"]
    with scene_client.websocket_connect("/api/scene/events", headers=HOST) as ws:
        assert ws.receive_json()["type"] == "hello"
        status = ws.receive_json()
        assert status["type"] == "scene_status" and status["cell"] == "ur5_bin"
        moved = {"position": [0.5, 0.2, 0.35], "orientation": [0.0, 1.0, 0.0, 0.0]}
        r = scene_client.post("/api/scene/gizmo", json=moved)
        assert r.status_code == 200
        msg = ws.receive_json()
        assert msg == {"type": "param_edited", "routine": "main", "node": "place",
                       "param": "target",
                       "value": {"position": [0.5, 0.2, 0.35],
                                 "orientation": [0.0, 1.0, 0.0, 0.0]}}
    # A bad pose is refused with the field named.
    r = scene_client.post("/api/scene/gizmo", json={"position": [0, 0, 0], "orientation": [2, 0, 0, 0]})
    assert r.status_code == 422 and "orientation" in r.json()["detail"]["message"]
    # Deselecting removes the gizmo; moving it then is a conflict.
    scene_client.post("/api/scene/select", json={"cell": "ur5_bin", "node": None})
    r = scene_client.post("/api/scene/gizmo", json=POSE)
    assert r.status_code == 409 and "no node is selected" in r.json()["detail"]["message"]


def test_joint_target_shows_the_tcp_and_run_events_move_the_robot(scene_client):
    scene = scene_client.app.state.scene
    q = [0.1, -1.2, 1.4, -1.6, -1.5, 0.2]
    r = scene_client.post("/api/scene/select", json={"cell": "ur5_bin", "routine": "main",
                                               "node": "home", "param": "target",
                                               "kind": "joints", "value": q}).json()
    assert r["gizmo"] is True
    scene.follow_run("r1", "ur5_bin")
    scene.on_event("r1", {"type": "robot_progress", "positions": q})
    scene.flush()
    j = scene_client.get("/api/scene/joints").json()
    assert j["source"] == "run" and j["positions"] == pytest.approx(q)
    # Events of another run do not move the robot.
    scene.on_event("other", {"type": "robot_progress", "positions": [0.0] * 6})
    scene.flush()
    assert scene_client.get("/api/scene/joints").json()["positions"] == pytest.approx(q)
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


def test_dragging_a_joint_target_solves_ik_near_the_old_joints(scene_client):
    import numpy as np

    scene = scene_client.app.state.scene
    q0 = [0.1, -1.2, 1.4, -1.6, -1.5, 0.2]
    q1 = np.array([0.3, -1.1, 1.3, -1.7, -1.5, 0.1])
    scene_client.post("/api/scene/select", json={"cell": "ur5_bin", "routine": "main", "node": "mj",
                                           "param": "target", "kind": "joints", "value": q0})
    want = scene.robot.fk_tcp(q1, 0)
    from planner.geometry import Pose

    pose = Pose.from_matrix(want).model_dump(mode="json")
    msg = scene_client.post("/api/scene/gizmo", json=pose).json()
    assert msg["type"] == "param_edited" and msg["node"] == "mj"
    q = np.array(msg["value"])
    assert np.allclose(scene.robot.fk_tcp(q, 0)[:3, 3], want[:3, 3], atol=1e-4)
    assert np.allclose(q, q1, atol=1e-3)  # the branch nearest the old joints
    # Out of reach: nothing is sent.
    far = {"position": [5.0, 0.0, 0.0], "orientation": [1.0, 0.0, 0.0, 0.0]}
    assert scene_client.post("/api/scene/gizmo", json=far).json() == {"unreachable": True}
    # Showing the target does not change what "teach" reports.
    assert scene_client.get("/api/scene/joints").json()["positions"] != pytest.approx(list(q))


def test_a_pose_in_the_tray_frame_is_shown_and_dragged_in_that_frame(scene_client):
    import numpy as np

    from planner.cell import load_cell
    from planner.geometry import Pose

    T_tray = load_cell("ur5_bin").frames()["tray"].matrix()
    rel = {"position": [0.05, -0.02, 0.2], "orientation": [0.0, 1.0, 0.0, 0.0], "frame": "tray"}
    sel = {"cell": "ur5_bin", "routine": "main", "node": "put", "param": "target",
           "kind": "pose", "value": rel}
    r = scene_client.post("/api/scene/select", json=sel).json()
    assert r["gizmo"] is True and r["frame"] == "tray"
    want = T_tray @ Pose(position=rel["position"], orientation=rel["orientation"]).matrix()
    assert np.allclose(r["pose"]["position"], want[:3, 3])  # the gizmo sits at the world pose
    with scene_client.websocket_connect("/api/scene/events", headers=HOST) as ws:
        assert ws.receive_json()["type"] == "hello"
        assert ws.receive_json()["type"] == "scene_status"
        # drag 10 cm along world x: the parameter keeps its frame, the values are tray-relative
        world = Pose.from_matrix(want)
        moved = {"position": [world.position[0] + 0.1, world.position[1], world.position[2]],
                 "orientation": list(world.orientation)}
        assert scene_client.post("/api/scene/gizmo", json=moved).status_code == 200
        msg = ws.receive_json()
    value = msg["value"]
    assert msg["type"] == "param_edited" and value["frame"] == "tray"
    expect = np.linalg.inv(T_tray) @ Pose(position=moved["position"],
                                          orientation=moved["orientation"]).matrix()
    assert np.allclose(value["position"], expect[:3, 3], atol=1e-5)
    assert np.allclose(value["position"], [0.15, -0.02, 0.2], atol=1e-5)  # the tray is not turned
    # a frame the cell does not have: no gizmo, and why
    r = scene_client.post("/api/scene/select", json={**sel, "value": {**rel, "frame": "shelf"}}).json()
    assert r["gizmo"] is False and "shelf" in r["error"]
    # teach in the frame: the TCP pose relative to the tray, naming it
    j = scene_client.get("/api/scene/joints?cell=ur5_bin&frame=tray").json()
    w = scene_client.get("/api/scene/joints?cell=ur5_bin").json()
    assert j["tcp_pose"]["frame"] == "tray" and "frame" not in w["tcp_pose"]
    back = T_tray @ Pose(position=j["tcp_pose"]["position"],
                         orientation=j["tcp_pose"]["orientation"]).matrix()
    assert np.allclose(back[:3, 3], w["tcp_pose"]["position"], atol=1e-6)
    assert scene_client.get("/api/scene/joints?cell=ur5_bin&frame=shelf").status_code == 404
    scene_client.post("/api/scene/select", json={"cell": "ur5_bin", "node": None})


def test_a_cell_of_the_workspace_is_shown_and_reloaded_when_its_file_changes(scene_client):
    import yaml

    from planner.cell import samples_dir

    data = yaml.safe_load((samples_dir() / "cells" / "ur5_bin.yaml").read_text())
    folder = scene_client.app.state.store.root / "cells"
    folder.mkdir(exist_ok=True)
    path = folder / "my_cell.yaml"
    path.write_text(yaml.safe_dump({**data, "name": "my_cell"}))
    assert scene_client.get("/api/scene/joints?cell=my_cell").status_code == 200
    scene = scene_client.app.state.scene
    assert scene.cell.name == "my_cell"
    tray = next(o for o in data["obstacles"] if o["name"] == "tray")
    tray["pose"]["position"][0] += 0.2
    path.write_text(yaml.safe_dump({**data, "name": "my_cell"}))
    import os

    st = path.stat()
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))  # a later edit
    scene_client.get("/api/scene/joints?cell=my_cell")
    assert scene.cell.frames()["tray"].position[0] == tray["pose"]["position"][0]


@pytest.mark.parametrize("ref", ["../../../../etc/x", "/etc/hostname", "../cells/ur5_bin",
                                 "ur5_bin.yaml"])
def test_select_and_joints_take_plain_cell_names_only(scene_client, tmp_path, ref):
    # A cell file outside the search path: over HTTP it must not be loaded by its path.
    secret = tmp_path / "secret.json"
    secret.write_text('{"name": "hunter2"}')
    for cell in (ref, str(secret)):
        shown = scene_client.app.state.scene.cell
        r = scene_client.post("/api/scene/select", json={"cell": cell, "node": None})
        assert r.status_code == 422 and "name of a cell" in r.json()["detail"]["message"], r.text
        r = scene_client.get("/api/scene/joints", params={"cell": cell})
        assert r.status_code == 400 and "name of a cell" in r.json()["detail"]["message"], r.text
        assert scene_client.app.state.scene.cell is shown
