"""``/api/snippets``: pieces of a routine kept by name, to insert into any program.

A snippet is some nodes and the edges between them, saved from a selection in the IDE
(*Save as snippet*) and inserted from the palette's *Snippets* group, where its nodes
get fresh ids. Snippets are files of the workspace (``<workspace>/snippets/<name>.json``);
the edges must join nodes of the snippet, node ids must be unique, every node type must
exist, and no entry node is allowed (a snippet goes inside a routine).
"""

from __future__ import annotations

import json
from pathlib import Path

from fastapi import APIRouter, Response

from app.routers.deps import Store, api_error, plain_name
from app.routers.schemas import (
    ErrorResponse,
    SnippetBody,
    SnippetDocument,
    SnippetInfo,
    SnippetList,
)
from app.store import BadDocument, atomic_write, check_document

router = APIRouter(prefix="/api/snippets", tags=["programs"],
                   responses={404: {"model": ErrorResponse}})

MAX_SNIPPETS = 500
"""Most snippets a workspace keeps (a save beyond is refused)."""


def _dir(root: Path) -> Path:
    return Path(root) / "snippets"


def _read(path: Path) -> SnippetDocument | None:
    try:
        return SnippetDocument.model_validate({"name": path.stem,
                                               **json.loads(path.read_text(encoding="utf-8"))})
    except (OSError, ValueError):
        return None  # a file broken by hand is not offered (it stays on disk)


def _info(doc: SnippetDocument) -> SnippetInfo:
    return SnippetInfo(name=doc.name, description=doc.description, nodes=len(doc.nodes),
                       types=sorted({n.type for n in doc.nodes}))


def _check(body: SnippetBody) -> None:
    from interpreter.registry import default_registry

    reg = default_registry()
    ids: set[str] = set()
    for i, n in enumerate(body.nodes):
        where = f"body.nodes.{i}"
        if n.id in ids:
            raise api_error(422, f"node id {n.id!r} is used twice", where=f"{where}.id")
        ids.add(n.id)
        cls = reg.get(n.type)
        if cls is None:
            raise api_error(422, f"unknown node type {n.type!r}", where=f"{where}.type")
        if cls.entry_for is not None:
            raise api_error(422, f"a snippet cannot hold an entry node ({n.type})",
                            where=f"{where}.type")
    for i, e in enumerate(body.edges):
        for end, value in (("from", e.from_), ("to", e.to)):
            if value not in ids:
                raise api_error(422, f"the edge {e.from_}.{e.port} → {e.to} leaves the snippet: "
                                f"no node {value!r} in it", where=f"body.edges.{i}.{end}")


@router.get("", response_model=SnippetList, summary="List snippets")
def list_snippets(store: Store) -> SnippetList:
    """The workspace's snippets by name, each with its description, size and node types."""
    d = _dir(store.root)
    docs = [_read(p) for p in sorted(d.glob("*.json"))] if d.is_dir() else []
    return SnippetList(snippets=[_info(x) for x in docs if x is not None])


@router.get("/{name}", response_model=SnippetDocument, summary="Get a snippet")
def get_snippet(name: str, store: Store) -> SnippetDocument:
    """A snippet's nodes and edges."""
    plain_name(name, "snippet", 404)
    doc = _read(_dir(store.root) / f"{name}.json")
    if doc is None:
        raise api_error(404, f"no snippet {name!r}", where="path.name")
    return doc


@router.put("/{name}", response_model=SnippetInfo, summary="Save a snippet",
            responses={422: {"model": ErrorResponse}, 507: {"model": ErrorResponse}})
def put_snippet(name: str, body: SnippetBody, store: Store, response: Response) -> SnippetInfo:
    """Save (or replace) snippet ``name``: 201 when it is new."""
    plain_name(name, "snippet")
    _check(body)
    data = body.model_dump(mode="json", by_alias=True, exclude_none=True)
    try:
        check_document(data)
    except BadDocument as e:
        raise api_error(422, str(e), where="body") from None
    d = _dir(store.root)
    path = d / f"{name}.json"
    new = not path.exists()
    if new and d.is_dir() and sum(1 for _ in d.glob("*.json")) >= MAX_SNIPPETS:
        raise api_error(507, f"the workspace holds {MAX_SNIPPETS} snippets already: delete some",
                        where="path.name")
    d.mkdir(parents=True, exist_ok=True)
    atomic_write(path, json.dumps(data, indent=1, ensure_ascii=False))
    response.status_code = 201 if new else 200
    if new:
        response.headers["Location"] = f"/api/snippets/{name}"
    return _info(SnippetDocument(name=name, **body.model_dump()))


@router.delete("/{name}", status_code=204, summary="Delete a snippet")
def delete_snippet(name: str, store: Store) -> Response:
    plain_name(name, "snippet", 404)
    path = _dir(store.root) / f"{name}.json"
    if not path.is_file():
        raise api_error(404, f"no snippet {name!r}", where="path.name")
    path.unlink()
    return Response(status_code=204)
