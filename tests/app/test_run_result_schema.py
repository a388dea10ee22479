"""The run result's schema (``app.routers.schemas.RunResult``) matches what runs return.

The model allows keys it does not declare (so nothing a run returns is lost), so these
tests check the other direction themselves: every key a real run's result holds, at every
level, is declared in the model, and every declared key is produced — a key added to (or
dropped from) ``app.runner.Run._finish`` without a schema update fails here.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel

from app.routers.schemas import RunInfo, RunResult
from tests.app.test_api_runs import program, wait_end

HOME = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]
A_Q = [0.4, -1.57, 1.57, -1.57, -1.57, 0.0]
FAR = [0.0, 0.9, 0.0, -1.57, -1.57, 0.0]  # the arm in the table: no plan
SUCTION = 1  # ur5_bin's suction output


def _mismatch(model: BaseModel, path: str = "result") -> list[str]:
    """Keys of the validated data the model does not declare (extra="forbid" would refuse
    them) and declared keys the data did not hold, at every level."""
    out = [f"undeclared: {path}.{k}" for k in (model.model_extra or {})]
    out += [f"not produced: {path}.{k}"
            for k in type(model).model_fields if k not in model.model_fields_set]
    for name in type(model).model_fields:
        value = getattr(model, name)
        items = list(enumerate(value)) if isinstance(value, list) else [(None, value)]
        for i, item in items:
            if isinstance(item, BaseModel):
                out += _mismatch(item, f"{path}.{name}" + (f"[{i}]" if i is not None else ""))
    return out


def _check(client, rid: str) -> tuple[RunResult, dict[str, Any]]:
    """The ended run's result, validated against the model, and as the runner made it."""
    info = wait_end(client, rid)
    raw = client.get(f"/api/runs/{rid}/result").json()
    model = RunResult.model_validate(raw)
    assert _mismatch(model) == [], raw
    # The typed RunInfo carries the result unchanged (extra keys too).
    assert RunInfo.model_validate(info).result == model
    assert info["result"] == raw
    return model, raw


def test_finished_run_result_is_fully_declared(client):
    r = client.post("/api/runs", json={"program": program(), "time_scale": 0})
    assert r.status_code == 201, r.text
    res, raw = _check(client, r.json()["run_id"])
    assert res.status == "finished" and res.error is None
    assert res.variables == {"i": 3} and res.plans == [] and res.safe_state == []
    assert set(raw) == set(RunResult.model_fields)


def _plan_program() -> dict:
    """A lone motion node (an implicit plan-routine, planned) and a plan-routine that
    cannot be planned (its failure taken through PlanFailure)."""
    return {
        "format": "kilobot.program/1", "name": "plans", "cell": "ur5_bin",
        "variables": {"out": ""},
        "routines": [{
            "name": "main", "kind": "routine",
            "nodes": [
                {"id": "entry", "type": "RoutineEntry"},
                {"id": "go", "type": "MoveJoint", "params": {"target": A_Q}},
                {"id": "inv", "type": "RoutineInvoke", "params": {"routine": "far"}},
                {"id": "pf", "type": "SetVariable", "params": {"var": "out",
                                                               "value": "'plan_failure'"}},
                {"id": "end", "type": "RoutineExit"},
            ],
            "edges": [
                {"from": "entry", "port": "next", "to": "go"},
                {"from": "go", "port": "next", "to": "inv"},
                {"from": "inv", "port": "done", "to": "end"},
                {"from": "inv", "port": "PlanFailure", "to": "pf"},
                {"from": "pf", "port": "next", "to": "end"},
            ],
        }, {
            "name": "far", "kind": "plan",
            "nodes": [
                {"id": "entry", "type": "PlanRoutineEntry"},
                {"id": "move", "type": "MoveJoint", "params": {"target": FAR}},
                {"id": "end", "type": "RoutineExit"},
            ],
            "edges": [
                {"from": "entry", "port": "next", "to": "move"},
                {"from": "move", "port": "next", "to": "end"},
            ],
        }],
    }


def test_plans_entries_are_fully_declared(client):
    r = client.post("/api/runs", json={"program": _plan_program(), "time_scale": 0})
    assert r.status_code == 201, r.text
    res, _ = _check(client, r.json()["run_id"])
    assert res.status == "finished", res.error
    assert res.variables["out"] == "plan_failure"
    ok, failed = res.plans
    assert ok.result == "ok" and ok.failure is None
    assert failed.routine == "far" and failed.result.startswith("failed: ")
    assert failed.failure is not None and failed.failure.node == "move"
    assert res.robot.trajectories >= 1


def test_stopped_run_safe_state_is_fully_declared(client):
    doc = program()
    main = doc["routines"][0]
    main["nodes"] = [
        {"id": "entry", "type": "RoutineEntry"},
        {"id": "on", "type": "SetDigitalOutput", "params": {"port": SUCTION, "value": True}},
        {"id": "wait", "type": "Wait", "params": {"seconds": 30}},
        {"id": "end", "type": "RoutineExit"},
    ]
    main["edges"] = [
        {"from": "entry", "port": "next", "to": "on"},
        {"from": "on", "port": "next", "to": "wait"},
        {"from": "wait", "port": "next", "to": "end"},
    ]
    r = client.post("/api/runs", json={"program": doc, "time_scale": 1})
    assert r.status_code == 201, r.text
    rid = r.json()["run_id"]
    with client.websocket_connect(f"/api/runs/{rid}/events") as ws:
        while True:  # the output is switched, the run waits: stop it
            ev = ws.receive_json()
            assert ev["type"] not in ("run_ended", "stream_end"), ev
            if ev["type"] == "node_entered" and ev["node"] == "wait":
                break
    assert client.post(f"/api/runs/{rid}/stop").status_code == 200
    res, _ = _check(client, rid)
    assert res.status == "stopped"
    assert res.safe_state, "the switched output is in the safe state actions"
    assert any(a.device == f"robot/output/{SUCTION}" for a in res.safe_state), res.safe_state


def test_results_of_records_and_runner_faults_validate():
    """Results not built by ``Run._finish`` (an aborted run's record, a runner fault)."""
    aborted = RunResult.model_validate({"status": "aborted", "error": {
        "code": "E_ABORTED", "routine": None, "node": None, "message": "the server stopped"}})
    assert aborted.steps == 0 and aborted.plans == [] and aborted.safe_state == []
    fault = RunResult.model_validate({"status": "failed",
                                      "error": {"code": "internal", "message": "boom"}})
    assert fault.error is not None and fault.error.node is None
    kept = RunResult.model_validate({"status": "finished", "new_key": {"x": 1}})
    assert kept.model_dump()["new_key"] == {"x": 1}
