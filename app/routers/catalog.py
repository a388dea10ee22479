"""``/api/catalog``: the node types the editor offers (from the interpreter's registry)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException

router = APIRouter(prefix="/api", tags=["catalog"])


def load_catalog() -> dict[str, Any]:
    """The registry's catalog; 503 when the interpreter's node registry is not installed."""
    try:
        from interpreter.registry import catalog
    except ImportError as e:
        raise HTTPException(503, f"the node registry is not available: {e}") from None
    return catalog()


@router.get("/catalog", summary="Node catalog")
def get_catalog() -> dict[str, Any]:
    """Every node type: family, ports, parameter JSON schema, where it is allowed."""
    return load_catalog()
