"""Dependencies shared by the routers: the objects the app factory put on ``app.state``."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import Depends, HTTPException, Request

from app.store import NAME_RE, ProgramStore


def api_error(status: int, message: str, *, code: str | None = None, where: str | None = None,
              headers: dict[str, str] | None = None, **extra: Any) -> HTTPException:
    """An HTTP error answered as :class:`app.routers.schemas.ErrorResponse`: ``code`` (None:
    from the status), ``message``, ``where`` (the part of the request at fault, e.g.
    ``body.scene``) and ``extra`` fields (e.g. ``available``). A plain
    ``HTTPException(status, message)`` is answered in the same shape, with no ``where``."""
    detail = {"code": code, "message": message, "where": where, **extra}
    return HTTPException(status, {k: v for k, v in detail.items() if v is not None},
                         headers=headers)


def plain_name(value: object, kind: str, status: int = 422) -> str:
    """``value`` if it is a plain name (:data:`app.store.NAME_RE`), else HTTP ``status``.

    Every cell, scene and program name a request carries goes through this: a path
    (``../../etc/x``, ``/abs``) would let a request make the server read, parse and
    echo any YAML or JSON file of the machine. Paths are for the command line only.
    """
    if not isinstance(value, str) or not NAME_RE.match(value):
        raise HTTPException(status, f"`{kind}` must be the name of a {kind} of the server "
                                    f"(got {str(value)[:80]!r}); a path is accepted only by "
                                    "`kilobot check` and `kilobot run`")
    return value


def _store(request: Request) -> ProgramStore:
    return request.app.state.store


def _runs(request: Request):
    return request.app.state.runs


def _scene(request: Request):
    return request.app.state.scene


Store = Annotated[ProgramStore, Depends(_store)]
"""The program workspace."""
Runs = Annotated[object, Depends(_runs)]
"""The run manager (:class:`app.routers.runs.RunManager`)."""
Scene = Annotated[object, Depends(_scene)]
"""The 3D scene (:class:`app.scene3d.Scene3D`), or None when it is off."""
