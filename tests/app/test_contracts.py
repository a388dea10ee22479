"""The contract between server and editor: one model per thing, the served data matches it,
the editor's generated types and the server state the same protocol version."""

from __future__ import annotations

import re
from pathlib import Path

from app.routers import schemas
from app.routers.schemas import PROTOCOL_VERSION, CatalogResponse
from interpreter.catalog import Catalog
from interpreter.compiler import Diagnostic
from interpreter.events import EventBus, PlanFailure, PlanningFinished, RunEnded, RunError
from interpreter.registry import default_registry
from tests.app.test_api import PROGRAM, save

API_TS = Path(__file__).resolve().parents[2] / "web" / "src" / "generated" / "api.ts"


def test_the_registry_catalog_is_exactly_the_catalog_model():
    # Every key the model declares is there (all are required), and no other (extra=forbid).
    cat = Catalog.model_validate(default_registry().catalog())
    assert cat.node_types and cat.functors
    assert {t.type for t in cat.node_types} >= {"RoutineEntry", "Branch", "Wait"}


def test_served_catalog_states_the_protocol_and_matches_its_response_model(client):
    r = client.get("/api/catalog")
    served = CatalogResponse.model_validate(r.json())
    assert served.protocol == PROTOCOL_VERSION
    op = client.get("/openapi.json").json()["paths"]["/api/catalog"]["get"]
    schema = op["responses"]["200"]["content"]["application/json"]["schema"]
    assert schema == {"$ref": "#/components/schemas/CatalogResponse"}


def test_generated_editor_types_state_the_servers_protocol_version():
    text = API_TS.read_text(encoding="utf-8")
    assert re.findall(r"export const PROTOCOL_VERSION = (\d+);", text) == [str(PROTOCOL_VERSION)]
    assert schemas.HelloMessage(stream="run").protocol == PROTOCOL_VERSION


def test_websocket_hello_states_the_protocol_version(client):
    r = client.post("/api/runs", json={"program": PROGRAM, "time_scale": 0})
    assert r.status_code == 201, r.text
    with client.websocket_connect(f"/api/runs/{r.json()['run_id']}/events") as ws:
        assert ws.receive_json()["protocol"] == PROTOCOL_VERSION


def test_one_model_each_for_diagnostics_run_errors_and_plan_failures():
    assert schemas.CompileResponse.model_fields["diagnostics"].annotation == list[Diagnostic]
    assert schemas.RunResult.model_fields["error"].annotation == RunError | None
    assert schemas.PlanRecord.model_fields["failure"].annotation == PlanFailure | None
    assert RunEnded.model_fields["error"].annotation == RunError | None
    assert PlanningFinished.model_fields["failure"].annotation == PlanFailure | None
    for name in ("Diagnostic", "RunError", "PlanFailure", "PlanOptionFailure", "Program",
                 "Routine", "Node", "Edge", "NodeTypeInfo", "CatalogResponse", "RunResult"):
        assert len(re.findall(rf"^export interface {name} ", API_TS.read_text(), re.M)) == 1, name


def test_run_ended_and_planning_finished_hold_their_models_when_given_dicts():
    bus = EventBus("r")
    q = bus.subscribe()
    bus.emit(RunEnded, status="failed",
             error={"code": "E_STOP", "routine": "main", "node": "s", "message": "bad part"})
    bus.emit(PlanningFinished, routine="p", invocation=1, preplanned=False, ok=False,
             planning_s=0.1, failure={"node": "go", "constraint": "no_option", "message": "m",
                                      "counts": {}, "options": [{"option": "a", "path": ["a"]}],
                                      "extra": 1})
    ended, fin = q.get_nowait(), q.get_nowait()
    assert isinstance(ended.error, RunError) and ended.error.node == "s"
    assert isinstance(fin.failure, PlanFailure) and fin.failure.options[0].option == "a"
    assert fin.model_dump(mode="json")["failure"]["extra"] == 1


def test_rest_schemas_describe_the_program_document_with_its_model(client):
    comp = client.get("/openapi.json").json()["components"]["schemas"]
    for model in ("SaveRequest", "StoredProgram"):
        prog = comp[model]["properties"]["program"]
        prog = comp["Program"] if "$ref" in prog else prog  # FastAPI may inline it
        assert prog["title"] == "Program" and prog["required"] == ["cell", "routines"], model
        assert prog["properties"]["routines"]["items"] == {"$ref": "#/components/schemas/Routine"}
    assert {"Routine", "Node", "Edge"} <= set(comp)


def test_save_takes_drafts_and_unknown_keys_as_before(client):
    # The schema is the Program model's, but the store keeps what it is given: a draft the
    # compiler reports on (no cell, an empty routine name) is saved, unknown keys kept.
    draft = {"format": "kilobot.program/1", "routines": [{"name": "", "nodes": [{"id": "x"}]}],
             "future_key": {"a": 1}}
    r = save(client, "draft", draft)
    assert r.status_code == 200, r.text
    got = client.get("/api/programs/draft").json()["program"]
    assert got == {**draft, "name": "draft"}
    keeps = {**PROGRAM, "editor": {"zoom": 2}}
    keeps["routines"] = [{**PROGRAM["routines"][0], "note": "x"}]
    assert save(client, "keeps", keeps).status_code == 200
    assert client.get("/api/programs/keeps").json()["program"] == {**keeps, "name": "keeps"}
