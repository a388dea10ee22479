"""Replaying a recorded run in the IDE as a person does it: a sample run to its end, its replay
opened from the list of runs, the time slider dragged back with the mouse — the highlighted
node and the variables are those of that moment, as the run's record says — and two runs
compared, one with a fault injected, the first step where they diverged named."""

from __future__ import annotations

import json

from tests.e2e.test_ide import LONG, counter_program, open_ide, wait_compiled
from tests.e2e.test_ide_editing import put, stop_going_runs, wait_status
from tests.wait_helpers import until_sync

PROGRAM = "capture_count"


def expected_at(record: dict, t: float) -> tuple[str | None, dict]:
    """The node running at ``t`` and the variables then, from the record's events."""
    active, variables = None, {}
    for e in sorted(record["events"], key=lambda e: e["seq"]):
        if e["t"] > t:
            break
        if e["type"] == "node_entered":
            active = e["node"]
        elif e["type"] == "variable_changed":
            variables[e["name"]] = e["value"]
        elif e["type"] == "run_ended":
            active = None
    return active, variables


def window(record: dict, name: str, value) -> tuple[float, float]:
    """From when variable ``name`` holds ``value`` to its next change (seconds)."""
    changes = [e for e in record["events"] if e["type"] == "variable_changed" and e["name"] == name]
    for a, b in zip(changes, changes[1:], strict=False):
        if a["value"] == value:
            return a["t"], b["t"]
    raise AssertionError(f"{name} never held {value!r} before another change: {changes}")


def latest_run(server, program: str, **match) -> dict:
    runs = server.api("GET", "/api/runs")["runs"]
    return next(r for r in runs if r["program"] == program
                and all(r.get(k) == v for k, v in match.items()))


def drag_slider_to(page, t: float, duration: float):
    """Drag the replay slider's thumb (at the end of the run) to time ``t`` with the mouse."""
    slider = page.locator("[data-testid=replay-slider]")
    box = slider.bounding_box()
    thumb = 16  # Chromium's range thumb is about 16 px wide: values span the track less it
    y = box["y"] + box["height"] / 2
    x_end = box["x"] + box["width"] - thumb / 2
    x = box["x"] + thumb / 2 + (box["width"] - thumb) * t / duration
    page.mouse.move(x_end, y)
    page.mouse.down()
    page.mouse.move((x_end + x) / 2, y, steps=8)
    page.mouse.move(x, y, steps=8)
    page.mouse.up()


def as_fast_as_possible(page):
    """Choose the fastest speed for the next Run (no waiting for the robot's moves)."""
    if page.locator("[data-testid=run-speed]").count():
        page.select_option("[data-testid=run-speed]", "0")
    else:
        page.fill("[data-testid=time-scale]", "0")


def shown_time(page) -> float:
    return float(page.get_attribute("[data-testid=replay-time]", "data-t"))


