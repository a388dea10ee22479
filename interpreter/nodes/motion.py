"""Motion and picking nodes (LANGUAGE.md §4): the nodes a plan-routine is planned for.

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

from interpreter.registry import NodeError, NodeType, Params, Port
from interpreter.variables import CannotSimulate, check_simulable, perception_var
from planner import actions as A
from planner.geometry import Pose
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

    async def execute(self, ctx: Any) -> str:
        from interpreter.planning import execute_step

        planning = getattr(ctx, "planning", None)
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


# -- movements ---------------------------------------------------------------------------


class MoveJointParams(Params):
    target: list[float] = Field(..., min_length=1, max_length=16, description=(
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
        return []

    def to_action(self, variables: dict[str, Any], label: str) -> A.Action:
        return A.MoveJoint(label, target=list(self.params.target), cfg=_cfg(self.params))


class MovePoseParams(Params):
    target: Pose = Field(..., description=(
        "Pose of the active tool's TCP to move to, in the world frame."))
    trajectory_config: TrajectoryConfig = _config_field()


class MovePose(MotionNode):
    """Moves the active tool's TCP to a pose; the planner picks the IK branch."""

    type = "MovePose"
    title = "Move to pose"
    Params = MovePoseParams

    def to_action(self, variables: dict[str, Any], label: str) -> A.Action:
        return A.MovePose(label, target=self.params.target, cfg=_cfg(self.params))


class RelativeMoveParams(Params):
    offset: Pose = Field(..., description=(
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
    target: Pose | dict[str, Pose] | None = Field(None, description=(
        "World pose for the picked object's centre, or a map from object type to pose "
        "(the type of the first picked object chooses)."))
    target_var: str | None = Field(None, description=(
        "Variable holding the target instead (a pose or a map type → pose), e.g. computed "
        "by a SetVariable from a counter; used when set."))
    trajectory_config: TrajectoryConfig = _config_field("planned")

    @model_validator(mode="after")
    def _one_target(self) -> MoveToObjectPoseParams:
        if self.target is None and not self.target_var:
            raise ValueError("give `target` or `target_var`")
        return self


class MoveToObjectPose(MotionNode):
    """Moves the picked object (not the TCP) to a pose; the planner uses its symmetry."""

    type = "MoveToObjectPose"
    title = "Move object to pose"
    Params = MoveToObjectPoseParams

    def reads(self) -> set[str]:
        return {self.params.target_var} if self.params.target_var else set()

    def to_action(self, variables: dict[str, Any], label: str) -> A.Action:
        target: Any = self.params.target
        if self.params.target_var:
            check_simulable(variables, [self.params.target_var])
            target = variables.get(self.params.target_var)
            if not isinstance(target, dict):
                raise NodeError("E_BAD_PARAM", f"variable {self.params.target_var!r} does not "
                                f"hold a pose (it holds {type(target).__name__})")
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
    srv_id: str = Field("camera", min_length=1, description=(
        "Perception service whose last result (`{srv_id}_perception`) holds the objects."))
    filters: PickFilters = Field(default_factory=PickFilters, description=(
        "Restrictions on the objects, their number and the tool."))
    trajectory_config: TrajectoryConfig = _config_field()


class MoveToPick(MotionNode):
    """Reaches a grasp of object(s) from the perception result; the planner chooses them.

    The chosen objects move from `{srv_id}_perception` to `picked_objects` (attached to the
    tool). Switching the gripper on is a separate node (e.g. SetDigitalOutput).
    """

    type = "MoveToPick"
    title = "Move to pick"
    Params = MoveToPickParams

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
                            max_tilt=f.max_tilt)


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
        return {f"{self.params.pallet}_state"}

    def system_writes(self) -> set[str]:
        return set(MOTION_WRITES) | {f"{self.params.pallet}_state"}

    def to_action(self, variables: dict[str, Any], label: str) -> A.Action:
        return A.PalletizationMove(label, pallet=self.params.pallet, cfg=_cfg(self.params))


class MoveTrajectoryByVariableParams(Params):
    var: str = Field(..., min_length=1, description=(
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
