"""Debugging a program in the IDE as a person does it: breakpoints set with the mouse (and F9),
a run that pauses there, Step and Resume; a fault injected from the Debug panel, the exception
path it makes the run take, and the coverage of the exception paths over the session's runs."""

from __future__ import annotations

import re

from playwright.sync_api import TimeoutError as PlaywrightTimeout

from tests.e2e.test_ide import LONG, open_ide, wait_compiled
from tests.e2e.test_ide_editing import wait_status


def click_breakpoint_dot(page, node: str, on: bool):
    """Click the dot in the corner of ``node``'s card until its breakpoint is ``on`` (or off):
    a click can land on the canvas while the card still moves into place under load."""
    want = "1" if on else "0"
    for _ in range(3):
        if page.get_attribute(f"[data-testid=bp-{node}]", "data-on") != want:
            page.click(f"[data-testid=bp-{node}]")
        try:
            page.wait_for_selector(f"[data-testid=bp-{node}][data-on='{want}']", timeout=10_000)
            return
        except PlaywrightTimeout:
            continue
    raise AssertionError(f"the breakpoint of {node!r} never turned {'on' if on else 'off'}")


def wait_paused_at(page, node: str, reason: str):
    """Wait until the run is paused before ``node``: its card says so, and the banner why."""
    page.wait_for_selector(f"[data-testid=node-{node}][data-state=paused]", timeout=LONG)
    page.wait_for_selector(f"[data-testid=node-paused-{node}]")
    label = page.locator(f"[data-testid=node-{node}] .kilo-node-title").inner_text()
    banner = page.locator("[data-testid=run-banner]")
    page.wait_for_function(
        "t => document.querySelector('[data-testid=run-banner]').textContent.includes(t)",
        arg=f"Paused before {label} ({reason})", timeout=LONG)
    assert page.locator("[data-testid=run-status]").inner_text() == "paused"
    # Paused is not running: no card says "running".
    assert page.locator(".badge.active").count() == 0, banner.inner_text()


def open_debug_panel(page):
    if page.get_attribute("[data-testid=debug-toggle]", "aria-expanded") != "true":
        page.click("[data-testid=debug-toggle]")
    page.wait_for_selector("[data-testid=debug-toggle][aria-expanded=true]")


def coverage(page) -> tuple[int, int]:
    el = page.locator("[data-testid=coverage-count]")
    return int(el.get_attribute("data-proved")), int(el.get_attribute("data-total"))


def test_a_breakpoint_pauses_the_run_step_and_resume_go_on(page, server):
    open_ide(page, server, "counter_loop")
    wait_compiled(page)
    # The controls are words a person can read (no glyph a font may lack).
    assert page.locator("[data-testid=resume]").inner_text() == "Resume"
    assert page.locator("[data-testid=pause]").inner_text() == "Pause"
    assert page.locator("[data-testid=resume]").bounding_box()["width"] > 30
    # A breakpoint on `sum` with the mouse (the dot in the card's corner) and one on `done`
    # with F9 on the selected node.
    click_breakpoint_dot(page, "sum", on=True)
    for _ in range(3):
        page.click("[data-testid=node-done] .kilo-node-head")
        try:
            page.wait_for_selector(".react-flow__node.selected[data-id=done]", timeout=10_000)
            break
        except PlaywrightTimeout:
            continue
    page.keyboard.press("F9")
    page.wait_for_selector("[data-testid=bp-done][data-on='1']")
    open_debug_panel(page)
    keys = page.eval_on_selector_all("[data-testid=breakpoint-item]",
                                     "els => els.map(e => e.dataset.key)")
    assert keys == ["main/done", "main/sum"]
    page.select_option("[data-testid=run-speed]", "0")
    page.click("[data-testid=run]")
    wait_paused_at(page, "sum", "breakpoint")
    assert page.locator("[data-testid=resume]").is_enabled()
    # Step runs `sum` and pauses before the next node.
    page.click("[data-testid=step]")
    wait_paused_at(page, "log", "step")
    assert page.locator("[data-testid=node-sum][data-state=visited]").count() == 1
    # Removing the breakpoint while paused reaches the run: Resume goes on to `done`, not `sum`.
    click_breakpoint_dot(page, "sum", on=False)
    page.click("[data-testid=resume]")
    wait_paused_at(page, "done", "breakpoint")
    page.click("[data-testid=bottom-trace]")
    trace = page.locator("[data-testid=trace-item]").all_inner_texts()
    assert trace.count("main/sum") == 5, trace
    page.click("[data-testid=resume]")
    wait_status(page, "finished", "failed", "stopped")
    assert page.locator("[data-testid=run-status]").inner_text() == "finished"
    assert page.locator("[data-testid^=node-][data-state=paused]").count() == 0
    # The breakpoints are the editor's, kept for this program in this browser.
    page.reload()
    page.wait_for_selector("[data-testid=bp-done][data-on='1']", timeout=LONG)
    assert page.get_attribute("[data-testid=bp-sum]", "data-on") == "0"


def test_an_injected_plan_failure_takes_the_exception_path_and_counts_as_proved(page, server):
    open_ide(page, server, "bin_picking")
    wait_compiled(page)
    page.select_option("[data-testid=run-speed]", "0")
    open_debug_panel(page)
    # A run without faults: the pick's PlanFailure port is marked as not taken yet.
    page.click("[data-testid=run]")
    wait_status(page, "finished", "failed", "stopped", timeout=240_000)
    page.wait_for_selector("[data-testid=coverage-count]:not([data-total='0'])", timeout=LONG)
    before, total = coverage(page)
    page.click("[data-testid=tab-main]")
    port = page.locator("[data-testid=port-pick-PlanFailure]")
    assert port.get_attribute("data-coverage") == "untaken"
    assert port.get_attribute("title") == "no run has taken this exception path yet"
    # Inject a plan failure at `pick`, once.
    page.select_option("[data-testid=fault-where]", "node:main/pick")
    page.select_option("[data-testid=fault-kind]", "plan_failure")
    page.fill("[data-testid=fault-times]", "1")
    page.click("[data-testid=fault-add]")
    page.wait_for_selector("[data-testid=fault-item]")
    assert "plan_failure at main/pick, 1×" in page.locator("[data-testid=fault-item]").inner_text()
    page.click("[data-testid=run]")
    page.wait_for_selector("[data-testid=trace-item]", timeout=LONG)
    wait_status(page, "finished", "failed", "stopped", timeout=240_000)
    # The run left `pick` by PlanFailure; the fault fired once; one more path is proved.
    page.wait_for_selector("[data-testid=fault-fired][data-fired='1']", timeout=LONG)
    assert "fired 1 of 1" in page.locator("[data-testid=fault-fired]").inner_text()
    page.click("[data-testid=tab-main]")
    page.wait_for_selector("[data-testid=port-pick-PlanFailure][data-coverage=taken]")
    after, total_after = coverage(page)
    assert (after, total_after) == (before + 1, total)
    text = page.locator("[data-testid=coverage-count]").inner_text()
    assert re.fullmatch(rf"exception paths proved: {after} of {total}", text), text
    row = page.locator("[data-testid=coverage-path][data-path='main/pick/PlanFailure']")
    assert int(row.get_attribute("data-taken")) >= 1
    page.click("[data-testid=bottom-trace]")
    result = page.locator("[data-testid=run-result]").inner_text()
    assert '"port": "PlanFailure"' in result and '"fired": 1' in result