def test_replay_a_finished_run_with_the_slider(page, server, tmp_path):
    open_ide(page, server, PROGRAM)
    wait_compiled(page)
    as_fast_as_possible(page)
    page.click("[data-testid=run]")
    page.wait_for_selector("[data-testid=trace-item]", timeout=LONG)
    wait_status(page, "finished", "failed", "stopped", timeout=120_000)
    assert page.locator("[data-testid=run-status]").inner_text() == "finished"
    run = latest_run(server, PROGRAM, status="finished")
    record = server.api("GET", f"/api/runs/{run['run_id']}/record")
    end_active, end_vars = expected_at(record, record["duration_s"])
    assert end_vars["captures"] == 3
    # Open its replay from the list of recorded runs: it opens at the end of the run.
    page.click("[data-testid=replay]")
    page.click(f"[data-testid=replay-open-{run['run_id']}]")
    page.wait_for_selector("[data-testid=replay-slider]", timeout=LONG)
    duration = float(page.get_attribute("[data-testid=replay-slider]", "max"))
    assert abs(duration - record["duration_s"]) < 1e-6
    assert abs(shown_time(page) - duration) < 1e-6
    assert run["run_id"] in page.locator("[data-testid=replay-source]").inner_text()
    # Back to the moment after the first capture was counted, with the mouse.
    lo, hi = window(record, "captures", 1)
    drag_slider_to(page, (lo + hi) / 2, duration)
    page.wait_for_function(
        "d => parseFloat(document.querySelector('[data-testid=replay-time]').dataset.t) < d",
        arg=duration * 0.999, timeout=LONG)
    t = shown_time(page)
    active, variables = expected_at(record, t)
    assert variables.get("captures") == 1, (t, lo, hi, variables)
    # The canvas highlights the node that was running then, and only that one.
    page.wait_for_selector(f"[data-testid=node-{active}][data-state=active]", timeout=LONG)
    assert page.locator("[data-testid^=node-][data-state=active]").count() == 1
    # The variables are those of that moment.
    page.click("[data-testid=bottom-variables]")
    for name in ("captures", "seen"):
        cell = page.locator(f"[data-testid=var-{name}] code")
        assert json.loads(cell.inner_text()) == variables[name], name
    assert json.loads(page.locator("[data-testid=var-captures] code").inner_text()) != \
        end_vars["captures"]
    # Play goes on from there to the end of the run, which shows the run as it ended.
    page.click("[data-testid=replay-play]")
    page.wait_for_function(
        "d => parseFloat(document.querySelector('[data-testid=replay-time]').dataset.t) >= d",
        arg=duration, timeout=LONG)
    page.wait_for_function(
        "() => document.querySelector('[data-testid=var-captures] code').textContent === '3'",
        timeout=LONG)
    # Ending the replay gives the canvas back to the live (here: the last) run.
    page.click("[data-testid=replay-close]")
    page.wait_for_selector("[data-testid=replay-slider]", state="detached")
    # The exported file replays the same, opened in the browser.
    exported = tmp_path / f"run-{run['run_id']}.json"
    exported.write_text(json.dumps(record))
    page.set_input_files("[data-testid=replay-file]", str(exported))
    page.wait_for_function(
        "n => document.querySelector('[data-testid=replay-source]')?.textContent.includes(n)",
        arg=exported.name, timeout=LONG)
    assert float(page.get_attribute("[data-testid=replay-slider]", "max")) == duration
    page.wait_for_function(
        "() => document.querySelector('[data-testid=var-captures] code').textContent === '3'",
        timeout=LONG)
    # A file that is not a record is refused, saying which and why.
    wrong = tmp_path / "not-a-record.json"
    wrong.write_text(json.dumps({"format": "kilobot.program/1", "routines": []}))
    page.set_input_files("[data-testid=replay-file]", str(wrong))
    page.wait_for_function(
        "() => document.querySelector('[data-testid=message]')?.textContent.includes("
        "'not-a-record.json is not a KiloBot run record: format is \"kilobot.program/1\"')",
        timeout=LONG)


def test_compare_two_runs_names_where_they_diverged(page, server):
    a = server.api("POST", "/api/runs", {"program_name": PROGRAM, "speed": 0})
    b = server.api("POST", "/api/runs", {"program_name": PROGRAM, "speed": 0,
                                         "faults": [{"node": "cap", "kind": "error"}]})
    for info in (a, b):
        rid = info["run_id"]
        until_sync(lambda rid=rid: server.api("GET", f"/api/runs/{rid}")["result"] is not None,
                   f"run {rid} ended", timeout_s=240, every_s=0.2)
    assert server.api("GET", f"/api/runs/{b['run_id']}")["status"] == "failed"
    open_ide(page, server, PROGRAM)
    wait_compiled(page)
    page.click("[data-testid=replay]")
    page.wait_for_selector(f"[data-testid=compare-a-{a['run_id']}]", timeout=LONG)
    page.click(f"[data-testid=compare-a-{a['run_id']}]")
    page.click(f"[data-testid=compare-b-{b['run_id']}]")
    div = page.locator("[data-testid=compare-divergence]")
    div.wait_for(timeout=LONG)
    # Both ran the entry, then took the image: A got it, B's camera call failed.
    assert div.get_attribute("data-kind") == "outcome"
    assert div.get_attribute("data-index") == "1"
    assert div.inner_text() == ("Diverged at step 2: Take image (main) — run A left by ok, "
                                "run B left by error")
    row = page.locator("[data-testid=compare-row][data-index='1']")
    assert "diverged" in row.get_attribute("class")
    cells = row.locator("td").all_inner_texts()
    assert cells[1] == cells[4] == "Take image (main)" and (cells[3], cells[6]) == ("ok", "error")
    for k in (2, 5):  # the time of the step in each run, in seconds
        assert float(cells[k]) >= 0


