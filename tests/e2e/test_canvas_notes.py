"""Notes and groups on the canvas: a note is written and resized in place, a group frames the
selected nodes and moves them when its title is dragged; both are saved in the routine's
editor-only lists and never change what the program does."""

from __future__ import annotations

from tests.e2e.test_canvas_quick_add import program
from tests.e2e.test_ide import LONG, open_ide, wait_compiled
from tests.e2e.test_ide_editing import centre, put


def saved_routine(page, server, name: str) -> dict:
    page.keyboard.press("Control+s")
    page.wait_for_selector("[data-testid=revision][data-dirty='0']", timeout=LONG)
    return server.api("GET", f"api/programs/{name}")["program"]["routines"][0]


def position(routine: dict, node: str) -> list[float]:
    return next(n["position"] for n in routine["nodes"] if n["id"] == node)


def test_a_note_is_written_on_the_canvas_and_saved(page, server):
    put(server, "notes", program("notes"))
    open_ide(page, server, "notes")
    wait_compiled(page)
    problems = page.locator("[data-testid=bottom-problems]").inner_text()
    page.click("[data-testid=add-note]")
    page.wait_for_selector("[data-testid=note-text]", timeout=LONG)
    page.dblclick("[data-testid=note-text]")
    page.keyboard.type("Pick the big parts first.")
    page.keyboard.press("Enter")  # a new line in a note; Ctrl+Enter (or a click away) keeps it
    page.keyboard.type("Then the rest.")
    page.keyboard.press("Control+Enter")
    page.wait_for_function(
        "() => document.querySelector('[data-testid=note-text]').textContent"
        ".includes('Then the rest.')")
    r = saved_routine(page, server, "notes")
    [note] = r["notes"]
    assert note["text"] == "Pick the big parts first.\nThen the rest."
    # Delete removes the selected note, and nothing else
    page.click("[data-testid=note-text]")
    page.keyboard.press("Delete")
    page.wait_for_selector("[data-testid=note-text]", state="detached", timeout=LONG)
    r = saved_routine(page, server, "notes")
    assert not r.get("notes") and len(r["nodes"]) == 3
    wait_compiled(page)
    assert page.locator("[data-testid=bottom-problems]").inner_text() == problems


def test_a_group_frames_its_nodes_and_moves_them(page, server):
    put(server, "groups", program("groups"))
    open_ide(page, server, "groups")
    wait_compiled(page)
    assert page.locator("[data-testid=add-group]").is_disabled()
    page.click("[data-testid=node-entry]")
    page.click("[data-testid=node-end]", modifiers=["Shift"])
    page.click("[data-testid=add-group]")
    head = page.locator(".canvas-group-head")
    head.wait_for(timeout=LONG)
    frame = page.locator(".react-flow__node-group").bounding_box()
    for node in ("entry", "end"):
        b = page.locator(f"[data-testid=node-{node}]").bounding_box()
        assert frame["x"] < b["x"] and b["x"] + b["width"] < frame["x"] + frame["width"]
        assert frame["y"] < b["y"] and b["y"] + b["height"] < frame["y"] + frame["height"]
    page.dblclick("[data-testid=group-label]")
    page.keyboard.press("Control+a")
    page.keyboard.type("Start and end")
    page.keyboard.press("Enter")
    page.wait_for_function(
        "() => document.querySelector('[data-testid=group-label]').textContent === 'Start and end'")
    before = saved_routine(page, server, "groups")
    assert before["groups"][0]["label"] == "Start and end"
    assert sorted(before["groups"][0]["nodes"]) == ["end", "entry"]
    # dragging the title moves the framed nodes, not the one outside
    x, y = centre(page, ".canvas-group-head")
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x - 90, y + 50, steps=12)
    page.mouse.up()
    after = saved_routine(page, server, "groups")
    for node in ("entry", "end"):
        (x0, y0), (x1, y1) = position(before, node), position(after, node)
        assert x1 < x0 - 30 and y1 > y0 + 15, (node, (x0, y0), (x1, y1))
    assert position(after, "pause") == position(before, "pause")
    # deleting a framed node takes it out of the group
    page.click("[data-testid=node-end]")
    page.keyboard.press("Delete")
    page.wait_for_selector("[data-testid=node-end]", state="detached")
    assert saved_routine(page, server, "groups")["groups"][0]["nodes"] == ["entry"]
