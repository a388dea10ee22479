"""``/api/compile``: diagnostics for a posted program (the editor calls it as you type)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fastapi import APIRouter, HTTPException

from app.routers.deps import Store, plain_name
from app.routers.schemas import CompileResponse, ProgramDocument
from interpreter.compiler import CompileResult, compile_program

router = APIRouter(prefix="/api", tags=["compile"])


def compile_document(program: dict[str, Any], workspace: Path | None = None) -> CompileResult:
    """Compile a program document; returns the compiler's result object.

    Over HTTP a program's ``cell`` must be the name of a cell of the server (shipped, in
    the ``workspace``, or in KILOBOT_SAMPLES): a path would let a request read (and echo
    parts of) any file (422). A document :func:`app.store.check_document` refuses (too
    deep, lone surrogates, NaN) is answered 422 naming the place (routine and node).
    """
    from app.store import BadDocument, check_document

    try:
        check_document(program)
    except BadDocument as e:
        raise HTTPException(422, str(e)) from None
    cell = program.get("cell") if isinstance(program, dict) else None
    if isinstance(cell, str):
        plain_name(cell, "cell")
    return compile_program(program, workspace=workspace)


@router.post("/compile", response_model=CompileResponse, summary="Compile a program")
def compile_endpoint(program: ProgramDocument, store: Store) -> CompileResponse:
    """Check a program without running it; every problem is listed, with routine, node, port."""
    result = compile_document(program, store.root)
    return CompileResponse(ok=result.ok, diagnostics=result.diagnostics)
