"""``/api/programs``: list, get, save, delete, history and restore of stored programs."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException

from app.routers.deps import Store
from app.routers.schemas import (
    ErrorResponse,
    History,
    HistoryEntry,
    ProgramInfo,
    ProgramList,
    RestoreRequest,
    SaveRequest,
    StoredProgram,
)
from app.store import StaleRevision, StoreError

router = APIRouter(prefix="/api/programs", tags=["programs"],
                   responses={400: {"model": ErrorResponse}, 404: {"model": ErrorResponse}})

FORMAT_PREFIX = "kilobot.program/"


def _fail(e: StoreError):
    if isinstance(e, StaleRevision):
        raise HTTPException(409, {"message": str(e), "current_revision": e.current})
    raise HTTPException(e.status, str(e))


def _check_document(program: dict) -> None:
    fmt = program.get("format")
    if not isinstance(fmt, str) or not fmt.startswith(FORMAT_PREFIX):
        raise HTTPException(
            422, f"not a KiloBot program: `format` must be \"{FORMAT_PREFIX}1\" (got {fmt!r})")
    if not isinstance(program.get("routines", []), list):
        raise HTTPException(422, "`routines` must be a list")


@router.get("", response_model=ProgramList, summary="List stored programs")
def list_programs(store: Store) -> ProgramList:
    """Every program of the workspace with its current revision."""
    return ProgramList(
        programs=[ProgramInfo(name=n, revision=store.revision(n)) for n in store.names()],
        workspace=str(store.root), default=store.default_program())


@router.get("/{name}", response_model=StoredProgram, summary="Get a program")
def get_program(name: str, store: Store) -> StoredProgram:
    """The current version of a program."""
    try:
        s = store.get(name)
    except StoreError as e:
        _fail(e)
    return StoredProgram(name=s.name, revision=s.revision, program=s.program)


@router.put("/{name}", response_model=StoredProgram, summary="Save a program",
            responses={409: {"model": ErrorResponse}, 413: {"model": ErrorResponse}})
def save_program(name: str, body: SaveRequest, store: Store) -> StoredProgram:
    """Store a new version. ``revision`` must be the current one (0 to create), else 409."""
    _check_document(body.program)
    program = {**body.program, "name": name}
    try:
        s = store.save(name, program, body.revision)
    except StoreError as e:
        _fail(e)
    return StoredProgram(name=s.name, revision=s.revision, program=s.program)


@router.delete("/{name}", status_code=204, summary="Delete a program")
def delete_program(name: str, store: Store) -> None:
    """Remove a program; its earlier versions stay in the history."""
    try:
        store.delete(name)
    except StoreError as e:
        _fail(e)


@router.get("/{name}/history", response_model=History, summary="Earlier versions")
def history(name: str, store: Store) -> History:
    """The kept earlier versions of a program, newest first."""
    try:
        versions = store.history(name)
    except StoreError as e:
        _fail(e)
    return History(name=name, revision=store.revision(name),
                   versions=[HistoryEntry(**v) for v in versions])


@router.get("/{name}/history/{revision}", response_model=StoredProgram,
            summary="One earlier version")
def get_version(name: str, revision: int, store: Store) -> StoredProgram:
    """A kept version of a program."""
    try:
        s = store.get_version(name, revision)
    except StoreError as e:
        _fail(e)
    return StoredProgram(name=s.name, revision=s.revision, program=s.program)


@router.post("/{name}/restore", response_model=StoredProgram, summary="Restore a version",
             responses={409: {"model": ErrorResponse}})
def restore(name: str, body: RestoreRequest, store: Store) -> StoredProgram:
    """Make a kept version current again (saved as a new revision)."""
    try:
        s = store.restore(name, body.revision, body.base_revision)
    except StoreError as e:
        _fail(e)
    return StoredProgram(name=s.name, revision=s.revision, program=s.program)
