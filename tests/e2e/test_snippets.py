"""Snippets: the selected nodes saved by name, offered in the palette, inserted into another
program with fresh ids and their wires; a snippet the server refuses says why in the box."""

from __future__ import annotations

from tests.e2e.test_canvas_quick_add import empty_point, program
from tests.e2e.test_ide import LONG, counter_program, open_ide, wait_compiled
from tests.e2e.test_ide_editing import put


def test_save_a_selection_as_a_snippet_and_insert_it_elsewhere(page, server):
    put(server, "snip_from", counter_program("snip_from"))
    put(server, "snip_to", program("snip_to"))
    open_ide(page, server, "snip_from")
    wait_compiled(page)
    assert page.locator("[data-testid=save-snippet-open]").is_disabled()
    # an entry node cannot go in a snippet: the server's reason is shown, nothing is saved
    page.click("[data-testid=node-entry]")
    page.click("[data-testid=node-inc]", modifiers=["Shift"])
    page.click("[data-testid=save-snippet-open]")
    page.fill("[data-testid=snippet-name]", "with_entry")
    page.click("[data-testid=snippet-save]")
    page.wait_for_selector("[data-testid=snippet-error]", timeout=LONG)
    assert "entry node" in page.inner_text("[data-testid=snippet-error]")
    page.keyboard.press("Escape")
    page.wait_for_selector("[data-testid=save-snippet]", state="detached")
    # the counting loop: increase, wait, branch (a click on the empty canvas clears the selection)
    page.mouse.click(*empty_point(page, 0.9, 0.9))
    page.click("[data-testid=node-inc]")
    for node in ("wait", "check"):
        page.click(f"[data-testid=node-{node}]", modifiers=["Shift"])
    page.click("[data-testid=save-snippet-open]")
    page.fill("[data-testid=snippet-name]", "count_loop")
    page.fill("[data-testid=snippet-description]", "count i up with a pause")
    page.click("[data-testid=snippet-save]")
    page.wait_for_selector("[data-testid=snippet-count_loop]", timeout=LONG)
    [info] = server.api("GET", "api/snippets")["snippets"]
    assert (info["name"], info["nodes"]) == ("count_loop", 3)

    # another program: drag the snippet from the palette onto the canvas
    page.select_option("[data-testid=program-select]", "snip_to")
    page.wait_for_function(
        "() => document.querySelector('[data-testid=program-name]').value === 'snip_to'")
    page.wait_for_selector("[data-testid=node-pause]", timeout=LONG)
    page.drag_and_drop("[data-testid=snippet-count_loop]", "[data-testid=canvas] .react-flow__pane",
                       target_position=_offset(page, 0.25, 0.5))
    for node in ("increase_counter_1", "wait_1", "branch_1"):
        page.wait_for_selector(f"[data-testid=node-{node}]", timeout=LONG)
    page.keyboard.press("Control+s")
    page.wait_for_selector("[data-testid=revision][data-dirty='0']", timeout=LONG)
    r = server.api("GET", "api/programs/snip_to")["program"]["routines"][0]
    edges = {(e["from"], e["port"], e["to"]) for e in r["edges"]}
    assert {("increase_counter_1", "next", "wait_1"), ("wait_1", "next", "branch_1"),
            ("branch_1", "true", "increase_counter_1")} <= edges
    assert next(n for n in r["nodes"] if n["id"] == "branch_1")["params"] == {"condition": "i < 4"}

    # delete it from the palette: the browser asks first; cancelled, it stays
    asked: list[str] = []

    def answer(accept: bool):
        def on_dialog(d):
            asked.append(d.message)
            d.accept() if accept else d.dismiss()
        return on_dialog

    page.once("dialog", answer(False))
    page.click("[data-testid=snippet-delete-count_loop]")
    assert asked == ["Delete the snippet count_loop?"]
    assert [s["name"] for s in server.api("GET", "api/snippets")["snippets"]] == ["count_loop"]
    assert page.locator("[data-testid=snippet-count_loop]").count() == 1
    page.once("dialog", answer(True))
    page.click("[data-testid=snippet-delete-count_loop]")
    page.wait_for_selector("[data-testid=snippet-count_loop]", state="detached", timeout=LONG)
    assert len(asked) == 2 and server.api("GET", "api/snippets")["snippets"] == []
    # the program it went into keeps its nodes
    assert page.locator("[data-testid=node-wait_1]").count() == 1


def _offset(page, fx: float, fy: float) -> dict:
    x, y = empty_point(page, fx, fy)
    b = page.locator("[data-testid=canvas] .react-flow__pane").bounding_box()
    return {"x": x - b["x"], "y": y - b["y"]}
