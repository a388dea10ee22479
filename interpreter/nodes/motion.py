"""Motion and picking nodes (docs/language.md §4): the nodes a plan-routine is planned for.

Each node type turns its user-parameters into a :mod:`planner.actions` action
(:meth:`MotionNode.to_action`); the planner chooses its online-parameters
(trajectory, certificate, object, grasp, tool, slot…) when the plan-routine
is invoked (:mod:`interpreter.planning`). ``execute`` sends the planned,
time-parameterised trajectory to the robot service and applies the planner's
``state_after`` to the variables; ``simulate`` applies the same state without
moving the robot, so simulating a node and executing it leave the same
variables (the pre-planner depends on it).

They are allowed inside plan-routines; a lone one in an ordinary routine is
compiled into an implicit one-node plan-routine. ``PlannerSelect`` is a
control node (:mod:`interpreter.nodes.control`); the planner fills it in too.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, field_validator, model_validator

from interpreter.nodekit import NodeContext, NodeError, NodeType, Params, Port
from interpreter.patterns import PlacePattern, pattern_var
from interpreter.variables import CannotSimulate, check_simulable, perception_var
from planner import actions as A
from planner.geometry import WORLD_FRAME, FramedPose, Pose
from planner.motion import TrajectoryConfig

#: Built-in variables every motion node may change (through the plan's ``state_after``).
MOTION_WRITES = frozenset({"jps", "active_tool", "picked_objects", "placed_objects"})


def _config_field(default_kind: str = "joint") -> Any:
    return Field(
        default_factory=lambda: TrajectoryConfig(kind=default_kind),
        description="How to move: path kind (`joint`, `linear`, `planned`), speed and "
        "acceleration as fractions of the robot's limits, planning time budget, collision "
        "and singularity checks.",
    )


class MotionNode(NodeType):
    """Base of the motion and picking node types (not registered itself)."""

    family = "motion"
    ports = (Port("next"),)
    allowed_in = "plan"
    motion = True
    is_async = True

    def to_action(self, variables: dict[str, Any], label: str) -> A.Action:
        """The planner-facing action of this node, from the variables before it.

        Raises :class:`CannotSimulate` when a variable it needs is not known yet.
        """
        raise NotImplementedError

    def system_writes(self) -> set[str]:
        return set(MOTION_WRITES)

    def services(self) -> set[str]:
        return {"robot"}

    async def execute(self, ctx: NodeContext) -> str:
        from interpreter.planning import execute_step

        planning = ctx.planning
        if planning is None:
            raise NodeError("E_NO_PLAN", f"{self.type} needs a planner; none is attached to "
                                         "this run")
        await execute_step(ctx, self, planning.step(self))
        return "next"

    def simulate(self, variables: dict[str, Any]) -> str:
        from interpreter.planning import PLAN_VAR, apply_state

        cursor = variables.get(PLAN_VAR)
        if cursor is None:
            raise CannotSimulate(PLAN_VAR, f"{self.type} {self.node!r}: its online-parameters "
                                           "are known only once its plan-routine is planned")
        step = cursor.take(self)
        apply_state(variables.__setitem__, variables, step.state_after)
        return "next"


def _cfg(p: Any) -> TrajectoryConfig:
    return p.trajectory_config


# -- poses in named frames ---------------------------------------------------------------


def check_frame(cell: Any, pose: Any, param: str) -> list[tuple[str, str, str]]:
    """The problem of a pose parameter whose ``frame`` the cell does not have (or none)."""
    if not isinstance(pose, FramedPose):
        return []
    names = list(cell.frames())
    if pose.frame in names:
        return []
    return [("E_BAD_PARAM", f"{param}.frame", f"no frame {pose.frame!r} in cell {cell.name!r} "
             f"(frames: {', '.join(names)})")]


def world_pose(pose: Any, variables: dict[str, Any], where: str) -> Any:
    """A pose given in a named frame (a FramedPose, or a pose dict with ``frame``) in the world.

    The frame's pose comes from ``static_env.frames`` (the cell's named frames). Anything
    else is returned as it is (the planner checks it). Raises
    :class:`planner.actions.ActionError` naming ``where`` for an unknown frame.
    """
    if isinstance(pose, dict) and "frame" in pose:
        try:
            pose = FramedPose.model_validate(pose)
        except ValueError as e:
            raise A.ActionError(f"{where}: not a pose: {e}") from None
    if not isinstance(pose, FramedPose):
        return pose
    if pose.frame == WORLD_FRAME:
        return pose.in_world(None)
    env = variables.get("static_env")
    frames = env.get("frames") if isinstance(env, dict) else None
    frame = frames.get(pose.frame) if isinstance(frames, dict) else None
    if frame is None:
        known = ", ".join(frames) if isinstance(frames, dict) else "none known"
        raise A.ActionError(f"{where}.frame: no frame {pose.frame!r} in the cell "
                            f"(frames: {known})")
    return pose.in_world(Pose.model_validate(frame).matrix())


# -- joint limits ------------------------------------------------------------------------

#: id(cell) → (cell, its joint limits): a compile checks many nodes of one cell object.
_LIMITS: dict[int, tuple[Any, list[tuple[str, float, float]] | None]] = {}


def joint_limits(cell: Any) -> list[tuple[str, float, float]] | None:
    """``(joint name, lower, upper)`` of each arm joint of ``cell``'s robot, in joint order.

    Read from the robot model shared with runs (:func:`planner.robot.shared_robot`, loaded
    once per cell content); None when the robot cannot be loaded (the cell check says why).
    """
    hit = _LIMITS.get(id(cell))
    if hit is not None and hit[0] is cell:
        return hit[1]
    try:
        from planner.robot import shared_robot

        robot = shared_robot(cell)
        limits = [(str(nm), float(lo), float(hi))
                  for nm, lo, hi in zip(robot.joint_names, robot.lower, robot.upper, strict=True)]
    except Exception:  # noqa: BLE001 - an unloadable robot is reported by the cell check
        limits = None
    while len(_LIMITS) >= 16:
        _LIMITS.pop(next(iter(_LIMITS)))
    _LIMITS[id(cell)] = (cell, limits)
    return limits


# -- movements ---------------------------------------------------------------------------


class MoveJointParams(Params):
    target: list[float] = Field(..., min_length=1, max_length=16,
                                json_schema_extra={"x-widget": "joints"}, description=(
        "Joint positions to move to, radians (metres for prismatic joints), in the robot's "
        "joint order."))
    trajectory_config: TrajectoryConfig = _config_field()

    @field_validator("target")
    @classmethod
    def _finite(cls, v: list[float]) -> list[float]:
        import math

        if not all(math.isfinite(x) for x in v):
            raise ValueError("joint values must be finite")
        return v


class MoveJoint(MotionNode):
    """Moves the robot to a joint target; the planner makes the trajectory."""

    type = "MoveJoint"
    title = "Move joint"
    Params = MoveJointParams

    def check_cell(self, cell: Any) -> list[tuple[str, str, str]]:
        dof = len(cell.robot.home)
        n = len(self.params.target)
        if n != dof:
            return [("E_BAD_PARAM", "target", f"{n} joint values; the robot of cell "
                     f"{cell.name!r} has {dof} joints")]
        limits = joint_limits(cell)
        if limits is None or len(limits) != n:
            return []
        out = []
        for i, (v, (name, lo, hi)) in enumerate(zip(self.params.target, limits, strict=True)):
            if not lo - 1e-9 <= v <= hi + 1e-9:
                out.append(("E_BAD_PARAM", f"target[{i}]", f"{v:g} rad for joint {name!r} is "
                            f"outside its limits [{lo:.4g}, {hi:.4g}] rad (robot of cell "
                            f"{cell.name!r})"))
        return out

    def to_action(self, variables: dict[str, Any], label: str) -> A.Action:
        return A.MoveJoint(label, target=list(self.params.target), cfg=_cfg(self.params))


class MovePoseParams(Params):
    target: FramedPose = Field(..., description=(
        "Pose of the active tool's TCP to move to, in the world frame or in the frame of a "
        "cell object named by its `frame` (e.g. above the tray)."))
    trajectory_config: TrajectoryConfig = _config_field()


class MovePose(MotionNode):
    """Moves the active tool's TCP to a pose; the planner picks the IK branch."""

    type = "MovePose"
    title = "Move to pose"
    Params = MovePoseParams

    def check_cell(self, cell: Any) -> list[tuple[str, str, str]]:
        return check_frame(cell, self.params.target, "target")

    def to_action(self, variables: dict[str, Any], label: str) -> A.Action:
        return A.MovePose(label, target=world_pose(self.params.target, variables, "target"),
                          cfg=_cfg(self.params))


