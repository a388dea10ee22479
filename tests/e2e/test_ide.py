"""The IDE in a real headless Chromium against a real `kilobot serve`."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from playwright.sync_api import TimeoutError as PlaywrightTimeout

ROOT = Path(__file__).resolve().parents[2]
LONG = 60_000  # ms; SwiftShader WebGL and the simulated cell are slow on 2 cores


def counter_program(name: str) -> dict:
    """Small program: count to 4 with a short Wait, then log and exit."""
    return {
        "format": "kilobot.program/1", "name": name, "cell": "ur5_bin", "variables": {"i": 0},
        "routines": [{
            "name": "main", "kind": "routine",
            "nodes": [
                {"id": "entry", "type": "RoutineEntry", "position": [0, 0]},
                {"id": "inc", "type": "IncreaseCounter", "params": {"counter_var": "i"},
                 "position": [0, 120]},
                {"id": "wait", "type": "Wait", "params": {"seconds": 0.25}, "position": [0, 240]},
                {"id": "check", "type": "Branch", "params": {"condition": "i < 4"},
                 "position": [0, 360]},
                {"id": "log", "type": "Log", "params": {"message": "counted to {i}"},
                 "position": [200, 480]},
                {"id": "end", "type": "RoutineExit", "position": [200, 600]},
            ],
            "edges": [
                {"from": "entry", "port": "next", "to": "inc"},
                {"from": "inc", "port": "next", "to": "wait"},
                {"from": "wait", "port": "next", "to": "check"},
                {"from": "check", "port": "true", "to": "inc"},
                {"from": "check", "port": "false", "to": "log"},
                {"from": "log", "port": "next", "to": "end"},
            ],
        }],
    }


def open_ide(page, server, program: str | None = None, view3d: bool = False):
    """Open the IDE (without the 3D view unless asked: SwiftShader WebGL costs CPU)."""
    query = {"view3d": "1" if view3d else "0", **({"program": program} if program else {})}
    page.goto(server.url + "?" + "&".join(f"{k}={v}" for k, v in query.items()))
    page.wait_for_selector("[data-testid=palette-Wait]", timeout=LONG)
    if program:
        page.wait_for_function(
            "n => document.querySelector('[data-testid=program-name]').value === n", arg=program)
    page.wait_for_selector("[data-testid=node-entry]")
    # the scenes are known (the per-type pose form offers their object types)
    page.wait_for_selector("[data-testid=scene-select][data-loaded='1']", timeout=LONG)


def select_node(page, node_id: str, field: str):
    """Click node ``node_id`` until its form shows ``field``: a click can land on the canvas
    while it still moves into place (fit to the routine) under load, and select nothing."""
    for _ in range(3):
        page.click(f"[data-testid=node-{node_id}]")
        try:
            page.wait_for_selector(f"[data-testid={field}]", timeout=10_000)
            return
        except PlaywrightTimeout:
            print(f"select_node: {node_id!r} not selected; side panel: "
                  f"{page.inner_text('.side')[:300]!r}" if page.query_selector(".side")
                  else f"select_node: {node_id!r} not selected")
            continue
    raise AssertionError(f"node {node_id!r} never showed its form field {field!r}")


def click_in_form(page, node_id: str, field: str):
    """Click ``field`` of node ``node_id``'s form. On a freshly opened page the form has been
    seen to go away just after it appeared (the selection lost once, in a full suite run);
    then the node is selected again and the state is printed, to find the cause."""
    for _ in range(3):
        try:
            page.click(f"[data-testid={field}]", timeout=10_000)
            return
        except PlaywrightTimeout:
            selected = page.eval_on_selector_all(
                ".react-flow__node.selected", "els => els.map(e => e.dataset.id)")
            print(f"click_in_form: {field!r} gone; selected nodes: {selected}")
            select_node(page, node_id, field)
    raise AssertionError(f"{field!r} of node {node_id!r} could not be clicked")


_STILL = """([sel, ms]) => {
  const el = document.querySelector(sel);
  if (!el) return false;
  const r = el.getBoundingClientRect();
  const key = [r.x, r.y, r.width, r.height].join(",");
  const seen = (window.__still ??= {});
  const now = performance.now();
  if (!seen[sel] || seen[sel].key !== key) { seen[sel] = { key, since: now }; return false; }
  return now - seen[sel].since >= ms;
}"""


def settled_box(page, selector: str, still_ms: int = 300) -> dict:
    """The element's box once the view has stopped moving under it — it has not moved for
    ``still_ms`` of the page's time (the view is fitted again a moment after a routine opens,
    cards grow as they are measured): a person aims when the view is still."""
    page.wait_for_function(_STILL, arg=[selector, still_ms], polling="raf", timeout=LONG)
    return page.locator(selector).bounding_box()


def drag_handle(page, src: str, dst: str):
    """Drag from one React Flow handle to another with the mouse, as a person would."""
    a = settled_box(page, src)
    b = settled_box(page, dst)
    page.mouse.move(a["x"] + a["width"] / 2, a["y"] + a["height"] / 2)
    page.mouse.down()
    page.mouse.move(b["x"] + b["width"] / 2, b["y"] + b["height"] / 2, steps=12)
    page.mouse.up()


def problems(page) -> list[dict]:
    return page.eval_on_selector_all(
        "[data-testid=problem]",
        "els => els.map(e => ({code: e.dataset.code, node: e.dataset.node}))")


def wait_compiled(page):
    page.wait_for_function(
        "() => ['ok', 'errors'].includes("
        "document.querySelector('[data-testid=compile-state]').textContent)", timeout=LONG)


def test_build_program_by_dragging_diagnostics_save_and_reload(page, server):
    open_ide(page, server)
    page.click("[data-testid=new]")
    page.click("[data-testid=new-empty]")
    page.fill("[data-testid=program-name]", "dragged")
    page.wait_for_selector("[data-testid=node-end]")
    page.click("[data-testid=fit]")
    # Drag a Wait node from the palette onto an empty part of the canvas.
    canvas = page.locator("[data-testid=canvas]").bounding_box()
    page.drag_and_drop("[data-testid=palette-Wait]", "[data-testid=canvas]",
                       target_position={"x": canvas["width"] * 0.2, "y": canvas["height"] * 0.3})
    page.wait_for_selector("[data-testid=node-wait_1]")
    # The new node lacks its required parameter: a diagnostic appears on it.
    page.wait_for_function(
        "() => [...document.querySelectorAll('[data-testid=problem]')]"
        ".some(e => e.dataset.node === 'wait_1')", timeout=LONG)
    assert page.locator("[data-testid=node-wait_1]").get_attribute("class").find("has-error") >= 0
    # Fill the parameter from the generated form.
    page.click("[data-testid=node-wait_1]")
    page.fill("[data-testid=param-seconds]", "0.1")
    # Wire entry → wait_1 → end (the entry's old edge to end is replaced).
    drag_handle(page, "[data-testid=handle-entry-next]", "[data-testid=in-wait_1]")
    drag_handle(page, "[data-testid=handle-wait_1-next]", "[data-testid=in-end]")
    page.wait_for_function(
        "() => !document.querySelectorAll('[data-testid=problem]').length && "
        "document.querySelector('[data-testid=compile-state]').textContent === 'ok'",
        timeout=LONG)
    assert "has-error" not in page.locator("[data-testid=node-wait_1]").get_attribute("class")
    # Copy, paste and delete with the keyboard.
    page.click("[data-testid=node-wait_1]")
    page.keyboard.press("Control+c")
    page.keyboard.press("Control+v")
    page.wait_for_selector("[data-testid=node-wait_2]")
    page.keyboard.press("Delete")
    page.wait_for_selector("[data-testid=node-wait_2]", state="detached")
    assert page.locator("[data-testid=node-wait_1]").count() == 1
    # Undo brings the diagnostic back, redo removes it again.
    page.locator("[data-testid=canvas]").click(position={"x": 5, "y": 5})
    page.keyboard.press("Control+z")
    page.wait_for_function(
        "() => document.querySelectorAll('[data-testid=problem]').length > 0", timeout=LONG)
    page.keyboard.press("Control+Shift+z")
    page.wait_for_function(
        "() => document.querySelectorAll('[data-testid=problem]').length === 0 && "
        "document.querySelector('[data-testid=compile-state]').textContent === 'ok'",
        timeout=LONG)
    # Save, then reload the page and find the program as saved.
    page.click("[data-testid=save]")
    page.wait_for_selector("[data-testid=message]:has-text('saved dragged')")
    stored = server.api("GET", "api/programs/dragged")
    assert stored["revision"] == 1
    main = stored["program"]["routines"][0]
    assert {"from": "entry", "port": "next", "to": "wait_1"} in main["edges"]
    assert {"from": "wait_1", "port": "next", "to": "end"} in main["edges"]
    assert [n for n in main["nodes"] if n["id"] == "wait_1"][0]["params"] == {"seconds": 0.1}
    open_ide(page, server, "dragged")
    page.wait_for_selector("[data-testid=node-wait_1]")
    assert page.locator("[data-testid=revision]").inner_text().startswith("rev 1")
    # A save from a stale revision is refused and offers to reload.
    server.api("PUT", "api/programs/dragged", {"program": stored["program"], "revision": 1})
    page.click("[data-testid=node-wait_1]")
    page.fill("[data-testid=param-seconds]", "0.2")
    page.click("[data-testid=save]")
    page.wait_for_selector("[data-testid=conflict-reload]")
    assert "changed elsewhere" in page.locator("[data-testid=message]").inner_text()


def shipped_sample() -> str | None:
    d = ROOT / "samples" / "programs"
    names = sorted(p.stem for p in d.glob("*.json")) if d.is_dir() else []
    return "bin_picking" if "bin_picking" in names else (names[0] if names else None)


def test_run_highlights_nodes_in_order_and_finishes(page, server):
    server.api("PUT", "api/programs/counter", {"program": counter_program("counter"),
                                               "revision": 0})
    open_ide(page, server, "counter")
    wait_compiled(page)
    page.click("[data-testid=run]")
    # While running, the executing node is highlighted on the canvas.
    page.wait_for_selector("[data-testid^=node-][data-state=active]", timeout=LONG)
    page.wait_for_function(
        "() => ['finished', 'failed', 'stopped'].includes("
        "document.querySelector('[data-testid=run-status]').textContent)", timeout=LONG)
    assert page.locator("[data-testid=run-status]").inner_text() == "finished"
    trace = page.locator("[data-testid=trace-item]").all_inner_texts()
    assert trace[:5] == ["main/entry", "main/inc", "main/wait", "main/check", "main/inc"]
    assert trace[-2:] == ["main/log", "main/end"]
    assert trace.count("main/wait") == 4
    # Nodes that ran are marked; the live variables show the counter.
    assert page.locator("[data-testid=node-log][data-state=visited]").count() == 1
    page.click("[data-testid=bottom-variables]")
    assert "4" in page.locator("[data-testid=var-i]").inner_text()


def test_shipped_sample_runs_to_the_end(page, server):
    name = shipped_sample()
    if name is None:
        pytest.skip("no sample program is shipped in samples/programs yet")
    open_ide(page, server, name)
    wait_compiled(page)
    assert page.locator("[data-testid=compile-state]").inner_text() == "ok", problems(page)
    # Five times real time: quick, yet the robot's moves leave the pre-planner a window.
    page.select_option("[data-testid=run-speed]", "5")
    page.click("[data-testid=run]")
    page.wait_for_selector("[data-testid=trace-item]", timeout=LONG)
    page.wait_for_function(
        "() => ['finished', 'failed', 'stopped'].includes("
        "document.querySelector('[data-testid=run-status]').textContent)", timeout=180_000)
    status = page.locator("[data-testid=run-status]").inner_text()
    page.click("[data-testid=bottom-problems]")
    assert status == "finished", page.locator(".bottom-body").all_inner_texts()
    # The 3D view followed the robot of the run.
    assert server.api("GET", "api/scene/joints")["source"] == "run"
    # The timeline shows every plan-routine invocation of the run.
    page.click("[data-testid=bottom-timeline]")
    assert page.locator("[data-testid=timeline-row]").count() >= 2


def project(view: dict, point, box: dict) -> np.ndarray:
    """Page pixel of a world point in a 3D view (its camera from ``api/scene/views``)."""
    pos, look, up = (np.asarray(view[k], dtype=float) for k in ("position", "look_at", "up"))
    f = (look - pos) / np.linalg.norm(look - pos)
    r = np.cross(f, up)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    d = np.asarray(point, dtype=float) - pos
    t = math.tan(view["fov"] / 2)
    nx = (d @ r) / ((d @ f) * t * box["width"] / box["height"])
    ny = (d @ u) / ((d @ f) * t)
    return np.array([box["x"] + (nx + 1) / 2 * box["width"],
                     box["y"] + (1 - ny) / 2 * box["height"]])


def drag_gizmo_arrow(page, server, frame, param: str, position, wxyz):
    """Press on the gizmo's x arrow and drag it along itself, as an engineer would."""
    from app.scene3d import GIZMO_SCALE
    from planner.geometry import Pose

    axis = Pose(position=position, orientation=wxyz).matrix()[:3, 0]
    x0 = page.input_value(f"[data-testid=param-{param}-x]")
    fields = ("y", "z")
    others = [page.input_value(f"[data-testid=param-{param}-{k}]") for k in fields]
    for _ in range(60):  # the browser reports its camera once the view has drawn
        views = server.api("GET", "api/scene/views")["views"]
        if views:
            break
        page.wait_for_timeout(500)
    assert views, "the 3D view never reported its camera"
    page.wait_for_timeout(2000)  # a few frames at the enlarged size
    box = frame.locator("canvas").first.bounding_box()
    for along in (0.8, 0.65, 0.9):  # points on the arrow, tip to middle
        start = project(views[-1], np.asarray(position) + along * GIZMO_SCALE * axis, box)
        ahead = project(views[-1], np.asarray(position) + 2 * GIZMO_SCALE * axis, box)
        step = (ahead - start) / np.linalg.norm(ahead - start) * 6
        page.mouse.move(*start)
        page.mouse.down()
        for k in range(1, 11):
            page.mouse.move(*(start + k * step))
            page.wait_for_timeout(80)
        page.mouse.up()
        try:
            page.wait_for_function(
                "([sel, x0]) => document.querySelector(sel).value !== x0",
                arg=[f"[data-testid=param-{param}-x]", x0], timeout=10_000)
            break
        except Exception:  # missed the arrow: try another point on it
            continue
    x1 = page.input_value(f"[data-testid=param-{param}-x]")
    assert float(x1) > float(x0) + 10, f"dragging the x arrow moved x from {x0} to {x1} mm"
    assert [page.input_value(f"[data-testid=param-{param}-{k}]") for k in fields] == others


