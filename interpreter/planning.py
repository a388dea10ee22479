"""Invoking a plan-routine: skeleton, planner call, and the plan the execution walks.

docs/language.md §5. When a ``RoutineInvoke`` reaches a plan-routine:

1. :func:`prepare` walks the routine's backend graph from its entry with a copy
   of the variables: exception edges are ignored (an exception node takes its
   first non-exception port), branches are evaluated as data flow with the
   effects of the nodes before them (``simulate``), ordinary routines invoked
   inside are inlined, motion nodes become :mod:`planner.actions` actions
   (``to_action``), and each ``PlannerSelect`` becomes a
   :class:`planner.actions.Select` over the rest of the path of each option.
   The variables become a :class:`planner.solve.PlanState`.
2. :meth:`planner.solve.Planner.solve` fills in every online-parameter (run off
   the event loop by :class:`interpreter.preplan.PlannerPool`).
3. :func:`finish` follows the chosen path once more, applying each step's
   ``state_after``: the result is a :class:`Plan` — the steps in path order,
   the backend nodes the execution will pass, the exit it leaves by and the
   variables after it.

Execution then walks the routine node by node; a motion node takes its step
from the :class:`PlanCursor` (:func:`execute_step`). An exception that really
happens leaves the path, and the rest of the plan is never used.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from interpreter.backend import BackendProgram, BNode, node_name
from interpreter.cursor import At, Cursor, Unwired, simulated_port
from interpreter.expressions import ExpressionError
from interpreter.nodekit import NodeContext, NodeError, NodeType
from interpreter.patterns import pattern_var
from interpreter.variables import (
    AVAILABLE_UPON_EXECUTION,
    CannotSimulate,
    pallet_var,
    perception_var,
)
from planner import actions as A
from planner.solve import PlanResult, PlanState, StepPlan

#: Hidden variable holding the :class:`PlanCursor` while a walk follows a plan.
PLAN_VAR = "__plan"

#: Steps a walk through one plan-routine may take before it is called a runaway.
MAX_WALK = 100_000

#: Built-ins a plan always reads (besides the perception and pallet variables).
STATE_VARS = ("jps", "active_tool", "picked_objects", "placed_objects")

#: Paths through the PlannerSelects of a failed plan that are planned one by one to say
#: why each option fails (:func:`option_paths`); the others are listed as not tried.
MAX_OPTION_PATHS = 12


class SkeletonError(Exception):
    """The routine cannot be turned into a planning problem; names the node and why.

    ``variable`` is set when a value only execution can produce was needed
    (the pre-planner then waits instead of failing).
    """

    def __init__(self, node: BNode | None, message: str, variable: str | None = None,
                 constraint: str = "skeleton"):
        super().__init__(message)
        self.node = node
        self.message = message
        self.variable = variable
        self.constraint = constraint


@dataclass
class Prepared:
    """A planning problem built from a plan-routine and the variables before it."""

    routine: str
    actions: list[A.Action]
    state: PlanState
    #: label → backend node (failures and steps name nodes through it).
    labels: dict[str, BNode]
    #: Variables the plan depends on, with their values at planning time.
    inputs: dict[str, Any]
    #: The variables the plan was made from (copy; the walk after planning starts here).
    variables: dict[str, Any]
    #: The routine's ``plan_budget_s``, seconds (None: the planner's default).
    budget_s: float | None = None


@dataclass
class Plan:
    """The outcome of planning one invocation of a plan-routine."""

    routine: str
    invocation: int
    ok: bool
    planning_s: float
    inputs: dict[str, Any]
    #: (backend node, step) in path order, motion nodes and PlannerSelects.
    pairs: list[tuple[BNode, StepPlan]] = field(default_factory=list)
    #: Backend nodes an execution along the plan passes, entry to exit.
    path: list[BNode] = field(default_factory=list)
    #: Exit name the routine leaves by when everything goes as planned.
    exit: str | None = None
    #: Variables after the routine, when everything goes as planned.
    vars_after: dict[str, Any] | None = None
    #: ``{"node", "routine", "constraint", "message", "counts", "options"}`` when planning
    #: failed; ``options`` (one entry per path through the PlannerSelects when none of them
    #: can be planned, else empty): ``{"select", "option", "path", "node", "routine",
    #: "constraint", "message"}``.
    failure: dict[str, Any] | None = None
    result: PlanResult | None = None
    preplanned: bool = False

    @property
    def message(self) -> str:
        """``ok`` or ``failed: <reason>``."""
        return "ok" if self.ok else f"failed: {cast(dict[str, Any], self.failure)['message']}"

    def summary(self) -> dict[str, Any]:
        """What the UI shows: chosen objects, grasp, tool, slot, options, trajectories."""
        steps = []
        for bn, s in self.pairs:
            steps.append({
                "node": bn.source, "routine": bn.routine, "kind": s.kind,
                "objects": list(s.objects), "grasp": s.grasp, "tool": s.tool,
                "symmetry": s.symmetry, "slot": s.slot, "option": s.option,
                "ik_branch": s.ik_branch,
                "duration": s.trajectory.duration if s.trajectory is not None else None,
            })
        return {"steps": steps}

    def trajectories(self) -> list[dict[str, Any]]:
        """``[{"node", "trajectory"}]`` with each trajectory in the wire format."""
        return [{"node": bn.source, "trajectory": s.trajectory.to_wire()}
                for bn, s in self.pairs if s.trajectory is not None]


class PlanCursor:
    """Hands out the steps of a plan in path order (one cursor per walk along it)."""

    __slots__ = ("plan", "i")

    def __init__(self, plan: Plan, i: int = 0):
        self.plan = plan
        self.i = i

    def clone(self) -> PlanCursor:
        """An independent cursor at the same position."""
        return PlanCursor(self.plan, self.i)

    def __deepcopy__(self, memo: dict) -> PlanCursor:
        return self.clone()

    def _next(self, impl: Any) -> StepPlan:
        pairs = self.plan.pairs
        if self.i >= len(pairs) or pairs[self.i][0].impl is not impl:
            want = pairs[self.i][0].source if self.i < len(pairs) else "the routine's exit"
            raise NodeError("E_PLAN_MISMATCH", f"the execution left the planned path: reached "
                            f"{impl.type} {impl.node!r}, the plan expected {want!r}")
        step = pairs[self.i][1]
        self.i += 1
        return step

    def take(self, impl: Any) -> StepPlan:
        """The step of motion node ``impl`` (the next one of the path)."""
        return self._next(impl)

    def choice(self, impl: Any) -> str | None:
        """The option the planner chose at PlannerSelect ``impl``."""
        return self._next(impl).option

    @property
    def done(self) -> bool:
        """True when every step was handed out."""
        return self.i >= len(self.plan.pairs)


class PlanContext:
    """What the motion nodes of a run consult: the plan being executed (``ctx.planning``)."""

    def __init__(self) -> None:
        #: Cursor over the plan of the plan-routine being executed (None before the first).
        self.cursor: PlanCursor | None = None
        #: Trajectories sent to the robot, in order: ``{"node", "routine", "trajectory"}``.
        self.executed: list[dict[str, Any]] = []

    def step(self, impl: Any) -> StepPlan:
        """The planned step of motion node ``impl``."""
        if self.cursor is None:
            raise NodeError("E_NO_PLAN", f"{impl.type} {impl.node!r} runs outside a planned "
                            "plan-routine")
        return self.cursor.take(impl)

    def choice(self, impl: Any) -> str | None:
        """The option chosen at PlannerSelect ``impl``."""
        if self.cursor is None:
            raise NodeError("E_NO_PLAN", f"PlannerSelect {impl.node!r} runs outside a planned "
                            "plan-routine")
        return self.cursor.choice(impl)


# -- variables ↔ plan state ------------------------------------------------------------------


def _known(variables: dict[str, Any], name: str) -> Any:
    v = variables.get(name)
    if v is AVAILABLE_UPON_EXECUTION:
        raise CannotSimulate(name)
    return v


def plan_state(variables: dict[str, Any], cell: Any, srv_ids: set[str],
               patterns: set[str] | frozenset[str] = frozenset()) -> PlanState:
    """The planner's state from the variables (CannotSimulate if one is not known yet).

    ``patterns``: the place patterns the plan places on; the slots taken of each are in
    its ``{name}_state`` (unset: none taken yet).
    """
    jps = _known(variables, "jps")
    if not isinstance(jps, list | tuple) or not jps:
        raise SkeletonError(None, "the robot's joint positions (`jps`) are not known",
                            constraint="bad_input")
    picked = list(_known(variables, "picked_objects") or [])
    placed = list(_known(variables, "placed_objects") or [])
    # One object, one place: a camera that sees a held object again does not make it a
    # second object (the tool holds it); one that sees a placed object again sees where it is
    # now (a belt may have moved it), so that view replaces the place it was put.
    held = {o.get("id") for o in picked if isinstance(o, dict)}
    perception, seen = {}, set()
    for srv in sorted(srv_ids):
        v = _known(variables, perception_var(srv))
        if isinstance(v, dict) and isinstance(v.get("objects"), list):
            if held:
                v = {**v, "objects": [o for o in v["objects"]
                                      if not (isinstance(o, dict) and o.get("id") in held)]}
            seen |= {o.get("id") for o in v["objects"] if isinstance(o, dict)}
        if v is not None:
            perception[srv] = v
    placed = [o for o in placed if not (isinstance(o, dict) and o.get("id") in seen)]
    pallets = {}
    for p in getattr(cell, "pallets", []) or []:
        v = _known(variables, pallet_var(p.name))
        if isinstance(v, dict) and "boxes" in v:  # else the planner starts an empty pallet
            pallets[p.name] = v
    taken = {}
    for name in sorted(patterns):
        v = _known(variables, pattern_var(name))
        if v is not None:  # unset: the planner starts the pattern empty
            taken[name] = v
    return PlanState(jps=np.array(list(jps), dtype=float), active_tool=int(_known(variables, "active_tool") or 0),
                     picked=picked, placed=placed, perception=perception, pallets=pallets,
                     patterns=taken)


def state_updates(state: PlanState) -> dict[str, Any]:
    """The variables a plan state sets (JSON values)."""
    d = state.to_json()
    out = {"jps": d["jps"], "active_tool": d["active_tool"], "picked_objects": d["picked"],
           "placed_objects": d["placed"]}
    for srv, r in d["perception"].items():
        out[perception_var(srv)] = r
    for p, s in d["pallets"].items():
        out[pallet_var(p)] = s
    for name, s in d["patterns"].items():
        out[pattern_var(name)] = s
    return out


def apply_state(setter: Any, variables: dict[str, Any], state: PlanState | None) -> None:
    """Set the variables to a step's ``state_after`` (only those that change)."""
    if state is None:
        return
    for k, v in state_updates(state).items():
        if variables.get(k) != v:
            setter(k, v)