class RelativeMoveParams(Params):
    offset: Pose = Field(..., json_schema_extra={"x-pose": "offset", "x-frame-param": "frame"},
                         description=(
        "Offset from the previous target of the TCP (the current TCP pose at the start of "
        "the plan-routine): a translation in metres and a rotation."))
    frame: Literal["tool", "world"] = Field("tool", description=(
        "`tool`: the offset is in the TCP frame (z points out of the tool); `world`: "
        "translate along world axes and rotate about the TCP point in world axes."))
    trajectory_config: TrajectoryConfig = _config_field("linear")


class RelativeMove(MotionNode):
    """Moves the TCP by an offset from the previous target (e.g. lift 10 cm)."""

    type = "RelativeMove"
    title = "Relative move"
    Params = RelativeMoveParams

    def to_action(self, variables: dict[str, Any], label: str) -> A.Action:
        return A.RelativeMove(label, offset=self.params.offset, frame=self.params.frame,
                              cfg=_cfg(self.params))


class MoveToObjectPoseParams(Params):
    target: FramedPose | dict[str, FramedPose] | None = Field(None, json_schema_extra={
        "x-pose": "object"}, description=(
        "Pose for the picked object's centre, or a map from object type to pose (the type of "
        "the first picked object chooses); each in the world frame or in the frame of a cell "
        "object named by its `frame` (e.g. a slot of the tray)."))
    target_var: str | None = Field(None, json_schema_extra={
        "x-choices": "variables", "x-replaces": "target"}, description=(
        "Variable holding the target instead (a pose or a map type → pose, each may name its "
        "`frame`), e.g. computed by a SetVariable from a counter; used when set."))
    pattern: PlacePattern | None = Field(None, description=(
        "Place on a pattern instead: a grid of rows × columns (× layers) slots, `pitch_x` / "
        "`pitch_y` apart, starting at `origin` (in a frame of the cell, e.g. the tray). Each "
        "placement takes the next free slot (one the planner cannot reach now is left for "
        "later); the runtime counts the slots taken (in "
        "`{name}_state`), so no counter or expression is needed. When every slot is taken "
        "the plan fails, naming this node and the pattern."))
    trajectory_config: TrajectoryConfig = _config_field("planned")

    @model_validator(mode="after")
    def _one_target(self) -> MoveToObjectPoseParams:
        given = [k for k in ("target", "target_var", "pattern") if getattr(self, k)]
        if not given:
            raise ValueError("give `target`, `target_var` or `pattern`")
        if self.pattern is not None and len(given) > 1:
            raise ValueError(f"give one of `target`, `target_var` or `pattern`, not "
                             f"{' and '.join(f'`{k}`' for k in given)}")
        return self