def test_3d_view_loads_and_gizmo_edits_the_pose_parameter(page, server):
    cat = server.api("GET", "api/catalog")
    pose_type = None
    for t in cat["node_types"]:
        props = t["params_schema"].get("properties", {})
        defs = t["params_schema"].get("$defs", {})
        for pname, p in props.items():
            ref = (p.get("$ref") or "").rsplit("/", 1)[-1]
            for alt in p.get("anyOf", []):
                ref = ref or (alt.get("$ref") or "").rsplit("/", 1)[-1]
            if ref and "position" in defs.get(ref, {}).get("properties", {}):
                pose_type, pose_param = t["type"], pname
                break
        if pose_type:
            break
    if pose_type is None:
        pytest.fail("no node type with a pose parameter in the catalog")
    prog = counter_program("posed")
    main = prog["routines"][0]
    main["nodes"].append({"id": "target", "type": pose_type, "position": [300, 200],
                          "params": {pose_param: {"position": [0.4, 0.1, 0.3],
                                                  "orientation": [0, 1, 0, 0]}}})
    server.api("PUT", "api/programs/posed", {"program": prog, "revision": 0})
    open_ide(page, server, "posed", view3d=True)
    # The 3D view (viser, proxied by the app) connects and renders a canvas.
    frame = page.frame_locator("[data-testid=viewer3d]")
    frame.locator("canvas").first.wait_for(state="attached", timeout=LONG)
    page.wait_for_function(
        "() => !document.querySelector('.viewer-head').textContent.includes('connecting')",
        timeout=LONG)
    page.click("[data-testid=node-target]")
    page.wait_for_selector(f"[data-testid=param-{pose_param}-x]")
    # Drag the gizmo's x arrow with the mouse: the node's x follows, y and z stay.
    page.click("[data-testid=enlarge-3d]")
    drag_gizmo_arrow(page, server, frame, pose_param, [0.4, 0.1, 0.3], [0, 1, 0, 0])
    page.click("[data-testid=enlarge-3d]")  # dock again
    # Move the gizmo to an exact pose (as a drag does): the editor follows.
    deadline_ok = False
    for _ in range(60):
        try:
            server.api("POST", "api/scene/gizmo",
                       {"position": [0.5, 0.2, 0.35], "orientation": [0, 1, 0, 0]})
            deadline_ok = True
            break
        except Exception:
            page.wait_for_timeout(500)
    assert deadline_ok, "the 3D view never selected the node"
    page.wait_for_function(
        f"() => document.querySelector('[data-testid=param-{pose_param}-x]').value === '500'",
        timeout=LONG)
    assert page.locator(f"[data-testid=param-{pose_param}-y]").input_value() == "200"
    assert re.match(r"rev \d+ •", page.locator("[data-testid=revision]").inner_text())
    page.click("[data-testid=save]")
    page.wait_for_selector("[data-testid=message]:has-text('saved posed')")
    saved = server.api("GET", "api/programs/posed")["program"]
    node = [n for n in saved["routines"][0]["nodes"] if n["id"] == "target"][0]
    assert node["params"][pose_param]["position"] == [0.5, 0.2, 0.35]
    # "Teach" sets the pose from the robot's current TCP.
    tcp = server.api("GET", "api/scene/joints?cell=ur5_bin")["tcp_pose"]
    page.click(f"[data-testid=param-{pose_param}-teach]")
    want = str(round(tcp["position"][0] * 1000, 1)).removesuffix(".0")
    page.wait_for_function(
        f"() => document.querySelector('[data-testid=param-{pose_param}-x]').value === '{want}'",
        timeout=LONG)