def copy_variables(variables: dict[str, Any]) -> dict[str, Any]:
    """A deep copy of a variable map (``static_env`` is read-only and shared)."""
    return {k: (v if k == "static_env" else copy.deepcopy(v)) for k, v in variables.items()}


# -- walking the routine ---------------------------------------------------------------------


def sim_port(node: BNode, variables: dict[str, Any], lenient: bool = False) -> str | None:
    """The port a walk that does not execute takes at ``node`` (:func:`simulated_port`)."""
    return simulated_port(node.impl, list(node.next), node.exception_ports, variables,
                          lenient)[0]


def source_type(program: BackendProgram | None, node: BNode) -> str | None:
    """The node type the user wrote for ``node`` (the frontend node it was lowered from)."""
    src = getattr(program, "source", None)
    if not isinstance(src, dict):
        return None
    for r in src.get("routines") or ():
        if isinstance(r, dict) and r.get("name") == node.routine:
            for n in r.get("nodes") or ():
                if isinstance(n, dict) and n.get("id") == node.source:
                    t = n.get("type")
                    return t if isinstance(t, str) else None
    return None


def node_words(node: BNode, top: str | None = None,
               program: BackendProgram | None = None) -> str:
    """A node as the user wrote it: ``Type 'id'`` (the type of the frontend node, not of
    the primitive it was lowered to), with its routine when it is not ``top``."""
    t = source_type(program, node) or (node.impl.type if node.id == node.source else None)
    words = f"{t or 'node'} {node_name(program, node)}"
    if top is not None and node.routine != top:
        words += f" (routine {node.routine!r})"
    return words


