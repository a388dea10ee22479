"""What the forms and a failed run tell the person at the screen (issue 15, findings 6 and 9).

* a required field with no value looks unset — empty, marked *required · not set*, a yes/no
  field a three-state choice "— not set —" — never like a value (an unticked box, 0/0/0);
* a plan-routine that cannot be planned marks the node inside it that failed (and its tab),
  and the node that invoked it as *failed inside*; the messages name nodes by their labels;
  a tool-frame "lift" that goes down into the bin says why and what to do.
"""

from __future__ import annotations

from tests.e2e.test_ide import LONG, counter_program, open_ide, select_node, wait_compiled
from tests.e2e.test_ide_editing import put, wait_status

#: Within the joint limits, but the arm is in the table there.
INTO_TABLE = [0.0, 0.9, 0.0, -1.57, -1.57, 0.0]
#: Above the middle of the bin, the tool pointing down.
ABOVE_BIN = {"position": [0.55, -0.05, 0.3], "orientation": [0, 1, 0, 0]}
POSE_FIELDS = ("x", "y", "z", "roll", "pitch", "yaw")


def test_unset_required_fields_look_unset(page, server):
    prog = counter_program("unset_fields")
    prog["routines"][0]["nodes"] += [
        {"id": "dout", "type": "SetDigitalOutput", "params": {"port": 1}, "position": [300, 120]},
        {"id": "go", "type": "MovePose", "params": {}, "position": [300, 300]},
    ]
    put(server, "unset_fields", prog)
    open_ide(page, server, "unset_fields")
    wait_compiled(page)
    # The output's level has no value: not an unticked box but "— not set —", marked.
    select_node(page, "dout", "param-value")
    assert page.eval_on_selector("[data-testid=param-value]", "e => e.tagName") == "SELECT"
    assert page.eval_on_selector(
        "[data-testid=param-value]", "e => e.options[e.selectedIndex].text") == "— not set —"
    assert "not set" in page.inner_text("[data-testid=param-value-unset]")
    # the port has one: no mark on it
    assert page.locator("[data-testid=param-port-unset]").count() == 0
    # Chosen with the mouse, the mark goes and the value is saved as chosen.
    page.click("[data-testid=param-value]")
    page.select_option("[data-testid=param-value]", "false")
    page.wait_for_selector("[data-testid=param-value-unset]", state="detached")
    # The pose target has no value: blank fields (not 0/0/0), marked.
    select_node(page, "go", "param-target-x")
    assert [page.input_value(f"[data-testid=param-target-{k}]") for k in POSE_FIELDS] == [""] * 6
    assert "not set" in page.inner_text("[data-testid=param-target-unset]")
    # Typing one number makes it a pose.
    page.click("[data-testid=param-target-x]")
    page.keyboard.type("400")
    page.wait_for_selector("[data-testid=param-target-unset]", state="detached")
    assert page.input_value("[data-testid=param-target-y]") == "0"
    page.click("[data-testid=save]")
    page.wait_for_selector("[data-testid=message]:has-text('saved unset_fields')")
    nodes = {n["id"]: n for n in server.api("GET", "api/programs/unset_fields")["program"]
             ["routines"][0]["nodes"]}
    assert nodes["dout"]["params"] == {"port": 1, "value": False}
    assert nodes["go"]["params"]["target"]["position"] == [0.4, 0, 0]


def _failing_program(name: str, plan_nodes: list, plan_edges: list) -> dict:
    """main: entry → invoke `pick` (its PlanFailure not wired) → exit; `pick` a plan-routine."""
    return {
        "format": "kilobot.program/1", "name": name, "cell": "ur5_bin", "variables": {},
        "routines": [
            {"name": "main", "kind": "routine",
             "nodes": [{"id": "entry", "type": "RoutineEntry", "position": [0, 0]},
                       {"id": "inv", "type": "RoutineInvoke", "label": "Pick one part",
                        "params": {"routine": "pick"}, "position": [0, 150]},
                       {"id": "end", "type": "RoutineExit", "position": [0, 320]}],
             "edges": [{"from": "entry", "port": "next", "to": "inv"},
                       {"from": "inv", "port": "done", "to": "end"}]},
            {"name": "pick", "kind": "plan",
             "nodes": [{"id": "entry", "type": "PlanRoutineEntry", "position": [0, 0]},
                       *plan_nodes,
                       {"id": "x", "type": "RoutineExit", "params": {"name": "done"},
                        "position": [0, 600]}],
             "edges": plan_edges},
        ],
    }


def run_to_failure(page):
    wait_compiled(page)
    page.click("[data-testid=run]")
    wait_status(page, "failed", "finished", "stopped")
    assert page.inner_text("[data-testid=run-status]") == "failed"


def test_a_failure_inside_a_plan_routine_is_marked_there(page, server):
    prog = _failing_program("fails_inside", [
        {"id": "down", "type": "MoveJoint", "label": "Go down", "params": {"target": INTO_TABLE},
         "position": [0, 150]}],
        [{"from": "entry", "port": "next", "to": "down"}, {"from": "down", "port": "next", "to": "x"}])
    put(server, "fails_inside", prog)
    open_ide(page, server, "fails_inside")
    run_to_failure(page)
    # The plan-routine's tab opens and is marked; the node that could not be planned is red.
    page.wait_for_selector("[data-testid=tab-pick][data-run-failed='1']", timeout=LONG)
    page.wait_for_selector("[data-testid=node-down][data-state=failed]", timeout=LONG)
    # The messages name the nodes by their labels (with their ids).
    banner = page.inner_text("[data-testid=run-banner]")
    assert "inside: Go down · pick / down" in banner, banner
    err = page.inner_text("[data-testid=run-error]")
    assert "“Pick one part” (inv)" in err and "“Go down” (down)" in err, err
    # The invoking node is marked as failed inside.
    page.click("[data-testid=tab-main]")
    page.wait_for_selector("[data-testid=node-inv][data-state=failed_inside]")
    assert page.inner_text("[data-testid=node-failed-inside-inv]") == "failed inside"
    # The problem's line leads back to the node inside.
    page.click("[data-testid=run-error]")
    page.wait_for_selector("[data-testid=node-down][data-state=failed]")


def test_a_tool_frame_lift_into_the_bin_floor_says_what_to_do(page, server):
    prog = _failing_program("lift_down", [
        {"id": "over", "type": "MovePose", "label": "Over the bin",
         "params": {"target": ABOVE_BIN}, "position": [0, 150]},
        {"id": "lift", "type": "RelativeMove", "label": "Lift",
         "params": {"offset": {"position": [0, 0, 0.4], "orientation": [1, 0, 0, 0]},
                    "frame": "tool"}, "position": [0, 350]}],
        [{"from": "entry", "port": "next", "to": "over"},
         {"from": "over", "port": "next", "to": "lift"},
         {"from": "lift", "port": "next", "to": "x"}])
    put(server, "lift_down", prog)
    open_ide(page, server, "lift_down")
    run_to_failure(page)
    page.wait_for_selector("[data-testid=node-lift][data-state=failed]", timeout=LONG)
    err = page.inner_text("[data-testid=run-error]")
    assert "RelativeMove “Lift” (lift)" in err, err
    assert "bin_floor" in err
    assert "the tool's z points down here" in err and "use the world frame" in err, err
