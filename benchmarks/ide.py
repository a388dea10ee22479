"""IDE figures in a real browser: Run to the first highlighted node, the event rate and frame
time while bin picking streams, the bundle's size.

Starts a real ``kilobot serve`` (with the 3D view) on a free loopback port with a temporary
workspace and opens the IDE in headless Debian Chromium (Playwright, as ``tests/e2e`` does):

* **Run → first highlight**: from the click on *Run* (the real mouse) to the first card drawn
  as running, in the page's own clock (``performance.now``); the counter sample, median of
  several runs, and the first run of bin picking;
* **streaming**: ``bin_picking`` on ``bin_parts`` (twenty parts) at ×1 (real time), once with
  the 3D view shown and once without it: run events received per second over the run's
  WebSocket, and the intervals of ``requestAnimationFrame`` in the IDE's page (median, 95th
  percentile, longest) while it streams;
* **bundle**: the main chunk and the layout engine's (ELK) chunk of ``web/dist``, raw and
  gzipped, and whether the page loads ELK before *Layout* is used.

    .venv/bin/python benchmarks/ide.py [--quick] [--json]

Run from another checkout (copied into its ``benchmarks/``), it measures that version of the
IDE: an older run list (a bare list) and an IDE without the speed control are read as such.

WebGL is SwiftShader (software) in this browser, so the frame times are those of a machine
without a GPU: an upper bound of what a desktop shows. The robot's overrun slack is raised as
the e2e fixtures raise it (the browser shares the CPU with the simulated cell).
"""

from __future__ import annotations

import argparse
import gzip
import json
import os
import re
import statistics
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "tests" / "reliability")]

# Counts the run events the page receives, whatever batches the client makes of them.
_COUNT_EVENTS = """(() => {
  const Base = window.WebSocket;
  window.__stream = { events: 0, first: null, last: null, entered: null };
  window.WebSocket = class extends Base {
    constructor(url, protocols) {
      super(url, protocols);
      if (String(url).includes('/api/runs/')) this.addEventListener('message', (m) => {
        const s = window.__stream, now = performance.now();
        s.events += 1;
        if (s.entered === null && String(m.data).includes('"node_entered"')) s.entered = now;
        if (s.first === null) s.first = now;
        s.last = now;
      });
    }
  };
  // Frame intervals while recording.
  window.__frames = []; window.__recording = false;
  let prev = null;
  const tick = (t) => {
    if (window.__recording) { if (prev !== null) window.__frames.push(t - prev); prev = t; }
    else prev = null;
    requestAnimationFrame(tick);
  };
  requestAnimationFrame(tick);
})();"""

# Times the next click on Run and the first card drawn as running, in the page's clock.
_ARM = """() => {
  window.__hl = { click: null, active: null };
  document.querySelector('[data-testid=run]').addEventListener(
    'click', () => { window.__hl.click = performance.now(); }, { capture: true, once: true });
  const seen = () => {
    if (window.__hl.active === null && document.querySelector('.kilo-node.state-active')) {
      window.__hl.active = performance.now();
      mo.disconnect();
    }
  };
  const mo = new MutationObserver(seen);
  mo.observe(document.body, { subtree: true, childList: true, attributes: true,
                              attributeFilter: ['class'] });
}"""


def _put(url: str, program: dict) -> None:
    """Store ``program`` in the server's workspace (as revision 1)."""
    req = urllib.request.Request(f"{url}/api/programs/{program['name']}", method="PUT",
                                 data=json.dumps({"program": program, "revision": 0}).encode(),
                                 headers={"content-type": "application/json"})
    urllib.request.urlopen(req, timeout=30).read()


def percentile(xs: list[float], q: float) -> float:
    s = sorted(xs)
    return s[min(len(s) - 1, max(0, round(q * (len(s) - 1))))]


def bundle() -> dict:
    """Sizes of the built chunks (bytes, raw and gzipped) and whether index.html loads ELK."""
    dist = ROOT / "web" / "dist"
    assets = dist / "assets"
    if not (dist / "index.html").exists():
        raise SystemExit("web/dist is not built: cd web && npm run build")
    html = (dist / "index.html").read_text()
    main = re.search(r'src="/?(?:\./)?assets/([^"]+\.js)"', html)
    out: dict = {}
    for key, path in (("main", assets / main.group(1) if main else None),
                      ("elk", next(iter(sorted(assets.glob("elk*.js"))), None))):
        if path is None or not path.exists():
            out[key] = None
            continue
        data = path.read_bytes()
        out[key] = {"file": path.name, "bytes": len(data), "gzip": len(gzip.compress(data, 9))}
    css = sorted(assets.glob("*.css"))
    out["css_bytes"] = sum(p.stat().st_size for p in css)
    out["elk_in_index_html"] = "elk" in html
    return out