def _label(node: BNode, top: str, seen: set[str]) -> str:
    base = node.source if node.routine == top else f"{node.routine}/{node.source}"
    label, k = base, 1
    while label in seen:
        k += 1
        label = f"{base}#{k}"
    seen.add(label)
    return label


class _Walk:
    def __init__(self, program: BackendProgram, top: str):
        self.program = program
        self.top = top
        self.labels: dict[str, BNode] = {}
        self.reads: set[str] = set()  # read before written along the path
        self.written: set[str] = set()
        self.srv_ids: set[str] = set()
        self.patterns: set[str] = set()  # place patterns the path places on
        self.planned_by: dict[str, BNode] = {}  # variable → motion node that changes it

    def build(self, cur: Cursor, variables: dict, seen: set[str]) -> list[A.Action]:
        """The actions along the path from where ``cur`` is to the end of the routine."""
        actions: list[A.Action] = []
        for _ in range(MAX_WALK):
            try:
                at = cur.settle()
            except Unwired:
                raise SkeletonError(None, "the path ends at an unwired port") from None
            node = cur.node
            if at is At.END:
                return actions
            if at is At.PLAN:
                raise SkeletonError(node, f"plan-routine {self.top!r} invokes plan-routine "
                                    f"{cur.callee().name!r}")
            impl = node.impl
            if impl.motion:
                label = _label(node, self.top, seen)
                try:
                    a = impl.to_action(variables, label)
                except CannotSimulate as e:
                    raise self._unknown(node, e) from None
                except (A.ActionError, NodeError, ExpressionError) as e:
                    # an input of the plan that is not usable (a target variable unset or
                    # of the wrong kind): no plan, the invoking node leaves by PlanFailure
                    raise self._bad_input(node, e) from None
                self.labels[label] = node
                self.reads |= impl.reads() - self.written
                self.written |= impl.system_writes()
                if isinstance(a, A.MoveToPick):
                    self.srv_ids.add(a.srv_id)
                if isinstance(a, A.MoveToObjectPose) and a.pattern is not None:
                    self.patterns.add(a.pattern["name"])
                actions.append(a)
                for v in impl.system_writes():
                    if variables.get(v) is not AVAILABLE_UPON_EXECUTION:
                        variables[v] = AVAILABLE_UPON_EXECUTION
                        self.planned_by[v] = node
                port = "next"
            elif impl.plan_choice:
                label = _label(node, self.top, seen)
                self.labels[label] = node
                options = {}
                for opt in impl.params.options:
                    branch = cur.fork()
                    try:
                        branch.take(opt)
                    except Unwired:
                        raise SkeletonError(None, "the path ends at an unwired port") from None
                    options[opt] = self.build(branch, copy_variables(variables), set(seen))
                actions.append(A.Select(label, options=options))
                return actions
            else:
                self.reads |= impl.reads() - self.written
                self.written |= impl.writes() | impl.system_writes()
                try:
                    port = sim_port(node, variables, lenient=True)
                except CannotSimulate as e:
                    raise self._unknown(node, e) from None
                except (NodeError, ExpressionError) as e:
                    raise self._bad_input(node, e) from None
            try:
                cur.take(port)
            except Unwired:
                raise SkeletonError(None, "the path ends at an unwired port") from None
        raise SkeletonError(cur.node, "the path through the plan-routine does not end (a loop?)")

    def _bad_input(self, node: BNode, e: Exception) -> SkeletonError:
        why = e.message if isinstance(e, NodeError | ExpressionError) else str(e)
        return SkeletonError(node, f"{node_words(node, self.top, self.program)}: {why}",
                             constraint="bad_input")

    def _unknown(self, node: BNode, e: CannotSimulate) -> SkeletonError:
        by = self.planned_by.get(e.variable)
        if by is not None:
            return SkeletonError(node, f"{node.impl.type} {node.source!r} reads {e.variable!r}, "
                                 f"which depends on what the planner chooses at "
                                 f"{by.impl.type} {by.source!r}; decide it with a PlannerSelect",
                                 constraint="undecidable_branch")
        return SkeletonError(node, f"{node.impl.type} {node.source!r} needs {e.variable!r}, "
                             "which is known only upon execution", variable=e.variable)


