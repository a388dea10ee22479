"""``/api/catalog``: the node types the editor offers (from the interpreter's registry)."""

from __future__ import annotations

import json
from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import Response

from app.routers.schemas import PROTOCOL_VERSION, CatalogResponse
from interpreter.registry import catalog

router = APIRouter(prefix="/api", tags=["catalog"])


def load_catalog() -> dict[str, Any]:
    """The registry's catalog and the server's protocol version (``CatalogResponse``)."""
    return {**catalog(), "protocol": PROTOCOL_VERSION}


@router.get("/catalog", response_model=CatalogResponse, summary="Node catalog")
async def get_catalog(request: Request) -> Response:
    """Every node type: family, ports, parameter JSON schema, where it is allowed; and the
    server's protocol version, which the editor checks before it sends anything."""
    # The registry does not change while the server runs: encode it once. (The response
    # model documents it; the test suite checks that the catalog matches it.)
    body = getattr(request.app.state, "catalog_json", None)
    if body is None:
        body = json.dumps(load_catalog()).encode()
        request.app.state.catalog_json = body
    return Response(body, media_type="application/json")
