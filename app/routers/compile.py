"""``/api/compile``: diagnostics for a posted program (the editor calls it as you type)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fastapi import APIRouter, HTTPException

from app.routers.deps import Store
from app.routers.schemas import CompileResponse, Diagnostic

router = APIRouter(prefix="/api", tags=["compile"])


def _as_dict(d: Any) -> dict:
    if hasattr(d, "model_dump"):
        return d.model_dump()
    if isinstance(d, dict):
        return d
    return {k: getattr(d, k, None)
            for k in ("severity", "code", "routine", "node", "port", "message")}


def compile_document(program: dict[str, Any], workspace: Path | None = None):
    """Compile a program document; returns the compiler's result object.

    Over HTTP a program's ``cell`` must be the name of a cell of the server (shipped, in
    the ``workspace``, or in KILOBOT_SAMPLES): a path would let a request read (and echo
    parts of) any file (422).
    """
    from app.store import NAME_RE

    cell = program.get("cell") if isinstance(program, dict) else None
    if isinstance(cell, str) and not NAME_RE.match(cell):
        raise HTTPException(
            422, f"`cell` must be the name of a cell of the server (got {cell[:80]!r}); "
                 "a path to a cell file is accepted only by `kilobot check` and `kilobot run`")
    try:
        from interpreter.compiler import compile_program
    except ImportError as e:
        raise HTTPException(503, f"the compiler is not available: {e}") from None
    return compile_program(program, workspace=workspace)


@router.post("/compile", response_model=CompileResponse, summary="Compile a program")
def compile_endpoint(program: dict[str, Any], store: Store) -> CompileResponse:
    """Check a program without running it; every problem is listed, with routine, node, port."""
    result = compile_document(program, store.root)
    diags = [Diagnostic(**_as_dict(d)) for d in result.diagnostics]
    return CompileResponse(ok=bool(result.ok), diagnostics=diags)
