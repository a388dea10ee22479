"""Starting as someone who never programmed: New offers the shipped applications as templates
(one opens ready to run), a place target fills the slots of a tray pattern with no counter,
and the program's variables are a form. Each test counts the person's actions — a click, a
drag, a field typed into, a choice from a list — and prints them."""

from __future__ import annotations

import pytest

from tests.e2e.test_ide import LONG, drag_handle, open_ide, wait_compiled
from tests.e2e.test_ide_editing import stop_going_runs, type_into, wait_status

#: A run of a whole template may take minutes on a loaded 2-core machine.
RUN_TIMEOUT = 600_000

TEMPLATES = ["tray_pick_place", "bin_picking", "mixed_case_palletizing",
             "multi_pick_depalletizing", "planning_failure_recovery", "dual_use_gripper"]


class Actions:
    """What a person does in the IDE, counted: each click, drag, field typed into (whatever
    its length) and choice from a list is one action."""

    def __init__(self, page):
        self.page = page
        self.done: list[str] = []

    def click(self, selector: str):
        self.page.click(selector)
        self.done.append(f"click {selector}")

    def drag(self, src: str, dst: str):
        drag_handle(self.page, src, dst)
        self.done.append(f"drag {src} → {dst}")

    def drop(self, palette_type: str, x: float, y: float):
        """Drag a node type from the palette onto the canvas at (x, y) of the canvas."""
        self.page.drag_and_drop(f"[data-testid=palette-{palette_type}]", "[data-testid=canvas]",
                                target_position={"x": x, "y": y})
        self.done.append(f"drop {palette_type}")

    def type(self, selector: str, text: str):
        type_into(self.page, selector, text)
        self.done.append(f"type {selector} = {text}")

    def choose(self, selector: str, value: str):
        self.page.select_option(selector, value)
        self.done.append(f"choose {selector} = {value}")

    def set_bool(self, selector: str, value: bool):
        """Set a yes/no field: a checkbox is clicked (twice for "no" while it is unset: a
        required field starts unset), a list is chosen from."""
        if self.page.get_attribute(selector, "type") == "checkbox":
            self.click(selector)
            if not value:
                self.click(selector)
            assert self.page.is_checked(selector) is value
        else:
            self.choose(selector, "true" if value else "false")

    def report(self, what: str) -> int:
        print(f"\n{what}: {len(self.done)} actions")
        for i, a in enumerate(self.done, 1):
            print(f"  {i:3}. {a}")
        return len(self.done)


def last_result(server, program: str) -> dict:
    runs = [r for r in server.api("GET", "api/runs")["runs"] if r["program"] == program]
    assert runs, f"no run of {program}"
    run = max(runs, key=lambda r: r.get("created", 0) or 0)
    return server.api("GET", f"api/runs/{run['run_id']}/result")


@pytest.fixture(autouse=True)
def _no_run_left(server):
    stop_going_runs(server)
    yield
    stop_going_runs(server)


def test_templates_are_listed_with_a_description_cell_and_scene(server):
    got = server.api("GET", "api/templates")["templates"]
    assert [t["name"] for t in got] == TEMPLATES
    for t in got:
        assert t["error"] is None and t["title"] and t["description"] and t["cell"] and t["scene"], t
        assert "\n" not in t["description"]
    tray = got[0]
    assert (tray["title"], tray["cell"], tray["scene"]) == ("Pick and place on a tray", "ur5_bin",
                                                             "bin_parts")
    doc = server.api("GET", "api/templates/tray_pick_place")["program"]
    put = [n for r in doc["routines"] for n in r["nodes"] if n["type"] == "MoveToObjectPose"]
    assert put and "pattern" in put[0]["params"]


def test_new_from_the_tray_template_runs_to_the_end_with_every_part_in_its_own_slot(page, server):
    open_ide(page, server)
    wait_compiled(page)
    act = Actions(page)
    act.click("[data-testid=new]")
    page.wait_for_selector("[data-testid=new-template-tray_pick_place]:not([disabled])",
                           timeout=LONG)
    titles = page.locator("[data-testid=new-templates] .new-title").all_inner_texts()
    assert titles == ["Pick and place on a tray", "Bin picking", "Palletising", "Depalletising",
                      "Recovery from planning failure", "Dual tool"]
    assert "cell ur5_bin · scene bin_parts" in page.inner_text(
        "[data-testid=new-template-tray_pick_place]")
    act.click("[data-testid=new-template-tray_pick_place]")
    page.wait_for_selector("[data-testid=new-dialog]", state="detached")
    # the seeded sample of that name is not overwritten: the new program has a name of its own
    name = page.input_value("[data-testid=program-name]")
    assert name.startswith("tray_pick_place") and name != "tray_pick_place", name
    page.wait_for_selector("[data-testid=node-pick]")
    wait_compiled(page)
    assert page.inner_text("[data-testid=compile-state]") == "ok"
    act.choose("[data-testid=run-speed]", "0")  # as fast as the computer can
    act.click("[data-testid=run]")
    wait_status(page, "finished", "failed", "stopped", timeout=RUN_TIMEOUT)
    assert page.inner_text("[data-testid=run-status]") == "finished"
    n = act.report("tray template, fresh IDE to a finished run")
    assert n == 4
    result = last_result(server, name)
    assert result["status"] == "finished", result["error"]
    taken = result["variables"]["tray_state"]["taken"]
    assert result["objects"]["placed"] == 20 == len(taken)
    assert sorted(t["slot"] for t in taken) == list(range(1, 21))
    assert len({tuple(round(c, 3) for c in t["pose"]["position"]) for t in taken}) == 20
    assert len({o for t in taken for o in t["objects"]}) == 20


