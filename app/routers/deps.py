"""Dependencies shared by the routers: the objects the app factory put on ``app.state``."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from app.store import ProgramStore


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