def prepare(program: BackendProgram, routine: str, variables: dict[str, Any],
            cell: Any) -> Prepared:
    """Build the planning problem of invoking ``routine`` with ``variables``.

    Raises :class:`SkeletonError` (with ``variable`` set when a value known only
    upon execution is needed).
    """
    r = program.routines[routine]
    w = _Walk(program, routine)
    walk_vars = copy_variables(variables)
    walk_vars.pop(PLAN_VAR, None)
    start = Cursor(program, r.entry)
    start.take("next")
    actions = w.build(start, walk_vars, set())
    try:
        state = plan_state(variables, cell, w.srv_ids, w.patterns)
    except CannotSimulate as e:
        raise SkeletonError(None, f"the plan needs {e.variable!r}, which is known only upon "
                            "execution", variable=e.variable) from None
    names = set(STATE_VARS) | {perception_var(s) for s in w.srv_ids} | w.reads
    names |= {pallet_var(p.name) for p in getattr(cell, "pallets", []) or []}
    names |= {pattern_var(n) for n in w.patterns}
    inputs = {n: copy.deepcopy(variables[n]) for n in sorted(names)
              if n in variables and variables[n] is not AVAILABLE_UPON_EXECUTION}
    base = copy_variables(variables)
    base.pop(PLAN_VAR, None)
    return Prepared(routine, actions, state, w.labels, inputs, base, r.plan_budget_s)