def test_pose_per_object_type_is_edited_in_the_form(page, server):
    prog = counter_program("per_type")
    prog["routines"][0]["nodes"].append(
        {"id": "place", "type": "MoveToObjectPose", "position": [300, 200],
         "params": {"target": {"position": [0.1, 0.5, 0.2], "orientation": [1, 0, 0, 0]}}})
    server.api("PUT", "api/programs/per_type", {"program": prog, "revision": 0})
    open_ide(page, server, "per_type")
    wait_compiled(page)  # the page has settled: catalog, program, scenes, first diagnostics
    select_node(page, "place", "param-target-per-type")
    # One pose becomes a map object type → pose, the first type from the cell's scenes.
    click_in_form(page, "place", "param-target-per-type")
    page.wait_for_selector("[data-testid=param-target-map]")
    assert page.input_value("[data-testid=param-target-type-0]") == "part_a"
    assert page.input_value("[data-testid=param-target-0-x]") == "100"
    # A second type starts as a copy of the last pose, gets its own name and position.
    page.click("[data-testid=param-target-add]")
    assert page.input_value("[data-testid=param-target-type-1]") == "part_b"
    page.fill("[data-testid=param-target-1-x]", "250")
    page.click("[data-testid=save]")
    page.wait_for_selector("[data-testid=message]:has-text('saved per_type')")
    saved = server.api("GET", "api/programs/per_type")["program"]
    target = [n for n in saved["routines"][0]["nodes"] if n["id"] == "place"][0]["params"]["target"]
    assert target == {"part_a": {"position": [0.1, 0.5, 0.2], "orientation": [1, 0, 0, 0]},
                      "part_b": {"position": [0.25, 0.5, 0.2], "orientation": [1, 0, 0, 0]}}
    # A type removed, then back to one pose for every type.
    page.click("[data-testid=param-target-remove-0]")
    assert page.input_value("[data-testid=param-target-type-0]") == "part_b"
    page.click("[data-testid=param-target-single]")
    page.wait_for_selector("[data-testid=param-target-per-type]")
    assert page.input_value("[data-testid=param-target-x]") == "250"


