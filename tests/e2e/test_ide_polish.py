"""The smaller things a person meets in the IDE: the wheel scrolls the canvas, a 1280×720
screen keeps the toolbar on one row and the canvas free of the minimap, the timeline fills its
panel with bars one can see and hover, failure marks go once the program is edited, the saved
versions are listed and restored, a save refused as saved elsewhere shows what differs, the Run
control says its speed, nested parameters are titled in words."""

from __future__ import annotations

import re

from tests.e2e.test_ide import LONG, counter_program, open_ide, select_node, wait_compiled
from tests.e2e.test_ide_editing import put, type_into, wait_status


def viewport(page) -> tuple[float, float, float]:
    """The canvas' pan (x, y, px) and zoom, from the React Flow viewport's transform."""
    t = page.eval_on_selector(".react-flow__viewport", "e => e.style.transform")
    m = re.search(r"translate\(([-\d.]+)px, ?([-\d.]+)px\) scale\(([\d.]+)\)", t)
    assert m, t
    return float(m.group(1)), float(m.group(2)), float(m.group(3))


def wait_viewport_changed(page, before: tuple[float, float, float]):
    page.wait_for_function(
        "([x, y, z]) => { const t = document.querySelector('.react-flow__viewport').style.transform;"
        " const m = /translate\\(([-\\d.]+)px, ?([-\\d.]+)px\\) scale\\(([\\d.]+)\\)/.exec(t);"
        " return m && (Math.abs(+m[1] - x) > 0.5 || Math.abs(+m[2] - y) > 0.5"
        " || Math.abs(+m[3] - z) > 1e-4); }",
        arg=list(before), timeout=LONG)


def empty_canvas_point(page) -> tuple[float, float]:
    """A point of the canvas with no card under it (right of the cards, mid-height)."""
    c = page.locator("[data-testid=canvas]").bounding_box()
    right = max(b["x"] + b["width"] for b in page.eval_on_selector_all(
        ".kilo-node", "els => els.map(e => { const r = e.getBoundingClientRect();"
        " return {x: r.x, width: r.width}; })"))
    x = min(c["x"] + c["width"] - 200, max(right + 40, c["x"] + c["width"] * 0.6))
    return x, c["y"] + c["height"] * 0.45


def test_the_wheel_scrolls_the_canvas_and_ctrl_wheel_zooms(page, server):
    put(server, "wheel", counter_program("wheel"))
    open_ide(page, server, "wheel")
    wait_compiled(page)
    page.wait_for_selector("[data-testid=node-end]")
    x, y = empty_canvas_point(page)
    page.mouse.move(x, y)
    before = viewport(page)
    # The wheel scrolls: the canvas moves up, the zoom stays.
    page.mouse.wheel(0, 240)
    wait_viewport_changed(page, before)
    after = viewport(page)
    assert after[2] == before[2], (before, after)
    assert after[1] < before[1] - 20, (before, after)
    # Shift+wheel scrolls sideways.
    page.keyboard.down("Shift")
    page.mouse.wheel(0, 240)
    page.keyboard.up("Shift")
    wait_viewport_changed(page, after)
    side = viewport(page)
    assert side[2] == after[2] and side[0] < after[0] - 20, (after, side)
    # Ctrl+wheel zooms (as a pinch on a touchpad does), towards the pointer.
    page.keyboard.down("Control")
    page.mouse.wheel(0, -240)
    page.keyboard.up("Control")
    wait_viewport_changed(page, side)
    zoomed = viewport(page)
    assert zoomed[2] > side[2] * 1.05, (side, zoomed)


def small_screen_page(browser, server):
    ctx = browser.new_context(viewport={"width": 1280, "height": 720})
    pg = ctx.new_page()
    pg.set_default_timeout(30_000)
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    return ctx, pg, errors


def toolbar_rows(page) -> int:
    """How many rows the toolbar's items take."""
    tops = page.eval_on_selector_all(
        ".toolbar > *", "els => els.filter(e => e.offsetParent !== null)"
        ".map(e => Math.round(e.getBoundingClientRect().top))")
    tops.sort()
    return 1 + sum(1 for a, b in zip(tops, tops[1:], strict=False) if b - a > 12)


def minimap_share(page) -> float:
    """Share of the canvas the minimap (and the canvas' controls) cover."""
    return page.evaluate(
        "() => { const c = document.querySelector('[data-testid=canvas]').getBoundingClientRect();"
        " const m = document.querySelector('.react-flow__minimap');"
        " if (!m) return 0; const r = m.getBoundingClientRect();"
        " return (r.width * r.height) / (c.width * c.height); }")