def failed(routine: str, invocation: int, inputs: dict[str, Any], node: BNode | None,
           constraint: str, message: str, planning_s: float = 0.0,
           counts: dict | None = None, options: list[dict[str, Any]] | None = None,
           collision: dict | None = None) -> Plan:
    """A failed :class:`Plan` (the invoking node leaves through PlanFailure)."""
    failure = {
        "node": node.source if node is not None else None,
        "routine": node.routine if node is not None else routine,
        "constraint": constraint, "message": message, "counts": dict(counts or {}),
        "options": list(options or [])}
    if collision is not None:
        failure["collision"] = collision
    return Plan(routine, invocation, False, planning_s, inputs, failure=failure)


Choices = tuple[tuple[str, str], ...]
"""``(PlannerSelect label, option)`` per PlannerSelect passed, in path order."""


def option_paths(actions: list[A.Action]) -> list[tuple[Choices, list[A.Action]]]:
    """Every path through the PlannerSelects of a skeleton, as a skeleton without them.

    Each path is the choices it makes and its actions (the actions before each Select,
    then the chosen option's). Empty when the skeleton has no PlannerSelect. Planned one
    by one, they tell why each option fails when the whole skeleton cannot be planned.
    """
    out: list[tuple[Choices, list[A.Action]]] = []

    def walk(acts: list[A.Action], head: list[A.Action], choices: Choices) -> None:
        if acts and isinstance(acts[-1], A.Select):
            sel = acts[-1]
            before = head + list(acts[:-1])
            for name, rest in sel.options.items():
                walk(rest, before, (*choices, (sel.label, name)))
        else:
            out.append((choices, head + list(acts)))

    walk(actions, [], ())
    return out if out and out[0][0] else []


