"""Editing and running in the IDE as a person does it: undo steps, unsaved edits, Ctrl+S in a
field, a run stream that drops, a reload mid-run, cards that keep their size, the layout engine
loaded on demand."""

from __future__ import annotations

import json
import re

from tests.e2e.test_ide import LONG, counter_program, open_ide, select_node, wait_compiled
from tests.wait_helpers import until_sync


def undo_steps(page) -> int:
    return int(page.get_attribute("[data-testid=undo]", "data-steps"))


def wait_steps(page, n: int):
    page.wait_for_selector(f"[data-testid=undo][data-steps='{n}']", timeout=LONG)


def wait_status(page, *statuses: str, timeout: int = LONG):
    page.wait_for_function(
        "s => s.includes(document.querySelector('[data-testid=run-status]').textContent)",
        arg=list(statuses), timeout=timeout)


def type_into(page, selector: str, text: str):
    """Click a field and type ``text`` over its content, key by key."""
    page.click(selector)
    page.keyboard.press("Control+a")
    page.keyboard.type(text)


def centre(page, selector: str) -> tuple[float, float]:
    b = page.locator(selector).bounding_box()
    return b["x"] + b["width"] / 2, b["y"] + b["height"] / 2


def counter_trace() -> list[str]:
    return ["main/entry"] + ["main/inc", "main/wait", "main/check"] * 4 + ["main/log", "main/end"]


def endless_program(name: str) -> dict:
    """The counter program, counting far enough to run until it is stopped."""
    prog = counter_program(name)
    prog["routines"][0]["nodes"][3]["params"]["condition"] = "i < 1000000"
    return prog


def put(server, name: str, prog: dict):
    try:
        rev = server.api("GET", f"api/programs/{name}")["revision"]
    except Exception:
        rev = 0
    server.api("PUT", f"api/programs/{name}", {"program": prog, "revision": rev})


def stop_going_runs(server):
    for r in server.api("GET", "api/runs")["runs"]:
        if r["status"] in ("starting", "running", "paused"):
            try:
                server.api("POST", f"api/runs/{r['run_id']}/stop")
            except Exception:
                pass


def test_typing_in_a_field_and_dragging_a_card_are_one_undo_step_each(page, server):
    put(server, "undo_steps", counter_program("undo_steps"))
    open_ide(page, server, "undo_steps")
    wait_compiled(page)
    assert undo_steps(page) == 0
    select_node(page, "wait", "param-seconds")
    type_into(page, "[data-testid=param-seconds]", "0.75")
    wait_steps(page, 1)
    type_into(page, "[data-testid=node-label]", "pause")
    wait_steps(page, 2)
    # Drag a card with the mouse: a dozen moves, one step.
    before = page.get_attribute(".react-flow__node[data-id=log]", "style")
    x, y = centre(page, "[data-testid=node-log] .kilo-node-head")
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + 120, y + 60, steps=12)
    page.mouse.up()
    wait_steps(page, 3)
    assert page.get_attribute(".react-flow__node[data-id=log]", "style") != before
    # Undo: the drag, then the whole label, then the whole number.
    page.locator("[data-testid=canvas]").click(position={"x": 5, "y": 5})
    page.keyboard.press("Control+z")
    page.wait_for_function(
        "s => document.querySelector('.react-flow__node[data-id=log]').getAttribute('style') === s",
        arg=before)
    page.keyboard.press("Control+z")
    wait_steps(page, 1)
    select_node(page, "wait", "param-seconds")
    assert page.input_value("[data-testid=node-label]") == ""
    assert page.input_value("[data-testid=param-seconds]") == "0.75"
    page.click("[data-testid=undo]")
    wait_steps(page, 0)
    page.wait_for_function(
        "() => document.querySelector('[data-testid=param-seconds]').value === '0.25'")


