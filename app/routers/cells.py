"""``/api/cells`` and ``/api/scenes``: the shipped cells and simulation scenes."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException

from app.routers.schemas import CellInfo, SceneInfo
from app.store import NAME_RE
from planner.cell import CellError, list_cells, load_cell, read_data_file, samples_dir

router = APIRouter(prefix="/api", tags=["cells"])


def _check(name: str, kind: str) -> None:
    if not NAME_RE.match(name):
        raise HTTPException(400, f"invalid {kind} name {name!r}")


@router.get("/cells", response_model=list[CellInfo], summary="List cells")
def cells() -> list[CellInfo]:
    """The shipped cells."""
    out = []
    for p in list_cells():
        try:
            c = load_cell(p)
        except CellError:
            continue
        out.append(CellInfo(name=c.name, description=c.description,
                            robot=c.robot.model or c.robot.urdf or "",
                            tools=[t.name for t in c.tools], devices=[d.id for d in c.devices]))
    return out


@router.get("/cells/{name}", summary="Get a cell")
def cell(name: str) -> dict[str, Any]:
    """One cell, validated, as JSON (the cell file format, see docs/cells.md)."""
    _check(name, "cell")
    try:
        c = load_cell(name)
    except CellError as e:
        raise HTTPException(404, str(e).replace(str(samples_dir()), "samples")) from None
    return c.model_dump(mode="json", exclude={"source"})


def _scene_files():
    d = samples_dir() / "scenes"
    if not d.is_dir():
        return []
    return sorted(p for p in d.iterdir()
                  if p.suffix in (".yaml", ".yml", ".json") and NAME_RE.match(p.stem))


@router.get("/scenes", response_model=list[SceneInfo], summary="List scenes")
def scenes() -> list[SceneInfo]:
    """The shipped scenes."""
    out = []
    for p in _scene_files():
        try:
            data = read_data_file(p)
        except CellError:
            continue
        if isinstance(data, dict):
            types = data.get("object_types")
            names = [str(t["name"]) for t in types if isinstance(t, dict) and "name" in t] \
                if isinstance(types, list) else []
            out.append(SceneInfo(name=p.stem, cell=data.get("cell"),
                                 description=str(data.get("description", "")),
                                 object_types=names))
    return out


@router.get("/scenes/{name}", summary="Get a scene")
def scene(name: str) -> dict[str, Any]:
    """One scene file as JSON."""
    _check(name, "scene")
    for p in _scene_files():
        if p.stem == name:
            try:
                data = read_data_file(p)
            except CellError as e:
                raise HTTPException(500, str(e)) from None
            return {"name": name, **(data if isinstance(data, dict) else {})}
    raise HTTPException(404, f"no scene named {name!r}")