def test_a_replay_leaves_the_3d_view_to_a_going_run(page, server):
    """Someone replays a run while another run goes on the cell: the 3D view stays with the
    live run (the replay says why it is not shown there) and follows the replay once the
    live run has ended."""
    stop_going_runs(server)
    done = server.api("POST", "/api/runs", {"program_name": PROGRAM, "speed": 0})
    until_sync(lambda: server.api("GET", f"/api/runs/{done['run_id']}")["result"] is not None,
               "the recorded run ended", timeout_s=240, every_s=0.2)
    hold = counter_program("replay_hold")
    next(n for n in hold["routines"][0]["nodes"] if n["id"] == "wait")["params"]["seconds"] = 600
    put(server, "replay_hold", hold)
    live = server.api("POST", "/api/runs", {"program_name": "replay_hold", "speed": 1})["run_id"]
    until_sync(lambda: server.api("GET", "api/scene/shown")["run_id"] == live,
               "the 3D view follows the live run", timeout_s=120, every_s=0.2)
    open_ide(page, server, PROGRAM, view3d=True)
    wait_compiled(page)
    page.click("[data-testid=replay]")
    page.click(f"[data-testid=replay-open-{done['run_id']}]")
    problem = page.locator("[data-testid=replay-view-problem]")
    problem.wait_for(timeout=LONG)
    assert f"shows run {live}" in problem.inner_text() and "replay_hold" in problem.inner_text()
    assert server.api("GET", "api/scene/shown")["run_id"] == live
    # The live run ends: the next moment the replay is moved to is shown in the 3D view.
    server.api("POST", f"api/runs/{live}/stop")
    until_sync(lambda: server.api("GET", f"/api/runs/{live}")["result"] is not None,
               "the live run ended", timeout_s=120, every_s=0.2)
    duration = float(page.get_attribute("[data-testid=replay-slider]", "max"))
    drag_slider_to(page, duration / 2, duration)
    problem.wait_for(state="detached", timeout=LONG)
    until_sync(lambda: server.api("GET", "api/scene/shown")["run_id"] == f"replay:{done['run_id']}",
               "the 3D view follows the replay", timeout_s=60, every_s=0.2)
    page.click("[data-testid=replay-close]")


def test_the_runs_list_shows_a_going_run_in_the_editor(page, server):
    """The runs of the server, going and ended, are listed; a going run of another program is
    shown in the editor with one click (its program opens, the running card is highlighted,
    Stop stops it), and once ended it is listed for replay."""
    stop_going_runs(server)
    hold = counter_program("runs_hold")
    next(n for n in hold["routines"][0]["nodes"] if n["id"] == "wait")["params"]["seconds"] = 600
    put(server, "runs_hold", hold)
    put(server, "runs_other", counter_program("runs_other"))
    live = server.api("POST", "/api/runs", {"program_name": "runs_hold", "speed": 1})["run_id"]
    until_sync(lambda: server.api("GET", f"/api/runs/{live}")["status"] == "running",
               "the run goes", timeout_s=120, every_s=0.2)
    open_ide(page, server, "runs_other")
    wait_compiled(page)
    assert page.inner_text("[data-testid=run-status]") == "idle"  # another program's run
    page.click("[data-testid=replay]")
    page.wait_for_selector(f"[data-testid=replay-run][data-run='{live}'][data-status=running]",
                           timeout=LONG)
    assert page.locator(f"[data-testid=replay-open-{live}]").count() == 0  # not replayable yet
    page.click(f"[data-testid=runs-show-{live}]")
    page.wait_for_function(
        "() => document.querySelector('[data-testid=program-name]').value === 'runs_hold'",
        timeout=LONG)
    page.wait_for_selector("[data-testid=node-wait][data-state=active]", timeout=LONG)
    wait_status(page, "running")
    page.click("[data-testid=stop]")
    wait_status(page, "stopped", timeout=LONG)
    page.wait_for_selector(f"[data-testid=replay-run][data-run='{live}'][data-status=stopped]",
                           timeout=LONG)
    page.wait_for_selector(f"[data-testid=replay-open-{live}]", timeout=LONG)