def test_a_1280x720_screen_keeps_the_toolbar_on_one_row_and_the_canvas_free(browser, server):
    put(server, "small_screen", counter_program("small_screen"))
    ctx, page, errors = small_screen_page(browser, server)
    try:
        open_ide(page, server, "small_screen")
        wait_compiled(page)
        assert toolbar_rows(page) == 1
        # Everything of the toolbar is on screen, nothing cut off at its right end.
        right = page.evaluate(
            "() => Math.max(...[...document.querySelectorAll('.toolbar > *')]"
            ".filter(e => e.offsetParent !== null).map(e => e.getBoundingClientRect().right))")
        assert right <= 1280
        for tid in ("save", "new", "run", "stop", "validate", "history", "run-speed"):
            assert page.locator(f"[data-testid={tid}]").is_visible(), tid
        # The minimap starts hidden on a canvas this small; the canvas' button shows it, small.
        assert page.locator(".react-flow__minimap").count() == 0
        page.click("[data-testid=minimap-toggle]")
        page.wait_for_selector(".react-flow__minimap")
        assert minimap_share(page) < 0.06
        # The choice is kept in this browser.
        page.reload()
        page.wait_for_selector("[data-testid=node-entry]")
        page.wait_for_selector(".react-flow__minimap")
        page.click("[data-testid=minimap-toggle]")
        page.wait_for_selector(".react-flow__minimap", state="detached")
        # The commands that left the toolbar's row are under its ⋯ menu.
        page.click("[data-testid=toolbar-more]")
        page.wait_for_selector("[data-testid=export]", state="visible")
        assert page.locator("[data-testid=copy]").is_visible()
        assert toolbar_rows(page) == 1
    finally:
        ctx.close()
    assert not errors, errors


def plan_program(name: str) -> dict:
    """A loop of three invocations of a plan-routine that moves the robot between two joint
    configurations: plans of milliseconds in a run of seconds."""
    home = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]
    away = [0.3, -1.4, 1.4, -1.57, -1.57, 0.0]
    prog = counter_program(name)
    prog["variables"] = {"i": 0}
    main = prog["routines"][0]
    main["nodes"] = [n for n in main["nodes"] if n["id"] != "wait"] + [
        {"id": "move", "type": "RoutineInvoke", "params": {"routine": "shuttle"},
         "position": [0, 240]}]
    main["edges"] = [e for e in main["edges"] if "wait" not in (e["from"], e["to"])] + [
        {"from": "inc", "port": "next", "to": "move"},
        {"from": "move", "port": "done", "to": "check"}]
    next(n for n in main["nodes"] if n["id"] == "check")["params"]["condition"] = "i < 3"
    prog["routines"].append({
        "name": "shuttle", "kind": "plan",
        "nodes": [
            {"id": "entry", "type": "PlanRoutineEntry", "position": [0, 0]},
            {"id": "there", "type": "MoveJoint", "params": {"target": away}, "position": [0, 120]},
            {"id": "back", "type": "MoveJoint", "params": {"target": home}, "position": [0, 240]},
            {"id": "done", "type": "RoutineExit", "params": {"name": "done"},
             "position": [0, 360]}],
        "edges": [{"from": "entry", "port": "next", "to": "there"},
                  {"from": "there", "port": "next", "to": "back"},
                  {"from": "back", "port": "next", "to": "done"}]})
    return prog


def test_the_timeline_fills_its_panel_and_short_bars_show_their_times(page, server):
    put(server, "timeline", plan_program("timeline"))
    open_ide(page, server, "timeline")
    wait_compiled(page)
    assert page.locator("[data-testid=compile-state]").inner_text() == "ok"
    page.click("[data-testid=run]")
    wait_status(page, "finished", "failed", "stopped", timeout=180_000)
    assert page.locator("[data-testid=run-status]").inner_text() == "finished"
    page.click("[data-testid=bottom-timeline]")
    page.wait_for_selector("[data-testid=timeline-row]")
    assert page.locator("[data-testid=timeline-row]").count() == 3
    # The chart is as wide as its panel, not a fixed 560 px.
    box = page.locator("[data-testid=timeline-box]").bounding_box()
    svg = page.locator("[data-testid=timeline]").bounding_box()
    assert box["width"] > 600 and abs(svg["width"] - box["width"]) <= 2, (box, svg)
    # Plans of milliseconds in a run of seconds are still bars one can see and point at.
    widths = page.eval_on_selector_all(
        "[data-testid=tl-plan]", "els => els.map(e => e.getBoundingClientRect().width)")
    assert len(widths) == 3 and min(widths) >= 5, widths
    # Hovering a bar tells its times.
    b = page.locator("[data-testid=tl-plan]").first.bounding_box()
    px, py = b["x"] + b["width"] / 2, b["y"] + b["height"] / 2
    page.mouse.move(px, py)
    tip = page.evaluate(
        "([x, y]) => { const e = document.elementFromPoint(x, y);"
        " return e && e.querySelector('title') ? e.querySelector('title').textContent : null; }",
        [px, py])
    assert tip and tip.startswith("shuttle #1"), tip
    assert re.search(r"planning \d+\.\d\d–\d+\.\d\d s \(\d+\.\d{3} s\)", tip), tip


