"""Building on the canvas as Node-RED users do: a loose node dropped onto a wire is spliced
into it, a double-click (or "/") on the empty canvas opens quick-add where typing picks the
node type, and a wire dropped on the empty canvas adds the node it goes to."""

from __future__ import annotations

from tests.e2e.test_ide import LONG, open_ide, wait_compiled
from tests.e2e.test_ide_editing import centre, put


def program(name: str) -> dict:
    return {
        "format": "kilobot.program/1", "name": name, "cell": "ur5_bin", "variables": {},
        "routines": [{
            "name": "main", "kind": "routine",
            "nodes": [
                {"id": "entry", "type": "RoutineEntry", "position": [0, 0]},
                {"id": "end", "type": "RoutineExit", "position": [0, 320]},
                {"id": "pause", "type": "Wait", "params": {"seconds": 0.1}, "position": [360, 120]},
            ],
            "edges": [{"from": "entry", "port": "next", "to": "end"}],
        }],
    }


def empty_point(page, fx: float, fy: float) -> tuple[float, float]:
    """The point of empty canvas nearest the fractions (fx, fy) of the canvas (on a grid of
    twentieths, at least 40 px from anything else)."""
    flow = page.locator("[data-testid=canvas] .react-flow__pane").bounding_box()
    found = page.evaluate("""([b, fx, fy]) => {
        const empty = (x, y) => [[0, 0], [-40, 0], [40, 0], [0, -40], [0, 40]].every(([dx, dy]) => {
            const el = document.elementFromPoint(x + dx, y + dy);
            return el && el.classList.contains('react-flow__pane');
        });
        let best = null;
        for (let i = 1; i < 20; i++) for (let j = 1; j < 20; j++) {
            const x = b.x + b.width * i / 20, y = b.y + b.height * j / 20;
            const d = (i / 20 - fx) ** 2 + (j / 20 - fy) ** 2;
            if ((best === null || d < best[2]) && empty(x, y)) best = [x, y, d];
        }
        return best;
    }""", [flow, fx, fy])
    assert found, "no empty canvas"
    return found[0], found[1]


def saved_edges(page, server, name: str) -> set[tuple[str, str, str]]:
    page.keyboard.press("Control+s")
    page.wait_for_selector("[data-testid=revision][data-dirty='0']", timeout=LONG)
    doc = server.api("GET", f"api/programs/{name}")["program"]
    return {(e["from"], e["port"], e["to"]) for e in doc["routines"][0]["edges"]}


def test_a_loose_node_dropped_on_a_wire_is_spliced_into_it(page, server):
    put(server, "splice", program("splice"))
    open_ide(page, server, "splice")
    wait_compiled(page)
    page.click("[data-testid=fit]")
    wx, wy = centre(page, "[data-testid=rf__edge-entry\\:next] path.react-flow__edge-path")
    x, y = centre(page, "[data-testid=node-pause] .kilo-node-head")
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(wx, wy, steps=15)
    # while the card is over the wire, the wire shows where it will go
    page.wait_for_selector(".react-flow__edge.edge-splice", state="attached", timeout=LONG)
    page.mouse.up()
    page.wait_for_selector("[data-testid=rf__edge-pause\\:next]", state="attached", timeout=LONG)
    assert page.query_selector(".react-flow__edge.edge-splice") is None
    assert saved_edges(page, server, "splice") == {("entry", "next", "pause"),
                                                    ("pause", "next", "end")}
    # a wired node is moved, not spliced: dragging it across another wire leaves the wires
    ex, ey = centre(page, "[data-testid=rf__edge-pause\\:next] path.react-flow__edge-path")
    x, y = centre(page, "[data-testid=node-pause] .kilo-node-head")
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + 200, y + 40, steps=10)
    page.mouse.up()
    assert saved_edges(page, server, "splice") == {("entry", "next", "pause"),
                                                    ("pause", "next", "end")}
    assert (ex, ey) != centre(page, "[data-testid=rf__edge-pause\\:next] path.react-flow__edge-path")


def test_quick_add_by_typing_on_the_canvas(page, server):
    put(server, "quick", program("quick"))
    open_ide(page, server, "quick")
    wait_compiled(page)
    at = empty_point(page, 0.7, 0.3)
    page.mouse.dblclick(*at)
    page.wait_for_selector("[data-testid=quick-add-input]", timeout=LONG)
    page.keyboard.type("log")
    page.wait_for_selector("[data-testid=quick-add-Log]")
    # nodes a plan-routine only allows are not offered in an ordinary routine
    assert page.query_selector("[data-testid=quick-add-PlanRoutineEntry]") is None
    page.keyboard.press("Enter")
    page.wait_for_selector("[data-testid=node-log_1]", timeout=LONG)
    assert page.query_selector("[data-testid=quick-add]") is None
    box = page.locator("[data-testid=node-log_1]").bounding_box()
    assert abs(box["x"] - at[0]) < 40 and abs(box["y"] - at[1]) < 40, "added where clicked"

    # a wire from the new node's port dropped on the empty canvas: quick-add wires it
    hx, hy = centre(page, ".react-flow__handle[data-nodeid=log_1][data-handleid=next]")
    page.mouse.move(hx, hy)
    page.mouse.down()
    to = empty_point(page, 0.2, 0.6)
    page.mouse.move(*to, steps=12)
    page.mouse.up()
    page.wait_for_selector("[data-testid=quick-add-input]", timeout=LONG)
    page.keyboard.type("wai")
    page.keyboard.press("ArrowDown")
    page.keyboard.press("ArrowUp")
    page.keyboard.press("Enter")
    page.wait_for_selector("[data-testid=node-wait_1]", timeout=LONG)
    assert ("log_1", "next", "wait_1") in saved_edges(page, server, "quick")

    # "/" with the canvas focused opens it at the pointer; Escape closes it and adds nothing
    page.mouse.click(*empty_point(page, 0.15, 0.2))
    page.keyboard.press("/")
    page.wait_for_selector("[data-testid=quick-add-input]", timeout=LONG)
    page.keyboard.type("zzzz")
    page.wait_for_selector("[data-testid=quick-add] li.none")
    page.keyboard.press("Escape")
    page.wait_for_selector("[data-testid=quick-add]", state="detached")
    assert page.locator(".react-flow__node").count() == 5