def test_new_asks_before_discarding_and_leaving_the_page_is_guarded(page, server):
    put(server, "guarded", counter_program("guarded"))
    open_ide(page, server, "guarded")
    wait_compiled(page)
    select_node(page, "wait", "param-seconds")
    type_into(page, "[data-testid=param-seconds]", "0.5")
    page.wait_for_selector("[data-testid=revision][data-dirty='1']")
    # New with unsaved edits asks first; declining keeps the program and its edit.
    dialogs = []

    def on_dialog(d):
        dialogs.append(d.type)
        d.dismiss()

    page.on("dialog", on_dialog)
    page.click("[data-testid=new]")
    assert dialogs == ["confirm"]
    assert page.input_value("[data-testid=program-name]") == "guarded"
    assert page.input_value("[data-testid=param-seconds]") == "0.5"
    # Leaving the page with unsaved edits is guarded too.
    page.remove_listener("dialog", on_dialog)
    with page.expect_event("dialog") as d:
        page.close(run_before_unload=True)
    assert d.value.type == "beforeunload"
    d.value.dismiss()
    assert not page.is_closed()
    assert page.input_value("[data-testid=param-seconds]") == "0.5"
    # Once saved, New asks nothing.
    page.click("[data-testid=save]")
    page.wait_for_selector("[data-testid=message]:has-text('saved guarded')")
    page.wait_for_selector("[data-testid=revision][data-dirty='0']")
    asked = []
    page.on("dialog", lambda dd: (asked.append(dd.type), dd.dismiss()))
    page.click("[data-testid=new]")
    page.click("[data-testid=new-empty]")
    page.wait_for_function(
        "() => document.querySelector('[data-testid=program-name]').value === 'untitled'")
    assert asked == []


def test_ctrl_s_in_a_form_field_saves_the_program(page, server):
    put(server, "keyed", counter_program("keyed"))
    rev = server.api("GET", "api/programs/keyed")["revision"]
    open_ide(page, server, "keyed")
    wait_compiled(page)
    select_node(page, "wait", "param-seconds")
    type_into(page, "[data-testid=param-seconds]", "0.4")
    page.evaluate("() => window.addEventListener('keydown', e => { "
                  "if (e.key === 's') window.__savePrevented = e.defaultPrevented; })")
    page.keyboard.press("Control+s")
    page.wait_for_selector("[data-testid=message]:has-text('saved keyed')")
    assert page.evaluate("() => window.__savePrevented") is True  # not the browser's Save page
    stored = server.api("GET", "api/programs/keyed")
    assert stored["revision"] == rev + 1
    wait = [n for n in stored["program"]["routines"][0]["nodes"] if n["id"] == "wait"][0]
    assert wait["params"] == {"seconds": 0.4}
    # The focus stayed in the field.
    assert page.evaluate("() => document.activeElement.dataset.testid") == "param-seconds"


RUN_EVENTS = re.compile(r"/api/runs/[^/?]+/events")


def test_a_dropped_run_stream_reconnects_from_the_last_event(page, server):
    put(server, "dropped", counter_program("dropped"))
    urls: list[str] = []

    def route(ws):
        urls.append(ws.url)
        srv = ws.connect_to_server()
        if len(urls) > 1:
            return
        state = {"entered": 0, "dropped": False}

        def from_server(msg):
            if state["dropped"]:
                return
            d = json.loads(msg)
            if d.get("type") == "node_entered":
                state["entered"] += 1
                if state["entered"] > 3:  # the link drops in the middle of the run
                    state["dropped"] = True
                    ws.close(code=4000, reason="dropped by the test")
                    srv.close()
                    return
            ws.send(msg)

        srv.on_message(from_server)

    page.route_web_socket(RUN_EVENTS, route)
    open_ide(page, server, "dropped")
    wait_compiled(page)
    page.click("[data-testid=run]")
    wait_status(page, "finished", "failed", "stopped")
    assert page.locator("[data-testid=run-status]").inner_text() == "finished"
    assert len(urls) >= 2, urls
    since = int(re.search(r"[?&]since=(\d+)", urls[1]).group(1))
    assert since > 0
    # Every step once, in order: nothing lost in the gap, nothing shown twice.
    page.click("[data-testid=bottom-trace]")
    assert page.locator("[data-testid=trace-item]").all_inner_texts() == counter_trace()


def test_the_servers_error_is_shown_when_the_stream_lost_the_end_of_the_run(page, server):
    prog = counter_program("lost_end")
    prog["routines"][0]["nodes"][3]["params"]["condition"] = "i < 'four'"
    put(server, "lost_end", prog)

    def route(ws):
        srv = ws.connect_to_server()

        def from_server(msg):
            if json.loads(msg).get("type") != "run_ended":  # the end event is lost
                ws.send(msg)

        srv.on_message(from_server)

    page.route_web_socket(RUN_EVENTS, route)
    open_ide(page, server, "lost_end")
    wait_compiled(page)
    page.click("[data-testid=run]")
    wait_status(page, "failed")
    page.wait_for_selector("[data-testid=node-check][data-state=failed]", timeout=LONG)
    run_id = server.api("GET", "api/runs")["runs"][0]["run_id"]
    error = server.api("GET", f"api/runs/{run_id}")["result"]["error"]
    banner = page.locator("[data-testid=run-banner]").inner_text()
    assert error["message"] in banner and error["code"] in banner, banner
    assert "unknown error" not in banner
    page.click("[data-testid=bottom-problems]")
    assert error["message"] in page.locator("[data-testid=run-error]").inner_text()