def test_a_workspace_cell_is_offered_and_a_pose_is_given_in_a_cell_frame(page, server):
    import yaml

    data = yaml.safe_load((ROOT / "samples" / "cells" / "ur5_bin.yaml").read_text())
    (server.workspace / "cells").mkdir(exist_ok=True)
    (server.workspace / "cells" / "my_cell.yaml").write_text(
        yaml.safe_dump({**data, "name": "my_cell"}))
    prog = counter_program("framed")
    prog["routines"][0]["nodes"].append(
        {"id": "go", "type": "MovePose", "position": [300, 200],
         "params": {"target": {"position": [0.1, 0.0, 0.2], "orientation": [0, 1, 0, 0]}}})
    server.api("PUT", "api/programs/framed", {"program": prog, "revision": 0})
    open_ide(page, server, "framed")
    # the cell picker groups the cells by source: the user's cell is there
    page.wait_for_selector("[data-testid=program-cell] optgroup[label=workspace] "
                           "option[value=my_cell]", state="attached", timeout=LONG)
    # the scene choice lists the scenes that serve the program's cell
    page.wait_for_selector("[data-testid=scene-select] option[value=bin_parts]",
                           state="attached", timeout=LONG)
    scenes = page.eval_on_selector_all("[data-testid=scene-select] option",
                                       "os => os.map(o => o.value)")
    assert "bin_parts" in scenes and "bin_mixed" not in scenes and "stations" not in scenes
    page.click("[data-testid=node-go]")
    frames = page.eval_on_selector_all("[data-testid=param-target-frame] option",
                                       "os => os.map(o => o.value)")
    assert frames == ["world", "table", "tray", "bin"]
    page.select_option("[data-testid=param-target-frame]", "tray")
    assert page.input_value("[data-testid=param-target-x]") == "100"  # values now in the tray
    page.fill("[data-testid=param-target-z]", "150")
    page.click("[data-testid=save]")
    page.wait_for_selector("[data-testid=message]:has-text('saved framed')")
    saved = server.api("GET", "api/programs/framed")["program"]
    target = [n for n in saved["routines"][0]["nodes"] if n["id"] == "go"][0]["params"]["target"]
    assert target == {"position": [0.1, 0.0, 0.15], "orientation": [0, 1, 0, 0], "frame": "tray"}
    wait_compiled(page)
    assert {"code": "E_BAD_PARAM", "node": "go"} not in problems(page)


