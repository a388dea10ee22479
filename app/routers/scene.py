"""The 3D view through the app: ``/viser/`` (client page + proxied WebSocket) and ``/api/scene``.

The viser server opens no port: it listens on a private Unix socket and wants a
per-process secret (:mod:`app.scene3d`). The browser reaches it only here, on
the app's own port, so the security middleware (host, token, origin) applies
to it like to every other route.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from pathlib import Path
from typing import Any

from fastapi import APIRouter, HTTPException, WebSocket, WebSocketDisconnect
from fastapi.responses import HTMLResponse, RedirectResponse

from app.routers.deps import Runs, Scene, plain_name
from app.routers.schemas import (
    HelloMessage,
    JointsResponse,
    ReachRequest,
    ReachResponse,
    SceneStatusMessage,
    SelectRequest,
    TeachResponse,
    ViewsResponse,
)
from app.store import NAME_RE
from planner.geometry import Pose

router = APIRouter(tags=["scene"])
log = logging.getLogger(__name__)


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
def select(body: SelectRequest, scene: Scene, runs: Runs) -> dict[str, Any]:
    """Show the cell and put the gizmo on the node's pose (or joint) parameter; an offset
    (``relative``) is drawn from the pose it is relative to."""
    plain_name(body.cell, "cell")
    s = _need(scene)
    base = None
    if body.relative is not None and body.kind == "pose":
        from app import teach as T

        c, robot, sc = _cell_robot_scene(runs, body.cell, None)
        try:
            base = T.base_tcp(c, robot, T.robot_now(runs, c, robot), body.relative.base, sc)
        except ValueError as e:
            return {"gizmo": False, "error": str(e)}
    return s.select(body, base)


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


def _cell_robot_scene(runs: Any, cell: str, scene: str | None):
    """The cell named, its robot and the scene whose grasps it uses (``scene``, else the
    cell's default one, None when none serves it); 404 naming what is missing."""
    from app.sim.scene import default_scene, load_scene
    from planner.cell import CellError, load_cell, resolve_sample
    from planner.robot import shared_robot

    ws = getattr(runs, "workspace", None)
    try:
        c = load_cell(resolve_sample(plain_name(cell, "cell", 404), "cells", ws))
        robot = shared_robot(c)
    except (CellError, OSError) as e:
        raise HTTPException(404, f"cell {cell!r}: {e}") from None
    try:
        sc = load_scene(plain_name(scene, "scene"), ws) if scene else default_scene(c, ws)
    except CellError as e:
        raise HTTPException(404, f"scene {scene!r}: {e}") from None
    return c, robot, sc


@router.post("/api/scene/reach", response_model=ReachResponse, tags=["scene"],
             summary="Can the robot reach a target (IK)")
def reach(body: ReachRequest, runs: Runs) -> ReachResponse:
    """Whether the cell's robot can put its TCP at the target, by its inverse kinematics
    (within the joint limits; collisions are the planner's to find). An object target is
    held by its grasp; an offset is taken from what it is relative to."""
    from app import teach as T

    c, robot, sc = _cell_robot_scene(runs, body.cell, body.scene)
    now = T.robot_now(runs, c, robot)
    try:
        if body.relative is not None:
            base = T.base_tcp(c, robot, now, body.relative.base, sc)
            Tt = T.moved(base, Pose.model_validate(body.value).matrix(), body.relative.frame)
        else:
            Tt = T.world_of(body.value, c.frames())
        if body.target == "object":
            T_obj_tcp, why = T.grasp(c, sc, now.tool, body.object_type)
            if T_obj_tcp is None:
                raise ValueError(why)
            Tt = Tt @ T_obj_tcp
    except ValueError as e:
        raise HTTPException(422, f"cannot tell: {e}") from None
    n = T.reach(robot, Tt, now.tool)
    words = (f"reachable ({n} IK solution{'s' if n != 1 else ''})" if n else
             "out of reach: no IK solution within the joint limits")
    return ReachResponse(reachable=n > 0, solutions=n, message=f"{words} — robot of {c.name}",
                         tcp_pose=Pose.from_matrix(Tt).model_dump(mode="json"))


@router.get("/api/scene/teach", response_model=TeachResponse, tags=["scene"],
            summary="Where the robot is now (teach)")
def teach(runs: Runs, cell: str, frame: str = "world", object_type: str | None = None,
          scene: str | None = None) -> TeachResponse:
    """The robot of ``cell`` at the moment of the request — the robot of the run going on the
    cell, else the cell's home (never what a 3D view last showed) — with its TCP pose and
    the pose an object target takes from it (the held object, else the TCP with the grasp
    of ``object_type`` undone; the grasps are the scene's, ``scene`` or the cell's default
    one). Poses are in ``frame``, a named frame of the cell (default the world).
    """
    from app import teach as T

    c, robot, sc = _cell_robot_scene(runs, cell, scene)
    frames = c.frames()
    if frame not in frames:
        raise HTTPException(404, f"no frame {frame!r} in cell {c.name!r} (frames: "
                                 f"{', '.join(frames)})")
    now = T.robot_now(runs, c, robot)
    T_tcp = robot.fk_tcp(now.joints, now.tool)
    T_frame = frames[frame].matrix()
    T_obj, why = T.object_pose(now, T_tcp, c, sc, object_type)
    return TeachResponse(
        joint_names=list(robot.joint_names), positions=[float(v) for v in now.joints],
        tcp_pose=T.in_frame(T_tcp, frame, T_frame),
        object_pose=T.in_frame(T_obj, frame, T_frame) if T_obj is not None else None,
        object_from=why, source=now.source, run_id=now.run_id)


@router.get("/api/scene/shown", tags=["scene"], summary="What the 3D view shows")
def shown(scene: Scene) -> dict[str, Any]:
    """The cell shown, the run followed (None: at rest), where the robot's position comes
    from (`home`, `run`) and how many objects and tool paths are drawn."""
    return _need(scene).shown()


def _rest(scene: Any, runs: Any, cell: str, busy) -> None:
    """Show ``cell`` at rest with the objects its default scene starts with."""
    objects: list[dict] = []
    try:
        from app.sim.world import World

        c, robot, sc = _cell_robot_scene(runs, cell, None)
        if sc is not None:
            types = {t.name: t for t in sc.object_types}
            objects = [{**o, "shape": types[o["type"]].shape.model_dump(mode="json")}
                       for o in World(c, sc, robot=robot).snapshot()["objects"]
                       if o["type"] in types]
    except Exception:  # noqa: BLE001 - the cell is still shown at rest, without the objects
        log.exception("3D view: the scene's objects are not shown")
    scene.rest(cell, busy, objects)


@router.websocket("/api/scene/events")
async def scene_events(ws: WebSocket, session: str | None = None,
                       cell: str | None = None) -> None:
    """Messages of the 3D view for the editor: gizmo edits (param_edited), scene status.

    ``session=new`` (an editor page that has just opened, with its program's ``cell``): when
    no run goes, the view shows that cell at rest — robot at home, no objects or
    paths of an earlier run — rather than what an earlier session left.
    """
    scene = ws.app.state.scene
    await ws.accept()
    if session == "new" and scene is not None and cell and NAME_RE.match(cell):
        from app.teach import going_run

        runs = ws.app.state.runs
        # (one view for every run: while any run goes, it shows that run)
        await asyncio.to_thread(_rest, scene, runs, cell, lambda: going_run(runs) is not None)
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