def test_variables_are_built_with_the_form_and_saved_as_a_json_object(page, server):
    open_ide(page, server)
    wait_compiled(page)
    act = Actions(page)
    act.click("[data-testid=new]")
    act.click("[data-testid=new-empty]")
    page.wait_for_selector("[data-testid=variables-form]")
    act.type("[data-testid=program-name]", "with_variables")
    # an integer counter
    act.click("[data-testid=var-add]")
    act.type("[data-testid=var-name-0]", "count")
    assert page.input_value("[data-testid=var-type-0]") == "integer"
    act.type("[data-testid=var-value-0]", "3")
    # a speed, typed wrongly first: the row says so and the value is not kept
    act.click("[data-testid=var-add]")
    act.type("[data-testid=var-name-1]", "speed")
    act.choose("[data-testid=var-type-1]", "number")
    act.type("[data-testid=var-value-1]", "fast")
    page.wait_for_selector("[data-testid=var-error-1]:has-text('not a number')")
    act.type("[data-testid=var-value-1]", "0.25")
    page.wait_for_selector("[data-testid=var-error-1]", state="detached")
    # a pose on the tray, with the pose editor (mm and degrees, in a frame of the cell)
    act.click("[data-testid=var-add]")
    act.type("[data-testid=var-name-2]", "drop_here")
    act.choose("[data-testid=var-type-2]", "pose")
    act.choose("[data-testid=var-value-2-frame]", "tray")
    act.type("[data-testid=var-value-2-x]", "120")
    act.type("[data-testid=var-value-2-z]", "50")
    act.type("[data-testid=var-value-2-yaw]", "90")
    # a flag
    act.click("[data-testid=var-add]")
    act.type("[data-testid=var-name-3]", "tidy")
    act.choose("[data-testid=var-type-3]", "boolean")
    act.click("[data-testid=var-value-3]")
    # a name that is not one is refused on its row, and the others are kept
    act.click("[data-testid=var-add]")
    act.type("[data-testid=var-name-4]", "2nd")
    page.wait_for_selector("[data-testid=var-error-4]:has-text('starts with a letter')")
    act.type("[data-testid=var-name-4]", "count")
    page.wait_for_selector("[data-testid=var-error-4]:has-text('count is there twice')")
    act.click("[data-testid=var-remove-4]")
    page.wait_for_selector("[data-testid=var-row-4]", state="detached")
    act.click("[data-testid=save]")
    page.wait_for_selector("[data-testid=revision][data-dirty='0']", timeout=LONG)
    act.report("variables form, four variables saved")
    doc = server.api("GET", "api/programs/with_variables")["program"]
    v = doc["variables"]
    assert list(v) == ["count", "speed", "drop_here", "tidy"]
    assert (v["count"], v["speed"], v["tidy"]) == (3, 0.25, True)
    pose = v["drop_here"]
    assert pose["frame"] == "tray"
    assert pose["position"] == pytest.approx([0.12, 0.0, 0.05])
    assert pose["orientation"] == pytest.approx([0.7071068, 0, 0, 0.7071068], abs=1e-6)
    # opened again, the form shows what was saved, each with its type
    open_ide(page, server, "with_variables")
    page.wait_for_selector("[data-testid=var-row-3]")
    assert [page.input_value(f"[data-testid=var-type-{i}]") for i in range(4)] == [
        "integer", "number", "pose", "boolean"]
    assert page.input_value("[data-testid=var-value-2-x]") == "120"


def canvas_point(page, fx: float, fy: float) -> tuple[float, float]:
    """A point of the canvas, as fractions of its width and height (canvas coordinates)."""
    b = page.locator("[data-testid=canvas]").bounding_box()
    return b["width"] * fx, b["height"] * fy