def test_failed_run_points_at_the_node_and_invoke_shows_callee_exits(page, server):
    prog = counter_program("failing")
    main = prog["routines"][0]
    # The branch reads a variable that is not a number: the run fails at `check`.
    main["nodes"][3]["params"]["condition"] = "i < 'four'"
    # An invoke of a plan-routine shows the callee's exits and PlanFailure (an exception port).
    prog["routines"].append({
        "name": "sub", "kind": "plan",
        "nodes": [{"id": "entry", "type": "PlanRoutineEntry", "position": [0, 0]},
                  {"id": "ok", "type": "RoutineExit", "params": {"name": "placed"},
                   "position": [0, 150]}],
        "edges": [{"from": "entry", "port": "next", "to": "ok"}]})
    main["nodes"].append({"id": "inv", "type": "RoutineInvoke", "params": {"routine": "sub"},
                          "position": [400, 300]})
    main["edges"] += [{"from": "inv", "port": "placed", "to": "end"},
                      {"from": "inv", "port": "PlanFailure", "to": "end"}]
    server.api("PUT", "api/programs/failing", {"program": prog, "revision": 0})
    open_ide(page, server, "failing")
    page.wait_for_selector("[data-testid=port-inv-placed]")
    assert "exception" in page.locator("[data-testid=port-inv-PlanFailure]").get_attribute("class")
    assert "exception" not in page.locator("[data-testid=port-inv-placed]").get_attribute("class")
    assert page.locator("[data-testid=tab-sub]").count() == 1
    wait_compiled(page)
    page.click("[data-testid=run]")
    page.wait_for_function(
        "() => document.querySelector('[data-testid=run-status]').textContent === 'failed'",
        timeout=LONG)
    page.wait_for_selector("[data-testid=node-check][data-state=failed]")
    page.click("[data-testid=bottom-problems]")
    err = page.locator("[data-testid=run-error]").inner_text()
    assert "main/check" in err
    # The run banner names the failing node; a click selects it and shows its parameters.
    banner = page.locator("[data-testid=run-banner]")
    assert "main / check" in banner.inner_text()
    page.locator("[data-testid=node-inv]").click()
    banner.click()
    page.wait_for_selector("[data-testid=param-condition]")
    # The invoke's PlanFailure edge is drawn as an exception edge.
    assert "edge-exception" in page.locator(
        ".react-flow__edge[data-id='inv:PlanFailure']").get_attribute("class")


