"""Take the README's screenshot of the IDE (docs/ide.png) while a sample program runs.

    .venv/bin/python -m tests.e2e.screenshot [--out docs/ide.png] [--program bin_picking]

Starts a real `kilobot serve` on a free port with a scratch workspace, opens the IDE in the
system Chromium at 1600×950 (as the e2e tests do), starts the program and shoots once the run
has been going for `--after` seconds. `--no-run` shoots the freshly opened program instead.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

from tests.e2e.conftest import CHROMIUM, FLAGS, ROOT, _free_port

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
  return r.top > c.top + 40 && r.bottom < c.bottom - 20;
}"""


def _serve(workspace: Path) -> tuple[subprocess.Popen, str]:
    port = _free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "serve", "--port", str(port), "--workspace",
         str(workspace)], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}/"
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(url + "api/health", timeout=2) as r:
                if r.status == 200:
                    return proc, url
        except OSError:
            time.sleep(0.3)
    proc.kill()
    raise SystemExit("kilobot serve did not start")


def main(argv: list[str] | None = None) -> int:
    """Shoot the IDE; returns the exit code."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "ide.png"), help="PNG file to write")
    ap.add_argument("--program", default="bin_picking", help="shipped program to open")
    ap.add_argument("--routine", default=None, help="routine tab to show (default: follow run)")
    ap.add_argument("--after", type=float, default=16.0, help="seconds of run before the shot")
    ap.add_argument("--time-scale", default="1", help="simulation time factor of the run")
    ap.add_argument("--no-run", action="store_true", help="shoot without starting a run")
    ap.add_argument("--no-3d", action="store_true", help="hide the 3D view")
    ap.add_argument("--width", type=int, default=1600)
    ap.add_argument("--height", type=int, default=950)
    args = ap.parse_args(argv)
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory() as tmp:
        proc, url = _serve(Path(tmp))
        try:
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS, headless=True)
                page = browser.new_page(viewport={"width": args.width, "height": args.height})
                page.set_default_timeout(90_000)
                view3d = "0" if args.no_3d else "1"
                page.goto(f"{url}?program={args.program}&view3d={view3d}")
                page.wait_for_function(
                    "n => document.querySelector('[data-testid=program-name]')?.value === n",
                    arg=args.program)
                page.wait_for_selector("[data-testid=node-entry]")
                page.wait_for_selector("[data-testid=palette-Wait]")
                page.wait_for_timeout(500)
                page.wait_for_function(
                    "() => document.querySelector('[data-testid=compile-state]')"
                    ".textContent === 'ok'")
                if not args.no_3d:
                    page.wait_for_function(
                        "() => !document.querySelector('.viewer-head').textContent"
                        ".includes('connecting')")
                    page.wait_for_timeout(4000)
                    # viser warns about software WebGL (SwiftShader): close its notice.
                    for fr in page.frames:
                        if "viser" in fr.url:
                            fr.evaluate(_CLOSE_NOTICES)
                    page.wait_for_timeout(500)
                if args.routine:
                    page.click(f"[data-testid=tab-{args.routine}]")
                    page.wait_for_timeout(500)
                if not args.no_run:
                    page.fill("[data-testid=time-scale]", args.time_scale)
                    page.click("[data-testid=run]")
                    page.wait_for_selector("[data-testid=trace-item]")
                    page.click("[data-testid=bottom-timeline]")
                    page.wait_for_timeout(int(args.after * 1000))
                    # Shoot when the running node is on screen (the view follows the run).
                    for _ in range(40):
                        if page.evaluate(_ACTIVE_IN_VIEW):
                            break
                        page.wait_for_timeout(250)
                page.screenshot(path=args.out)
                browser.close()
        finally:
            proc.terminate()
            proc.wait(15)
    print(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