def test_a_reload_mid_run_shows_the_run_again_and_no_second_run_starts(page, server, browser):
    put(server, "endless", endless_program("endless"))
    put(server, "other_prog", counter_program("other_prog"))
    try:
        open_ide(page, server, "endless")
        wait_compiled(page)
        page.click("[data-testid=run]")
        page.wait_for_selector("[data-testid^=node-][data-state=active]", timeout=LONG)
        page.reload()
        page.wait_for_selector("[data-testid=node-entry]", timeout=LONG)
        # The run is shown again: status, highlight, trace; Stop is enabled, Run is not.
        wait_status(page, "running")
        page.wait_for_selector("[data-testid^=node-][data-state=active]", timeout=LONG)
        page.wait_for_selector("[data-testid=trace-item]", timeout=LONG)
        assert page.locator("[data-testid=trace-item]").first.inner_text() == "main/entry"
        assert page.locator("[data-testid=stop]").is_enabled()
        assert page.locator("[data-testid=run]").is_disabled()
        # Another program of the same cell, in another tab, does not start a second run on it.
        ctx = browser.new_context(viewport={"width": 1500, "height": 900})
        other = ctx.new_page()
        try:
            open_ide(other, server, "other_prog")
            wait_compiled(other)
            other.click("[data-testid=run]")
            other.wait_for_selector("[data-testid=message]:has-text('is busy')", timeout=LONG)
        finally:
            ctx.close()
        going = [r for r in server.api("GET", "api/runs")["runs"]
                 if r["status"] in ("starting", "running", "paused")]
        assert [r["program"] for r in going] == ["endless"]
        # Stop, from the reloaded page.
        page.click("[data-testid=stop]")
        wait_status(page, "stopped")
    finally:
        stop_going_runs(server)


def test_a_card_keeps_its_size_when_a_diagnostic_appears(page, server):
    put(server, "steady", counter_program("steady"))
    open_ide(page, server, "steady")
    wait_compiled(page)
    assert page.get_attribute("[data-testid=node-check]", "data-diagnostics") == "0"
    card = page.locator("[data-testid=node-check]").bounding_box()
    port = page.locator("[data-testid=handle-check-false]").bounding_box()
    select_node(page, "check", "param-condition")
    type_into(page, "[data-testid=param-condition]", "i <")
    page.wait_for_function(
        "() => document.querySelector('[data-testid=node-check]').dataset.diagnostics !== '0'",
        timeout=LONG)
    # Same size, same ports: the out-port is still under the pointer.
    assert page.locator("[data-testid=node-check]").bounding_box() == card
    assert page.locator("[data-testid=handle-check-false]").bounding_box() == port
    x, y = port["x"] + port["width"] / 2, port["y"] + port["height"] / 2
    page.mouse.move(x, y)
    assert page.evaluate("([x, y]) => document.elementFromPoint(x, y).dataset.testid",
                         [x, y]) == "handle-check-false"
    # The diagnostic is a badge on the card, its message in the tooltip.
    badge = page.locator("[data-testid=node-diag-check]")
    assert badge.is_visible()
    codes = [p["code"] for p in page.eval_on_selector_all(
        "[data-testid=problem][data-node=check]", "els => els.map(e => ({code: e.dataset.code}))")]
    assert codes and codes[0] in badge.get_attribute("title")


def test_the_layout_engine_loads_only_when_a_layout_is_asked_for(page, server):
    put(server, "placed", counter_program("placed"))
    fetched: list[str] = []
    page.on("request", lambda r: fetched.append(r.url))
    open_ide(page, server, "placed")
    wait_compiled(page)
    assert fetched and not [u for u in fetched if "elk" in u]
    with page.expect_request(lambda r: "elk" in r.url):
        page.click("[data-testid=layout]")
    wait_steps(page, 1)


