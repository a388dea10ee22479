"""``/api/templates``: the shipped applications a new program can start from.

*New* in the IDE offers an empty program and these. A template is a shipped sample
program (``samples/programs/``) listed in ``samples/templates.json`` with the title the
IDE shows; its description is the program's own, its cell the program's, its scene
the cell's default scene (the one a run uses when it names none). The document is
served from the shipped samples, not from the workspace copy a user may have edited.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from fastapi import APIRouter

from app.routers.deps import Store, api_error, plain_name
from app.routers.schemas import ErrorResponse, TemplateInfo, TemplateList, TemplateProgram
from planner.cell import CellError, load_cell, samples_dir

router = APIRouter(prefix="/api/templates", tags=["programs"],
                   responses={404: {"model": ErrorResponse}})


def _listed() -> list[tuple[str, str]]:
    """``(program, title)`` of every template, in the order offered."""
    data = json.loads((samples_dir() / "templates.json").read_text(encoding="utf-8"))
    return [(t["program"], t["title"]) for t in data["templates"]]


def _document(name: str) -> dict[str, Any]:
    path: Path = samples_dir() / "programs" / f"{name}.json"
    return json.loads(path.read_text(encoding="utf-8"))


def _one_line(text: str) -> str:
    """The first sentence of a description, without the name it starts with ("Bin picking:
    one image, …" → "One image, …"; the IDE shows the title beside it)."""
    head, dot, _ = text.partition(". ")
    named, colon, rest = head.partition(": ")
    if colon and len(named) <= 40 and rest:
        head = rest[0].upper() + rest[1:]
    return head + ("." if dot else "")


def _info(name: str, title: str, workspace: Path) -> TemplateInfo:
    from app.sim.scene import default_scene

    try:
        doc = _document(name)
    except (OSError, ValueError) as e:
        return TemplateInfo(name=name, title=title, cell="", error=f"program {name!r}: {e}")
    cell_name = str(doc.get("cell", ""))
    info = TemplateInfo(name=name, title=title, cell=cell_name,
                        description=_one_line(str(doc.get("description", ""))))
    try:
        scene = default_scene(load_cell(cell_name, workspace), workspace)
    except CellError as e:
        info.error = f"cell {cell_name!r}: {e}"
        return info
    info.scene = scene.name if scene is not None else None
    return info


@router.get("", response_model=TemplateList, summary="List program templates")
def list_templates(store: Store) -> TemplateList:
    """The shipped applications *New* offers, each with its title, a one-line description,
    the cell it runs on and the scene a run of it uses."""
    return TemplateList(templates=[_info(n, t, store.root) for n, t in _listed()])


@router.get("/{name}", response_model=TemplateProgram, summary="Get a template's program")
def get_template(name: str) -> TemplateProgram:
    """The program document of a template, as shipped."""
    plain_name(name, "template", 404)
    names = [n for n, _ in _listed()]
    if name not in names:
        raise api_error(404, f"no template {name!r} (templates: {', '.join(names)})",
                        where="path.name", available=names)
    return TemplateProgram(name=name, program=_document(name))
