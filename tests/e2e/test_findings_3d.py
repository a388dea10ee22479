"""The 3D view and Teach as a field engineer uses them (issue 15, findings 7, 8 and 5).

* a new browser shows the cell at rest — robot at home, no objects or tool paths of an
  earlier session — unless a run goes; parts placed above the tray rest on it;
* Teach reads the robot where it is at the moment of the click (the going run's robot,
  else home), not what the 3D view showed last; on an object target it takes the object's
  pose (the TCP with the grasp undone), never the tool's orientation as the object's.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.e2e.test_ide import LONG, open_ide, select_node, wait_compiled
from tests.e2e.test_ide_editing import put, stop_going_runs, wait_status

HOME = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]
A_Q = [0.4, -1.4, 1.5, -1.7, -1.57, 0.0]
#: Above the tray (its top is at z = 0.10): a part let go here falls 8 cm onto it.
OVER_TRAY = {"position": [0.05, 0.55, 0.2], "orientation": [1, 0, 0, 0]}
TRAY_TOP = 0.10


def tcp_of(q) -> np.ndarray:
    from planner.cell import load_cell, resolve_sample
    from planner.robot import shared_robot

    return shared_robot(load_cell(resolve_sample("ur5_bin", "cells"))).fk_tcp(np.array(q), 0)


def mm(v: float) -> str:
    """A length in metres as the pose form shows it (mm, one decimal, no trailing .0)."""
    return str(round(v * 1000, 1)).removesuffix(".0")


def program(name: str, main_nodes: list, main_edges: list, plan: dict | None = None,
            variables: dict | None = None) -> dict:
    routines = [{"name": "main", "kind": "routine",
                 "nodes": [{"id": "entry", "type": "RoutineEntry", "position": [0, 0]},
                           *main_nodes],
                 "edges": main_edges}]
    if plan is not None:
        routines.append(plan)
    return {"format": "kilobot.program/1", "name": name, "cell": "ur5_bin",
            "variables": variables or {}, "routines": routines}


def chain(*ids: str, port: str = "next") -> list[dict]:
    return [{"from": a, "port": port, "to": b} for a, b in zip(ids, ids[1:], strict=False)]


def pick_place_program(name: str) -> dict:
    """Capture, then one pick from the bin, let go above the tray."""
    plan = {"name": "pp", "kind": "plan",
            "nodes": [{"id": "entry", "type": "PlanRoutineEntry", "position": [0, 0]},
                      {"id": "grasp", "type": "MoveToPick", "position": [0, 120]},
                      {"id": "on", "type": "SetDigitalOutput", "params": {"port": 1, "value": True},
                       "position": [0, 240]},
                      {"id": "lift", "type": "RelativeMove", "position": [0, 360], "params": {
                          "offset": {"position": [0, 0, 0.1], "orientation": [1, 0, 0, 0]},
                          "frame": "world"}},
                      {"id": "over", "type": "MoveToObjectPose", "params": {"target": OVER_TRAY},
                       "position": [0, 480]},
                      {"id": "place", "type": "PlaceObject", "position": [0, 600]},
                      {"id": "off", "type": "SetDigitalOutput",
                       "params": {"port": 1, "value": False}, "position": [0, 720]},
                      {"id": "x", "type": "RoutineExit", "params": {"name": "done"},
                       "position": [0, 840]}],
            "edges": chain("entry", "grasp", "on", "lift", "over", "place", "off", "x")}
    return program(name, [
        {"id": "cap", "type": "Capture", "position": [0, 120]},
        {"id": "inv", "type": "RoutineInvoke", "params": {"routine": "pp"}, "position": [0, 240]},
        {"id": "away", "type": "MoveJoint", "params": {"target": A_Q}, "position": [0, 360]},
        {"id": "end", "type": "RoutineExit", "position": [0, 480]}],
        [*chain("entry", "cap"), {"from": "cap", "port": "ok", "to": "inv"},
         {"from": "cap", "port": "no_objects", "to": "end"},
         {"from": "inv", "port": "done", "to": "away"}, *chain("away", "end")], plan)


def shown(server) -> dict:
    return server.api("GET", "api/scene/shown")


def wait_shown(page, server, check, what: str) -> dict:
    """Poll what the 3D view shows until ``check`` holds (the scene is drawn off the loop)."""
    for _ in range(120):
        s = shown(server)
        if check(s):
            return s
        page.wait_for_timeout(250)
    raise AssertionError(f"the 3D view never showed {what}: {shown(server)}")


def test_a_new_browser_shows_the_cell_at_rest_and_placed_parts_on_the_tray(page, server,
                                                                             browser):
    stop_going_runs(server)
    put(server, "rest_after", pick_place_program("rest_after"))
    open_ide(page, server, "rest_after")
    wait_compiled(page)
    page.click("[data-testid=run]")
    wait_status(page, "finished", "failed", "stopped")
    assert page.inner_text("[data-testid=run-status]") == "finished"
    after = wait_shown(page, server, lambda s: s["placed"], "the placed part")
    assert after["robot"] == "run" and after["objects"] > 0 and after["paths"] > 0
    # The part was let go 8 cm above the tray: it is drawn resting on it, not in the air.
    [placed] = after["placed"]
    z_bottom = placed["position"][2] - 0.02  # a part_b is 4 cm high, its frame at its centre
    assert abs(z_bottom - TRAY_TOP) < 0.005, placed
    # Another browser opens the IDE: the cell at rest, not what the run left.
    ctx = browser.new_context(viewport={"width": 1500, "height": 900})
    other = ctx.new_page()
    try:
        open_ide(other, server, "rest_after")
        rest = wait_shown(other, server, lambda s: s["robot"] == "home",
                          "the robot at home")
        # the parts the scene starts with (bin_parts: twenty in the bin), nothing else
        assert (rest["run_id"], rest["paths"], rest["placed"]) == (None, 0, []), rest
        assert rest["objects_by_kind"] == {"scene": 20}, rest
        assert server.api("GET", "api/scene/joints?cell=ur5_bin")["positions"] == HOME
    finally:
        ctx.close()


def test_teach_reads_the_robot_now_and_an_object_target_takes_the_objects_pose(page, server):
    stop_going_runs(server)
    prog = program("teach_now", [
        {"id": "away", "type": "MoveJoint", "params": {"target": A_Q}, "position": [0, 120]},
        {"id": "hold", "type": "Wait", "params": {"seconds": 600}, "position": [0, 240]},
        {"id": "end", "type": "RoutineExit", "position": [0, 360]},
        {"id": "go", "type": "MovePose", "position": [300, 120], "params": {
            "target": {"position": [0.4, 0.1, 0.3], "orientation": [0, 1, 0, 0]}}},
        {"id": "put", "type": "MoveToObjectPose", "position": [300, 240], "params": {
            "target": {"position": [0.1, 0.5, 0.2], "orientation": [1, 0, 0, 0]}}}],
        [*chain("entry", "away", "hold", "end"), *chain("go", "end"), *chain("put", "end")])
    put(server, "teach_now", prog)
    open_ide(page, server, "teach_now")
    wait_compiled(page)
    # The robot waits at A_Q in a going run: Teach takes that pose, from the run.
    page.click("[data-testid=run]")
    page.wait_for_selector("[data-testid=node-hold][data-state=active]", timeout=LONG)
    select_node(page, "go", "param-target-teach")
    page.click("[data-testid=param-target-teach]")
    at_a = tcp_of(A_Q)
    page.wait_for_function("v => document.querySelector('[data-testid=param-target-x]').value "
                           "=== v", arg=mm(at_a[0, 3]), timeout=LONG)
    assert "going run" in page.inner_text("[data-testid=message]")
    page.click("[data-testid=stop]")
    wait_status(page, "stopped", "finished", "failed")
    for _ in range(120):  # the server has let the run go (its world freed)
        if not [r for r in server.api("GET", "api/runs")["runs"]
                if r["status"] in ("starting", "running", "paused")]:
            break
        page.wait_for_timeout(250)
    # No run goes: the robot is at home (where the next run starts) — not where the 3D view
    # last showed the stopped run's robot.
    page.click("[data-testid=param-target-teach]")
    at_home = tcp_of(HOME)
    page.wait_for_function("v => document.querySelector('[data-testid=param-target-x]').value "
                           "=== v", arg=mm(at_home[0, 3]), timeout=LONG)
    assert "at home" in page.inner_text("[data-testid=message]")
    assert abs(abs(float(page.input_value("[data-testid=param-target-roll]"))) - 180) < 1
    # An object target: the object under the suction cup lies flat (roll 0), its centre
    # 1.5 cm below the TCP (part_a's grasp: the centre of its top face).
    select_node(page, "put", "param-target-teach")
    page.click("[data-testid=param-target-teach]")
    page.wait_for_function("v => document.querySelector('[data-testid=param-target-z]').value "
                           "=== v", arg=mm(at_home[2, 3] - 0.015), timeout=LONG)
    for k in ("roll", "pitch"):
        assert abs(float(page.input_value(f"[data-testid=param-target-{k}]"))) < 1
    assert "grasp 'top'" in page.inner_text("[data-testid=message]")


def test_each_object_type_row_is_taught_as_its_own_object_and_checked_for_reach(page, server):
    stop_going_runs(server)
    rows = {"part_a": {"position": [0.1, 0.5, 0.2], "orientation": [1, 0, 0, 0]},
            "part_b": {"position": [0.1, 0.5, 0.2], "orientation": [1, 0, 0, 0]}}
    prog = program("teach_types", [
        {"id": "put", "type": "MoveToObjectPose", "position": [0, 120], "params": {
            "target": rows}},
        {"id": "end", "type": "RoutineExit", "position": [0, 240]}],
        chain("entry", "put", "end"))
    put(server, "teach_types", prog)
    open_ide(page, server, "teach_types")
    wait_compiled(page)
    select_node(page, "put", "param-target-1-teach")
    at_home = tcp_of(HOME)
    # Each row is its type's object under the cup at home: part_b's centre 2 cm below the TCP,
    # part_a's 1.5 cm (the centres of their top faces, where their grasps are).
    for i, kind in enumerate(("part_a", "part_b")):
        assert f"the {kind} under the tool" in page.inner_text(f"[data-testid=param-target-{i}-teach]")
    page.click("[data-testid=param-target-1-teach]")
    page.wait_for_function("v => document.querySelector('[data-testid=param-target-1-z]').value "
                           "=== v", arg=mm(at_home[2, 3] - 0.02), timeout=LONG)
    assert "part_b" in page.inner_text("[data-testid=message]")
    assert page.input_value("[data-testid=param-target-0-z]") == mm(0.2)  # the other row kept
    page.click("[data-testid=param-target-0-teach]")
    page.wait_for_function("v => document.querySelector('[data-testid=param-target-0-z]').value "
                           "=== v", arg=mm(at_home[2, 3] - 0.015), timeout=LONG)
    # Each row says whether the robot reaches it (an object taught from home is reached).
    for i in (0, 1):
        page.wait_for_selector(f"[data-testid=param-target-{i}-reach][data-reachable='1']",
                               timeout=LONG)
    page.keyboard.press("Control+s")
    page.wait_for_selector("[data-testid=revision][data-dirty='0']", timeout=LONG)
    saved = server.api("GET", "api/programs/teach_types")["program"]["routines"][0]["nodes"]
    target = next(n for n in saved if n["id"] == "put")["params"]["target"]
    assert set(target) == {"part_a", "part_b"}
    assert target["part_b"]["position"][2] == pytest.approx(at_home[2, 3] - 0.02, abs=1e-3)
    assert target["part_a"]["position"][2] == pytest.approx(at_home[2, 3] - 0.015, abs=1e-3)


def open_3d(page, server, name: str):
    open_ide(page, server, name, view3d=True)
    frame = page.frame_locator("[data-testid=viewer3d]")
    frame.locator("canvas").first.wait_for(state="attached", timeout=LONG)
    page.wait_for_function(
        "() => !document.querySelector('.viewer-head').textContent.includes('connecting')",
        timeout=LONG)
    return frame


def selected_in_3d(page, node_id: str, field: str) -> dict:
    """Select a node with the mouse; the 3D view's answer (gizmo, its pose) once it has it."""
    with page.expect_response(lambda r: "api/scene/select" in r.url and r.ok
                              and (r.request.post_data_json or {}).get("node") == node_id,
                              timeout=LONG) as resp:
        select_node(page, node_id, field)
    return resp.value.json()


