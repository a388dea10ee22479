"""docs/language.md §8: `kilobot check`, `kilobot run`, the run result, the HTTP equivalents."""

import json

import pytest

from app.cli import main as cli
from tests.conformance.helpers import DIAG_KEYS, FIXTURES, RESULT_KEYS, main, write

HOME = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]
COUNT = main(["e:RoutineEntry", ("i", "IncreaseCounter", {"counter_var": "n"}),
              ("b", "Branch", {"condition": "n < 3"}), "x:RoutineExit"],
             ["e.next>i", "i.next>b", "b.true>i", "b.false>x"], variables={"n": 0})
BROKEN = main(["e:RoutineEntry", ("b", "Branch", {"condition": "n."})], ["e.next>b"])


def _json(capsys):
    return json.loads(capsys.readouterr().out)


# -- kilobot check ---------------------------------------------------------------------------

def test_check_exit_0_and_json(tmp_path, capsys):
    assert cli(["check", write(tmp_path, COUNT), "--json"]) == 0
    assert _json(capsys) == {"ok": True, "diagnostics": []}
    assert cli(["check", str(FIXTURES / "language_example.json")]) == 0


def test_check_warnings_only_is_exit_0(tmp_path, capsys):
    prog = main(["e:RoutineEntry", "x:RoutineExit", "y:RoutineExit"], ["e.next>x"])
    assert cli(["check", write(tmp_path, prog), "--json"]) == 0
    out = _json(capsys)
    assert out["ok"] is True and [d["code"] for d in out["diagnostics"]] == ["W_UNREACHABLE_NODE"]


def test_check_exit_1_with_errors_and_json_shape(tmp_path, capsys):
    assert cli(["check", write(tmp_path, BROKEN), "--json"]) == 1
    out = _json(capsys)
    assert set(out) == {"ok", "diagnostics"} and out["ok"] is False
    assert out["diagnostics"]
    for d in out["diagnostics"]:
        assert set(d) == DIAG_KEYS
    assert cli(["check", write(tmp_path, BROKEN)]) == 1


@pytest.mark.parametrize("content", ["{nope", None, "\xff\xfe"])
def test_check_exit_2_when_the_file_cannot_be_read_as_json(tmp_path, capsys, content):
    path = str(tmp_path / "missing.json") if content is None else write(tmp_path, content)
    if content == "\xff\xfe":
        (tmp_path / "p.json").write_bytes(b"\xff\xfe\x00")
    assert cli(["check", path]) == 2
    capsys.readouterr()
    assert cli(["check", path, "--json"]) == 2
    out = _json(capsys)
    assert set(out) == {"ok", "diagnostics"} and out["ok"] is False
    (d,) = out["diagnostics"]
    assert set(d) == DIAG_KEYS and d["code"] == "E_FORMAT" and d["severity"] == "error"


def test_check_json_that_is_not_a_program_is_exit_1(tmp_path, capsys):
    assert cli(["check", write(tmp_path, "[1, 2]"), "--json"]) == 1
    out = _json(capsys)
    assert [d["code"] for d in out["diagnostics"]] == ["E_FORMAT"]


# -- kilobot run ------------------------------------------------------------------------------

def _check_result(res):
    assert set(res) == RESULT_KEYS
    assert res["status"] in ("finished", "failed", "stopped")
    assert res["error"] is None or set(res["error"]) == {"code", "routine", "node", "message"}
    assert isinstance(res["steps"], int) and isinstance(res["wall_s"], float)
    assert isinstance(res["plans"], list)
    for p in res["plans"]:
        assert {"routine", "invocation", "planning_s", "waiting_s", "preplanned", "hit",
                "result"} <= set(p)
        assert isinstance(p["routine"], str) and isinstance(p["invocation"], int)
        assert isinstance(p["planning_s"], float) and isinstance(p["waiting_s"], float)
        assert isinstance(p["preplanned"], bool) and isinstance(p["hit"], bool)
        assert isinstance(p["result"], str)
    assert set(res["robot"]) == {"motion_s", "trajectories"}
    assert isinstance(res["robot"]["motion_s"], float)
    assert isinstance(res["robot"]["trajectories"], int)
    assert set(res["objects"]) == {"picked", "placed"}
    assert all(isinstance(v, int) for v in res["objects"].values())
    assert isinstance(res["variables"], dict)


def test_run_finished_is_exit_0_with_the_result(tmp_path, capsys):
    assert cli(["run", write(tmp_path, COUNT), "--json", "--time-scale", "0", "--seed", "3"]) == 0
    res = _json(capsys)
    _check_result(res)
    assert res["status"] == "finished" and res["error"] is None
    assert res["variables"] == {"n": 3}  # user variables only
    assert res["steps"] > 0 and res["plans"] == []


def test_run_failed_is_exit_1(tmp_path, capsys):
    prog = main(["e:RoutineEntry", ("s", "Stop", {"status": "failed", "message": "no"})],
                ["e.next>s"])
    assert cli(["run", write(tmp_path, prog), "--json", "--time-scale", "0"]) == 1
    res = _json(capsys)
    _check_result(res)
    assert res["status"] == "failed" and res["error"]["node"] == "s"
    assert res["error"]["routine"] == "main"


