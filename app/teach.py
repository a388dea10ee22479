"""Teach: where the robot is *now*, read at the moment it is asked, and the poses a target
takes from it.

The robot's position comes from the server's own state, never from what a 3D view last
showed: while a run of the cell goes, the robot of that run (the simulated world's joints,
or the run's ``jps`` with real services); else the cell's home, where every run starts.

Two poses can be taught from it:

* the **TCP pose** (a target of the tool: *Move to pose*);
* the **object pose** (a target of the held object: *Move object to pose*). It is the held
  object's pose when the robot holds one (TCP × ``T_tcp_obj``); else the pose an object would
  have if it were held by its grasp: TCP × ``T_object_tcp``⁻¹, with the grasp of the object
  type asked for (or the first type of the scene with a grasp for the active tool). The
  tool's orientation is never the object's: a suction cup points down (roll 180°) on an
  object lying flat (roll 0°).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.cell import Cell
from planner.geometry import WORLD_FRAME, FramedPose, Pose


@dataclass
class RobotNow:
    """The robot as it is now."""

    joints: np.ndarray
    #: ``run`` (the robot of a going run) or ``home`` (no run goes: the cell's home).
    source: str
    run_id: str | None = None
    #: Index of the active tool.
    tool: int = 0
    #: The objects the tool holds: ``(id, type, T_tcp_obj)``.
    held: list[tuple[str, str, np.ndarray]] = field(default_factory=list)


def going_run(runs: Any, cell: str | None = None) -> Any:
    """The run going on the server (a :class:`ManagedRun`) — of ``cell``, or of any cell
    when None — else None."""
    for m in list(getattr(runs, "runs", {}).values()):
        if cell in (None, m.cell) and not m.ended.is_set() \
                and getattr(m.run, "result", None) is None:  # (None until it has ended)
            return m
    return None


def robot_now(runs: Any, cell: Cell, robot: Any) -> RobotNow:
    """The robot of ``cell`` now (see the module doc)."""
    m = going_run(runs, cell.name)
    run = m.run if m is not None else None
    variables = getattr(run, "variables", None) or {}
    if run is None:
        return RobotNow(np.array(robot.home, dtype=float), "home")
    tool = variables.get("active_tool", 0)
    tool = tool if isinstance(tool, int) and 0 <= tool < len(cell.tools) else 0
    world = getattr(run, "world", None)
    if world is not None:
        held = [(o.id, o.type.name, np.asarray(o.attached.T_tcp_object, dtype=float))
                for o in sorted(world.objects.values(), key=lambda o: o.id)
                if o.attached is not None and o.attached.tool == tool]
        return RobotNow(np.array(world.joints, dtype=float), "run", m.run_id, tool, held)
    jps = variables.get("jps")
    q = np.array(jps if isinstance(jps, list) and len(jps) == robot.dof else robot.home,
                 dtype=float)
    held = []
    for o in variables.get("picked_objects") or []:
        if isinstance(o, dict) and "T_tcp_obj" in o and int(o.get("tool", 0)) == tool:
            T = np.asarray(o["T_tcp_obj"], dtype=float)
            if T.shape == (4, 4):
                held.append((str(o.get("id", "")), str(o.get("type", "")), T))
    return RobotNow(q, "run", m.run_id, tool, held)


def grasp(cell: Cell, scene: Any, tool: int, object_type: str | None
          ) -> tuple[np.ndarray | None, str]:
    """``T_object_tcp`` of the grasp an object is held by — the first grasp for ``tool`` of
    ``object_type`` (None: of the scene's first type that has one) — and its words;
    ``(None, why)`` when there is none."""
    if scene is None:
        return None, "no scene names the object types of this cell"
    tool_name = cell.tools[tool].name if 0 <= tool < len(cell.tools) else None
    for t in scene.object_types:
        if object_type not in (None, t.name):
            continue
        for g in t.grasps:
            if g.tool == tool_name:
                return g.pose.matrix(), f"{t.name} held by its grasp {g.id!r}"
    if object_type:
        return None, (f"object type {object_type!r} of scene {scene.name!r} has no grasp for "
                      f"tool {tool_name!r}")
    return None, f"no object type of scene {scene.name!r} has a grasp for tool {tool_name!r}"


def object_pose(now: RobotNow, T_world_tcp: np.ndarray, cell: Cell, scene: Any,
                object_type: str | None) -> tuple[np.ndarray | None, str]:
    """The world pose an object target takes from the robot now, and where it comes from
    (see the module doc); ``(None, why)`` when there is none."""
    held = [h for h in now.held if object_type in (None, h[1])] or now.held
    if held:
        oid, _, T_tcp_obj = held[0]
        return T_world_tcp @ T_tcp_obj, f"the held object {oid}"
    T_obj_tcp, why = grasp(cell, scene, now.tool, object_type)
    if T_obj_tcp is None:
        return None, why
    return T_world_tcp @ np.linalg.inv(T_obj_tcp), f"the TCP with {why}"


def moved(T_base: np.ndarray, offset: np.ndarray, frame: str) -> np.ndarray:
    """The TCP pose an offset (4x4) in ``frame`` leads to from ``T_base`` — the planner's rule
    for a Relative move (:class:`planner.actions.RelativeMove`)."""
    if frame == "tool":
        return T_base @ offset
    T = np.eye(4)
    T[:3, :3] = offset[:3, :3] @ T_base[:3, :3]
    T[:3, 3] = T_base[:3, 3] + offset[:3, 3]
    return T


def offset_of(T_base: np.ndarray, T: np.ndarray, frame: str) -> np.ndarray:
    """The offset (4x4) in ``frame`` that leads from ``T_base`` to ``T`` (inverse of :func:`moved`)."""
    if frame == "tool":
        return np.linalg.inv(T_base) @ T
    off = np.eye(4)
    off[:3, :3] = T[:3, :3] @ T_base[:3, :3].T
    off[:3, 3] = T[:3, 3] - T_base[:3, 3]
    return off


def world_of(value: Any, frames: dict[str, Pose]) -> np.ndarray:
    """A pose value (may name a cell ``frame``) in the world, 4x4; ValueError naming it."""
    fp = FramedPose.model_validate(value)
    f = frames.get(fp.frame)
    if f is None:
        raise ValueError(f"no frame {fp.frame!r} in the cell (frames: {', '.join(frames)})")
    return fp.in_world(f.matrix()).matrix()


def base_tcp(cell: Cell, robot: Any, now: RobotNow, steps: list, scene: Any) -> np.ndarray:
    """The TCP pose (4x4, world) an offset is relative to: the robot's TCP now, moved through
    ``steps`` (:class:`app.routers.schemas.BaseStep`) in order. ValueError naming a bad step."""
    frames = cell.frames()
    T = robot.fk_tcp(now.joints, now.tool)
    for k, st in enumerate(steps):
        try:
            if st.kind == "pose":
                T = world_of(st.value, frames)
            elif st.kind == "object":
                T_obj_tcp, why = grasp(cell, scene, now.tool, st.object_type)
                if T_obj_tcp is None:
                    raise ValueError(why)
                T = world_of(st.value, frames) @ T_obj_tcp
            elif st.kind == "joints":
                T = robot.fk_tcp(np.asarray(st.value, dtype=float), now.tool)
            else:
                T = moved(T, Pose.model_validate(st.value).matrix(), st.frame)
        except (ValueError, TypeError) as e:
            raise ValueError(f"base step {k} ({st.kind}): {e}") from None
    return T


def reach(robot: Any, T_world_tcp: np.ndarray, tool: int = 0) -> int:
    """How many IK solutions (within the joint limits) put ``tool``'s TCP at ``T_world_tcp``."""
    from planner.ik import ik

    return len(ik(robot, T_world_tcp, tool))


def in_frame(T_world: np.ndarray, frame: str, T_world_frame: np.ndarray) -> dict:
    """A world pose (4x4) as a pose parameter in ``frame`` holds it (naming a frame not the
    world's)."""
    p = FramedPose.from_world(Pose.from_matrix(T_world), frame, T_world_frame)
    return p.model_dump(mode="json", exclude={"frame"} if frame == WORLD_FRAME else None)