def move_gizmo(server, position, wxyz=(0, 1, 0, 0)) -> dict:
    return server.api("POST", "api/scene/gizmo", {"position": list(position),
                                                  "orientation": list(wxyz)})


def test_the_gizmo_edits_what_the_run_uses(page, server):
    from tests.e2e.test_ide import drag_gizmo_arrow

    stop_going_runs(server)
    place_above = {"position": [0.05, 0.55, 0.3], "orientation": [1, 0, 0, 0]}
    over = {"position": [0.4, 0.1, 0.3], "orientation": [0, 1, 0, 0]}
    plan = {"name": "pp", "kind": "plan",
            "nodes": [{"id": "entry", "type": "PlanRoutineEntry", "position": [0, 0]},
                      {"id": "over", "type": "MovePose", "params": {"target": over},
                       "position": [0, 120]},
                      {"id": "lift", "type": "RelativeMove", "position": [0, 240], "params": {
                          "offset": {"position": [0, 0, 0.1], "orientation": [1, 0, 0, 0]},
                          "frame": "world"}},
                      {"id": "put", "type": "MoveToObjectPose",
                       "params": {"target_var": "place_above"}, "position": [0, 360]},
                      {"id": "free", "type": "MovePose", "position": [300, 120]},
                      {"id": "x", "type": "RoutineExit", "params": {"name": "done"},
                       "position": [0, 480]}],
            "edges": [*chain("entry", "over", "lift", "put", "x"), *chain("free", "x")]}
    prog = program("gizmo_targets", [
        {"id": "inv", "type": "RoutineInvoke", "params": {"routine": "pp"}, "position": [0, 120]},
        {"id": "end", "type": "RoutineExit", "position": [0, 240]}],
        [*chain("entry", "inv"), {"from": "inv", "port": "done", "to": "end"}], plan,
        variables={"place_above": place_above})
    put(server, "gizmo_targets", prog)
    frame = open_3d(page, server, "gizmo_targets")
    page.click("[data-testid=tab-pp]")
    # 1. A target given by a variable: the form says so and shows the variable's value; the
    # gizmo sits there and moves the variable (what the run uses), not the unused parameter.
    sel = selected_in_3d(page, "put", "param-target-via-var")
    assert sel["gizmo"] is True and sel["variable"] == "place_above"
    assert sel["pose"]["position"] == place_above["position"]
    assert page.input_value("[data-testid=param-target-x]") == "50"
    move_gizmo(server, [0.1, 0.55, 0.3], (1, 0, 0, 0))
    page.wait_for_function(
        "() => document.querySelector('[data-testid=param-target-x]').value === '100'",
        timeout=LONG)
    # 2. A relative offset is drawn from its base (the target before it), not at the origin.
    sel = selected_in_3d(page, "lift", "param-offset-x")
    assert sel["relative"] is True
    assert np.allclose(sel["pose"]["position"], [0.4, 0.1, 0.4]), sel
    move_gizmo(server, [0.4, 0.1, 0.45])
    page.wait_for_function(
        "() => document.querySelector('[data-testid=param-offset-z]').value === '150'",
        timeout=LONG)
    assert page.input_value("[data-testid=param-offset-x]") == "0"
    # 3. Edit in 3D on an unset target starts where the robot's TCP is, and sets it.
    select_node(page, "free", "param-target-edit3d")
    with page.expect_response(lambda r: "api/scene/select" in r.url and r.ok
                              and (r.request.post_data_json or {}).get("value"),
                              timeout=LONG) as resp:
        page.click("[data-testid=param-target-edit3d]")
    at_home = tcp_of(HOME)
    assert resp.value.json()["gizmo"] is True
    assert np.allclose(resp.value.json()["pose"]["position"], at_home[:3, 3], atol=1e-3)
    assert page.input_value("[data-testid=param-target-x]") == mm(at_home[0, 3])
    # 4. A drag on an arrow moves the target and does not turn it (the rings are apart).
    sel = selected_in_3d(page, "over", "param-target-x")
    assert sel["scale"] >= 0.2
    turn = [page.input_value(f"[data-testid=param-target-{k}]") for k in ("roll", "pitch", "yaw")]
    page.click("[data-testid=enlarge-3d]")
    drag_gizmo_arrow(page, server, frame, "target", over["position"], over["orientation"])
    assert [page.input_value(f"[data-testid=param-target-{k}]")
            for k in ("roll", "pitch", "yaw")] == turn
    page.click("[data-testid=enlarge-3d]")
    # Saved: the variable holds the moved target; the node names it and has no target.
    page.click("[data-testid=save]")
    page.wait_for_selector("[data-testid=message]:has-text('saved gizmo_targets')")
    saved = server.api("GET", "api/programs/gizmo_targets")["program"]
    assert saved["variables"]["place_above"]["position"] == [0.1, 0.55, 0.3]
    nodes = {n["id"]: n for n in saved["routines"][1]["nodes"]}
    assert nodes["put"]["params"] == {"target_var": "place_above"}
    assert nodes["lift"]["params"]["offset"]["position"] == [0, 0, 0.15]