def wait_ended(page, url: str, timeout_ms: int) -> str:
    """Wait for the run's end in the page, then on the server (the next Run would otherwise
    be shown the run that is ending instead of starting one)."""
    page.wait_for_function(
        "() => ['finished', 'failed', 'stopped', 'aborted'].includes("
        "document.querySelector('[data-testid=run-status]').textContent)", timeout=timeout_ms)
    deadline = time.monotonic() + 60
    while any(r["status"] in ("starting", "running", "paused") for r in _runs(url)):
        if time.monotonic() > deadline:
            raise SystemExit("the server still lists the run as going a minute after its end")
        time.sleep(0.1)
    return page.inner_text("[data-testid=run-status]")


def open_program(page, url: str, program: str, view3d: bool) -> None:
    """Open ``program`` in the IDE at ``url`` and wait until it is compiled, its scenes known
    and (with ``view3d``) the 3D view connected (also used by ``scripts/screenshots.py``)."""
    page.goto(f"{url}/?program={program}&view3d={'1' if view3d else '0'}")
    page.wait_for_function(
        "n => document.querySelector('[data-testid=program-name]')?.value === n", arg=program)
    page.wait_for_selector("[data-testid=node-entry]")
    page.wait_for_selector("[data-testid=scene-select][data-loaded='1']")
    page.wait_for_function(
        "() => document.querySelector('[data-testid=compile-state]').textContent === 'ok'",
        timeout=120_000)
    if view3d:
        page.wait_for_function(
            "() => !document.querySelector('.viewer-head').textContent.includes('connecting')",
            timeout=120_000)


def first_highlight_ms(page) -> tuple[float, float]:
    """Click Run with the mouse; ms until the first card is drawn as running, and until the
    first ``node_entered`` event arrived."""
    page.evaluate("() => { window.__stream.entered = null; }")
    page.evaluate(_ARM)
    page.click("[data-testid=run]")
    page.wait_for_function("() => window.__hl.active !== null", timeout=600_000)
    hl = page.evaluate("() => window.__hl")
    entered = page.evaluate("() => window.__stream.entered")
    return hl["active"] - hl["click"], (entered - hl["click"]) if entered else float("nan")


def _runs(url: str) -> list[dict]:
    """The server's run list (a page of it, or the bare list older servers answer)."""
    got = json.loads(urllib.request.urlopen(f"{url}/api/runs", timeout=30).read())
    return got["runs"] if isinstance(got, dict) else got


def _speed_one(page) -> None:
    """Set the Run control to ×1 (real time); an IDE without the control ran at ×1."""
    if page.locator("[data-testid=run-speed]").count():
        page.select_option("[data-testid=run-speed]", "1")


