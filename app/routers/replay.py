"""``/api/replay``: the 3D view shows a recorded run at the moment a replay is at.

A replay runs in the browser (over a record, ``GET /api/runs/{id}/record`` or a record
file opened there): at each moment it sends what the 3D view draws — the robot's joints,
the perceived, held and placed objects, the current plan's movements — as a
:class:`app.records.ReplayFrame`. The scene shows it the way it shows a live run, as the
events of a run named ``replay:<run_id>`` (:meth:`app.scene3d.Scene3D.on_event`); a run
started later takes the view back. While a run goes, the view is that run's: a replay frame
is refused (409), so nobody watching the live run is shown a recorded robot instead.
"""

from __future__ import annotations

import asyncio
from typing import Any

from fastapi import APIRouter

from app.records import ReplayFrame
from app.routers.deps import Runs, Scene, api_error, plain_name
from app.routers.schemas import ErrorResponse

router = APIRouter(prefix="/api/replay", tags=["replay"])

SCENE_VARIABLES = ("picked_objects", "placed_objects")
"""Variables of a frame the 3D view draws, besides the ``{service}_perception`` ones."""


def _key(run_id: str) -> str:
    return f"replay:{run_id}"


def show_frame(scene: Any, frame: ReplayFrame) -> None:
    """Show ``frame`` in ``scene`` and wait until it is drawn (call it in a worker thread)."""
    key = _key(frame.run_id)
    # Following the replay anew clears the objects and paths of the moment shown before.
    scene.follow_run(key, frame.cell)
    if frame.positions is not None:
        scene.on_event(key, {"type": "robot_progress", "positions": list(frame.positions)})
    for name, value in frame.variables.items():
        if name.endswith("_perception") or name in SCENE_VARIABLES:
            scene.on_event(key, {"type": "variable_changed", "name": name, "value": value})
    if frame.trajectories:
        wires = [{"node": tr.node, "trajectory": {
            "joint_names": tr.joint_names,
            "points": [{"t": t, "positions": q} for t, q in zip(tr.times, tr.positions,
                                                               strict=False)]}}
            for tr in frame.trajectories]
        scene.on_event(key, {"type": "planning_finished", "trajectories": wires})
    scene.flush()


@router.post("/frame", summary="Show a recorded run's moment in the 3D view",
             responses={409: {"model": ErrorResponse,
                              "description": "a run goes: the 3D view is that run's"},
                        503: {"model": ErrorResponse, "description": "the 3D view is off"}})
async def replay_frame(frame: ReplayFrame, scene: Scene, runs: Runs) -> dict[str, Any]:
    """The 3D view shows the robot at `positions`, the objects of `variables` and the tool
    paths of `trajectories` (a replay's moment `t`), and answers once they are drawn.
    Refused while a run goes (the view shows that run)."""
    from app.teach import going_run

    plain_name(frame.cell, "cell")
    if scene is None:
        raise api_error(503, "the 3D view is switched off on this server (kilobot serve "
                             "--no-3d): a replay shows the canvas, variables and timeline "
                             "only", code="no_3d_view")
    live = going_run(runs)
    if live is not None:
        raise api_error(409, f"the 3D view shows run {live.run_id} ({live.program}, going on "
                             f"cell {live.cell}): a replay shows the canvas, variables and "
                             "timeline only until it ends", code="view_in_use",
                        run_id=live.run_id)
    await asyncio.to_thread(show_frame, scene, frame)
    return {"run_id": frame.run_id, "t": frame.t, "shown": True}
