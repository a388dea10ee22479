"""The 3D view through the app: ``/viser/`` (client page + proxied WebSocket) and ``/api/scene``.

The viser server opens no port: it listens on a private Unix socket and wants a
per-process secret (:mod:`app.scene3d`). The browser reaches it only here, on
the app's own port, so the security middleware (host, token, origin) applies
to it like to every other route.
"""

from __future__ import annotations

import asyncio
import contextlib
from pathlib import Path
from typing import Any

from fastapi import APIRouter, HTTPException, WebSocket, WebSocketDisconnect
from fastapi.responses import HTMLResponse, RedirectResponse

from app.routers.deps import Scene, plain_name
from app.routers.schemas import (
    HelloMessage,
    JointsResponse,
    SceneStatusMessage,
    SelectRequest,
    ViewsResponse,
)
from planner.geometry import Pose

router = APIRouter(tags=["scene"])


def _need(scene):
    if scene is None:
        raise HTTPException(503, "the 3D view is switched off on this server")
    return scene


def _client_html() -> str:
    import viser

    return (Path(viser.__file__).parent / "client" / "build" / "index.html").read_text("utf-8")


@router.get("/viser", include_in_schema=False)
def viser_redirect() -> RedirectResponse:
    """``/viser`` → ``/viser/`` (the client derives its WebSocket URL from the page URL)."""
    return RedirectResponse("viser/", status_code=307)


@router.get("/viser/", include_in_schema=False)
def viser_page(scene: Scene) -> HTMLResponse:
    """The viser client page (self-contained; it makes no external requests)."""
    _need(scene)
    return HTMLResponse(_client_html(), headers={"Cache-Control": "no-cache"})


async def _proxy(ws: WebSocket) -> None:
    scene = ws.app.state.scene
    if scene is None:
        await ws.close(code=1011, reason="3D view off")
        return
    protos = ws.scope.get("subprotocols") or []
    try:
        # The viser server's private Unix socket and secret (app.scene3d): this is its only door.
        upstream = await scene.connect(subprotocols=protos or None, max_size=None,
                                       open_timeout=10, compression=None)
    except Exception as e:
        await ws.close(code=1011, reason=f"3D view unreachable: {e}"[:120])
        return
    await ws.accept(subprotocol=upstream.subprotocol)

    async def down():
        async for msg in upstream:
            if isinstance(msg, bytes):
                await ws.send_bytes(msg)
            else:
                await ws.send_text(msg)

    async def up():
        while True:
            m = await ws.receive()
            if m["type"] == "websocket.disconnect":
                return
            if m.get("bytes") is not None:
                await upstream.send(m["bytes"])
            elif m.get("text") is not None:
                await upstream.send(m["text"])

    tasks = [asyncio.create_task(down()), asyncio.create_task(up())]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for t in tasks:
            t.cancel()
        await upstream.close()
        with contextlib.suppress(Exception):
            await ws.close()


@router.websocket("/viser")
async def viser_ws(ws: WebSocket) -> None:
    """The viser client's WebSocket, relayed to the viser server's private socket."""
    await _proxy(ws)


@router.websocket("/viser/")
async def viser_ws_slash(ws: WebSocket) -> None:
    """Same as ``/viser`` (some clients keep the trailing slash)."""
    await _proxy(ws)


@router.post("/api/scene/select", tags=["scene"], summary="Select a node in the 3D view")
def select(body: SelectRequest, scene: Scene) -> dict[str, Any]:
    """Show the cell and put the gizmo on the node's pose (or joint) parameter."""
    plain_name(body.cell, "cell")
    return _need(scene).select(body)


@router.post("/api/scene/gizmo", tags=["scene"], summary="Move the gizmo")
def move_gizmo(pose: Pose, scene: Scene) -> dict[str, Any]:
    """Move the gizmo to ``pose`` exactly as a drag in the 3D view would."""
    try:
        return _need(scene).move_gizmo(pose)
    except LookupError as e:
        raise HTTPException(409, str(e)) from None


@router.get("/api/scene/views", response_model=ViewsResponse, tags=["scene"],
            summary="Cameras of the open 3D views")
def views(scene: Scene) -> ViewsResponse:
    """The camera of every browser showing the 3D view, as the browser last reported it."""
    return ViewsResponse(views=_need(scene).views())


@router.get("/api/scene/joints", response_model=JointsResponse, tags=["scene"],
            summary="Robot's current joints (teach)")
def joints(scene: Scene, cell: str | None = None, frame: str = "world") -> JointsResponse:
    """The joints the robot is at: the last run's robot position, else the cell's home.

    ``frame``: a named frame of the cell (e.g. `tray`) the TCP pose is given in (default
    the world), as a pose parameter in that frame holds it.
    """
    s = _need(scene)
    if cell:
        s.show_cell(plain_name(cell, "cell", 400))
    try:
        return JointsResponse(**s.current_joints(frame))
    except KeyError as e:
        raise HTTPException(404, str(e.args[0])) from None
    except LookupError as e:
        raise HTTPException(409, str(e)) from None


@router.websocket("/api/scene/events")
async def scene_events(ws: WebSocket) -> None:
    """Messages of the 3D view for the editor: gizmo edits (param_edited), scene status."""
    scene = ws.app.state.scene
    await ws.accept()
    q: asyncio.Queue = asyncio.Queue()
    if scene is not None:
        scene.listeners.add(q)
    try:
        await ws.send_json(HelloMessage(stream="scene").model_dump())
        cell = scene.cell.name if scene is not None and scene.cell is not None else None
        await ws.send_json(SceneStatusMessage(
            cell=cell, run_id=scene.run_id if scene else None).model_dump())

        async def drain():
            while True:
                m = await ws.receive()
                if m["type"] == "websocket.disconnect":
                    return

        reader = asyncio.create_task(drain())
        try:
            while not reader.done():
                getter = asyncio.create_task(q.get())
                done, _ = await asyncio.wait({getter, reader}, return_when=asyncio.FIRST_COMPLETED)
                if getter in done:
                    await ws.send_json(getter.result())
                else:
                    getter.cancel()
        finally:
            reader.cancel()
    except WebSocketDisconnect:
        pass
    finally:
        if scene is not None:
            scene.listeners.discard(q)
