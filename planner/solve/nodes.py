"""The search's working data: nodes, branches, target alternatives and failure logs."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from planner.actions import Action
from planner.solve.state import PlanState, StepPlan

if TYPE_CHECKING:
    from planner.solve.backend import MotionBackend


@dataclass
class Node:
    """A search node: the plan state, its collision world and the previous target TCP pose."""

    state: PlanState
    world: Any
    prev_T: np.ndarray
    start_contact: Any = None  # world in which the touching pairs are ignored
    derived: dict = field(default_factory=dict)  # worlds without some objects, by ids
    prov: dict = field(default_factory=dict)  # state component -> depth of the action that set it

    def view(self, backend: MotionBackend, ids: tuple[str, ...] = (), tool: int | None = None):
        """This node's world without objects ``ids``, with tool ``tool`` mounted (cached)."""
        w = self.world
        if tool is not None and backend.active_tool(w) != tool:
            key = ("tool", tool)
            if key not in self.derived:
                self.derived[key] = backend.with_tool(w, tool)
            w = self.derived[key]
        if not ids:
            return w
        key2 = (tool, ids)
        if key2 not in self.derived:
            self.derived[key2] = backend.without(w, ids)
        return self.derived[key2]


@dataclass
class Branch:
    """One choice of an action: its step and the node after it."""

    step: StepPlan
    node: Node
    prov: dict | None = None  # provenance overrides (components no alternative changes)


@dataclass
class Alt:
    """One target alternative of an action."""

    T: np.ndarray | None  # TCP target (None when q is given)
    q: np.ndarray | None = None
    remove: tuple[str, ...] = ()  # objects touched at the target (a pick): out of the target
    # check and of the end of the motion
    tool: int | None = None  # tool of this alternative (default: the action's)
    meta: dict = field(default_factory=dict)


@dataclass
class Reached:
    """A target alternative reached: its joints, IK rank and motion."""

    alt: Alt
    q: np.ndarray
    rank: int
    motion: Any
    end_ignore: dict


class ActionLog:
    """Failure counts of one action over the whole search."""

    def __init__(self, action: Action, depth: int):
        self.action = action
        self.depth = depth
        self.counts: dict[str, int] = {}
        self.expansions = 0
        self.dead = 0  # expansions that produced no branch
        self.evaluated = 0  # alternatives evaluated in the current expansion
        self.blocked: list = []  # (world, q, excluded ids) of targets in collision, named on
        # failure only
        self.deps: set[str] = set()  # state components the current expansion's failures read
        self.constraint: str | None = None
        self.note: str | None = None

    def add(self, key: str, n: int = 1) -> None:
        """Count ``n`` more of ``key``."""
        self.counts[key] = self.counts.get(key, 0) + n