def failing_program(name: str) -> dict:
    prog = counter_program(name)
    # The branch compares a number with a text: the run fails at `check`.
    prog["routines"][0]["nodes"][3]["params"]["condition"] = "i < 'four'"
    return prog


def test_a_failure_mark_goes_once_the_program_is_edited(page, server):
    put(server, "stale_marks", failing_program("stale_marks"))
    open_ide(page, server, "stale_marks")
    wait_compiled(page)
    page.click("[data-testid=run]")
    wait_status(page, "failed")
    page.wait_for_selector("[data-testid=node-check][data-state=failed]")
    banner = page.locator("[data-testid=run-banner]")
    assert banner.get_attribute("data-earlier") == "0"
    # Moving a card is no change of the program: the mark stays.
    head = page.locator("[data-testid=node-log] .kilo-node-head").bounding_box()
    page.mouse.move(head["x"] + 20, head["y"] + head["height"] / 2)
    page.mouse.down()
    page.mouse.move(head["x"] + 80, head["y"] + head["height"] / 2 + 30, steps=8)
    page.mouse.up()
    page.wait_for_selector("[data-testid=undo][data-steps='1']")
    assert page.locator("[data-testid=node-check][data-state=failed]").count() == 1
    # Fixing the condition: the mark of the earlier version goes, the banner says why.
    select_node(page, "check", "param-condition")
    type_into(page, "[data-testid=param-condition]", "i < 4")
    page.wait_for_selector("[data-testid=run-banner][data-earlier='1']")
    assert page.locator("[data-testid=node-check][data-state=failed]").count() == 0
    assert page.locator("[data-testid=node-check] .badge.failed").count() == 0
    assert "earlier version" in banner.inner_text()
    # Undo back to the version that ran: its mark is shown again.
    page.locator("[data-testid=canvas]").click(position={"x": 5, "y": 60})
    page.click("[data-testid=undo]")
    page.wait_for_selector("[data-testid=node-check][data-state=failed]")
    assert banner.get_attribute("data-earlier") == "0"


def test_history_lists_the_saved_versions_compares_and_restores_one(page, server):
    prog = counter_program("versions")
    put(server, "versions", prog)
    for seconds in (0.5, 0.75):
        prog["routines"][0]["nodes"][2]["params"]["seconds"] = seconds
        put(server, "versions", prog)
    open_ide(page, server, "versions")
    wait_compiled(page)
    assert page.locator("[data-testid=revision]").inner_text().startswith("rev 3")
    page.click("[data-testid=history]")
    page.wait_for_selector("[data-testid=history-item]")
    revs = page.eval_on_selector_all("[data-testid=history-item]",
                                     "els => els.map(e => +e.dataset.revision)")
    assert revs == [2, 1]
    assert page.get_attribute("[data-testid=history-current]", "data-revision") == "3"
    first = page.locator("[data-testid=history-item][data-revision='1']").inner_text()
    assert re.search(r"\d+(\.\d)? kB|\d+ B", first), first
    # Compare revision 1 with the program in the editor: the Wait's seconds differ.
    page.click("[data-testid=history-compare-1]")
    page.wait_for_selector("[data-testid=history-diff-item]")
    rows = page.locator("[data-testid=history-diff-item]").all_inner_texts()
    assert len(rows) == 1 and "main / wait: seconds" in rows[0], rows
    assert "0.25" in rows[0] and "0.75" in rows[0], rows
    # Restore it: asked first, then saved as revision 4 and opened.
    page.once("dialog", lambda d: d.accept())
    page.click("[data-testid=history-restore-1]")
    page.wait_for_function(
        "() => document.querySelector('[data-testid=revision]').textContent.startsWith('rev 4')")
    stored = server.api("GET", "api/programs/versions")
    assert stored["revision"] == 4
    assert stored["program"]["routines"][0]["nodes"][2]["params"]["seconds"] == 0.25
    page.wait_for_function(
        "() => document.querySelectorAll('[data-testid=history-item]').length === 3")
    select_node(page, "wait", "param-seconds")
    assert page.input_value("[data-testid=param-seconds]") == "0.25"


