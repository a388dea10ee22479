"""Take the screenshots of the documentation: the README's (docs/ide.png) and docs/ide.md's
(docs/img/*.png), all at 1280×800.

    .venv/bin/python scripts/screenshots.py [--only NAME ...] [--list]

Starts a real ``kilobot serve`` (with the 3D view) on a free loopback port with a scratch
workspace and drives the IDE in headless Debian Chromium (Playwright, as ``tests/e2e`` does)
the way a person would: it types in the palette's search, selects nodes, sets a breakpoint with
the mouse, runs the shipped samples, opens the panels; then it shoots the window or one panel.
Each shot waits for what it shows (a compiled program, a running node on screen, a paused run),
never for a fixed time, except to let the software-rendered 3D view draw a few frames.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
import urllib.request
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "tests" / "reliability")]

WIDTH, HEIGHT = 1280, 800
IMG = ROOT / "docs" / "img"

# viser warns about software WebGL (SwiftShader) in a notice: closed before a shot.
_CLOSE_NOTICES = """() => {
  for (const el of document.querySelectorAll('div')) {
    if (!(el.textContent || '').startsWith('Software WebGL')) continue;
    let p = el;
    for (let i = 0; p && i < 6; i++, p = p.parentElement) {
      const b = p.querySelector('button');
      if (b) { b.click(); return true; }
    }
  }
  return false;
}"""

_ACTIVE_IN_VIEW = """() => {
  const a = document.querySelector('.kilo-node.state-active');
  const c = document.querySelector('[data-testid=canvas]').getBoundingClientRect();
  if (!a) return false;
  const r = a.getBoundingClientRect();
  return r.top > c.top + 40 && r.bottom < c.bottom - 20 && r.left > c.left && r.right < c.right;
}"""


def api(url: str, method: str, path: str, body=None):
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(f"{url}/{path}", data=data, method=method,
                                 headers={"content-type": "application/json"})
    with urllib.request.urlopen(req, timeout=60) as r:
        text = r.read()
    return json.loads(text) if text else None


def union(*boxes: dict) -> dict:
    x0 = min(b["x"] for b in boxes)
    y0 = min(b["y"] for b in boxes)
    x1 = max(b["x"] + b["width"] for b in boxes)
    y1 = max(b["y"] + b["height"] for b in boxes)
    return {"x": x0, "y": y0, "width": x1 - x0, "height": y1 - y0}


class Shooter:
    """One browser page on one server; each method makes one or more shots."""

    def __init__(self, page, url: str):
        self.page = page
        self.url = url
        self.written: list[Path] = []

    # ------------------------------------------------------------------ helpers
    def open(self, program: str, view3d: bool) -> None:
        from benchmarks.ide import open_program

        open_program(self.page, self.url, program, view3d)
        if view3d:
            self.settle_3d()

    def settle_3d(self, ms: int = 3000) -> None:
        """Let the software-rendered 3D view draw, and close its WebGL notice."""
        self.page.wait_for_timeout(ms)
        for fr in self.page.frames:
            if "viser" in fr.url:
                fr.evaluate(_CLOSE_NOTICES)
        self.page.wait_for_timeout(300)

    def select(self, node: str, field: str) -> None:
        page = self.page
        for _ in range(3):
            page.click(f"[data-testid=node-{node}] .kilo-node-head")
            try:
                page.wait_for_selector(f"[data-testid={field}]", timeout=10_000)
                return
            except Exception:  # noqa: BLE001 - a click that landed while the view moved
                continue
        raise SystemExit(f"node {node!r} never showed its field {field!r}")

    def wait_status(self, *statuses: str, timeout: int = 600_000) -> str:
        self.page.wait_for_function(
            "s => s.includes(document.querySelector('[data-testid=run-status]').textContent)",
            arg=list(statuses), timeout=timeout)
        return self.page.inner_text("[data-testid=run-status]")

    def stop(self) -> None:
        """Stop the run if it still goes, and wait for its end."""
        if self.page.locator("[data-testid=stop]").is_enabled():
            self.page.click("[data-testid=stop]")
        self.wait_status("stopped", "finished", "failed")

    def shot(self, name: str, clip: dict | None = None) -> None:
        path = ROOT / "docs" / name if name == "ide.png" else IMG / name
        path.parent.mkdir(parents=True, exist_ok=True)
        self.page.mouse.move(WIDTH - 2, HEIGHT - 2)  # no hover marks where there should be none
        t = time.monotonic()
        self.page.screenshot(path=str(path), clip=clip)
        self.written.append(path)
        print(f"{path.relative_to(ROOT)} ({time.monotonic() - t:.1f} s)")

    def box(self, selector: str) -> dict:
        b = self.page.locator(selector).first.bounding_box()
        assert b, selector
        return b

    # ------------------------------------------------------------------ shots
    def editing(self) -> None:
        """palette.png, canvas.png, parameters.png: bin picking as it opens."""
        page = self.page
        self.open("bin_picking", view3d=False)
        page.click("[data-testid=palette-search]")
        page.keyboard.type("move")
        page.wait_for_selector("[data-testid=palette-MovePose]")
        pal = self.box(".palette")
        self.shot("palette.png", clip=pal | {"height": min(pal["height"], 420)})
        page.keyboard.press("Control+a")
        page.keyboard.press("Backspace")
        page.click("[data-testid=tab-pick_place]")
        page.wait_for_selector("[data-testid=node-grasp]")
        page.click("[data-testid=fit]")
        # One step out with the canvas' zoom button: more of the routine, still readable.
        page.click(".react-flow__controls-zoomout")
        page.wait_for_timeout(400)  # the zoom animates
        self.shot("canvas.png", clip=self.box("main.canvas"))
        self.select("grasp", "param-srv_id")
        self.shot("parameters.png", clip=union(self.box("main.canvas"), self.box(".side")))

    def running(self) -> None:
        """ide.png (the README's), run.png, 3d.png: bin picking at ×1 with the 3D view."""
        page = self.page
        self.open("bin_picking", view3d=True)
        page.select_option("[data-testid=run-speed]", "1")
        page.click("[data-testid=run]")
        page.wait_for_selector("[data-testid=trace-item]", timeout=120_000)
        page.click("[data-testid=bottom-timeline]")
        # Until a few parts are placed: the timeline has rows, the variables have moved.
        page.wait_for_function(
            "() => document.querySelectorAll('[data-testid=timeline-row]').length >= 4",
            timeout=600_000)
        # The followed routine at a readable zoom; the view then keeps the running node in sight.
        page.click("[data-testid=fit]")
        for _ in range(60):
            if page.evaluate(_ACTIVE_IN_VIEW):
                break
            page.wait_for_timeout(250)
        self.shot("run.png", clip=union(self.box("main.canvas"), self.box("footer.bottom")))
        self.settle_3d(1000)
        self.shot("ide.png")
        page.click("[data-testid=enlarge-3d]")
        page.wait_for_selector(".viewer.big")
        self.settle_3d(2500)
        self.shot("3d.png", clip=self.box(".viewer.big"))
        page.click("[data-testid=enlarge-3d]")
        self.stop()

    def debugging(self) -> None:
        """debug.png: a breakpoint set with the mouse, the run paused there after a Step."""
        page = self.page
        self.open("counter_loop", view3d=False)
        page.click("[data-testid=bp-sum]")
        page.wait_for_selector("[data-testid=bp-sum][data-on='1']")
        if page.get_attribute("[data-testid=debug-toggle]", "aria-expanded") != "true":
            page.click("[data-testid=debug-toggle]")
        page.select_option("[data-testid=run-speed]", "0")
        page.click("[data-testid=run]")
        page.wait_for_selector("[data-testid=node-sum][data-state=paused]", timeout=120_000)
        page.click("[data-testid=resume]")
        page.wait_for_function(
            "() => document.querySelectorAll('[data-testid=trace-item]').length >= 6 &&"
            " document.querySelector('[data-testid=node-sum][data-state=paused]')",
            timeout=120_000)
        self.shot("debug.png")
        self.stop()

    def validating(self) -> None:
        """validate.png: the Validate panel with the program's campaign form."""
        page = self.page
        self.open("bin_picking", view3d=False)
        page.click("[data-testid=validate]")
        page.wait_for_selector(".validate:not([hidden])")
        self.shot("validate.png")
        page.click("[data-testid=validate]")

    def history(self) -> None:
        """history.png and conflict.png: saved versions compared; a save refused with its diff."""
        page = self.page
        prog = api(self.url, "GET", "api/programs/counter_loop")
        doc = prog["program"]
        doc["name"] = "counting"
        rev = 0
        for limit_msg in ("count={count} total={total}", "counted {count}: total {total}"):
            for n in doc["routines"][0]["nodes"]:
                if n["id"] == "log":
                    n["params"]["message"] = limit_msg
            rev = api(self.url, "PUT", "api/programs/counting",
                      {"program": doc, "revision": rev})["revision"]
        self.open("counting", view3d=False)
        self.select("done", "param-message")
        page.click("[data-testid=param-message]")
        page.keyboard.press("Control+a")
        page.keyboard.type("all done: total is {total}")
        page.click("[data-testid=history]")
        page.wait_for_selector("[data-testid=history-item]")
        page.click("[data-testid=history-compare-1]")
        page.wait_for_selector("[data-testid=history-diff-item]")
        self.shot("history.png")
        page.click("[data-testid=history-close]")
        # Someone else saves meanwhile: the save is refused and the two versions compared.
        for n in doc["routines"][0]["nodes"]:
            if n["id"] == "inc":
                n["label"] = "Count one more"
        api(self.url, "PUT", "api/programs/counting", {"program": doc, "revision": rev})
        page.click("[data-testid=save]")
        page.wait_for_selector("[data-testid=conflict-dialog]")
        self.shot("conflict.png")
        page.click("[data-testid=conflict-cancel]")

    def starting(self) -> None:
        """new.png: New, with the empty program and the templates."""
        page = self.page
        self.open("counter_loop", view3d=False)
        page.click("[data-testid=new]")
        page.wait_for_selector("[data-testid=new-template-tray_pick_place]:not([disabled])")
        self.shot("new.png", clip=self.box("[data-testid=new-dialog]"))
        page.click("[data-testid=new-cancel]")

    def replaying(self) -> None:
        """replay.png: the Runs panel, an ended run replayed with the slider dragged back."""
        from tests.e2e.test_replay import drag_slider_to

        page = self.page
        self.open("capture_count", view3d=False)
        page.select_option("[data-testid=run-speed]", "0")
        page.click("[data-testid=run]")
        self.wait_status("finished", "failed", "stopped")
        rid = api(self.url, "GET", "api/runs")["runs"][0]["run_id"]
        page.click("[data-testid=replay]")
        page.click(f"[data-testid=replay-open-{rid}]")
        page.wait_for_selector("[data-testid=replay-slider]")
        duration = float(page.get_attribute("[data-testid=replay-slider]", "max"))
        drag_slider_to(page, duration * 0.4, duration)
        page.wait_for_selector(".kilo-node.state-active")
        page.click("[data-testid=bottom-variables]")
        self.shot("replay.png")
        page.click("[data-testid=replay-hide]")

SHOTS: dict[str, Callable[[Shooter], None]] = {
    "editing": Shooter.editing, "running": Shooter.running, "debugging": Shooter.debugging,
    "validating": Shooter.validating, "history": Shooter.history,
    "starting": Shooter.starting, "replaying": Shooter.replaying,
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="+", choices=sorted(SHOTS), help="only these groups")
    ap.add_argument("--list", action="store_true", help="list the groups and their files")
    args = ap.parse_args(argv)
    if args.list:
        for name, fn in SHOTS.items():
            print(f"{name}: {(fn.__doc__ or '').strip()}")
        return 0
    from playwright.sync_api import sync_playwright
    from rel_helpers import served  # the suite's way of starting a real server

    from tests.e2e.conftest import CHROMIUM, FLAGS

    if not (ROOT / "web" / "dist" / "index.html").exists():
        raise SystemExit("web/dist is not built: cd web && npm run build")
    # The browser shares the CPU with the simulated cell, as in the e2e tests.
    os.environ.setdefault("KILOBOT_OVERRUN_SLACK_S", "5")
    os.environ.setdefault("KILOBOT_HEARTBEAT_TIMEOUT_S", "5")
    with tempfile.TemporaryDirectory(prefix="kilobot-shots-") as ws, \
            served(Path(ws)) as (_, url), sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS, headless=True)
        page = browser.new_page(viewport={"width": WIDTH, "height": HEIGHT})
        page.set_default_timeout(60_000)
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("dialog", lambda d: d.accept())
        shooter = Shooter(page, url)
        for name in args.only or list(SHOTS):
            SHOTS[name](shooter)
        browser.close()
    if errors:
        print(f"errors in the page: {errors}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
