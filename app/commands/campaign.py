"""``kilobot campaign FILE [--runs N] [--address ADDR] [--workers N] [--json] [--out DIR]``:
run a validation campaign on Ray and report (docs/campaigns.md).

Exit 0 when the campaign's expectation is met, 1 when it is not (or runs are missing),
2 when the campaign file (or what it names) is not usable, 130 when stopped (resume with
the same command).
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("campaign", help="run a validation campaign (many randomised runs) on Ray")
    p.add_argument("file", help="campaign file (YAML or JSON) or the name of a shipped one")
    p.add_argument("--runs", type=int, default=None, help="number of runs (default: the file's)")
    p.add_argument("--address", default=None, help=(
        "Ray cluster to run on: `auto`, `host:port` or `ray://host:port` "
        "(default: a local Ray on this machine)"))
    p.add_argument("--workers", type=int, default=None, help=(
        "CPUs of the local Ray (default: this machine's); ignored with --address"))
    p.add_argument("--out", default=None, help=(
        "results folder (default: campaign-out/<name>); an existing one of the same "
        "campaign is resumed"))
    p.add_argument("--json", action="store_true", help="print the report as one JSON document")
    p.set_defaults(func=run)


def _bar(p: dict, width: int = 28) -> str:
    done, total = p["done"], p["total"]
    filled = int(width * done / total) if total else width
    rate = f"{p['succeeded'] / done:.1%}" if done else "—"
    eta = p.get("eta_s")
    eta_s = "—" if eta is None else (f"{eta / 60:.0f} min" if eta >= 120 else f"{eta:.0f} s")
    extra = f", {p['retried']} retried" if p["retried"] else ""
    return (f"\r[{'#' * filled}{'-' * (width - filled)}] {done}/{total} runs, "
            f"{p['succeeded']} ok ({rate}){extra}, ETA {eta_s}   ")


def _stdout_to_stderr() -> int:
    """Point file descriptor 1 at standard error; returns the saved descriptor."""
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(2, 1)
    return saved


def _restore_stdout(saved: int) -> None:
    sys.stdout.flush()
    os.dup2(saved, 1)
    os.close(saved)


def run(args) -> int:
    from app.campaign.engine import check_runs, execute, prepare, read_results
    from app.campaign.report import build_report, html_page
    from app.campaign.spec import CampaignError, load_campaign
    from app.store import atomic_write

    try:
        check_runs(args.runs)
        if args.workers is not None and args.workers < 1:
            raise CampaignError("--workers: must be at least 1")
        campaign = load_campaign(args.file)
        plan = prepare(campaign)
    except CampaignError as e:
        print(str(e), file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else Path("campaign-out") / campaign.name
    tty = sys.stderr.isatty() and not args.json
    last = [0.0]

    def on_event(d: dict) -> None:
        if d["type"] == "campaign_started" and not args.json:
            resumed = f", {d['resumed']} already done in {out}" if d["resumed"] else ""
            print(f"campaign {d['name']}: {d['runs']} runs{resumed}", file=sys.stderr)
        if d["type"] == "campaign_progress" and tty:
            now = time.monotonic()
            if now - last[0] >= 0.2 or d["done"] == d["total"]:
                last[0] = now
                sys.stderr.write(_bar(d))
                sys.stderr.flush()

    total = args.runs if args.runs is not None else campaign.runs
    stopped = False
    # Ray's own notices (a node that died…) are printed to standard output: with --json,
    # that is kept for the one document, so everything else goes to standard error
    kept = _stdout_to_stderr() if args.json else None
    try:
        execute(plan, out, runs=total, address=args.address, workers=args.workers,
                on_event=on_event)
    except KeyboardInterrupt:
        stopped = True
    except CampaignError as e:
        print(str(e), file=sys.stderr)
        return 2
    finally:
        if kept is not None:
            _restore_stdout(kept)
    if tty:
        sys.stderr.write("\n")
    records = [r for i, r in read_results(out).items() if i < total]
    report = build_report(campaign, records, total)
    atomic_write(out / "report.json", json.dumps(report, indent=2))
    atomic_write(out / "report.html", html_page(report))
    if args.json:
        print(json.dumps({**report, "out": str(out), "stopped": stopped}, indent=2))
    else:
        print(report["headline"])
        for g in report["failures"]:
            print(f"  {g['count']:>5} × {g['code']} at {g['node']}: {g['example'][:160]}")
            for x in g["replays"]:
                print(f"        replay run {x['index']}: {x['command']}")
        for c in report["correlations"]["values"][:3]:
            print(f"  {c['text']}")
        if report["correlations"].get("pair"):
            print(f"  {report['correlations']['pair']['text']}")
        print(f"report: {out / 'report.html'} (and report.json); results: {out / 'results.jsonl'}")
    if stopped:
        print(f"stopped after {len(records)} of {total} runs: run the same command to resume",
              file=sys.stderr)
        return 130
    if len(records) < total:
        return 1
    return 0 if report["expectation"]["met"] else 1