def stream(browser, url: str, view3d: bool) -> dict:
    """Run bin picking on ``bin_parts`` at ×1 in a new page: its first highlight, the events
    received and the page's frame intervals while it streams."""
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    page.set_default_timeout(60_000)
    page.add_init_script(_COUNT_EVENTS)
    open_program(page, url, "bin_picking", view3d=view3d)
    _speed_one(page)
    if page.locator("[data-testid=scene-select] option[value=bin_parts]").count():
        page.select_option("[data-testid=scene-select]", "bin_parts")
    page.evaluate("() => { window.__frames = []; window.__recording = true; }")
    t0 = time.monotonic()
    first, arrived = first_highlight_ms(page)
    status = wait_ended(page, url, 1_800_000)
    wall = time.monotonic() - t0
    page.evaluate("() => { window.__recording = false; }")
    frames = page.evaluate("() => window.__frames")
    got = page.evaluate("() => window.__stream")
    info = max((r for r in _runs(url) if r["program"] == "bin_picking"),
               key=lambda r: r.get("started_at") or 0)  # the run just ended
    result = json.loads(page.evaluate(
        f"() => fetch('api/runs/{info['run_id']}').then(r => r.text())")).get("result") or {}
    page.close()
    span_s = ((got["last"] or 0) - (got["first"] or 0)) / 1000
    return {
        "status": status, "scene": "bin_parts", "speed": 1, "view3d": view3d,
        "wall_s": round(wall, 1), "picked": (result.get("objects") or {}).get("picked"),
        "run_to_highlight_ms": first, "run_to_first_event_ms": arrived,
        "events": got["events"], "stream_s": round(span_s, 1),
        "events_per_s": got["events"] / span_s if span_s > 0 else None,
        "frames": len(frames),
        "frame_ms": {"median": statistics.median(frames), "p95": percentile(frames, 0.95),
                     "max": max(frames)} if frames else None,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = ap.parse_args(argv)
    reps = 3 if args.quick else 7
    from playwright.sync_api import sync_playwright
    from rel_helpers import served  # the suite's way of starting a real server

    from tests.e2e.conftest import CHROMIUM, FLAGS
    from tests.e2e.test_ide import counter_program

    os.environ.setdefault("KILOBOT_OVERRUN_SLACK_S", "5")
    os.environ.setdefault("KILOBOT_HEARTBEAT_TIMEOUT_S", "5")
    figures: dict = {"bundle": bundle()}
    # Each run in its own server and browser page: the figure is that of an IDE just opened.
    times, arrived = [], []
    for _ in range(reps):
        with tempfile.TemporaryDirectory(prefix="kilobot-bench-ide-") as ws, \
                served(Path(ws), "--no-3d") as (_, url), sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS, headless=True)
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.set_default_timeout(60_000)
            page.add_init_script(_COUNT_EVENTS)
            # Run → first highlight on a counting loop with a short Wait (no 3D view: the
            # editor's own path; a loop without one ends before any card is drawn running)
            _put(url, counter_program("counter"))
            open_program(page, url, "counter", view3d=False)
            _speed_one(page)
            shown, got = first_highlight_ms(page)
            times.append(shown)
            arrived.append(got)
            wait_ended(page, url, 120_000)
            browser.close()
    figures["run_to_highlight_ms"] = {"program": "counter (4 loops of a 0.25 s Wait)", "runs": reps,
                                      "median": statistics.median(times),
                                      "min": min(times), "max": max(times),
                                      "event_arrived_median": statistics.median(arrived)}
    with tempfile.TemporaryDirectory(prefix="kilobot-bench-ide-") as ws, \
            served(Path(ws)) as (_, url), sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS, headless=True)
        # Bin picking at real time, with the 3D view and then without it (the editor's own
        # cost: in this browser the 3D view's software WebGL shares the page's main thread).
        for key, view3d in (("bin_picking", True), ("bin_picking_no_3d", False)):
            figures[key] = stream(browser, url, view3d)
        browser.close()

    if args.json:
        print(json.dumps(figures, indent=2))
        return 0
    b = figures["bundle"]
    for key, what in (("main", "main chunk"), ("elk", "ELK chunk ")):
        c = b[key]
        print(f"bundle {what}: " + (f"{c['bytes'] / 1e6:.2f} MB ({c['gzip'] / 1e3:.0f} kB gzipped)"
                                     f"  {c['file']}" if c else "missing"))
    print("bundle: index.html loads ELK at start" if b["elk_in_index_html"] else
          "bundle: index.html does not load ELK (fetched when Layout is first used)")
    h = figures["run_to_highlight_ms"]
    print(f"Run → first highlighted node ({h['program']}, {h['runs']} runs, no 3D view): median "
          f"{h['median']:.0f} ms (min {h['min']:.0f}, max {h['max']:.0f}); its node_entered "
          f"event arrived after {h['event_arrived_median']:.0f} ms")
    for key in ("bin_picking", "bin_picking_no_3d"):
        s = figures[key]
        print(f"bin_picking ×1, 3D view {'on' if s['view3d'] else 'off'}: {s['status']}, "
              f"{s['picked']} picked in {s['wall_s']} s; Run → first highlight "
              f"{s['run_to_highlight_ms']:.0f} ms (first node_entered received after "
              f"{s['run_to_first_event_ms']:.0f} ms)")
        rate = f"{s['events_per_s']:.1f}" if s["events_per_s"] else "n/a"
        print(f"  events received: {s['events']} in {s['stream_s']} s = {rate} events/s")
        if s["frame_ms"]:
            f = s["frame_ms"]
            print(f"  frame time (requestAnimationFrame, {s['frames']} frames): median "
                  f"{f['median']:.1f} ms, p95 {f['p95']:.1f} ms, longest {f['max']:.0f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