def select_prefix(actions: list[A.Action]) -> set[str]:
    """Labels of the actions before the first PlannerSelect (all of them when there is none)."""
    out = set()
    for a in actions:
        if isinstance(a, A.Select):
            break
        out.add(a.label)
    return out


def _failure_words(prep: Prepared, f: Any, budget_s: float | None,
                   program: BackendProgram | None = None) -> tuple[BNode | None, str]:
    """The node a planner failure names and its message in the user's words: the node by
    its label (with its id), else its id."""
    node = prep.labels.get(f.label) if f is not None else None
    msg = f.message if f is not None else "the planner found no plan"
    if node is not None and f is not None:
        named = node_name(program, node)
        if named != repr(f.label):
            msg = msg.replace(repr(f.label), named)
    if f is not None and f.constraint == "time_budget" and budget_s is not None:
        why = ("its `plan_budget_s`" if prep.budget_s is not None
               else "the default; set its `plan_budget_s` to allow more")
        msg += f" (plan budget of plan-routine {prep.routine!r}: {budget_s:g} s, {why})"
    return node, msg


def _options_failed(program: BackendProgram, prep: Prepared, invocation: int,
                    result: PlanResult, budget_s: float | None,
                    options: list[tuple[Choices, PlanResult | None]]) -> Plan:
    """The failure of a plan none of whose PlannerSelect options can be planned: names the
    first PlannerSelect and lists every option's own reason."""
    entries, parts = [], []
    for choices, r in options:
        sel = prep.labels.get(choices[-1][0])
        path = [opt for _, opt in choices]
        shown = " → ".join(repr(o) for o in path)
        if r is None:
            node, constraint = None, "not_tried"
            msg = "not tried: the plan budget was spent on the options before it"
        else:
            node, msg = _failure_words(prep, r.failure, budget_s, program)
            constraint = r.failure.constraint if r.failure is not None else "unknown"
        entries.append({
            "select": sel.source if sel is not None else None, "option": path[-1],
            "path": path, "node": node.source if node is not None else None,
            "routine": node.routine if node is not None else prep.routine,
            "constraint": constraint, "message": msg})
        parts.append(f"option {shown}: {msg}")
    top = prep.labels.get(options[0][0][0][0])
    where = node_words(top, prep.routine, program) if top is not None else "PlannerSelect"
    total = len(option_paths(prep.actions))
    more = f" ({total - len(options)} more not tried)" if total > len(options) else ""
    msg = f"{where}: no option can be planned{more} — " + "; ".join(parts)
    planning_s = result.planning_s + sum(r.planning_s for _, r in options if r is not None)
    counts = result.failure.counts if result.failure is not None else None
    return failed(prep.routine, invocation, prep.inputs, top, "no_option", msg, planning_s,
                  counts, entries)


def finish(program: BackendProgram, prep: Prepared, invocation: int,
           result: PlanResult, budget_s: float | None = None,
           options: list[tuple[Choices, PlanResult | None]] | None = None) -> Plan:
    """The :class:`Plan` of a planner result: steps by node, path, exit, variables after.

    ``budget_s`` is the time budget the planner was given; a plan it stopped names it.
    ``options``: when the result is a failure, the result of planning each path through
    the PlannerSelects alone (:func:`option_paths`; None for a path not tried) — the
    failure then lists every option's reason.
    """
    if not result.ok:
        if options:
            return _options_failed(program, prep, invocation, result, budget_s, options)
        f = result.failure
        node, msg = _failure_words(prep, f, budget_s, program)
        return failed(prep.routine, invocation, prep.inputs, node,
                      f.constraint if f else "unknown", msg, result.planning_s,
                      f.counts if f else None, collision=f.collision if f else None)
    pairs = []
    for s in result.steps:
        bn = prep.labels.get(s.label)
        if bn is None:
            raise NodeError("E_INTERNAL", f"the planner returned a step for unknown label "
                            f"{s.label!r}")
        pairs.append((bn, s))
    plan = Plan(prep.routine, invocation, True, result.planning_s, prep.inputs, pairs=pairs,
                result=result)
    cursor = PlanCursor(plan)
    variables = prep.variables
    variables[PLAN_VAR] = cursor
    path, exit_name = follow(Cursor(program, program.routines[prep.routine].entry), variables)
    variables.pop(PLAN_VAR, None)
    plan.path, plan.exit, plan.vars_after = path, exit_name, variables
    return plan


