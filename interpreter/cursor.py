"""The graph cursor: the one place that says what a backend graph means for control flow.

Four walks go through a compiled program: the interpreter runs it, the
skeleton builder turns a plan-routine into planner actions, the plan follower
walks a planned routine with the plan's choices, and the pre-planner's shadow
walks ahead of the real program. Each holds a :class:`Cursor` — the node it is
at (program counter) and the invocations it is inside (call stack) — and acts
only where the cursor stops:

- ``At.NODE``: a node that runs (:attr:`Role.STEP`). The walk executes or
  simulates it (or, for a ``plan_choice`` node, asks its plan) and calls
  :meth:`Cursor.take` with the port it leaves by.
- ``At.PLAN``: an invocation of a plan-routine. The walk plans it and then
  either :meth:`Cursor.take`\\ s the port it leaves by (``PlanFailure``, or the
  plan's exit) or :meth:`Cursor.enter`\\ s the routine to walk it along the plan.
- ``At.END``: the walk's own routine left by an exit (:attr:`Cursor.end` is
  its name) or a Stop node was reached (``end`` is :data:`STOPPED`).

Everything between — entering an ordinary routine, leaving a routine by an
exit and continuing at the invoking node's port of that name — the cursor
does itself in :meth:`Cursor.settle`, telling an optional :class:`Visitor`
about each node it passes, so a walk that records or announces nodes sees
every one.
"""

from __future__ import annotations

import enum
from typing import TYPE_CHECKING, Any, Protocol

from interpreter.nodekit import Role
from interpreter.variables import AVAILABLE_UPON_EXECUTION, CannotSimulate

if TYPE_CHECKING:
    from collections.abc import Collection, Sequence

    from interpreter.backend import BackendProgram, BNode
    from interpreter.nodekit import NodeType

#: :attr:`Cursor.end` after a Stop node.
STOPPED = "__stop"


class At(enum.Enum):
    """Where :meth:`Cursor.settle` stopped (see the module docstring)."""

    NODE = "node"
    PLAN = "plan"
    END = "end"
    #: Only with ``single=True``: one control-flow node was passed.
    PASSED = "passed"


class Unwired(Exception):
    """The path left ``node`` by ``port``, which leads nowhere.

    ``known`` is False when ``port`` is not a port of the node at all (a fault of
    the node type), True for a port left unwired (an exception port nobody handles).
    """

    def __init__(self, node: BNode, port: Any, known: bool):
        super().__init__(f"{node.source!r} left by {port!r}, which leads nowhere")
        self.node = node
        self.port = port
        self.known = known


class Visitor(Protocol):
    """What a walk may be told while :meth:`Cursor.settle` passes control-flow nodes."""

    def passing(self, node: BNode) -> None:
        """The cursor is about to pass ``node`` (an invocation of an ordinary routine, or an
        exit that returns to the invoking node)."""

    def returned(self, invoker: BNode, port: str) -> None:
        """An exit returned to ``invoker``; the cursor left it by ``port``."""


_MISSING: Any = object()


class Cursor:
    """A program counter and call stack over a compiled program.

    ``stack`` holds the invoking nodes of the routines the cursor is inside; the
    frames already on it when the cursor is made (``stack=`` of a walk that starts
    inside a routine) belong to the walk too. ``base`` frames are the walk's
    floor: an exit at that depth ends the walk (:data:`At.END`) instead of returning.
    """

    __slots__ = ("routines", "node", "stack", "base", "end", "left")

    def __init__(self, program: BackendProgram, node: BNode, stack: list[BNode] | None = None,
                 base: int | None = None):
        self.routines = program.routines
        #: The node the cursor is at.
        self.node = node
        self.stack: list[BNode] = stack if stack is not None else []
        self.base = len(self.stack) if base is None else base
        #: After :data:`At.END`: the exit name, or :data:`STOPPED`.
        self.end: str | None = None
        #: The last move left a frontend node (or entered or left a routine): the node the
        #: cursor is at now is entered afresh.
        self.left = True

    def fork(self) -> Cursor:
        """An independent copy (a walk that tries each option of a choice)."""
        c = Cursor.__new__(Cursor)
        c.routines, c.node, c.stack, c.base = self.routines, self.node, list(self.stack), self.base
        c.end, c.left = self.end, self.left
        return c

    def callee(self) -> Any:
        """At an invocation: the routine it invokes (a :class:`BRoutine`)."""
        return self.routines[self.node.impl.params.routine]

    def take(self, port: Any) -> bool:
        """Leave the current node by ``port``; the cursor is then at the node it leads to.

        Returns whether that node is one :meth:`settle` must see first (control flow or
        a plan-routine invocation); False: it runs, the walk may act on it at once.
        Raises :class:`Unwired` when ``port`` leads nowhere.
        """
        node = self.node
        nxt = node.next.get(port, _MISSING)
        if nxt is None or nxt is _MISSING:
            raise Unwired(node, port, nxt is None)
        self.left = port in node.last_ports
        self.node = nxt
        return not nxt.runs

    def enter(self) -> BNode:
        """At an invocation: go into the routine it invokes (at its entry node)."""
        node = self.node
        self.stack.append(node)
        self.left = True
        self.node = self.routines[node.impl.params.routine].entry
        return self.node

    def settle(self, visitor: Visitor | None = None, single: bool = False) -> At:
        """Pass the nodes that are control flow only and stop where the walk must act.

        With ``single``, return :data:`At.PASSED` after each node passed (a walk that
        pauses between any two nodes).
        """
        while True:
            node = self.node
            role = node.role
            if role is Role.STEP:
                return At.NODE
            if role is Role.INVOKE:
                callee = self.routines[node.impl.params.routine]
                if callee.kind == "plan":
                    return At.PLAN
                if visitor is not None:
                    visitor.passing(node)
                self.stack.append(node)
                self.left = True
                self.node = callee.entry
            elif role is Role.EXIT:
                name = node.impl.params.name
                if len(self.stack) <= self.base:
                    self.end = name
                    return At.END
                if visitor is not None:
                    visitor.passing(node)
                self.node = invoker = self.stack.pop()
                self.take(name)
                if visitor is not None:
                    visitor.returned(invoker, name)
            else:
                self.end = STOPPED
                return At.END
            if single:
                return At.PASSED

    def __repr__(self) -> str:
        return f"Cursor({self.node!r}, depth {len(self.stack)})"


def simulated_port(impl: NodeType, ports: Sequence[str], exceptional: Collection[str],
                   variables: dict[str, Any], lenient: bool = False
                   ) -> tuple[str | None, CannotSimulate | None]:
    """The port a walk that does not execute takes at a node, guessing "no exception".

    ``ports`` are the node's out-ports, ``exceptional`` those that are exceptions.
    ``simulate`` decides; when the node reads a value only execution produces and it
    has exception ports, the first other port is taken (docs/language.md §6);
    otherwise :class:`CannotSimulate` propagates — unless ``lenient`` (planning walks)
    and the node has a single other port: then the path goes on, what the node
    writes becomes unknown, and the :class:`CannotSimulate` is returned beside the port.
    """
    try:
        port = impl.simulate(variables)
    except CannotSimulate as e:
        normal = [p for p in ports if p not in exceptional]
        if exceptional and normal:
            return normal[0], None
        if lenient and len(normal) == 1:
            for v in impl.writes() | impl.system_writes():
                variables[v] = AVAILABLE_UPON_EXECUTION
            return normal[0], e
        raise
    if port is None and len(ports) == 1:
        port = ports[0]
    if port in exceptional:
        normal = [p for p in ports if p not in exceptional]
        if normal:
            port = normal[0]
    return port, None
