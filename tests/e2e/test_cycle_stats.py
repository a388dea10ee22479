"""Cycle-time statistics of a run, above its timeline: per plan-routine, the median (and p95)
time from one invocation's start of execution to the next, as the run's own events give it."""

from __future__ import annotations

import statistics
from itertools import pairwise

from tests.e2e.test_ide import LONG, open_ide, wait_compiled
from tests.e2e.test_ide_editing import wait_status


def events(server, run_id: str) -> list[dict]:
    out, after = [], 0
    while True:
        page = server.api("GET", f"api/runs/{run_id}/events?after={after}&limit=1000")
        out += [e for e in page if "seq" in e]
        if not page or page[-1].get("type") == "stream_end":
            return out
        after = out[-1]["seq"]


def test_cycle_statistics_follow_the_runs_events(page, server):
    open_ide(page, server, "bin_picking")
    wait_compiled(page)
    page.select_option("[data-testid=run-speed]", "0")
    page.click("[data-testid=run]")
    wait_status(page, "finished", "failed", "stopped", timeout=300_000)
    run_id = next(r["run_id"] for r in server.api("GET", "api/runs")["runs"]  # newest first
                  if r.get("program") == "bin_picking")
    starts: dict[str, list[tuple[int, float]]] = {}
    for e in events(server, run_id):
        if e["type"] == "waiting_finished":
            starts.setdefault(e["routine"], []).append((e["invocation"], e["t"]))
    assert starts, "the sample's run executed no plan-routine"
    page.click("[data-testid=bottom-timeline]")
    for routine, got in starts.items():
        ts = [t for _, t in sorted(got)]
        cycles = [b - a for a, b in pairwise(ts)]
        row = page.locator(f"[data-testid=cycle-stats-{routine}]")
        row.wait_for(timeout=LONG)
        assert int(row.get_attribute("data-cycles")) == len(cycles)
        shown = row.locator("[data-testid=cycle-median]").inner_text()
        assert shown == (f"{statistics.median(cycles):.2f} s" if cycles else "—")