def test_a_save_refused_as_saved_elsewhere_shows_the_diff_to_keep_mine_or_take_theirs(
        page, server):
    prog = counter_program("contested")
    put(server, "contested", prog)
    open_ide(page, server, "contested")
    wait_compiled(page)
    select_node(page, "wait", "param-seconds")
    type_into(page, "[data-testid=param-seconds]", "0.6")
    page.wait_for_selector("[data-testid=revision][data-dirty='1']")
    # Someone else saves another change meanwhile.
    theirs = counter_program("contested")
    theirs["routines"][0]["nodes"][4]["params"]["message"] = "theirs: {i}"
    put(server, "contested", theirs)
    page.click("[data-testid=save]")
    page.wait_for_selector("[data-testid=conflict-dialog]")
    rows = {r.split("\t")[0]: r.split("\t")[1:] for r in page.locator(
        "[data-testid=conflict-diff-item]").all_inner_texts()}
    assert rows == {"main / wait: seconds": ["0.6", "0.25"],
                    "main / log: message": ['"counted to {i}"', '"theirs: {i}"']}, rows
    # Keep mine: saved over theirs (which stays in the history).
    page.click("[data-testid=conflict-overwrite]")
    page.wait_for_selector("[data-testid=conflict-dialog]", state="detached")
    page.wait_for_selector("[data-testid=revision][data-dirty='0']")
    stored = server.api("GET", "api/programs/contested")
    assert stored["revision"] == 3
    assert stored["program"]["routines"][0]["nodes"][2]["params"]["seconds"] == 0.6
    assert [v["revision"] for v in server.api("GET", "api/programs/contested/history")[
        "versions"]][:1] == [2]
    # Again, and this time take theirs: the editor shows their program.
    type_into(page, "[data-testid=param-seconds]", "0.9")
    put(server, "contested", theirs)
    page.click("[data-testid=save]")
    page.wait_for_selector("[data-testid=conflict-dialog]")
    page.click("[data-testid=conflict-reload]")
    page.wait_for_selector("[data-testid=conflict-dialog]", state="detached")
    page.wait_for_function(
        "() => document.querySelector('[data-testid=revision]').textContent.startsWith('rev 4')")
    select_node(page, "wait", "param-seconds")
    assert page.input_value("[data-testid=param-seconds]") == "0.25"


def test_the_run_control_says_its_speed_and_the_run_asks_for_it(page, server):
    put(server, "speedy", counter_program("speedy"))
    open_ide(page, server, "speedy")
    wait_compiled(page)
    options = page.eval_on_selector_all("[data-testid=run-speed] option",
                                        "els => els.map(e => e.textContent)")
    assert options == ["×0.5", "×1", "×2", "×5", "max"]
    assert page.input_value("[data-testid=run-speed]") == "1"
    page.select_option("[data-testid=run-speed]", label="×2")
    with page.expect_request(lambda r: r.url.endswith("/api/runs") and r.method == "POST") as rq:
        page.click("[data-testid=run]")
    body = rq.value.post_data_json
    assert body["speed"] == 2 and "time_scale" not in body, body
    wait_status(page, "finished", "failed", "stopped")
    runs = [r for r in server.api("GET", "api/runs")["runs"] if r["program"] == "speedy"]
    assert runs and runs[0]["speed"] == 2


def test_nested_parameters_are_titled_in_words(page, server):
    prog = counter_program("nested_titles")
    main = prog["routines"][0]
    main["nodes"].append({"id": "home", "type": "MoveJoint",
                          "params": {"target": [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]},
                          "position": [400, 120]})
    put(server, "nested_titles", prog)
    open_ide(page, server, "nested_titles")
    wait_compiled(page)
    field = "param-trajectory_config.max_planning_s"
    select_node(page, "home", field.replace(".", "\\."))
    names = page.eval_on_selector_all(
        "[data-testid='param-trajectory_config.max_planning_s']",
        "els => els.map(e => e.closest('.field').querySelector('.field-name').textContent)")
    assert names == ["Max planning (s)"], names
    titles = page.eval_on_selector_all(".side .field-name", "els => els.map(e => e.textContent)")
    assert "Singularity check" in titles and not any(t.endswith(" S") for t in titles), titles
