"""The actions of a plan-routine skeleton: what each planning node constrains.

A skeleton is a list of actions, planned jointly by :class:`planner.solve.Planner`.
Every action has ``label`` (the node id; failures name it). Movement actions
carry ``cfg``, a :class:`planner.motion.TrajectoryConfig` (``None`` means the
default config). Targets are in the world frame; poses may be given as
:class:`planner.geometry.Pose`, a pose dict ``{"position", "orientation"}`` or a
4x4 transform.

The online-parameters the planner chooses for each action are in
:class:`planner.solve.StepPlan`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from planner.geometry import Pose

if TYPE_CHECKING:
    from planner.motion import TrajectoryConfig


class ActionError(ValueError):
    """An action whose user-parameters cannot be used; the message names the label and field."""


def as_matrix(p: Any, where: str) -> np.ndarray:
    """A pose given as Pose, pose dict or 4x4 → 4x4 transform; ActionError naming ``where``."""
    if isinstance(p, Pose):
        return p.matrix()
    if isinstance(p, dict):
        try:
            return Pose.model_validate(p).matrix()
        except ValueError as e:
            raise ActionError(f"{where}: not a pose: {e}") from None
    T = np.asarray(p, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ActionError(f"{where}: expected a Pose, a pose dict or a 4x4 transform")
    R = T[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or abs(np.linalg.det(R) - 1) > 1e-6:
        raise ActionError(f"{where}: the rotation part of the 4x4 transform is not a rotation")
    return T


def unit_direction(d: Any, where: str) -> np.ndarray:
    """A direction given as 3 numbers → unit vector; ActionError naming ``where`` when it is
    not 3 finite numbers or is (close to) zero."""
    try:
        v = np.asarray(d, dtype=float)
    except (TypeError, ValueError):
        v = np.zeros(0)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ActionError(f"{where}: expected a direction of 3 finite numbers, got {d!r}")
    n = float(np.linalg.norm(v))
    if n < 1e-9:
        raise ActionError(f"{where}: the direction must not be zero")
    return v / n


@dataclass
class Action:
    """Base of every skeleton action."""

    label: str

    @property
    def kind(self) -> str:
        """The node type this action comes from, e.g. ``"MoveToPick"``."""
        return type(self).__name__

    @property
    def moves(self) -> bool:
        """Whether the action produces a trajectory."""
        return True


@dataclass
class MoveJoint(Action):
    """Move to a joint target (no choice to make besides the path)."""

    target: list[float] = field(default_factory=list)
    cfg: TrajectoryConfig | None = None


@dataclass
class MovePose(Action):
    """Move a tool's TCP to a world pose; the planner picks the IK branch.

    ``tool`` is the tool index whose TCP is meant (default: the active tool).
    """

    target: Any = None
    cfg: TrajectoryConfig | None = None
    tool: int | None = None


@dataclass
class RelativeMove(Action):
    """Move relative to the previous action's target TCP pose.

    ``frame="tool"``: ``T_target = T_prev @ offset`` (offset in the TCP frame).
    ``frame="world"``: translate by the offset's position in world axes and
    rotate by its orientation about the TCP point, in world axes.
    """

    offset: Any = None
    frame: Literal["tool", "world"] = "tool"
    cfg: TrajectoryConfig | None = None


@dataclass
class MoveToObjectPose(Action):
    """Move the picked object(s) (not the TCP) to a world pose.

    ``target`` is a pose, or a dict ``object type -> pose`` (the first picked
    object's type chooses). With several picked objects the first one is the
    reference; the others move rigidly with it. The object's symmetry (order n
    about its z axis) gives n alternative TCP targets.

    ``pattern`` instead of ``target``: a place pattern (:func:`planner.pattern.grid`:
    ``name``, ``rows``, ``columns``, ``layers``, ``pitch``, world ``origin``); the
    object goes into the first free slot the planner can reach, which the state after
    the move (``PlanState.patterns``) marks taken.
    """

    target: Any = None
    cfg: TrajectoryConfig | None = None
    pattern: dict | None = None


@dataclass
class MoveToPick(Action):
    """Reach a grasp of object(s) from a perception result and attach them.

    Candidates are objects × grasps × grasp symmetries × tools, restricted by
    the filters ``types`` (object types allowed), ``min_objects``/``max_objects``
    (more than one needs a zoned suction tool) and ``tool`` (tool name);
    ``max_tilt`` (radians) bounds the angle between the approach (TCP z) and
    straight down.

    With ``approach`` > 0 (metres) the motion of ``cfg`` ends that far back from
    the grasp and a straight line (same speed) finishes it, the TCP travelling
    along ``approach_direction`` (in the grasp frame, i.e. the TCP frame at the
    grasp; default ``(0, 0, 1)``: along the tool's z axis, onto the part). With
    ``retreat`` > 0 (metres) a straight line leaves the grasp, the part held,
    along ``retreat_direction`` in ``retreat_frame`` (default: straight up in the
    world; ``"grasp"``: in the grasp frame, e.g. ``(0, 0, -1)`` backs out the way
    the tool came in); the tool's outputs holding the part switch on at the grasp
    (:attr:`planner.solve.StepPlan.grasp_point`). All of it is one trajectory,
    stopping in between. Directions need not be unit vectors, only non-zero.
    """

    srv_id: str = "camera"
    cfg: TrajectoryConfig | None = None
    types: list[str] | None = None
    min_objects: int = 1
    max_objects: int = 1
    tool: str | None = None
    max_tilt: float | None = None
    approach: float = 0.0
    approach_direction: tuple[float, float, float] = (0.0, 0.0, 1.0)
    retreat: float = 0.0
    retreat_direction: tuple[float, float, float] = (0.0, 0.0, 1.0)
    retreat_frame: Literal["world", "grasp"] = "world"


@dataclass
class PlaceObject(Action):
    """Detach the picked object(s) where they are now; they become obstacles."""

    @property
    def moves(self) -> bool:
        """PlaceObject produces no trajectory."""
        return False


@dataclass
class PalletizationMove(Action):
    """Move the picked box(es) into a free slot of a pallet.

    The slot comes from the pallet's palletisation state (``PlanState.pallets``),
    fitted to the picked box's size; the box may be turned 90° about z.
    ``offset`` (world frame, e.g. ``Pose(position=(0, 0, 0.1))``) stops the box
    that far from its slot, for an approach from above by a following
    RelativeMove; the slot is taken in the palletisation state either way.
    ``pattern``: the answer of a ``pallet_pattern`` service's ``next_slots``; its
    slots become the pallet's pattern (:func:`planner.pallet.with_service_pattern`),
    in the state after the move too.
    """

    pallet: str = "pallet"
    cfg: TrajectoryConfig | None = None
    offset: Any = None
    pattern: dict | None = None


@dataclass
class MoveTrajectoryByVariable(Action):
    """Execute a given trajectory (wire format); the planner checks it and certifies it."""

    trajectory: dict = field(default_factory=dict)


@dataclass
class Select(Action):
    """PlannerSelect: the planner picks one option; each option is the rest of the path.

    ``options`` maps the option (port) name to the actions that follow it. A
    Select must be the last action of its list.
    """

    options: dict[str, list[Action]] = field(default_factory=dict)

    @property
    def moves(self) -> bool:
        """Select produces no trajectory itself."""
        return False


ACTION_TYPES: dict[str, type[Action]] = {
    c.__name__: c
    for c in (MoveJoint, MovePose, RelativeMove, MoveToObjectPose, MoveToPick, PlaceObject,
              PalletizationMove, MoveTrajectoryByVariable, Select)
}
"""Every action class by node type name."""


def validate_skeleton(
    actions: list[Action], where: str = "skeleton", seen: frozenset[str] = frozenset()
) -> None:
    """Raise :class:`ActionError` naming the action when a skeleton is malformed.

    A label may appear once per path (options of a Select may share the nodes
    after them, so the same label can appear in several options).
    """
    if not isinstance(actions, list):
        raise ActionError(f"{where}: expected a list of actions")
    labels = set(seen)
    for i, a in enumerate(actions):
        if not isinstance(a, Action):
            raise ActionError(f"{where}[{i}]: not an action: {a!r}")
        if not a.label:
            raise ActionError(f"{where}[{i}]: {a.kind} has no label")
        if a.label in labels:
            raise ActionError(f"{where}: label {a.label!r} used twice")
        labels.add(a.label)
        if isinstance(a, Select):
            if i != len(actions) - 1:
                raise ActionError(f"{a.label}: Select must be the last action of its list")
            if not a.options:
                raise ActionError(f"{a.label}: Select has no options")
            for name, rest in a.options.items():
                validate_skeleton(rest, f"{a.label}.options[{name!r}]", frozenset(labels))
        if isinstance(a, MoveToPick):
            if a.min_objects < 1 or a.max_objects < a.min_objects:
                raise ActionError(
                    f"{a.label}: need 1 <= min_objects <= max_objects, got "
                    f"{a.min_objects}..{a.max_objects}"
                )
        if isinstance(a, MoveToPick):
            for name in ("approach", "retreat"):
                d = getattr(a, name)
                if not (isinstance(d, int | float) and math.isfinite(d) and d >= 0):
                    raise ActionError(f"{a.label}.{name}: must be a distance >= 0, got {d!r}")
                unit_direction(getattr(a, f"{name}_direction"), f"{a.label}.{name}_direction")
            if a.retreat_frame not in ("world", "grasp"):
                raise ActionError(f"{a.label}.retreat_frame: expected 'world' or 'grasp', got "
                                  f"{a.retreat_frame!r}")
        if isinstance(a, RelativeMove) and a.frame not in ("tool", "world"):
            raise ActionError(f"{a.label}.frame: expected 'tool' or 'world', got {a.frame!r}")