def test_teach_and_two_gizmo_drags_are_three_undo_steps(page, server):
    prog = counter_program("gizmo_steps")
    prog["routines"][0]["nodes"].append(
        {"id": "go", "type": "MovePose", "position": [300, 200],
         "params": {"target": {"position": [0.4, 0.1, 0.3], "orientation": [0, 1, 0, 0]}}})
    put(server, "gizmo_steps", prog)
    open_ide(page, server, "gizmo_steps", view3d=True)
    frame = page.frame_locator("[data-testid=viewer3d]")
    frame.locator("canvas").first.wait_for(state="attached", timeout=LONG)
    page.wait_for_function(
        "() => !document.querySelector('.viewer-head').textContent.includes('connecting')",
        timeout=LONG)
    select_node(page, "go", "param-target-x")
    assert page.input_value("[data-testid=param-target-x]") == "400"
    # Teach takes the robot as the server has it (no run goes: home), not the 3D view's picture
    tcp = server.api("GET", "api/scene/teach?cell=ur5_bin")["tcp_pose"]
    taught = str(round(tcp["position"][0] * 1000, 1)).removesuffix(".0")
    # The taught pose is selected in the 3D view (its gizmo) once the page has told the scene.
    with page.expect_response(lambda r: "api/scene/select" in r.url and r.ok, timeout=LONG):
        page.click("[data-testid=param-target-teach]")
    page.wait_for_function(
        "v => document.querySelector('[data-testid=param-target-x]').value === v", arg=taught,
        timeout=LONG)
    wait_steps(page, 1)

    def gizmo(x: float):
        server.api("POST", "api/scene/gizmo",
                   {"position": [x, 0.2, 0.35], "orientation": [0, 1, 0, 0]})
        page.wait_for_function(
            "v => document.querySelector('[data-testid=param-target-x]').value === v",
            arg=str(round(x * 1000)), timeout=LONG)

    def drag(*xs: float):
        """A press in the 3D view, the gizmo moved through ``xs``, the release."""
        bx, by = centre(page, "[data-testid=viewer3d]")
        page.mouse.move(bx, by)
        page.mouse.down()
        for x in xs:
            gizmo(x)
        page.mouse.up()

    drag(0.45, 0.47, 0.5)
    wait_steps(page, 2)
    drag(0.52, 0.55)
    wait_steps(page, 3)
    page.click("[data-testid=undo]")
    page.wait_for_function(
        "() => document.querySelector('[data-testid=param-target-x]').value === '500'")
    page.click("[data-testid=undo]")
    page.wait_for_function(
        "v => document.querySelector('[data-testid=param-target-x]').value === v", arg=taught)
    page.click("[data-testid=undo]")
    page.wait_for_function(
        "() => document.querySelector('[data-testid=param-target-x]').value === '400'")
    wait_steps(page, 0)


def _holder(held: list):
    def hold(route):
        held.append(route)
    return hold


def test_the_start_up_program_never_replaces_what_the_user_began(page, server):
    """The program the IDE opens first arrives after the user has typed a name, or opened a
    template: what they began stays, the start-up program is not loaded over it."""
    default = server.api("GET", "api/programs")["default"]
    for begin in ("typed", "template"):
        held: list = []
        hold = _holder(held)  # the request is answered when the test says
        page.route(f"**/api/programs/{default}", hold)
        page.goto(server.url + "?view3d=0")
        page.wait_for_selector("[data-testid=palette-Wait]", timeout=LONG)
        until_sync(lambda held=held: held or page.wait_for_timeout(50), "the start-up request")
        if begin == "typed":
            page.fill("[data-testid=program-name]", "my_first")
            expected = "my_first"
        else:
            page.click("[data-testid=new]")
            page.click("[data-testid=new-template-tray_pick_place]:not([disabled])")
            page.wait_for_function(
                "() => document.querySelector('[data-testid=program-name]').value"
                ".startsWith('tray_pick_place')", timeout=LONG)
            expected = page.input_value("[data-testid=program-name]")
        with page.expect_response(lambda r: f"api/programs/{default}" in r.url):
            held[0].continue_()
        # once the answer has been handled (a frame and a task later), nothing replaced it
        page.evaluate("() => new Promise(r => requestAnimationFrame(() => setTimeout(r, 0)))")
        assert page.input_value("[data-testid=program-name]") == expected, begin
        page.unroute(f"**/api/programs/{default}", hold)