def test_the_form_says_whether_the_robot_reaches_a_target(page, server):
    prog = program("reach", [
        {"id": "go", "type": "MovePose", "position": [0, 120], "params": {
            "target": {"position": [3.0, 0.0, 0.5], "orientation": [0, 1, 0, 0]}}},
        {"id": "end", "type": "RoutineExit", "position": [0, 240]}], chain("entry", "go", "end"))
    put(server, "reach", prog)
    open_ide(page, server, "reach")
    wait_compiled(page)
    select_node(page, "go", "param-target-x")
    page.wait_for_selector("[data-testid=param-target-reach][data-reachable='0']", timeout=LONG)
    assert "out of reach" in page.inner_text("[data-testid=param-target-reach]")
    page.click("[data-testid=param-target-x]")
    page.keyboard.press("Control+a")
    page.keyboard.type("400")
    page.wait_for_selector("[data-testid=param-target-reach][data-reachable='1']", timeout=LONG)
    assert "reachable" in page.inner_text("[data-testid=param-target-reach]")


def test_a_target_in_collision_is_drawn_in_3d_with_what_it_hits(page, server):
    """A plan that fails because its target is in collision: the 3D view draws the robot
    there as a red ghost with a label naming the pair; a run that plans clears it."""
    from tests.app.test_scene_collision import moving_to
    from tests.interpreter.test_failure_places import INTO_TABLE

    stop_going_runs(server)
    for name, joints in (("into_table", INTO_TABLE), ("clear_move", A_Q)):
        doc = moving_to(joints)
        doc["name"] = name
        for r in doc["routines"]:
            for i, n in enumerate(r["nodes"]):
                n.setdefault("position", [0, 120 * i])
                if n["id"] == "e":  # the page is ready once the entry card is drawn
                    n["id"] = "entry"
            for e in r["edges"]:
                e["from"] = "entry" if e["from"] == "e" else e["from"]
        put(server, name, doc)
    open_3d(page, server, "into_table")
    wait_compiled(page)
    page.click("[data-testid=run]")
    wait_status(page, "failed", timeout=LONG)
    coll = server.api("GET", "api/scene/shown")["collision"]
    assert coll["joints"] == pytest.approx(INTO_TABLE)
    assert {"body": "upper_arm_link", "other": "table"} in coll["pairs"]
    # What a person sees: the red ghost and the table in red fill a part of the view.
    ghost = wait_red(page, lambda n: n > RED_SHOWN)
    # the same target made free: the plan is found, the ghost and the red table go
    page.select_option("[data-testid=program-select]", "clear_move")
    page.wait_for_function(
        "() => document.querySelector('[data-testid=program-name]').value === 'clear_move'")
    wait_compiled(page)
    page.click("[data-testid=run]")
    wait_status(page, "finished", timeout=LONG)
    assert server.api("GET", "api/scene/shown")["collision"] is None
    wait_red(page, lambda n: n < ghost / 4)


#: Red pixels of the 3D view above which the collision ghost is drawn (the ghost and the table
#: in red are about 55,000 of the docked view in a 1500 × 900 page; none are red without them).
RED_SHOWN = 3000


def red_pixels(page) -> int:
    """Pixels of the 3D view that read as red (the collision colour, blended or not)."""
    import io

    from PIL import Image

    png = page.locator("[data-testid=viewer3d]").screenshot()
    im = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    r, g, b = im[..., 0], im[..., 1], im[..., 2]
    return int(((r - (g + b) / 2 > 60) & (np.abs(g - b) < 40)).sum())


def wait_red(page, ok, timeout_s: float = 60.0) -> int:
    """Screenshots of the 3D view until its red pixel count satisfies ``ok``; the count."""
    import time

    deadline = time.monotonic() + timeout_s
    while True:
        n = red_pixels(page)
        if ok(n):
            return n
        if time.monotonic() > deadline:
            raise AssertionError(f"the 3D view's red pixels stayed at {n}")
        page.wait_for_timeout(500)