def test_export_and_import_a_program_file(page, server, tmp_path):
    server.api("PUT", "api/programs/exported", {"program": counter_program("exported"),
                                                "revision": 0})
    open_ide(page, server, "exported")
    page.click("[data-testid=toolbar-more]")  # Export is under More…
    with page.expect_download() as dl:
        page.click("[data-testid=export]")
    path = tmp_path / "exported.json"
    dl.value.save_as(path)
    doc = json.loads(path.read_text())
    assert doc["format"] == "kilobot.program/1" and doc["routines"][0]["name"] == "main"
    # Import a changed copy: it opens unsaved, and saving creates a new program.
    doc["name"] = "imported"
    doc["routines"][0]["nodes"][2]["params"]["seconds"] = 0.5
    path.write_text(json.dumps(doc))
    page.set_input_files("[data-testid=import]", str(path))
    page.wait_for_function(
        "() => document.querySelector('[data-testid=program-name]').value === 'imported'")
    assert page.locator("[data-testid=revision]").inner_text().endswith("•")
    page.click("[data-testid=save]")
    page.wait_for_selector("[data-testid=message]:has-text('saved imported')")
    stored = server.api("GET", "api/programs/imported")["program"]
    assert stored["routines"][0]["nodes"][2]["params"]["seconds"] == 0.5
    # A file that is not a program is refused with a message.
    bad = tmp_path / "bad.json"
    bad.write_text("[1, 2]")
    page.set_input_files("[data-testid=import]", str(bad))
    page.wait_for_selector("[data-testid=message]:has-text('cannot import bad.json')")


