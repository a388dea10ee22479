"""What a plan reads and changes, and what the solver returns.

:class:`PlanState` maps 1:1 to the interpreter's variables; :class:`StepPlan` holds
the online-parameters of one action; :class:`PlanResult` is the outcome of
:meth:`planner.solve.Planner.solve`, with a :class:`Failure` when planning failed.
"""

from __future__ import annotations

import copy
import math
from dataclasses import asdict, dataclass, field, is_dataclass
from typing import Any

import numpy as np


def matrix_list(T) -> list[list[float]]:
    """A 4x4 transform as nested lists (JSON)."""
    return np.asarray(T, dtype=float).tolist()


@dataclass
class PlanState:
    """What a plan reads and changes; maps 1:1 to the interpreter's variables.

    ``picked`` entries are perception object dicts plus ``"tool"`` (index) and
    ``"T_tcp_obj"`` (4x4 as nested lists); ``placed`` entries are object dicts
    whose ``"pose"`` is their world pose; ``perception`` maps a service id to its
    perception result (contract format; picked objects are removed from it);
    ``pallets`` maps a pallet name to its palletisation state
    (:mod:`planner.pallet`); ``patterns`` maps a place pattern's name to its state
    (the slots taken, :mod:`planner.pattern`).
    """

    jps: np.ndarray
    active_tool: int = 0
    picked: list[dict] = field(default_factory=list)
    placed: list[dict] = field(default_factory=list)
    perception: dict[str, dict] = field(default_factory=dict)
    pallets: dict[str, dict] = field(default_factory=dict)
    patterns: dict[str, dict] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.jps = np.asarray(self.jps, dtype=float)

    def copy(self) -> PlanState:
        """A copy sharing nothing mutable with this state's lists and dicts at top level."""
        return PlanState(self.jps.copy(), self.active_tool, list(self.picked), list(self.placed),
                         dict(self.perception), dict(self.pallets), dict(self.patterns))

    def to_json(self) -> dict:
        """JSON form: ``jps``, ``active_tool``, ``picked``, ``placed``, ``perception``,
        ``pallets``, ``patterns``."""
        return {
            "jps": [float(v) for v in self.jps],
            "active_tool": int(self.active_tool),
            "picked": copy.deepcopy(self.picked),
            "placed": copy.deepcopy(self.placed),
            "perception": copy.deepcopy(self.perception),
            "pallets": copy.deepcopy(self.pallets),
            "patterns": copy.deepcopy(self.patterns),
        }

    @classmethod
    def from_json(cls, d: dict) -> PlanState:
        """Inverse of :meth:`to_json`; ValueError naming the field when ``d`` is malformed."""
        if not isinstance(d, dict) or "jps" not in d:
            raise ValueError("plan state: expected a dict with at least 'jps'")
        try:
            jps = np.asarray(d["jps"], dtype=float)
        except (TypeError, ValueError):
            raise ValueError("plan state.jps: expected a list of numbers") from None
        if jps.ndim != 1 or not np.all(np.isfinite(jps)):
            raise ValueError("plan state.jps: expected a list of finite numbers")
        for key in ("picked", "placed"):
            if not isinstance(d.get(key, []), list):
                raise ValueError(f"plan state.{key}: expected a list")
        for key in ("perception", "pallets", "patterns"):
            if not isinstance(d.get(key, {}), dict):
                raise ValueError(f"plan state.{key}: expected a dict")
        return cls(
            jps=jps,
            active_tool=int(d.get("active_tool", 0)),
            picked=copy.deepcopy(d.get("picked", [])),
            placed=copy.deepcopy(d.get("placed", [])),
            perception=copy.deepcopy(d.get("perception", {})),
            pallets=copy.deepcopy(d.get("pallets", {})),
            patterns=copy.deepcopy(d.get("patterns", {})),
        )


