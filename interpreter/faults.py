"""Faults a run injects on purpose, to prove a program's exception paths.

A test engineer names where and what (``POST /api/runs`` ``"faults"``, ``kilobot run
--fault NODE:KIND[:TIMES]``); the run then behaves as if the cell had failed there:

``plan_failure``
    at a plan-routine's invoking node, at a lone motion node, or at a motion node
    inside a plan-routine: that invocation gets no plan (the invoking node leaves by
    ``PlanFailure``, its failure says the fault was injected).
``error`` / ``timeout``
    at a node: the service calls the node makes answer with an error, or never answer
    (as a timeout); at a service: every call to that service does.
``drop``
    at a node: after the node, the tool loses what it holds during its next motion (or,
    when it holds nothing yet, what it grips next) — the simulated gripper only.

``times`` is how many times the fault fires (default 1); the run result lists every
fault with how often it fired. Faults name the user's own node ids (``routine/node``
when the same id is in several routines) and service ids.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

FaultKind = Literal["plan_failure", "error", "timeout", "drop"]
KINDS: tuple[str, ...] = ("plan_failure", "error", "timeout", "drop")


class FaultSpec(BaseModel):
    """One fault to inject into a run (where, what, how many times)."""

    model_config = ConfigDict(extra="forbid")

    node: str | None = Field(None, min_length=1, max_length=300, description=(
        "Node id where the fault happens (`routine/node` when the id is in several "
        "routines); set this or `service`."))
    service: str | None = Field(None, min_length=1, max_length=300, description=(
        "Service id whose calls fail (kinds `error` and `timeout`); set this or `node`."))
    kind: FaultKind = Field(..., description=(
        "`plan_failure`: no plan; `error` / `timeout`: service calls fail; `drop`: the "
        "tool loses what it holds."))
    times: int = Field(1, ge=1, le=1_000_000, description="How many times it fires.")

    @model_validator(mode="after")
    def _where(self) -> FaultSpec:
        if (self.node is None) == (self.service is None):
            raise ValueError("name exactly one of `node` and `service`")
        if self.service is not None and self.kind not in ("error", "timeout"):
            raise ValueError(f"a fault at a service is `error` or `timeout`, not {self.kind!r}")
        return self


class FaultError(ValueError):
    """A fault that names nothing the program or cell has; says which and what exists."""


def parse_fault(text: str) -> FaultSpec:
    """``NODE:KIND[:TIMES]`` (the CLI's ``--fault``); NODE may also be a service id."""
    parts = text.split(":")
    times = int(parts.pop()) if len(parts) >= 3 and parts[-1].isdigit() else 1
    kind = parts.pop() if len(parts) >= 2 else ""
    where = ":".join(parts)
    if not where or kind not in KINDS:
        raise FaultError(f"--fault {text!r}: expected NODE:KIND[:TIMES] with KIND one of "
                         f"{', '.join(KINDS)}")
    try:
        return FaultSpec(node=where, kind=kind, times=times)
    except ValueError as e:
        raise FaultError(f"--fault {text!r}: {e}") from None


def _user_nodes(program: Any) -> dict[str, list[str]]:
    """Frontend node id → the routines it is in."""
    out: dict[str, list[str]] = {}
    src = getattr(program, "source", None)
    for r in (src.get("routines") or []) if isinstance(src, dict) else []:
        for n in r.get("nodes") or []:
            if isinstance(n, dict) and isinstance(n.get("id"), str):
                out.setdefault(n["id"], []).append(r.get("name"))
    return out


class _Armed:
    __slots__ = ("spec", "routine", "node", "left", "fired")

    def __init__(self, spec: FaultSpec, routine: str | None, node: str | None):
        self.spec = spec
        self.routine = routine
        self.node = node
        self.left = spec.times
        self.fired = 0


class Faults:
    """The faults of one run, resolved against its program and cell; counts what fired."""

    def __init__(self, specs: list[FaultSpec], program: Any, service_ids: set[str] | None = None):
        nodes = _user_nodes(program)
        self._armed: list[_Armed] = []
        problems: list[str] = []
        for i, s in enumerate(specs):
            where = f"faults[{i}]"
            if s.service is not None:
                if service_ids is not None and s.service not in service_ids:
                    problems.append(f"{where}: the cell has no service {s.service!r} (it has "
                                    f"{', '.join(sorted(service_ids)) or 'none'})")
                self._armed.append(_Armed(s, None, None))
                continue
            assert s.node is not None
            routine, _, nid = s.node.rpartition("/")
            if nid in nodes and (not routine or routine in nodes[nid]):
                if not routine and len(nodes[nid]) > 1:
                    problems.append(f"{where}: node {nid!r} is in routines "
                                    f"{', '.join(map(repr, nodes[nid]))}; name one as "
                                    f"`routine/{nid}`")
                self._armed.append(_Armed(s, routine or nodes[nid][0], nid))
            elif s.kind in ("error", "timeout") and "/" not in s.node and (
                    service_ids is None or s.node in service_ids):
                # not a node: a service id (checked against the cell's when it is known)
                self._armed.append(_Armed(FaultSpec(service=s.node, kind=s.kind,
                                                    times=s.times), None, None))
            else:
                near = sorted(nodes)[:12]
                problems.append(f"{where}: the program has no node {s.node!r} (nodes: "
                                f"{', '.join(near)}{', …' if len(nodes) > 12 else ''})")
        if problems:
            raise FaultError("; ".join(problems))

    def __bool__(self) -> bool:
        return bool(self._armed)

    @property
    def specs(self) -> list[FaultSpec]:
        """The faults, resolved (a service id given as ``node`` is a service fault)."""
        return [a.spec for a in self._armed]

    def fire(self, kinds: tuple[str, ...], routine: str | None, node: str | None,
             service: str | None = None) -> FaultSpec | None:
        """The first armed fault of one of ``kinds`` at this node (or service), counted."""
        for a in self._armed:
            if a.left <= 0 or a.spec.kind not in kinds:
                continue
            if a.node is not None:
                if a.node != node or a.routine != routine:
                    continue
            elif a.spec.service != service or service is None:
                continue
            a.left -= 1
            a.fired += 1
            return a.spec
        return None

    def plan_failure(self, invoker_routine: str, invoker: str,
                     inside: list[tuple[str, str]]) -> tuple[str, str] | None:
        """A ``plan_failure`` fault at the invoking node or at a node of the routine it plans
        (``inside``: ``(routine, node)`` pairs); returns where it fired."""
        for routine, node in [(invoker_routine, invoker), *inside]:
            if self.fire(("plan_failure",), routine, node) is not None:
                return routine, node
        return None

    def summary(self) -> list[dict[str, Any]]:
        """Every fault with how often it fired (for the run result)."""
        return [{**a.spec.model_dump(exclude_none=True), "fired": a.fired} for a in self._armed]