class _Path:
    """Visitor of a plan follower: every node passed, in order."""

    __slots__ = ("nodes",)

    def __init__(self) -> None:
        self.nodes: list[BNode] = []

    def passing(self, node: BNode) -> None:
        self.nodes.append(node)

    def returned(self, invoker: BNode, port: str) -> None:
        pass


def follow(cur: Cursor, variables: dict[str, Any]) -> tuple[list[BNode], str]:
    """Walk a planned routine from where ``cur`` is, with ``simulate`` and the plan in
    ``PLAN_VAR``; ordinary routines it invokes are walked inline.

    Returns the nodes passed (up to and including the routine's exit) and the
    exit name (:data:`~interpreter.cursor.STOPPED` at a Stop node).
    """
    plan: PlanCursor = variables[PLAN_VAR]
    path = _Path()
    try:
        for _ in range(MAX_WALK):
            at = cur.settle(path)
            node = cur.node
            path.nodes.append(node)
            if at is At.END:
                return path.nodes, cur.end or ""
            if at is At.PLAN:
                raise NodeError("E_INTERNAL", "a planned routine invokes a plan-routine")
            if node.impl.plan_choice:
                cur.take(plan.choice(node.impl))
            else:
                cur.take(sim_port(node, variables, lenient=True))
    except Unwired:
        raise NodeError("E_INTERNAL", "the planned path ends at an unwired port") from None
    raise NodeError("E_INTERNAL", "the planned path does not end")


# -- execution -------------------------------------------------------------------------------


async def execute_step(ctx: NodeContext, impl: NodeType, step: StepPlan) -> None:
    """Execute one planned step: send its trajectory to the robot, then apply its state."""
    from interpreter.events import RobotProgress
    from interpreter.rpc import ServiceError

    traj = step.trajectory
    if traj is not None:
        wire = traj.to_wire()
        bus = ctx.bus

        def progress(p: dict) -> None:
            if bus.active and isinstance(p, dict):
                bus.emit(RobotProgress, routine=impl.routine, node=impl.node,
                         elapsed=float(p.get("t", 0.0)), fraction=float(p.get("fraction", 0.0)),
                         positions=list(p.get("positions") or []))

        scale = ctx.time_scale if ctx.time_scale > 0 else 0.0
        try:
            res = await ctx.call("robot", "execute_trajectory", wire,
                                 traj.duration * scale + 30.0, on_progress=progress)
        except ServiceError as e:
            if e.code == "incomplete":  # stopped short (robot.stop, a safety stop, shutdown)
                raise NodeError("E_ROBOT", e.message) from None
            raise NodeError("E_ROBOT", f"the robot did not execute the trajectory: {e.code}: "
                            f"{e.message}") from None
        planning = ctx.planning
        if planning is not None:
            planning.executed.append({"node": impl.node, "routine": impl.routine,
                                      "trajectory": wire})
        if isinstance(res, dict) and res.get("completed") is False:
            raise NodeError("E_ROBOT", "the robot stopped before the end of the trajectory")
    held, placed = ctx.vars.get("picked_objects"), ctx.vars.get("placed_objects")
    apply_state(ctx.set, ctx.vars, step.state_after)
    # counted as growth: both lists also shrink (a part dropped, a pallet cleared)
    ctx.picked_count += _growth(held, ctx.vars.get("picked_objects"))
    ctx.placed_count += _growth(placed, ctx.vars.get("placed_objects"))


def _growth(before: Any, after: Any) -> int:
    if isinstance(before, list) and isinstance(after, list) and len(after) > len(before):
        return len(after) - len(before)
    return 0
