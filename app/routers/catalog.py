"""``/api/catalog``: the node types the editor offers (from the interpreter's registry)."""

from __future__ import annotations

import json
from typing import Any

from fastapi import APIRouter, HTTPException, Request
from fastapi.responses import Response

router = APIRouter(prefix="/api", tags=["catalog"])


def load_catalog() -> dict[str, Any]:
    """The registry's catalog; 503 when the interpreter's node registry is not installed."""
    try:
        from interpreter.registry import catalog
    except ImportError as e:
        raise HTTPException(503, f"the node registry is not available: {e}") from None
    return catalog()


@router.get("/catalog", summary="Node catalog")
async def get_catalog(request: Request) -> Response:
    """Every node type: family, ports, parameter JSON schema, where it is allowed."""
    # The registry does not change while the server runs: encode it once.
    body = getattr(request.app.state, "catalog_json", None)
    if body is None:
        body = json.dumps(load_catalog()).encode()
        request.app.state.catalog_json = body
    return Response(body, media_type="application/json")