def test_run_max_steps(tmp_path, capsys):
    loop = main(["e:RoutineEntry", ("i", "IncreaseCounter", {"counter_var": "n"})],
                ["e.next>i", "i.next>i"], variables={"n": 0})
    assert cli(["run", write(tmp_path, loop), "--json", "--time-scale", "0",
                "--max-steps", "15"]) == 1
    res = _json(capsys)
    _check_result(res)
    assert res["status"] == "failed" and res["steps"] == 15


def test_run_program_with_errors_is_exit_1_with_a_result(tmp_path, capsys):
    assert cli(["run", write(tmp_path, BROKEN), "--json", "--time-scale", "0"]) == 1
    res = _json(capsys)
    _check_result(res)
    assert res["status"] == "failed" and res["error"]["routine"] == "main"
    assert res["error"]["node"] == "b"


def test_run_scene_and_seed(tmp_path, capsys):
    prog = main(["e:RoutineEntry", "c:Capture",
                 ("s", "SetVariable", {"var": "seen", "value": "len(camera_perception['objects'])"}),
                 ("p", "SetVariable", {"var": "first",
                                       "value": "camera_perception['objects'][0]['pose']"}),
                 "x:RoutineExit"],
                ["e.next>c", "c.ok>s", "c.no_objects>x", "s.next>p", "p.next>x"])
    path = write(tmp_path, prog)
    got = []
    for seed in ("1", "1", "2"):
        assert cli(["run", path, "--json", "--time-scale", "0", "--scene", "bin_parts",
                    "--seed", seed]) == 0
        got.append(_json(capsys)["variables"])
    assert got[0]["seen"] == 20
    assert got[0] == got[1] and got[0]["first"] != got[2]["first"]


def test_run_motion_without_preplanning(tmp_path, capsys):
    prog = main(["e:RoutineEntry", ("m", "MoveJoint", {"target": [0.3, -1.4, 1.4, -1.57, -1.57,
                                                                  0.0]}),
                 "x:RoutineExit"], ["e.next>m", "m.next>x"])
    assert cli(["run", write(tmp_path, prog), "--json", "--time-scale", "0",
                "--no-preplan"]) == 0
    res = _json(capsys)
    _check_result(res)
    assert res["robot"]["trajectories"] == 1 and res["robot"]["motion_s"] > 0
    assert [(p["invocation"], p["preplanned"], p["hit"]) for p in res["plans"]] == [
        (1, False, False)]


@pytest.mark.parametrize("bad", [["--time-scale", "-1"], ["--max-steps", "0"],
                                 ["--seed", "x"]])
def test_run_rejects_bad_flags(tmp_path, bad):
    with pytest.raises(SystemExit) as e:
        cli(["run", write(tmp_path, COUNT), *bad])
    assert e.value.code != 0


# -- HTTP ------------------------------------------------------------------------------------

def test_http_runs(client):
    doc = client.get("/openapi.json").json()
    assert "/api/runs" in doc["paths"] and "post" in doc["paths"]["/api/runs"]
    assert "/api/runs/{run_id}" in doc["paths"]
    r = client.post("/api/runs", json={"program": COUNT, "time_scale": 0})
    assert r.status_code == 201, r.text
    rid = r.json()["run_id"]
    types = []
    with client.websocket_connect(f"/api/runs/{rid}/events") as ws:
        while True:  # to stream_end: it follows run_ended once the result is set
            ev = ws.receive_json()
            types.append(ev["type"])
            if ev["type"] == "stream_end":
                break
    assert "node_entered" in types and "run_ended" in types
    res = client.get(f"/api/runs/{rid}").json()["result"]
    assert res is not None, "the run's result is not set at its stream_end"
    _check_result(res)
    assert res["status"] == "finished" and res["variables"] == {"n": 3}


def test_serve_host_and_port_flags():
    from app.cli import build_parser

    args = build_parser().parse_args(["serve"])
    assert (args.host, args.port) == ("127.0.0.1", 8000)
    args = build_parser().parse_args(["serve", "--host", "0.0.0.0", "--port", "9001"])
    assert (args.host, args.port) == ("0.0.0.0", 9001)


def test_run_flags_parse():
    from app.cli import build_parser

    a = build_parser().parse_args(["run", "p.json", "--scene", "bin_parts", "--seed", "4",
                                   "--time-scale", "0.5", "--no-preplan", "--max-steps", "7",
                                   "--json"])
    assert (a.program, a.scene, a.seed, a.time_scale, a.no_preplan, a.max_steps, a.json) == (
        "p.json", "bin_parts", 4, 0.5, True, 7, True)


def test_http_run_of_a_program_with_errors_lists_the_diagnostics(client):
    r = client.post("/api/runs", json={"program": BROKEN, "time_scale": 0})
    assert r.status_code == 422
    ds = r.json()["detail"]["diagnostics"]
    assert ds and all(set(d) == DIAG_KEYS for d in ds)
    assert ("E_BAD_EXPRESSION", "main", "b") in {(d["code"], d["routine"], d["node"]) for d in ds}
    assert client.get("/api/runs/no-such-run").status_code == 404


def test_run_of_a_file_that_is_not_json(tmp_path, capsys):
    path = write(tmp_path, "{nope")
    assert cli(["run", path, "--json", "--time-scale", "0"]) == 2
    res = _json(capsys)
    _check_result(res)
    assert res["status"] == "failed" and res["error"]["code"] == "E_FORMAT"
    assert cli(["run", str(tmp_path / "missing.json")]) == 2
