"""``/api/cells`` and ``/api/scenes``: the cells and simulation scenes on the search path.

The search path (:func:`planner.cell.sample_roots`) is the shipped samples, the
server's workspace (``cells/``, ``scenes/``) and the ``KILOBOT_SAMPLES`` folders.
Requests name a cell or a scene by its plain name only, never by a path.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fastapi import APIRouter, HTTPException

from app.routers.deps import Store, plain_name
from app.routers.schemas import CellInfo, SceneInfo
from app.store import NAME_RE
from planner.cell import (
    Cell,
    CellError,
    duplicate_of,
    load_cell,
    read_data_file,
    resolve_sample,
    sample_files,
    samples_dir,
)

router = APIRouter(prefix="/api", tags=["cells"])


def _check(name: str, kind: str) -> None:
    plain_name(name, kind, 400)


def _cells(workspace: Path) -> list[tuple[CellInfo, Cell | None]]:
    """Every cell file with a plain name, as listed, and its model when programs can use it."""
    files = [f for f in sample_files("cells", workspace) if NAME_RE.match(f.name)]
    out: list[tuple[CellInfo, Cell | None]] = []
    for f in files:
        info = CellInfo(name=f.name, source=f.source)
        try:
            c = load_cell(f.path)
        except CellError as e:
            info.error = str(e)
            out.append((info, None))
            continue
        info.description = c.description
        info.robot = c.robot.model or c.robot.urdf or ""
        info.tools = [t.name for t in c.tools]
        info.devices = [d.id for d in c.devices]
        info.frames = list(c.frames())
        info.error = duplicate_of(f, files)
        out.append((info, c if info.error is None else None))
    return out


@router.get("/cells", response_model=list[CellInfo], summary="List cells")
def cells(store: Store) -> list[CellInfo]:
    """The cells: shipped, the workspace's and those of KILOBOT_SAMPLES, each with its source.

    A cell that does not load, or whose name another file also has, is listed with the
    reason in `error`.
    """
    return [info for info, _ in _cells(store.root)]


@router.get("/cells/{name}", summary="Get a cell")
def cell(name: str, store: Store) -> dict[str, Any]:
    """One cell, validated, as JSON (the cell file format, see docs/cells.md)."""
    _check(name, "cell")
    try:
        c = load_cell(name, store.root)
    except CellError as e:
        raise HTTPException(404, str(e).replace(str(samples_dir()), "samples")) from None
    return c.model_dump(mode="json", exclude={"source"})


@router.get("/scenes", response_model=list[SceneInfo], summary="List scenes")
def scenes(store: Store) -> list[SceneInfo]:
    """The scenes: shipped, the workspace's and those of KILOBOT_SAMPLES, each with its source,
    what it needs of a cell and the listed cells that have it."""
    from app.sim.scene import load_scene

    usable = [(info.name, c) for info, c in _cells(store.root) if c is not None]
    files = [f for f in sample_files("scenes", store.root) if NAME_RE.match(f.name)]
    out = []
    for f in files:
        info = SceneInfo(name=f.name, source=f.source)
        try:
            s = load_scene(f.path)
        except CellError as e:
            info.error = str(e)
            out.append(info)
            continue
        info.cell = s.cell
        info.description = s.description
        info.object_types = [t.name for t in s.object_types]
        info.needs = {k: v for k, v in s.needs().items() if v}
        info.cells = [n for n, c in usable if not s.check_cell(c)]
        info.error = duplicate_of(f, files)
        out.append(info)
    return out


@router.get("/scenes/{name}", summary="Get a scene")
def scene(name: str, store: Store) -> dict[str, Any]:
    """One scene file as JSON."""
    _check(name, "scene")
    try:
        path = resolve_sample(name, "scenes", store.root)
    except CellError as e:
        raise HTTPException(404, str(e).replace(str(samples_dir()), "samples")) from None
    try:
        data = read_data_file(path)
    except CellError as e:
        raise HTTPException(500, str(e)) from None
    return {"name": name, **(data if isinstance(data, dict) else {})}