def _not_a_pose(var: str, value: Any) -> str:
    """Why the value of target variable ``var`` is not a target, in the user's words."""
    what = "a pose (or a map from object type to pose)"
    if value is None:
        return f"variable {var!r} is not set; it must hold {what}"
    if isinstance(value, bool):
        held = f"{str(value).lower()}"
    elif isinstance(value, int | float):
        held = f"the number {value:g}"
    elif isinstance(value, str):
        held = f"the text {value[:40]!r}" + ("…" if len(value) > 40 else "")
    elif isinstance(value, list | tuple):
        held = f"a list of {len(value)} value{'s' if len(value) != 1 else ''}"
    else:
        held = "a value of another kind"
    return f"variable {var!r} holds {held}, not {what}"


class MoveToObjectPose(MotionNode):
    """Moves the picked object (not the TCP) to a pose; the planner uses its symmetry."""

    type = "MoveToObjectPose"
    title = "Move object to pose"
    Params = MoveToObjectPoseParams

    def check_cell(self, cell: Any) -> list[tuple[str, str, str]]:
        pat = self.params.pattern
        if pat is not None:
            out = check_frame(cell, pat.origin, "pattern.origin")
            if pat.name in [p.name for p in cell.pallets]:
                out.append(("E_BAD_PARAM", "pattern.name", f"{pat.name!r} is a pallet of cell "
                            f"{cell.name!r} (its `{pattern_var(pat.name)}` is the pallet's "
                            "state); give the pattern another name"))
            return out
        t = self.params.target
        if isinstance(t, dict):
            return [p for k, v in t.items() for p in check_frame(cell, v, f"target.{k}")]
        return check_frame(cell, t, "target")

    def reads(self) -> set[str]:
        return {self.params.target_var} if self.params.target_var else set()

    def system_writes(self) -> set[str]:
        pat = self.params.pattern
        return set(MOTION_WRITES) | ({pattern_var(pat.name)} if pat is not None else set())

    def to_action(self, variables: dict[str, Any], label: str) -> A.Action:
        pat = self.params.pattern
        if pat is not None:
            origin = world_pose(pat.origin, variables, "pattern.origin")
            return A.MoveToObjectPose(label, cfg=_cfg(self.params),
                                      pattern=pat.to_spec(origin))
        target: Any = self.params.target
        where = "target"
        if self.params.target_var:
            check_simulable(variables, [self.params.target_var])
            target = variables.get(self.params.target_var)
            where = self.params.target_var
            if not isinstance(target, dict):
                raise NodeError("E_BAD_PARAM", _not_a_pose(self.params.target_var, target))
        if isinstance(target, dict) and "position" not in target:  # object type → pose
            target = {k: world_pose(v, variables, f"{where}.{k}") for k, v in target.items()}
        else:
            target = world_pose(target, variables, where)
        return A.MoveToObjectPose(label, target=target, cfg=_cfg(self.params))