def test_a_pick_and_place_loop_built_from_scratch_fills_the_pattern_without_blocking(page, server):
    """Finding 1 of the issue: the loop used to fail in its second cycle, blocked by the part
    placed in the first (one place for every cycle). With a pattern target every cycle has its
    own slot; nothing else is needed: no counter, no expression, no variable."""
    open_ide(page, server)
    wait_compiled(page)
    act = Actions(page)
    act.click("[data-testid=new]")
    act.click("[data-testid=new-empty]")
    page.wait_for_selector("[data-testid=node-end]")
    act.type("[data-testid=program-name]", "my_pick_place")
    # the plan-routine: pick, suction on, lift, onto the pattern, place, suction off
    act.type("[data-testid=new-routine-name]", "pick_place")
    act.click("[data-testid=add-plan-routine]")
    page.wait_for_selector("[data-testid=tab-pick_place].active")
    page.wait_for_selector("[data-testid=node-exit]")
    spots = [(0.55, 0.12), (0.8, 0.12), (0.55, 0.4), (0.8, 0.4), (0.55, 0.68), (0.8, 0.68)]
    kinds = ["MoveToPick", "SetDigitalOutput", "RelativeMove", "MoveToObjectPose", "PlaceObject",
             "SetDigitalOutput"]
    for kind, (fx, fy) in zip(kinds, spots, strict=True):
        act.drop(kind, *canvas_point(page, fx, fy))
    for nid in ("move_to_pick_1", "set_digital_output_2", "place_object_1"):
        page.wait_for_selector(f"[data-testid=node-{nid}]")
    # each node dropped is selected: its form is open; fill the one that needs it
    act.click("[data-testid=node-set_digital_output_1]")
    act.type("[data-testid=param-port]", "1")
    act.set_bool("[data-testid=param-value]", True)
    act.click("[data-testid=node-set_digital_output_2]")
    act.type("[data-testid=param-port]", "1")
    act.set_bool("[data-testid=param-value]", False)
    act.click("[data-testid=node-relative_move_1]")
    act.choose("[data-testid=param-frame]", '"world"')
    act.type("[data-testid=param-offset-z]", "100")
    act.click("[data-testid=node-move_to_object_pose_1]")
    act.type("[data-testid='param-pattern.columns']", "2")
    act.type("[data-testid='param-pattern.pitch_x']", "0.1")
    act.choose("[data-testid='param-pattern.origin-frame']", "tray")
    act.type("[data-testid='param-pattern.origin-z']", "50")
    act.click("[data-testid=fit]")
    chain = ["entry", "move_to_pick_1", "set_digital_output_1", "relative_move_1",
             "move_to_object_pose_1", "place_object_1", "set_digital_output_2", "exit"]
    for a, b in zip(chain, chain[1:], strict=False):
        port = "next"
        act.drag(f"[data-testid=handle-{a}-{port}]", f"[data-testid=in-{b}]")
    page.wait_for_selector("[data-testid='rf__edge-set_digital_output_2:next']")
    # main: capture, then twice: pick and place
    act.click("[data-testid=tab-main]")
    page.wait_for_selector("[data-testid=node-end]")
    for kind, (fx, fy) in zip(["Capture", "Repeat", "RoutineInvoke"],
                              [(0.55, 0.15), (0.55, 0.45), (0.8, 0.45)], strict=True):
        act.drop(kind, *canvas_point(page, fx, fy))
    page.wait_for_selector("[data-testid=node-routine_invoke_1]")
    act.type("[data-testid=param-routine]", "pick_place")
    act.click("[data-testid=node-repeat_1]")
    act.type("[data-testid=param-times]", "2")
    act.click("[data-testid=fit]")
    for a, port, b in [("entry", "next", "capture_1"), ("capture_1", "ok", "repeat_1"),
                       ("capture_1", "no_objects", "end"), ("repeat_1", "body", "routine_invoke_1"),
                       ("routine_invoke_1", "done", "repeat_1"), ("repeat_1", "done", "end")]:
        act.drag(f"[data-testid=handle-{a}-{port}]", f"[data-testid=in-{b}]")
    page.wait_for_function(
        "() => !document.querySelectorAll('[data-testid=problem]').length && "
        "document.querySelector('[data-testid=compile-state]').textContent === 'ok'",
        timeout=LONG)
    act.choose("[data-testid=run-speed]", "0")
    act.click("[data-testid=run]")
    wait_status(page, "finished", "failed", "stopped", timeout=RUN_TIMEOUT)
    assert page.inner_text("[data-testid=run-status]") == "finished", page.inner_text(
        "[data-testid=run-banner]") if page.query_selector("[data-testid=run-banner]") else ""
    act.report("from scratch with the pattern, fresh IDE to a finished run")
    result = last_result(server, "my_pick_place")
    assert result["status"] == "finished", result["error"]
    assert "blocked by" not in str(result["error"])
    taken = result["variables"]["tray_state"]["taken"]
    assert result["objects"]["placed"] == 2
    assert sorted(t["slot"] for t in taken) == [1, 2]
    assert len(result["plans"]) == 2 and all(p["result"] == "ok" for p in result["plans"])
    assert result["variables"] == {"tray_state": result["variables"]["tray_state"]}
