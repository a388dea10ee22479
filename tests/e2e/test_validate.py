"""The Validate panel in Chromium: a small campaign over the open program, from its variation
form to a failed run opened in the editor with its scene and seed and its failing node shown."""

from __future__ import annotations

import urllib.request

from tests.e2e.test_ide import LONG, open_ide

CAMPAIGN = 240_000  # ms; the server starts a local Ray for the campaign, on a loaded machine


def wait_campaign(page, *statuses: str):
    page.wait_for_function(
        "s => s.includes(document.querySelector('[data-testid=validate-status]').textContent)",
        arg=list(statuses), timeout=CAMPAIGN)


def stop_going_campaigns(server):
    for c in server.api("GET", "api/campaigns")["campaigns"]:
        if c["status"] in ("starting", "running"):
            server.api("POST", f"api/campaigns/{c['campaign_id']}/stop")


def test_a_campaign_runs_live_and_a_failed_run_opens_in_the_editor(page, server):
    stop_going_campaigns(server)
    open_ide(page, server, "bin_picking")
    page.click("[data-testid=validate]")
    page.wait_for_selector("[data-testid=validate-panel]:not([hidden])")
    page.fill("[data-testid=validate-runs]", "3")
    page.fill("[data-testid=validate-seed]", "5")
    assert page.input_value("[data-testid=validate-time-scale]") == "0"
    # Two parts per bin, and a robot that refuses every trajectory: every run fails at the
    # program's first motion.
    page.click("[data-testid=vary-add-parts]")
    page.select_option("[data-testid=vary-parts-0-count-kind]", "fixed")
    page.fill("[data-testid=vary-parts-0-count-value]", "2")
    page.click("[data-testid=vary-add-fault]")
    page.fill("[data-testid=vary-faults-0-service]", "robot")
    page.fill("[data-testid=vary-faults-0-method]", "execute_trajectory")
    page.fill("[data-testid=vary-faults-0-error-value]", "1")
    page.click("[data-testid=validate-start]")

    # Progress arrives over the campaign's event stream and reaches the end.
    wait_campaign(page, "finished")
    page.wait_for_selector("[data-testid=validate-progress][data-done='3'][data-total='3']")
    assert "3 / 3 runs" in page.inner_text("[data-testid=validate-progress]")
    rate = page.inner_text("[data-testid=validate-rate]")
    assert "success 0.0 %" in rate and "95 % interval" in rate
    groups = page.locator("[data-testid=validate-group]")
    assert groups.count() == 1
    assert groups.first.get_attribute("data-code") == "E_ROBOT"
    assert groups.first.inner_text().endswith("3")
    href = page.get_attribute("[data-testid=validate-report]", "href")
    with urllib.request.urlopen(server.url + href, timeout=30) as r:
        assert r.status == 200 and b"<svg" in r.read()

    # Open a failed run: its program, its scene and seed for the next Run, its node shown.
    failure = page.locator("[data-testid=validate-failure]").first
    routine, node = failure.get_attribute("data-routine"), failure.get_attribute("data-node")
    seed = failure.get_attribute("data-seed")
    assert routine and node
    failure.locator("[data-testid=validate-open]").click()
    page.wait_for_selector(f"[data-testid=tab-{routine}].active", timeout=LONG)
    page.wait_for_function(
        "id => document.querySelector(`[data-testid=node-${id}]`)?.className.includes('has-error')",
        arg=node, timeout=LONG)
    scene = page.input_value("[data-testid=scene-select]")
    assert scene.startswith("c") and scene.endswith(f"-run-{failure.get_attribute('data-index')}")
    assert page.input_value("[data-testid=run-seed]") == seed
    problem = page.locator(f"[data-testid=problem][data-node='{node}']")
    assert "E_ROBOT" in problem.inner_text() and f"seed {seed}" in problem.inner_text()


def test_the_shipped_campaign_of_the_program_is_started_and_stopped(page, server):
    stop_going_campaigns(server)
    open_ide(page, server, "bin_picking")
    page.click("[data-testid=validate]")
    page.select_option("[data-testid=validate-source]", "shipped")
    assert page.locator("[data-testid=validate-vary]").count() == 0
    # the shipped file can be loaded into the form, its variation there to change
    page.click("[data-testid=validate-edit-file]")
    page.wait_for_selector("[data-testid=validate-vary]", timeout=LONG)
    assert page.input_value("[data-testid=validate-name]") == "bin_picking"
    assert page.input_value("[data-testid=validate-runs]") == str(
        server.api("GET", "api/campaigns/files/bin_picking")["runs"])
    page.select_option("[data-testid=validate-source]", "shipped")
    page.fill("[data-testid=validate-runs]", "200")
    page.click("[data-testid=validate-start]")
    wait_campaign(page, "running")
    page.wait_for_function(
        "() => +document.querySelector('[data-testid=validate-progress]').dataset.done >= 1",
        timeout=CAMPAIGN)
    page.click("[data-testid=validate-stop]")
    wait_campaign(page, "stopped")
    done = int(page.get_attribute("[data-testid=validate-progress]", "data-done"))
    assert 1 <= done < 200
    assert page.is_enabled("[data-testid=validate-start]")
    assert server.api("GET", "api/campaigns")["campaigns"][0]["name"] == "bin_picking"