# -- picking and placing -----------------------------------------------------------------


class PickFilters(Params):
    """Which grasp candidates MoveToPick may choose from."""

    types: list[str] | None = Field(None, description=(
        "Object types that may be picked; empty: any type."))
    min_objects: int = Field(1, ge=1, le=64, description="Fewest objects picked at once.")
    max_objects: int = Field(1, ge=1, le=64, description=(
        "Most objects picked at once (more than one needs a zoned suction tool)."))
    tool: str | None = Field(None, description="Tool to pick with (its name); empty: any tool.")
    max_tilt: float | None = Field(None, ge=0, le=3.1416, description=(
        "Largest angle between the approach direction and straight down, radians; empty: "
        "no limit."))


class MoveToPickParams(Params):
    srv_id: str = Field("camera", json_schema_extra={"x-choices": "services"}, min_length=1, description=(
        "Perception service whose last result (`{srv_id}_perception`) holds the objects."))
    filters: PickFilters = Field(default_factory=PickFilters, description=(
        "Restrictions on the objects, their number and the tool."))
    approach: float = Field(0.05, ge=0.0, le=0.5, description=(
        "Last stretch of the motion, metres: the motion of `trajectory_config` ends this far "
        "back from the grasp and a straight line at the same speed finishes it, so the tool "
        "comes straight onto the part. 0: the whole motion is `trajectory_config`'s."))
    approach_direction: tuple[float, float, float] = Field((0.0, 0.0, 1.0), description=(
        "Direction the tool travels on the straight approach, in the grasp frame (the tool "
        "frame at the grasp); default [0, 0, 1]: along the tool's z axis, onto the part."))
    retreat: float = Field(0.0, ge=0.0, le=0.5, description=(
        "Straight line out of the grasp, metres, the part held: the outputs that hold it "
        "switch on at the grasp, then the tool moves this far along `retreat_direction`. "
        "0 (default): the motion ends at the grasp (switch the gripper on with a node "
        "after it)."))
    retreat_direction: tuple[float, float, float] = Field((0.0, 0.0, 1.0), description=(
        "Direction of the retreat, in `retreat_frame`; default [0, 0, 1] in the world: "
        "straight up, clear of the neighbours the part leaves."))
    retreat_frame: Literal["world", "grasp"] = Field("world", description=(
        "Frame of `retreat_direction`: `world`, or `grasp` (the tool frame at the grasp; "
        "[0, 0, -1] there backs out the way the tool came in)."))
    trajectory_config: TrajectoryConfig = _config_field()

    @field_validator("approach_direction", "retreat_direction")
    @classmethod
    def _direction(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        import math

        if not all(math.isfinite(x) for x in v):
            raise ValueError("the direction must be 3 finite numbers")
        if math.sqrt(sum(x * x for x in v)) < 1e-9:
            raise ValueError("the direction must not be zero")
        return v


class MoveToPick(MotionNode):
    """Reaches a grasp of object(s) from the perception result; the planner chooses them.

    The chosen objects move from `{srv_id}_perception` to `picked_objects` (attached to the
    tool). The tool comes onto the part on a straight line (`approach`). Switching the
    gripper on is a separate node (e.g. SetDigitalOutput), unless the node retreats
    (`retreat` > 0): it then switches the outputs holding the objects on at the grasp.
    """

    type = "MoveToPick"
    title = "Move to pick"
    Params = MoveToPickParams

    async def execute(self, ctx: NodeContext) -> str:
        from dataclasses import replace

        from interpreter.planning import execute_step
        from interpreter.rpc import ServiceError

        planning = ctx.planning
        if planning is None:
            raise NodeError("E_NO_PLAN", f"{self.type} needs a planner; none is attached to "
                                         "this run")
        step = planning.step(self)
        if step.grasp_point is None:
            await execute_step(ctx, self, step)
            return "next"
        # a retreat: to the grasp, the outputs that hold the objects on, then out of it
        to_grasp, out = split_trajectory(step.trajectory, step.grasp_point)
        await execute_step(ctx, self, replace(step, trajectory=to_grasp if len(to_grasp) > 1
                                              else None, state_after=None))
        for port in step.outputs:
            try:
                await ctx.call("robot", "set_digital_output", {"port": port, "value": True},
                               GRIP_TIMEOUT_S)
            except ServiceError as e:
                raise NodeError("E_ROBOT", f"output {port} (holding the picked objects) could "
                                f"not be switched on: {e.code}: {e.message}") from None
        await execute_step(ctx, self, replace(step, trajectory=out))
        return "next"

    def check_cell(self, cell: Any) -> list[tuple[str, str, str]]:
        tools = [t.name for t in cell.tools]
        tool = self.params.filters.tool
        if tool and tool not in tools:
            return [("E_BAD_PARAM", "filters.tool", f"no tool {tool!r} in cell {cell.name!r} "
                     f"(tools: {', '.join(tools) or 'none'})")]
        return []

    def reads(self) -> set[str]:
        return {perception_var(self.params.srv_id)}

    def system_writes(self) -> set[str]:
        return set(MOTION_WRITES) | {perception_var(self.params.srv_id)}

    def to_action(self, variables: dict[str, Any], label: str) -> A.Action:
        var = perception_var(self.params.srv_id)
        check_simulable(variables, [var])
        f = self.params.filters
        if f.max_objects < f.min_objects:
            raise NodeError("E_BAD_PARAM", "filters.max_objects is below filters.min_objects")
        return A.MoveToPick(label, srv_id=self.params.srv_id, cfg=_cfg(self.params),
                            types=list(f.types) if f.types else None,
                            min_objects=f.min_objects, max_objects=f.max_objects, tool=f.tool,
                            max_tilt=f.max_tilt, approach=self.params.approach,
                            approach_direction=self.params.approach_direction,
                            retreat=self.params.retreat,
                            retreat_direction=self.params.retreat_direction,
                            retreat_frame=self.params.retreat_frame)


GRIP_TIMEOUT_S = 5.0
"""How long MoveToPick waits for the robot to switch an output on (a retreat), seconds."""


def split_trajectory(traj: Any, i: int) -> tuple[Any, Any]:
    """A trajectory cut at point ``i`` (a stop): up to it, and from it (times from 0)."""
    from planner.timing import Trajectory

    first = Trajectory(list(traj.joint_names), traj.t[: i + 1].copy(), traj.q[: i + 1].copy(),
                       traj.qd[: i + 1].copy(), traj.qdd[: i + 1].copy())
    second = Trajectory(list(traj.joint_names), traj.t[i:] - traj.t[i], traj.q[i:].copy(),
                        traj.qd[i:].copy(), traj.qdd[i:].copy())
    return first, second


class PlaceObject(MotionNode):
    """Releases the picked object(s) where they are: they move to `placed_objects`.

    It does not move the robot; switching the gripper off is a separate node.
    """

    type = "PlaceObject"
    title = "Place object"

    def to_action(self, variables: dict[str, Any], label: str) -> A.Action:
        return A.PlaceObject(label)


class PalletizationMoveParams(Params):
    pallet: str = Field(..., min_length=1, description="Name of the pallet of the cell.")
    offset: Pose | None = Field(None, description=(
        "Stop the box this far from its slot (world frame, e.g. 10 cm above it), for a "
        "straight approach by a following RelativeMove; the slot is taken either way. "
        "Empty: into the slot."))
    pattern_var: str | None = Field(None, json_schema_extra={"x-choices": "variables"}, min_length=1, description=(
        "Variable holding the answer of a `pallet_pattern` service's `next_slots` (saved by "
        "a CallService with `response_save_var`): the box goes into one of those slots, "
        "and they become the pattern of `{pallet}_state`. Empty: the pattern of "
        "`{pallet}_state`."))
    trajectory_config: TrajectoryConfig = _config_field("planned")


class PalletizationMove(MotionNode):
    """Moves the picked box(es) into a free slot of a pallet; the planner picks the slot.

    The slot is taken in `{pallet}_state` when the box is placed (PlaceObject).
    """

    type = "PalletizationMove"
    title = "Palletization move"
    Params = PalletizationMoveParams

    def check_cell(self, cell: Any) -> list[tuple[str, str, str]]:
        pallets = [p.name for p in cell.pallets]
        if self.params.pallet not in pallets:
            return [("E_BAD_PARAM", "pallet", f"no pallet {self.params.pallet!r} in cell "
                     f"{cell.name!r} (pallets: {', '.join(pallets) or 'none'})")]
        return []

    def reads(self) -> set[str]:
        pattern = {self.params.pattern_var} if self.params.pattern_var else set()
        return {f"{self.params.pallet}_state"} | pattern

    def system_writes(self) -> set[str]:
        return set(MOTION_WRITES) | {f"{self.params.pallet}_state"}

    def to_action(self, variables: dict[str, Any], label: str) -> A.Action:
        pattern = None
        var = self.params.pattern_var
        if var:
            check_simulable(variables, [var])
            pattern = variables.get(var)
            if not (isinstance(pattern, dict) and isinstance(pattern.get("slots"), list)):
                held = "is not set" if pattern is None else "holds something else"
                raise NodeError("E_BAD_PARAM", f"pattern_var: variable {var!r} {held}; it must "
                                "hold the answer of a pallet_pattern service's next_slots")
        return A.PalletizationMove(label, pallet=self.params.pallet, cfg=_cfg(self.params),
                                   offset=self.params.offset, pattern=pattern)


class MoveTrajectoryByVariableParams(Params):
    var: str = Field(..., json_schema_extra={"x-choices": "variables"}, min_length=1, description=(
        "Variable holding a `robot_trajectory` value (the trajectory wire format: "
        "`joint_names` and time-stamped `points`), e.g. the response of a service."))


class MoveTrajectoryByVariable(MotionNode):
    """Executes a trajectory given in a variable, after the planner has checked it."""

    type = "MoveTrajectoryByVariable"
    title = "Move by trajectory variable"
    Params = MoveTrajectoryByVariableParams

    def reads(self) -> set[str]:
        return {self.params.var}

    def to_action(self, variables: dict[str, Any], label: str) -> A.Action:
        check_simulable(variables, [self.params.var])
        traj = variables.get(self.params.var)
        if not isinstance(traj, dict):
            raise NodeError("E_BAD_TRAJECTORY", f"variable {self.params.var!r} does not hold a "
                            f"trajectory (it holds {type(traj).__name__})")
        return A.MoveTrajectoryByVariable(label, trajectory=traj)


NODE_TYPES: tuple[type[NodeType], ...] = (
    MoveJoint, MovePose, RelativeMove, MoveToObjectPose, MoveToPick, PlaceObject,
    PalletizationMove, MoveTrajectoryByVariable,
)
FUNCTORS: tuple = ()
