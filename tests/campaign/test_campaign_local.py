"""The default path: a campaign on the local Ray, through the engine and the command line;
stopped and resumed without redoing finished runs."""

from __future__ import annotations

import json
import threading

from app.campaign.engine import RESULTS, execute, prepare, read_results
from app.campaign.spec import load_campaign


def _lines(out) -> list[dict]:
    return [json.loads(x) for x in (out / RESULTS).read_text().splitlines()]


def test_a_small_campaign_runs_on_the_local_ray_and_resumes(ray_local, campaign_file, tmp_path):
    plan = prepare(load_campaign(campaign_file(runs=3)))
    out = tmp_path / "out"
    events: list[dict] = []
    prog = execute(plan, out, on_event=events.append)
    assert (prog.total, prog.done, prog.ran) == (3, 3, 3)
    recs = _lines(out)
    assert sorted(r["index"] for r in recs) == [0, 1, 2]
    assert all(r["attempt"] == 1 and not r["retried"] for r in recs)
    assert {r["worker"]["pid"] for r in recs} and all(r["worker"]["node"] for r in recs)
    finished = [e for e in events if e["type"] == "run_finished"]
    assert sorted(e["index"] for e in finished) == [0, 1, 2]
    assert events[0]["type"] == "campaign_started" and events[-1]["done"] == 3
    for r in recs:  # a failing run has its scene written and its replay command
        assert r["ok"] == (r["status"] == "finished" and r["remaining"] == 0)
        if not r["ok"]:
            assert (out / "scenes" / f"run-{r['index']}.yaml").exists()
            assert "--scene" in r["replay"]

    # resumed: nothing is run again; with more runs, only the new ones
    again = execute(plan, out)
    assert (again.done, again.ran, again.resumed) == (3, 0, 3)
    more = execute(plan, out, runs=5)
    assert (more.done, more.ran) == (5, 2)
    assert sorted(r["index"] for r in _lines(out)) == [0, 1, 2, 3, 4]


def test_a_stopped_campaign_records_only_finished_runs(ray_local, campaign_file, tmp_path):
    plan = prepare(load_campaign(campaign_file(runs=6, seed=9)))
    out = tmp_path / "out"
    stop = threading.Event()

    def on_event(d: dict) -> None:
        if d["type"] == "run_finished":
            stop.set()  # stop after the first run

    prog = execute(plan, out, on_event=on_event, stop=stop)
    got = read_results(out)
    assert 1 <= len(got) == prog.done < 6
    rest = execute(plan, out)
    assert rest.ran == 6 - len(got)
    recs = _lines(out)
    assert sorted(r["index"] for r in recs) == list(range(6))  # each run exactly once


def test_kilobot_campaign_prints_one_json_document(ray_local, campaign_file, tmp_path, capsys):
    from app.cli import main

    out = tmp_path / "cli"
    code = main(["campaign", str(campaign_file(runs=2, seed=11)), "--out", str(out), "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert code == (0 if doc["expectation"]["met"] else 1)
    assert doc["runs"]["done"] == 2 and doc["runs"]["planned"] == 2
    assert (out / "report.html").exists() and (out / "report.json").exists()
    lo, hi = doc["success"]["ci95"]
    assert lo <= doc["success"]["rate"] <= hi


def test_kilobot_campaign_refuses_a_bad_file_naming_the_field(tmp_path, campaign_file, capsys):
    from app.cli import main

    f = tmp_path / "bad.yaml"
    f.write_text("name: x\nprogram: bin_picking\nruns: 0\n")
    assert main(["campaign", str(f)]) == 2
    assert "bad.yaml: runs:" in capsys.readouterr().err
    assert main(["campaign", str(campaign_file()), "--runs", "0"]) == 2
    assert "--runs: must be at least 1" in capsys.readouterr().err


def test_kilobot_campaign_starts_its_own_local_ray(campaign_file, tmp_path, ray_home):
    """Without --address and outside any Ray, the command starts a local Ray and stops it."""
    import os
    import subprocess
    import sys

    out = tmp_path / "own"
    env = {**os.environ, "HOME": str(ray_home)}
    r = subprocess.run([sys.executable, "-m", "app.cli", "campaign", str(campaign_file(runs=1)),
                        "--workers", "1", "--out", str(out), "--json"],
                       capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode in (0, 1), r.stderr[-3000:]
    doc = json.loads(r.stdout)
    assert doc["runs"]["done"] == 1 and len(_lines(out)) == 1
