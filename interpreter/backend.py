"""The backend graph: what the interpreter (and, later, the pre-planner) runs.

Routines of primitive nodes (sugar removed by the compiler), each node holding
its node-type instance, and its out-ports resolved to direct references to the
next node — ``None`` for an exception port left unwired (unhandled: the run
fails there). Backend nodes remember the frontend node they came from, so
events, errors and plans always name what the user drew.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from interpreter.nodekit import NodeType, Role


class BNode:
    """One primitive node of a backend routine."""

    __slots__ = ("id", "source", "routine", "impl", "next", "exception_ports", "report", "role", "runs", "fast",
                 "is_async", "motion", "first", "last_ports", "index")

    def __init__(self, id: str, source: str, routine: str, impl: NodeType):
        #: Backend id: the frontend id, or ``frontend_id/suffix`` for nodes sugar expands to.
        self.id = id
        #: Id of the frontend node it came from (events and errors name this one).
        self.source = source
        self.routine = routine
        self.impl = impl
        #: Out-port → next node (None: unwired exception port).
        self.next: dict[str, BNode | None] = {}
        #: Out-ports that are exceptions (by node type or by an edge's ``exception`` flag).
        self.exception_ports: frozenset[str] = frozenset()
        #: Out-port → port name of the frontend node, for ports that leave the frontend node.
        self.report: dict[str, str] = {}
        #: The node type's :class:`~interpreter.nodekit.Role` (read by the graph cursor only).
        self.role = impl.role
        #: The node runs (role STEP): a walk may act on it without settling the cursor.
        self.runs = impl.role is Role.STEP
        #: Normal ports whose next node runs (filled by :meth:`BackendProgram.link`): the
        #: interpreter's hot path follows these without the cursor's bookkeeping.
        self.fast: dict[str, BNode] = {}
        self.is_async = impl.is_async
        self.motion = impl.motion
        #: True for the node a frontend node is entered at.
        self.first = True
        #: Ports that leave the frontend node (node_left is emitted for those).
        self.last_ports: frozenset[str] = frozenset()
        self.index = 0

    def __repr__(self) -> str:
        return f"BNode({self.routine}/{self.id}: {self.impl.type})"


@dataclass
class BRoutine:
    """A backend routine."""

    name: str
    #: ``routine`` or ``plan``.
    kind: str
    nodes: list[BNode]
    entry: BNode
    #: Exit names in order of appearance.
    exits: list[str]
    #: True for a plan-routine the compiler made around a lone motion node.
    implicit: bool = False
    #: Plan-routines: the planner's time budget per invocation, seconds (None: the default).
    plan_budget_s: float | None = None

    def node(self, id: str) -> BNode | None:
        """The backend node with backend id ``id``."""
        for n in self.nodes:
            if n.id == id:
                return n
        return None


@dataclass
class BackendProgram:
    """A compiled program."""

    name: str
    #: The cell as named by the program, and the loaded cell model (None if it failed).
    cell_name: str
    cell: Any
    #: Initial values of the user variables.
    variables: dict[str, Any]
    routines: dict[str, BRoutine]
    #: Every built-in variable name of the cell.
    builtins: frozenset[str] = field(default_factory=frozenset)
    #: The JSON value of the frontend program it was compiled from.
    source: Any = None

    @property
    def main(self) -> BRoutine:
        """The routine runs start in."""
        return self.routines["main"]

    def __post_init__(self) -> None:
        for r in self.routines.values():
            for n in r.nodes:
                n.fast = {p: t for p, t in n.next.items()
                          if t is not None and t.runs and p not in n.exception_ports}

    def exception_ports(self) -> list[tuple[str, str, str]]:
        """``(routine, node, port)`` of every exception port of the user's nodes, in order."""
        out: dict[tuple[str, str, str], None] = {}
        for r in self.routines.values():
            for n in r.nodes:
                for port in n.exception_ports & n.last_ports:
                    out[(n.routine, n.source, n.report[port])] = None
        return sorted(out)

    def frontend_node(self, routine: str, node_id: str) -> dict[str, Any] | None:
        """The frontend node ``node_id`` of ``routine`` as the program file holds it (None
        when the program was not compiled from a file's JSON, or has no such node)."""
        src = self.source
        if not isinstance(src, dict):
            return None
        for r in src.get("routines") or ():
            if isinstance(r, dict) and r.get("name") == routine:
                for n in r.get("nodes") or ():
                    if isinstance(n, dict) and n.get("id") == node_id:
                        return n
        return None

    def node_count(self) -> int:
        """Number of backend nodes."""
        return sum(len(r.nodes) for r in self.routines.values())


def node_name(program: BackendProgram | None, node: BNode) -> str:
    """How messages name a node: by its label with the id in parentheses when it has a label
    (``“Reach a part” (grasp)``), else by its id (``'grasp'``)."""
    fn = program.frontend_node(node.routine, node.source) if program is not None else None
    label = fn.get("label") if fn is not None else None
    if isinstance(label, str) and label.strip() and label != node.source:
        return f"“{label.strip()}” ({node.source})"
    return repr(node.source)
