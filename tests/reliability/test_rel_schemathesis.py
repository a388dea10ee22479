"""Schemathesis against the real app's ``/openapi.json``: 0 server errors, 4xx with a message.

Valid and invalid requests (positive and negative generation) for every API
operation, bounded to keep CI short (``benchmarks/soak.py`` runs more).
"""

from __future__ import annotations

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis import GenerationMode

from app.main import AppConfig, create_app
from app.security import SecurityConfig

pytestmark = pytest.mark.timeout(600)

EXAMPLES_PER_OPERATION = 25


def make_app(tmp_root):
    cfg = AppConfig(workspace=tmp_root, scene3d=True,
                    security=SecurityConfig(extra_hosts={"testserver", "localhost"}))
    return create_app(cfg)


def _schema():
    import tempfile
    from pathlib import Path

    app = make_app(Path(tempfile.mkdtemp(prefix="kilobot-st-")) / "ws")
    schema = schemathesis.openapi.from_asgi("/openapi.json", app)
    schema.config.generation.update(modes=[GenerationMode.POSITIVE, GenerationMode.NEGATIVE])
    return schema, app


schema, APP = _schema()
#: What the sweep below ran in this process: cases, server errors, operations swept.
seen: dict = {"cases": 0, "5xx": 0, "operations": set()}


def check_response(case, response) -> None:
    """No 5xx; a 4xx carries a JSON body with a non-empty ``detail``."""
    seen["cases"] += 1
    seen["operations"].add(case.operation.label)
    status = response.status_code
    if status >= 500:
        seen["5xx"] += 1
    assert status < 500, (case.method, case.formatted_path, status, response.text[:300])
    if 400 <= status < 500:
        body = response.json()
        assert body.get("detail"), (case.method, case.formatted_path, status, body)


@pytest.fixture(scope="module")
def client():
    """One client for every case, the app's lifespan (3D view included) entered once."""
    from schemathesis.python import asgi

    with asgi.get_client(APP) as c:
        yield c


@schema.parametrize()
@settings(max_examples=EXAMPLES_PER_OPERATION, deadline=None, database=None,
          derandomize=True, suppress_health_check=list(HealthCheck))
def test_api_has_no_server_errors_and_every_refusal_says_why(case, client):
    response = case.call(session=client)
    check_response(case, response)


def test_schemathesis_ran_hundreds_of_cases_without_a_server_error():
    """The sum of the sweep above (which it reads, so it runs after it, in its process):
    skipped unless that sweep covered every operation here, as a part of it selected
    alone, or this test alone, would count too few cases."""
    operations = {op.ok().label for op in schema.get_all_operations()}
    missing = operations - seen["operations"]
    if missing:
        pytest.skip(f"the sweep above did not run whole before this test "
                    f"({len(missing)} of {len(operations)} operations not swept)")
    print(f"schemathesis: {seen['cases']} cases, {seen['5xx']} server errors")
    assert seen["cases"] >= 200 and seen["5xx"] == 0