@dataclass
class StepPlan:
    """The online-parameters of one action of the chosen path.

    ``ik_branch`` is the rank of the chosen IK solution among the target's
    solutions ordered by joint distance from the start (0 = nearest).
    ``symmetry`` is the grasp symmetry k (MoveToPick) or the object symmetry k
    (MoveToObjectPose, PalletizationMove: 0/1 for the box turned by π).
    """

    label: str
    kind: str
    trajectory: Any = None
    """:class:`planner.timing.Trajectory` (time-parameterised) or None (no motion)."""
    certificate: Any = None
    """:class:`planner.collision.Certificate` of the trajectory, or None."""
    ik_branch: int | None = None
    objects: list[str] = field(default_factory=list)
    grasp: str | None = None
    tool: int | None = None
    symmetry: int | None = None
    slot: dict | None = None
    option: str | None = None
    target_tcp: np.ndarray | None = None
    state_after: PlanState | None = None
    target_q: np.ndarray | None = None
    """Joint configuration at the end of the step."""
    zones: list[str] = field(default_factory=list)
    """Suction zones holding the picked objects (MoveToPick with a zoned tool)."""
    outputs: list[int] = field(default_factory=list)
    """Digital outputs that hold the picked objects (MoveToPick)."""
    grasp_point: int | None = None
    """Index of the trajectory point at the grasp when the trajectory goes on past it
    (MoveToPick with a retreat): the robot stops there, and the outputs holding the
    objects (:attr:`outputs`) switch on before it moves on."""
    motion: dict = field(default_factory=dict)
    """How the trajectory was made: ``method`` (``direct``/``rrtconnect``…), path length
    before and after shortcutting (``length_before``/``length_after``, radians)…"""

    def to_json(self, state: bool = True) -> dict:
        """JSON form; the trajectory in the wire format, the state after as PlanState JSON
        (``state=False`` leaves it out: it repeats the perception results)."""
        cert = self.certificate
        if is_dataclass(cert) and not isinstance(cert, type):
            cert = asdict(cert)
            cert["min_clearance"] = (None if not math.isfinite(cert["min_clearance"])
                                     else cert["min_clearance"])
        return {
            "label": self.label,
            "kind": self.kind,
            "trajectory": self.trajectory.to_wire() if self.trajectory is not None else None,
            "certificate": cert,
            "ik_branch": self.ik_branch,
            "objects": list(self.objects),
            "grasp": self.grasp,
            "tool": self.tool,
            "symmetry": self.symmetry,
            "slot": self.slot,
            "option": self.option,
            "target_tcp": None if self.target_tcp is None else matrix_list(self.target_tcp),
            "target_q": None if self.target_q is None else [float(v) for v in self.target_q],
            "zones": list(self.zones),
            "outputs": list(self.outputs),
            "grasp_point": self.grasp_point,
            "motion": dict(self.motion),
            "state_after": (self.state_after.to_json()
                            if state and self.state_after is not None else None),
        }


@dataclass
class Failure:
    """Why planning failed: the action (label, kind), the constraint, and counts.

    ``constraint`` is one of ``reachability``, ``collision``, ``path``,
    ``joint_limits``, ``no_candidates``, ``no_slot``, ``no_option``,
    ``bad_input``, ``start_mismatch``, ``limits``, ``search_limit``,
    ``time_budget``. ``counts`` (summed over every time the search tried the
    action): ``candidates`` (targets evaluated), ``out_of_reach``,
    ``in_collision`` with ``collision:<name>`` per obstacle or object hit,
    ``path`` with ``path:<name>``, ``filtered:<filter>`` (MoveToPick filters),
    ``slots`` (PalletizationMove), ``branch_limit`` / ``target_limit`` /
    ``planned_limit`` when a search limit cut the action short.
    """

    label: str
    kind: str
    constraint: str
    counts: dict[str, int]
    message: str
    collision: dict | None = None
    """For a target in collision: ``{"joints": [...], "pairs": [{"body", "other"}, ...]}``, the
    robot's configuration at that target and what collides there (for the 3D view)."""

    def to_json(self) -> dict:
        """JSON form."""
        out = {"label": self.label, "kind": self.kind, "constraint": self.constraint,
               "counts": dict(self.counts), "message": self.message}
        if self.collision is not None:
            out["collision"] = self.collision
        return out


@dataclass
class PlanResult:
    """The outcome of :meth:`Planner.solve`.

    ``stats``: ``candidates`` (alternatives generated), ``ik_calls`` (poses
    solved), ``collision_checks`` (target configurations checked), ``motions``
    (paths planned), ``branches`` (partial plans the search went through),
    ``backtracks``.
    """

    ok: bool
    steps: list[StepPlan]
    failure: Failure | None
    planning_s: float
    stats: dict

    def to_json(self, states: bool = True) -> dict:
        """JSON form (``states=False``: without each step's ``state_after``)."""
        return {"ok": self.ok, "steps": [s.to_json(states) for s in self.steps],
                "failure": None if self.failure is None else self.failure.to_json(),
                "planning_s": self.planning_s, "stats": dict(self.stats)}