def card_boxes(page) -> dict[str, dict]:
    """Screen boxes of the node cards on the canvas."""
    return page.eval_on_selector_all(
        ".kilo-node", "els => Object.fromEntries(els.map(e => [e.dataset.nodeId, "
        "(({x, y, width, height}) => ({x, y, width, height}))(e.getBoundingClientRect())]))")


def overlapping(boxes: dict[str, dict]) -> list[tuple[str, str]]:
    items = sorted(boxes.items())
    out = []
    for i, (a, p) in enumerate(items):
        for b, q in items[i + 1:]:
            if (p["x"] < q["x"] + q["width"] and q["x"] < p["x"] + p["width"]
                    and p["y"] < q["y"] + q["height"] and q["y"] < p["y"] + p["height"]):
                out.append((a, b))
    return out


def zoom(page) -> float:
    t = page.eval_on_selector(".react-flow__viewport", "e => e.style.transform")
    return float(re.search(r"scale\(([\d.]+)\)", t).group(1))


def test_layout_readable_zoom_loops_and_panels(page, server):
    # A program without positions is laid out on open: no two cards overlap.
    prog = counter_program("unplaced")
    for n in prog["routines"][0]["nodes"]:
        del n["position"]
    server.api("PUT", "api/programs/unplaced", {"program": prog, "revision": 0})
    open_ide(page, server, "unplaced")
    page.wait_for_function(
        "() => new Set([...document.querySelectorAll('.react-flow__node')]"
        ".map(e => e.style.transform)).size === 6", timeout=LONG)
    assert overlapping(card_boxes(page)) == []
    # The loop edge (check:true → inc) is told apart; the branch's edges are labelled.
    assert "edge-back" in page.locator(".react-flow__edge[data-id='check:true']").get_attribute(
        "class")
    labels = page.locator(".edge-label").all_inner_texts()
    assert "true" in labels and "false" in labels
    # Pile every card on one spot, then "Layout" spreads them again (and undo restores).
    piled = counter_program("piled")
    for n in piled["routines"][0]["nodes"]:
        n["position"] = [0, 0]
    server.api("PUT", "api/programs/piled", {"program": piled, "revision": 0})
    open_ide(page, server, "piled")
    wait_compiled(page)
    assert len(overlapping(card_boxes(page))) > 0
    page.click("[data-testid=layout]")
    page.wait_for_function(
        "() => new Set([...document.querySelectorAll('.react-flow__node')]"
        ".map(e => e.style.transform)).size === 6", timeout=LONG)
    page.wait_for_timeout(300)
    assert overlapping(card_boxes(page)) == []
    # A long routine is not shrunk below a readable zoom: the view shows its top instead.
    name = shipped_sample()
    if name is not None:
        open_ide(page, server, name)
        page.wait_for_timeout(500)
        # The shipped samples are laid out: their cards do not overlap.
        assert overlapping(card_boxes(page)) == []
        page.click("[data-testid=fit]")
        page.wait_for_timeout(300)
        assert zoom(page) >= 0.74
        entry = page.locator("[data-testid=node-entry]").bounding_box()
        canvas = page.locator("[data-testid=canvas]").bounding_box()
        assert canvas["y"] <= entry["y"] <= canvas["y"] + canvas["height"] / 2
    # The right-hand panel is resized by dragging its edge.
    before = page.locator(".side").bounding_box()["width"]
    bar = page.locator("[data-testid=split-side]").bounding_box()
    page.mouse.move(bar["x"] + bar["width"] / 2, bar["y"] + 200)
    page.mouse.down()
    page.mouse.move(bar["x"] - 100, bar["y"] + 200, steps=8)
    page.mouse.up()
    after = page.locator(".side").bounding_box()["width"]
    assert after == pytest.approx(before + 100 + bar["width"] / 2, abs=6)
