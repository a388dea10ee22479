"""The compiler: frontend graph (program file) → backend graph, with every diagnostic.

:func:`compile_program` never raises on bad input: whatever it is given, it
answers with a :class:`CompileResult` holding all diagnostics of
docs/language.md §7 that apply (each naming routine, node and port) and, when there
is no error, the :class:`~interpreter.backend.BackendProgram`.

What the compiler consults about node types comes from the registry
(``entry_for``, ``allowed_in``, ``motion``, ``dynamic_ports``, ``loop_port``,
ports and their exception flags, ``reads``/``writes``), so adding a node
family needs no edit here. Sugar nodes are lowered to primitives through
:class:`Lowering`; a motion node in an ordinary routine becomes an implicit
one-node plan-routine.
"""

from __future__ import annotations

import builtins
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, Field, TypeAdapter, ValidationError

from interpreter.backend import BackendProgram, BNode, BRoutine
from interpreter.cursor import simulated_port
from interpreter.nodekit import Lowering, LoweringError, NodeType, Prim, Role
from interpreter.program import (
    FORMAT,
    Edge,
    Group,
    Node,
    Note,
    Program,
    ProgramError,
    read_program_json,
)
from interpreter.registry import Registry, default_registry
from interpreter.variables import AVAILABLE_UPON_EXECUTION as AUE
from interpreter.variables import HIDDEN_PREFIX, CannotSimulate, builtin_names


class Diagnostic(BaseModel):
    """One problem found by the compiler."""

    severity: Literal["error", "warning"] = Field(..., description="`error` or `warning`.")
    code: str = Field(..., description="Stable code, e.g. `E_UNWIRED_PORT` (docs/language.md §7).")
    routine: str | None = Field(None, description="Routine it is in, if any.")
    node: str | None = Field(None, description="Node id it is about, if any.")
    port: str | None = Field(None, description="Out-port it is about, if any.")
    message: str = Field(..., description="What is wrong, for people.")

    def __str__(self) -> str:
        where = "/".join(x for x in (self.routine, self.node) if x)
        if self.port:
            where += f".{self.port}"
        return f"{self.severity} {self.code}{' at ' + where if where else ''}: {self.message}"


@dataclass
class CompileResult:
    """Diagnostics, the frontend program and (if no error) the backend program."""

    diagnostics: list[Diagnostic]
    program: BackendProgram | None = None
    #: The JSON value compiled.
    source: Any = None

    @property
    def frontend(self) -> Program | None:
        """The validated frontend program (None when the file is not shaped like one)."""
        try:
            return Program.model_validate(self.source)
        except ValidationError:
            return None

    @property
    def ok(self) -> bool:
        """True when there is no error (warnings allowed)."""
        return not any(d.severity == "error" for d in self.diagnostics)

    @property
    def errors(self) -> list[Diagnostic]:
        """The errors."""
        return [d for d in self.diagnostics if d.severity == "error"]

    def to_json(self) -> dict[str, Any]:
        """``{"ok": bool, "diagnostics": [...]}`` as ``kilobot check --json`` prints it."""
        return {"ok": self.ok, "diagnostics": [d.model_dump() for d in self.diagnostics]}


# --------------------------------------------------------------------------- lowering


# --------------------------------------------------------------------------- frontend model


@dataclass
class _FNode:
    id: str
    type: str
    spec: Node
    index: int
    # `builtins.type`: the field `type` above shadows the builtin in this class body.
    cls: builtins.type[NodeType] | None = None
    impl: NodeType | None = None
    ports: list[str] | None = None
    exc: set[str] = field(default_factory=set)
    extra_entry: bool = False


@dataclass
class _FRoutine:
    name: str
    kind: str
    nodes: dict[str, _FNode] = field(default_factory=dict)
    edges: list[Edge] = field(default_factory=list)
    out: dict[str, dict[str, tuple[str, bool]]] = field(default_factory=dict)
    entry: str | None = None
    reachable: set[str] = field(default_factory=set)
    plan_budget_s: float | None = None

    def succ(self, nid: str) -> list[str]:
        return [d for d, _ in self.out.get(nid, {}).values()]

    def exits(self) -> list[str]:
        names: list[str] = []
        for n in self.nodes.values():
            if n.impl is not None and n.impl.role is Role.EXIT and n.impl.params.name not in names:
                names.append(n.impl.params.name)
        return names


_NODES = TypeAdapter(list[Node])
#: Node fields only the editor uses (docs/language.md §1).
_EDITOR_FIELDS = frozenset({"position", "label", "comment", "collapsed"})
_EDGES = TypeAdapter(list[Edge])
_DECOR: dict[str, TypeAdapter[Any]] = {"notes": TypeAdapter(list[Note]),
                                       "groups": TypeAdapter(list[Group])}
"""A routine's editor-only lists, checked only to warn about a malformed one."""


def _loc(err: dict[str, Any]) -> str:
    return ".".join(str(x) for x in err.get("loc", ())) or "(value)"


def _load_cell_cached(ref: str, workspace: Path | None = None) -> Any:
    """Load a cell, reusing the model while its file is unchanged (cells are not mutated)."""
    from planner.cell import resolve_sample

    path = resolve_sample(ref, "cells", workspace).resolve()
    return _load_cell_at(str(path), path.stat().st_mtime_ns)


@lru_cache(maxsize=32)
def _load_cell_at(path: str, mtime_ns: int) -> Any:
    from planner.cell import load_cell

    return load_cell(path)


class _Compiler:
    def __init__(self, registry: Registry, cell: Any, base_dir: Path | None,
                 workspace: Path | None = None):
        self.reg = registry
        self.cell = cell
        self.base_dir = base_dir
        self.workspace = workspace
        self.diags: list[Diagnostic] = []
        self.routines: dict[str, _FRoutine] = {}
        self.variables: dict[str, Any] = {}
        self.name = "untitled"
        self.cell_name = ""
        self.builtins: frozenset[str] = frozenset()
        self.services: set[str] | None = None

    def err(self, code: str, message: str, routine: str | None = None, node: str | None = None,
            port: str | None = None, severity: str = "error") -> None:
        self.diags.append(Diagnostic(severity=severity, code=code, routine=routine, node=node,
                                     port=port, message=message))

    def warn(self, code: str, message: str, routine: str | None = None, node: str | None = None,
             port: str | None = None) -> None:
        self.err(code, message, routine, node, port, severity="warning")

    # -- A: parse leniently ------------------------------------------------------------

    def parse(self, data: Any) -> bool:
        if not isinstance(data, dict):
            self.err("E_FORMAT", f"not a program: the file holds a JSON {type(data).__name__}, "
                     "not an object")
            return False
        fmt = data.get("format")
        if fmt is None:
            self.err("E_FORMAT", f"missing `format` (expected {FORMAT!r})")
            return False
        if fmt != FORMAT:
            self.err("E_FORMAT", f"unsupported format {fmt!r}; this version reads {FORMAT!r}")
            return False
        name = data.get("name", "untitled")
        if not isinstance(name, str):
            self.err("E_FORMAT", "`name` must be text")
        else:
            self.name = name
        cell = data.get("cell")
        if not isinstance(cell, str) or not cell:
            self.err("E_FORMAT", "`cell` must name a cell (text)")
        else:
            self.cell_name = cell
        variables = data.get("variables", {})
        if not isinstance(variables, dict):
            self.err("E_FORMAT", "`variables` must be an object of name → initial value")
        else:
            for k in variables:
                if not k or not (k[0].isalpha()) or not all(c.isalnum() or c == "_" for c in k):
                    self.err("E_FORMAT", f"variable name {k!r}: use letters, digits and `_`, "
                             "starting with a letter")
            self.variables = variables
        routines = data.get("routines")
        if not isinstance(routines, list):
            self.err("E_FORMAT", "`routines` must be a list of routines")
            return True
        for i, r in enumerate(routines):
            self.parse_routine(i, r)
        return True

    def parse_routine(self, i: int, r: Any) -> None:
        if not isinstance(r, dict):
            self.err("E_FORMAT", f"routines[{i}] is not an object")
            return
        name = r.get("name")
        if not isinstance(name, str) or not name:
            self.err("E_FORMAT", f"routines[{i}] has no `name`")
            return
        kind = r.get("kind", "routine")
        if kind not in ("routine", "plan"):
            self.err("E_FORMAT", f"kind must be `routine` or `plan`, not {kind!r}", name)
            kind = "routine"
        if name in self.routines:
            self.err("E_DUPLICATE_ROUTINE", f"a second routine is called {name!r}", name)
            return
        fr = _FRoutine(name, kind)
        self.routines[name] = fr
        if "plan_budget_s" in r:
            fr.plan_budget_s = self.parse_budget(r["plan_budget_s"], kind, name)
        for key, adapter in _DECOR.items():
            if r.get(key) is not None:
                try:
                    adapter.validate_python(r[key])
                except ValidationError as e:
                    er = e.errors()[0]
                    self.warn("W_EDITOR_FIELD", f"{key}: {_loc(er)}: {er['msg']} (editor-only; "
                              "ignored)", name)
        nodes = r.get("nodes", [])
        edges = r.get("edges", [])
        if not isinstance(nodes, list):
            self.err("E_FORMAT", "`nodes` must be a list", name)
            nodes = []
        if not isinstance(edges, list):
            self.err("E_FORMAT", "`edges` must be a list", name)
            edges = []
        try:
            specs: list[Node | None] = _NODES.validate_python(nodes)
        except ValidationError:
            specs = [None] * len(nodes)
        for j, n in enumerate(nodes):
            spec = specs[j]
            if spec is None:
                nid = n.get("id") if isinstance(n, dict) and isinstance(n.get("id"), str) else None
                try:
                    spec = Node.model_validate(n)
                except ValidationError as e:
                    bad = {er["loc"][0] for er in e.errors() if er["loc"]}
                    if not (bad and bad <= _EDITOR_FIELDS):
                        for er in e.errors():
                            self.err("E_FORMAT", f"nodes[{j}]: {_loc(er)}: {er['msg']}", name,
                                     nid)
                        continue
                    # editor-only fields never change behaviour: a malformed one is ignored
                    spec = Node.model_validate({k: v for k, v in n.items() if k not in bad})
                    for er in e.errors():
                        self.warn("W_EDITOR_FIELD", f"nodes[{j}]: {_loc(er)}: {er['msg']} "
                                  "(editor-only; ignored)", name, nid)
            if spec.id in fr.nodes:
                self.err("E_DUPLICATE_NODE_ID", f"node id {spec.id!r} is used twice", name,
                         spec.id)
                continue
            fr.nodes[spec.id] = _FNode(spec.id, spec.type, spec, j)
        try:
            fr.edges = _EDGES.validate_python(edges)
            return
        except ValidationError:
            pass
        for j, e in enumerate(edges):
            try:
                fr.edges.append(Edge.model_validate(e))
            except ValidationError as ex:
                src = e.get("from") if isinstance(e, dict) and isinstance(e.get("from"), str) \
                    else None
                for er in ex.errors():
                    self.err("E_FORMAT", f"edges[{j}]: {_loc(er)}: {er['msg']}", name, src)

    def parse_budget(self, value: Any, kind: str, routine: str) -> float | None:
        """A routine's ``plan_budget_s``: a number of seconds, plan-routines only."""
        from interpreter.program import MAX_PLAN_BUDGET_S

        if value is None:
            return None
        if kind != "plan":
            self.err("E_FORMAT", "`plan_budget_s` is for plan-routines (`kind: plan`); an "
                     "ordinary routine is not planned as a whole", routine)
            return None
        if isinstance(value, bool) or not isinstance(value, int | float) or not (
                0 < value <= MAX_PLAN_BUDGET_S):
            self.err("E_FORMAT", f"`plan_budget_s` must be a number of seconds above 0 and at "
                     f"most {MAX_PLAN_BUDGET_S:g} (got {value!r})", routine)
            return None
        return float(value)

    # -- cell ------------------------------------------------------------------------------

    def load_cell(self) -> None:
        if self.cell is None and self.cell_name:
            from planner.cell import CellError

            ref = self.cell_name
            if self.base_dir is not None and ("/" in ref or ref.endswith((".yaml", ".json"))):
                cand = self.base_dir / ref
                if cand.exists():
                    ref = str(cand)
            try:
                self.cell = _load_cell_cached(ref, self.workspace)
            except (CellError, OSError, ValueError) as e:
                self.err("E_UNKNOWN_CELL", f"cannot load cell {self.cell_name!r}: {e}")
        self.builtins = builtin_names(self.cell)
        if self.cell is not None:
            self.services = {"robot", self.cell.camera.id, *(d.id for d in self.cell.devices)}

    # -- C: nodes --------------------------------------------------------------------------

    def check_nodes(self) -> None:
        if self.routines and "main" not in self.routines:
            self.err("E_NO_MAIN", "no routine is called `main` (runs start there)")
        elif not self.routines:
            self.err("E_NO_MAIN", "the program has no routines; it needs one called `main`")
        for k in self.variables:
            if k in self.builtins:
                self.err("E_READONLY_VARIABLE", f"{k!r} is a built-in variable; it cannot be "
                         "declared in `variables`")
        for r in self.routines.values():
            entries = []
            for n in r.nodes.values():
                cls = self.reg.get(n.type)
                if cls is None:
                    self.err("E_UNKNOWN_NODE_TYPE", f"unknown node type {n.type!r}", r.name, n.id)
                    continue
                n.cls = cls
                if cls.entry_for is not None:
                    entries.append(n)
                    if cls.entry_for != r.kind:
                        want = "PlanRoutineEntry" if r.kind == "plan" else "RoutineEntry"
                        self.err("E_WRONG_ENTRY", f"{cls.type} in a {r.kind}-routine; use {want}"
                                 if r.kind == "plan" else
                                 f"{cls.type} in an ordinary routine; use {want} or set "
                                 "`kind: plan`", r.name, n.id)
                if cls.allowed_in == "plan" and r.kind != "plan" and not cls.motion:
                    self.err("E_NODE_NOT_ALLOWED", f"{cls.type} is allowed only inside "
                             "plan-routines", r.name, n.id)
                elif cls.allowed_in == "routine" and r.kind == "plan":
                    self.err("E_NODE_NOT_ALLOWED", f"{cls.type} is not allowed inside "
                             "plan-routines", r.name, n.id)
                try:
                    params = cls.Params.model_validate(n.spec.params)
                except ValidationError as e:
                    for er in e.errors():
                        self.err("E_BAD_PARAM", f"{cls.type} parameter {_loc(er)}: {er['msg']}",
                                 r.name, n.id)
                    continue
                impl = cls(params, node=n.id, routine=r.name)
                problems = impl.prepare(self.reg)
                for code, param, msg in problems:
                    self.err(code, f"{cls.type} parameter {param}: {msg}", r.name, n.id)
                if problems:
                    continue
                n.impl = impl
            if not entries:
                want = "PlanRoutineEntry" if r.kind == "plan" else "RoutineEntry"
                self.err("E_NO_ENTRY", f"routine {r.name!r} has no {want}", r.name)
            else:
                r.entry = entries[0].id
                for extra in entries[1:]:
                    extra.extra_entry = True
                    self.err("E_MULTIPLE_ENTRIES", f"second entry node (the first is "
                             f"{entries[0].id!r})", r.name, extra.id)

    # -- D: ports and edges -------------------------------------------------------------

    def check_edges(self) -> None:
        for r in self.routines.values():
            for n in r.nodes.values():
                if n.impl is None:
                    continue
                cls = n.cls
                n.exc = {p.name for p in cls.ports if p.exception}
                if cls.dynamic_ports == "routine_exits":
                    callee = self.routines.get(n.impl.params.routine)
                    if callee is None:
                        self.err("E_UNKNOWN_ROUTINE", f"no routine called "
                                 f"{n.impl.params.routine!r}", r.name, n.id)
                        continue
                    n.ports = callee.exits()
                    if callee.kind == "plan":
                        n.ports.append("PlanFailure")
                        n.exc.add("PlanFailure")
                else:
                    n.ports = n.impl.port_names()
                    if cls.motion and r.kind == "routine":
                        # a lone motion node is an implicit plan-routine: it leaves through
                        # PlanFailure when it cannot be planned (docs/language.md §4)
                        n.ports.append("PlanFailure")
                        n.exc.add("PlanFailure")
            for e in r.edges:
                src, dst = r.nodes.get(e.from_), r.nodes.get(e.to)
                if src is None:
                    self.err("E_DANGLING_EDGE", f"edge from unknown node {e.from_!r}", r.name,
                             e.from_, e.port)
                    continue
                if dst is None:
                    self.err("E_DANGLING_EDGE", f"edge to unknown node {e.to!r}", r.name,
                             e.from_, e.port)
                    continue
                if src.ports is not None and e.port not in src.ports:
                    have = ", ".join(src.ports) or "none"
                    self.err("E_UNKNOWN_PORT", f"{src.type} has no port {e.port!r} (ports: "
                             f"{have})", r.name, e.from_, e.port)
                    continue
                if dst.cls is not None and dst.cls.entry_for is not None:
                    self.err("E_NO_IN_PORT", f"{dst.type} {dst.id!r} has no in-port; nothing "
                             "can lead into an entry", r.name, e.from_, e.port)
                    continue
                outs = r.out.setdefault(e.from_, {})
                if e.port in outs:
                    self.err("E_PORT_TWICE", f"a second edge leaves port {e.port!r}", r.name,
                             e.from_, e.port)
                    continue
                outs[e.port] = (e.to, e.exception)
            for n in r.nodes.values():
                if n.ports is None:
                    continue
                for p in n.ports:
                    if p not in r.out.get(n.id, {}) and p not in n.exc:
                        self.err("E_UNWIRED_PORT", f"port {p!r} of {n.type} is not wired",
                                 r.name, n.id, p)

    # -- E: reachability -------------------------------------------------------------------

    def check_reachability(self) -> None:
        for r in self.routines.values():
            if r.entry is None:
                continue
            seen = {r.entry}
            stack = [r.entry]
            while stack:
                for s in r.succ(stack.pop()):
                    if s not in seen:
                        seen.add(s)
                        stack.append(s)
            r.reachable = seen
            for n in r.nodes.values():
                if n.id not in seen and not n.extra_entry:
                    self.warn("W_UNREACHABLE_NODE", "no path from the entry leads here", r.name,
                              n.id)

    # -- F: invocations --------------------------------------------------------------------

    def invokes(self, r: _FRoutine) -> list[tuple[str, str]]:
        out = []
        for n in r.nodes.values():
            if n.impl is not None and n.cls.dynamic_ports == "routine_exits" \
                    and n.impl.params.routine in self.routines:
                out.append((n.id, n.impl.params.routine))
        return out

    def check_recursion(self) -> None:
        color: dict[str, int] = {}
        path: list[str] = []

        def visit(name: str) -> None:
            color[name] = 1
            path.append(name)
            for nid, callee in self.invokes(self.routines[name]):
                if color.get(callee) == 1:
                    cyc = path[path.index(callee):] + [callee]
                    self.err("E_RECURSION", "recursive invocation: " + " → ".join(cyc), name, nid)
                elif color.get(callee) is None:
                    visit(callee)
            path.pop()
            color[name] = 2

        for name in self.routines:
            if name not in color:
                visit(name)

    # -- G: plan-routine rules -----------------------------------------------------------

    def _cycle_node(self, r: _FRoutine) -> str | None:
        """A node on a cycle of ``r``'s own graph (the target of a back edge), or None."""
        color: dict[str, int] = {}
        for start in r.nodes:
            if start in color:
                continue
            stack = [(start, iter(r.succ(start)))]
            color[start] = 1
            while stack:
                nid, it = stack[-1]
                nxt = next(it, None)
                if nxt is None:
                    color[nid] = 2
                    stack.pop()
                elif color.get(nxt) == 1:
                    return nxt
                elif nxt not in color:
                    color[nxt] = 1
                    stack.append((nxt, iter(r.succ(nxt))))
        return None

    def _loops_in(self, name: str, seen: set[str]) -> str | None:
        """Where routine ``name`` or an ordinary routine it invokes has a loop (text), or None."""
        if name in seen:
            return None
        seen.add(name)
        r = self.routines[name]
        c = self._cycle_node(r)
        if c is not None:
            return f"{name}/{c}"
        for _, callee in self.invokes(r):
            if self.routines[callee].kind == "routine":
                w = self._loops_in(callee, seen)
                if w:
                    return w
        return None

    def _motion_in(self, name: str, seen: set[str]) -> str | None:
        if name in seen:
            return None
        seen.add(name)
        r = self.routines[name]
        for n in r.nodes.values():
            if n.cls is not None and n.cls.motion:
                return f"{name}/{n.id}"
        for _, callee in self.invokes(r):
            w = self._motion_in(callee, seen)
            if w:
                return w
        return None

    def check_plan_routines(self) -> None:
        for p in self.routines.values():
            if p.kind != "plan":
                continue
            for nid, n in p.nodes.items():
                if n.impl is not None and n.impl.role is Role.EXIT and n.impl.params.name == "PlanFailure":
                    self.err("E_BAD_PARAM", "RoutineExit parameter name: `PlanFailure` is the "
                             "port an invocation of a plan-routine leaves through when no plan "
                             "is found; give this exit another name", p.name, nid)
            c = self._cycle_node(p)
            if c is not None:
                self.err("E_LOOP_IN_PLAN_ROUTINE", "plan-routines contain no loop; a path "
                         "returns to this node", p.name, c)
            # nested plan-routines and loops in inlined ordinary routines
            stack = [(p.name, nid, callee) for nid, callee in self.invokes(p)]
            visited: set[str] = set()
            while stack:
                where, nid, callee = stack.pop()
                cr = self.routines[callee]
                if cr.kind == "plan":
                    self.err("E_PLAN_IN_PLAN_ROUTINE", f"plan-routine {p.name!r} cannot invoke "
                             f"plan-routine {callee!r}", where, nid)
                    continue
                if callee in visited:
                    continue
                visited.add(callee)
                loop = self._loops_in(callee, set())
                if loop:
                    self.err("E_LOOP_IN_PLAN_ROUTINE", f"routine {callee!r}, inlined into "
                             f"plan-routine {p.name!r}, has a loop (at {loop})", where, nid)
                stack += [(callee, n2, c2) for n2, c2 in self.invokes(cr)]
            # exception edges must reach an exit without passing a motion node
            for nid, outs in p.out.items():
                src = p.nodes[nid]
                for port, (dst, flagged) in outs.items():
                    if not (flagged or port in src.exc):
                        continue
                    hit = self._motion_after(p, dst)
                    if hit:
                        self.err("E_EXCEPTION_PATH", f"exception edge reaches motion node "
                                 f"{hit}; it must lead to a RoutineExit without motion, so the "
                                 "caller decides the recovery", p.name, nid, port)
                        continue
                    stop = self._stop_after(p, dst)
                    if stop:
                        self.err("E_EXCEPTION_PATH", f"exception edge reaches {stop}, which "
                                 "ends the run; it must lead to a RoutineExit, so the caller "
                                 "decides the recovery", p.name, nid, port)

    # -- G2: branches the planner must decide --------------------------------------------

    @staticmethod
    def _what(n: _FNode) -> str:
        """A node as the user knows it: type, id and label."""
        label = n.spec.label
        return f"{n.type} {n.id!r}" + (f" (“{label}”)" if label and label != n.id else "")

    @staticmethod
    def _normal_ports(r: _FRoutine, n: _FNode) -> list[str]:
        """The out-ports a planning walk may take at ``n`` (no exception port or edge)."""
        outs = r.out.get(n.id, {})
        return [p for p in (n.ports or []) if p not in n.exc and not outs.get(p, ("", False))[1]]

    def _normal_order(self, r: _FRoutine) -> list[str] | None:
        """The nodes a planning walk can reach (no exception edges), in topological order;
        None when they form a loop (reported as E_LOOP_IN_PLAN_ROUTINE)."""
        if r.entry is None:
            return None
        succ: dict[str, list[str]] = {}
        seen = {r.entry}
        stack = [r.entry]
        while stack:
            nid = stack.pop()
            outs = r.out.get(nid, {})
            succ[nid] = [outs[p][0] for p in self._normal_ports(r, r.nodes[nid]) if p in outs]
            for s2 in succ[nid]:
                if s2 not in seen:
                    seen.add(s2)
                    stack.append(s2)
        indeg = dict.fromkeys(seen, 0)
        for nid in seen:
            for s2 in succ[nid]:
                indeg[s2] += 1
        order, ready = [], [r.entry] if indeg[r.entry] == 0 else []
        while ready:
            nid = ready.pop()
            order.append(nid)
            for s2 in succ[nid]:
                indeg[s2] -= 1
                if indeg[s2] == 0:
                    ready.append(s2)
        return order if len(order) == len(seen) else None

    def _sim_node(self, r: _FRoutine, n: _FNode, state: dict[str, str]
                  ) -> tuple[dict[str, str], str | None, str | None]:
        """What a planning walk does at plain node ``n`` when the variables of ``state`` are
        known only upon execution (variable → the node that makes it so).

        Takes the port :func:`interpreter.cursor.simulated_port` takes, on the node's
        primitives. Returns the state after the node, and when the walk cannot decide
        which port the node leaves by: the variable it needed (None if it is internal
        to the node) and why.
        """
        impl = n.impl
        writes = impl.writes() | impl.system_writes()
        killed = {k: v for k, v in state.items() if k not in writes}
        b = Lowering(self.reg, r.name, n.id)
        if impl.sugar:
            try:
                impl.lower(b)
            except Exception:  # noqa: BLE001 - reported when building; nothing known here
                return killed, None, None
        else:
            prim = Prim(impl, "")
            prim.links = {p: p for p in n.ports or []}
            b.prims.append(prim)
            b.entry = prim
        outs = r.out.get(n.id, {})
        variables: dict[str, Any] = dict.fromkeys(state, AUE)
        origin = dict(state)  # what makes each unknown variable unknown
        prim = b.entry
        for _ in range(len(b.prims) + 1):
            if prim is None:
                break
            ports = prim.impl.port_names()
            exc = {p.name for p in prim.impl.ports if p.exception}
            for port in ports:
                target = prim.links.get(port)
                if target is None:
                    exc.add(port)
                elif isinstance(target, str):
                    edge = outs.get(target)
                    if edge is None or edge[1] or target in n.exc:
                        exc.add(port)
            try:
                port, unknown = simulated_port(prim.impl, ports, exc, variables, lenient=True)
            except CannotSimulate as e:
                v = e.variable
                if v in state and not v.startswith(HIDDEN_PREFIX):
                    return killed, v, state[v]
                return killed, None, None
            except Exception:  # noqa: BLE001 - values the compiler does not know: no verdict
                return killed, "", None
            if unknown is not None:
                src = origin.get(unknown.variable, self._what(n))
                for v in prim.impl.writes() | prim.impl.system_writes():
                    origin[v] = src
            for k, v in variables.items():
                if v is AUE:
                    origin.setdefault(k, self._what(n))
            target = prim.links.get(port)
            prim = target if isinstance(target, Prim) else None
        after = {k: origin.get(k, self._what(n)) for k, v in variables.items() if v is AUE}
        return after, "", None

    def _plan_flow(self, p: _FRoutine, r: _FRoutine, entry_state: dict[str, str],
                   depth: int, found: dict[tuple[str, str], Diagnostic]
                   ) -> dict[str, dict[str, str]] | None:
        """Walk routine ``r`` (``p`` itself, or an ordinary routine inlined into it) as the
        planner does, with the variables known only upon execution *on every path* (must
        analysis): a branch that reads one of them cannot be decided. Returns the state at
        each exit name, None when it cannot tell (a loop, too deep)."""
        order = self._normal_order(r) if depth < 16 else None
        if order is None:
            return None
        ins: dict[str, dict[str, str]] = {r.entry: entry_state}
        exits: dict[str, dict[str, str]] = {}
        via = "" if r is p else f" (routine {r.name!r} is inlined into it)"

        def meet(nid: str, st: dict[str, str]) -> None:
            old = ins.get(nid)
            ins[nid] = dict(st) if old is None else {k: v for k, v in old.items() if k in st}

        for nid in order:
            n = r.nodes[nid]
            st = ins.get(nid, {})
            outs = r.out.get(nid, {})
            normal = [q for q in self._normal_ports(r, n) if q in outs]
            if n.impl is None:
                for q in normal:
                    meet(outs[q][0], st)
                continue
            if n.cls.motion:
                after = dict(st)
                for v in n.impl.system_writes():
                    after.setdefault(v, f"motion:{self._what(n)}")
                for q in normal:
                    meet(outs[q][0], after)
                continue
            if n.impl.role is Role.EXIT:
                name = n.impl.params.name
                old = exits.get(name)
                exits[name] = dict(st) if old is None else {
                    k: v for k, v in old.items() if k in st}
                continue
            if n.impl.role is Role.STOP:
                continue
            if n.impl.role is Role.INVOKE:
                callee = self.routines.get(n.impl.params.routine)
                res = None
                if callee is not None and callee.kind == "routine":
                    res = self._plan_flow(p, callee, st, depth + 1, found)
                for q in normal:
                    meet(outs[q][0], res.get(q, {}) if res is not None else {})
                continue
            if n.cls.plan_choice:  # the planner's own choice
                for q in normal:
                    meet(outs[q][0], st)
                continue
            after, var, src = self._sim_node(r, n, st)
            if var is None:
                ports = ", ".join(f"`{q}`" for q in self._normal_ports(r, n))
                found.setdefault((r.name, nid), Diagnostic(
                    severity="error", code="E_NODE_NOT_ALLOWED", routine=r.name, node=nid,
                    message=f"{self._what(n)} cannot be inside plan-routine {p.name!r}{via}: "
                    f"which port it leaves by ({ports}) is known only when it runs, and the "
                    "planner plans the whole routine before any of it runs. Put it before the "
                    f"RoutineInvoke of {p.name!r} (in an ordinary routine) and branch there, "
                    "or let the planner choose with a PlannerSelect"))
            elif var and src is not None:
                if src.startswith("motion:"):
                    why = (f"which depends on what the planner chooses at {src[7:]}; decide "
                           "it with a PlannerSelect, or branch after the plan-routine")
                else:
                    why = (f"which depends on the answer of {src}, known only when it runs "
                           "(services are not called while planning); branch on it after the "
                           "plan-routine, or let the planner choose with a PlannerSelect")
                found.setdefault((r.name, nid), Diagnostic(
                    severity="error", code="E_UNDECIDABLE_BRANCH", routine=r.name, node=nid,
                    message=f"{self._what(n)} in plan-routine {p.name!r}{via} reads "
                    f"{var!r}, {why}"))
            for q in normal:
                meet(outs[q][0], after)
        return exits

    def check_plan_branches(self) -> None:
        """Refuse branches inside plan-routines that the planner cannot decide (docs/language.md
        §5: only data flow over variables known at planning time, and PlannerSelect)."""
        if any(d.code == "E_RECURSION" for d in self.diags):
            return
        found: dict[tuple[str, str], Diagnostic] = {}
        for p in self.routines.values():
            if p.kind == "plan" and p.entry is not None:
                self._plan_flow(p, p, {}, 0, found)
        self.diags += found.values()

    # -- G3: routines that look like forgotten plan-routines ------------------------------

    def check_plan_suggestions(self) -> None:
        inlined: set[str] = set()  # ordinary routines planned as part of a plan-routine
        stack = [c for r in self.routines.values() if r.kind == "plan"
                 for _, c in self.invokes(r)]
        while stack:
            name = stack.pop()
            if name in inlined or self.routines[name].kind != "routine":
                continue
            inlined.add(name)
            stack += [c for _, c in self.invokes(self.routines[name])]
        invoked = {c for r in self.routines.values() for _, c in self.invokes(r)}
        for r in self.routines.values():
            if r.kind != "routine" or r.name not in invoked or r.name in inlined:
                continue
            work = [n for n in r.nodes.values() if n.cls is not None
                    and n.cls.entry_for is None and n.cls.role not in (Role.EXIT, Role.STOP)]
            motion = [n for n in work if n.cls.motion]
            if len(motion) < 2 or 2 * len(motion) < len(work):
                continue
            if self._loops_in(r.name, set()) or any(
                    self.routines[c].kind == "plan" for _, c in self.invokes(r)):
                continue  # it could not be a plan-routine as it is
            names = ", ".join(f"{n.id!r}" for n in motion[:4]) + (
                ", …" if len(motion) > 4 else "")
            self.warn("W_PLAN_ROUTINE_SUGGESTED", f"routine {r.name!r} is mostly motion nodes "
                      f"({len(motion)} of {len(work)}: {names}), yet it is an ordinary "
                      "routine: each motion node is planned alone, when the robot gets there, "
                      "so the planner cannot choose e.g. a grasp that suits the place that "
                      "follows, and a later one can fail after the earlier ones moved. If they "
                      "belong together, make it a plan-routine: set `kind: plan` and start it "
                      "with a PlanRoutineEntry", r.name)

    @staticmethod
    def _stop_after(r: _FRoutine, start: str) -> str | None:
        seen = {start}
        stack = [start]
        while stack:
            nid = stack.pop()
            n = r.nodes[nid]
            if n.cls is not None and n.cls.role is Role.STOP:
                return f"{n.type} {nid!r}"
            for s in r.succ(nid):
                if s not in seen:
                    seen.add(s)
                    stack.append(s)
        return None

    def _motion_after(self, r: _FRoutine, start: str) -> str | None:
        seen = {start}
        stack = [start]
        while stack:
            nid = stack.pop()
            n = r.nodes[nid]
            if n.cls is not None and n.cls.motion:
                return nid
            if n.impl is not None and n.cls.dynamic_ports == "routine_exits" \
                    and n.impl.params.routine in self.routines:
                w = self._motion_in(n.impl.params.routine, set())
                if w:
                    return f"{nid} (via {w})"
            for s in r.succ(nid):
                if s not in seen:
                    seen.add(s)
                    stack.append(s)
        return None

    # -- H: variables and services --------------------------------------------------------

    def check_variables(self) -> None:
        for r in self.routines.values():
            for n in r.nodes.values():
                if n.impl is None:
                    continue
                for v in sorted(n.impl.writes() & self.builtins):
                    self.err("E_READONLY_VARIABLE", f"{v!r} is a built-in variable; user code "
                             "may read it but not assign it", r.name, n.id)
                for v in sorted(n.impl.writes()):
                    if v.startswith("_"):
                        self.err("E_BAD_PARAM", f"variable name {v!r}: names starting with '_' "
                                 "are reserved", r.name, n.id)
                if self.cell is not None:
                    for code, param, msg in n.impl.check_cell(self.cell):
                        self.err(code, f"{n.type} parameter {param}: {msg}", r.name, n.id)
                if self.services is not None:
                    for s in sorted(n.impl.services() - self.services):
                        self.err("E_UNKNOWN_SERVICE", f"no service {s!r} in cell "
                                 f"{self.cell_name!r} (services: "
                                 f"{', '.join(sorted(self.services))})", r.name, n.id)
        self.read_before_write()

    def _writes(self, n: _FNode) -> set[str]:
        return n.impl.writes() | n.impl.system_writes() if n.impl is not None else set()

    def read_before_write(self) -> None:
        # Transitive writes of every routine.
        all_w: dict[str, set[str]] = {name: set() for name in self.routines}
        for _ in range(len(self.routines) + 1):
            changed = False
            for name, r in self.routines.items():
                w = set(all_w[name])
                for n in r.nodes.values():
                    w |= self._writes(n)
                for _, callee in self.invokes(r):
                    w |= all_w[callee]
                if w != all_w[name]:
                    all_w[name] = w
                    changed = True
            if not changed:
                break
        entry_in: dict[str, set[str]] = {name: set() for name in self.routines}
        ins: dict[str, dict[str, set[str]]] = {}
        for _ in range(len(self.routines) + 2):
            changed = False
            for name, r in self.routines.items():
                if r.entry is None:
                    continue
                rin = {nid: set() for nid in r.nodes}
                rin[r.entry] = set(entry_in[name])
                work = [r.entry]
                queued = {r.entry}
                visited: set[str] = set()
                while work:
                    nid = work.pop()
                    queued.discard(nid)
                    visited.add(nid)
                    n = r.nodes[nid]
                    out = rin[nid] | self._writes(n)
                    if n.impl is not None and n.cls.dynamic_ports == "routine_exits" \
                            and n.impl.params.routine in self.routines:
                        out |= all_w[n.impl.params.routine]
                    for s in r.succ(nid):
                        if not out <= rin[s] or s not in visited:
                            rin[s] |= out
                            if s not in queued:
                                queued.add(s)
                                work.append(s)
                ins[name] = rin
                for nid, callee in self.invokes(r):
                    if not rin[nid] <= entry_in[callee]:
                        entry_in[callee] |= rin[nid]
                        changed = True
            if not changed:
                break
        known = set(self.variables) | self.builtins
        for name, r in self.routines.items():
            rin = ins.get(name)
            if rin is None:
                continue
            for nid in r.reachable:
                n = r.nodes[nid]
                if n.impl is None:
                    continue
                for v in sorted(n.impl.reads() - known - rin[nid]):
                    if v.startswith(HIDDEN_PREFIX):
                        continue
                    self.warn("W_READ_BEFORE_WRITE", f"variable {v!r} is read here but not "
                              "listed in `variables` nor written on any path before", name, nid)

    # -- J: lowering -----------------------------------------------------------------------

    def build(self) -> BackendProgram:
        routines: dict[str, BRoutine] = {}
        for r in self.routines.values():
            routines[r.name] = self.lower_routine(r, routines)
        return BackendProgram(name=self.name, cell_name=self.cell_name, cell=self.cell,
                              variables=dict(self.variables), routines=routines,
                              builtins=self.builtins)

    def _loop_body(self, r: _FRoutine, n: _FNode) -> set[str]:
        start = r.out.get(n.id, {}).get(n.cls.loop_port)
        if start is None:
            return set()
        seen: set[str] = set()
        stack = [start[0]]
        while stack:
            nid = stack.pop()
            if nid == n.id or nid in seen:
                continue
            seen.add(nid)
            stack += r.succ(nid)
        return seen

    def lower_routine(self, r: _FRoutine, routines: dict[str, BRoutine]) -> BRoutine:
        invoke_type = self.reg.by_role(Role.INVOKE)
        lowered: dict[str, Lowering] = {}
        for n in r.nodes.values():
            b = Lowering(self.reg, r.name, n.id)
            impl = n.impl
            if impl.sugar:
                impl.lower(b)
            elif impl.motion and r.kind == "routine":
                # A lone motion node: an implicit one-node plan-routine around it.
                sub = f"{r.name}/{n.id}"
                ports = [p for p in n.ports if p not in n.exc]
                routines[sub] = self._implicit(r.name, n, sub, ports)
                inv = b.add(invoke_type, {"routine": sub})
                for p in ports:
                    inv.links[p] = p
                inv.links["PlanFailure"] = "PlanFailure"
            else:
                prim = Prim(impl, "")
                b.prims.append(prim)
                b.entry = prim
                for p in n.ports:
                    prim.links[p] = p
            lowered[n.id] = b
        bnodes: dict[int, BNode] = {}
        nodes: list[BNode] = []
        for n in r.nodes.values():
            b = lowered[n.id]
            for prim in b.prims:
                bid = n.id if prim is b.entry else f"{n.id}/{prim.suffix or 'p'}"
                bn = BNode(bid, n.id, r.name, prim.impl)
                bn.first = prim is b.entry or prim is b.back_entry
                bn.index = len(nodes)
                bnodes[id(prim)] = bn
                nodes.append(bn)
        for n in r.nodes.values():
            b = lowered[n.id]
            outs = r.out.get(n.id, {})
            for prim in b.prims:
                bn = bnodes[id(prim)]
                exc = {p.name for p in prim.impl.ports if p.exception}
                if prim.impl.dynamic_ports == "routine_exits":
                    callee = routines.get(prim.impl.params.routine) or \
                        self.routines.get(prim.impl.params.routine)
                    if callee is not None and callee.kind == "plan":
                        exc.add("PlanFailure")
                last = set()
                for port in self._prim_ports(prim, routines):
                    target = prim.links.get(port)
                    if isinstance(target, Prim):
                        bn.next[port] = bnodes[id(target)]
                        continue
                    if target is None:
                        bn.next[port] = None
                        exc.add(port)
                        bn.report[port] = port
                        continue
                    bn.report[port] = target
                    last.add(port)
                    edge = outs.get(target)
                    if target in n.exc or (edge is not None and edge[1]):
                        exc.add(port)
                    if edge is None:
                        bn.next[port] = None
                        exc.add(port)
                        continue
                    dst = r.nodes[edge[0]]
                    db = lowered[dst.id]
                    entry = db.entry
                    if db.back_entry is not None and n.id in self._loop_body(r, dst):
                        entry = db.back_entry
                    bn.next[port] = bnodes[id(entry)]
                bn.exception_ports = frozenset(exc)
                bn.last_ports = frozenset(last)
        entry = bnodes[id(lowered[r.entry].entry)]
        return BRoutine(r.name, r.kind, nodes, entry, r.exits(), plan_budget_s=r.plan_budget_s)

    def _prim_ports(self, prim: Prim, routines: dict[str, BRoutine]) -> list[str]:
        impl = prim.impl
        if impl.dynamic_ports == "routine_exits":
            name = impl.params.routine
            if name in routines:
                callee = routines[name]
                return callee.exits + (["PlanFailure"] if callee.kind == "plan" else [])
            fr = self.routines[name]
            return fr.exits() + (["PlanFailure"] if fr.kind == "plan" else [])
        return impl.port_names()

    def _implicit(self, routine: str, n: _FNode, name: str, ports: list[str]) -> BRoutine:
        entry_type, exit_type = self.reg.entry("plan"), self.reg.by_role(Role.EXIT)
        entry = BNode(f"{n.id}/entry", n.id, routine, entry_type(node=n.id, routine=routine))
        entry.first = False
        motion = BNode(n.id, n.id, routine, n.impl)
        motion.first = False
        entry.next = {"next": motion}
        nodes = [entry, motion]
        for p in n.impl.port_names():
            if p in ports:
                ex = BNode(f"{n.id}/exit.{p}", n.id, routine, exit_type(
                    exit_type.Params(name=p), node=n.id, routine=routine))
                ex.first = False
                motion.next[p] = ex
                nodes.append(ex)
            else:
                motion.next[p] = None
        motion.exception_ports = frozenset(p for p in n.impl.port_names() if p not in ports)
        for i, bn in enumerate(nodes):
            bn.index = i
        return BRoutine(name, "plan", nodes, entry, list(ports), implicit=True)

    # -- driver ------------------------------------------------------------------------

    def run(self, data: Any) -> CompileResult:
        if not self.parse(data):
            return CompileResult(self.diags)
        self.load_cell()
        self.check_nodes()
        self.check_edges()
        self.check_reachability()
        self.check_recursion()
        self.check_plan_routines()
        self.check_plan_branches()
        self.check_plan_suggestions()
        self.check_variables()
        if any(d.severity == "error" for d in self.diags):
            return CompileResult(self.diags, None, data)
        return CompileResult(self.diags, self.build(), data)


def compile_program(source: Any, *, registry: Registry | None = None, cell: Any = None,
                    base_dir: str | Path | None = None,
                    workspace: str | Path | None = None) -> CompileResult:
    """Compile a program (its JSON value, or a :class:`Program`); never raises on bad input.

    ``cell`` overrides the program's cell (a loaded :class:`planner.cell.Cell`);
    ``base_dir`` resolves a relative cell path; ``workspace`` is the workspace whose
    ``cells/`` a cell name is also looked up in (None: the default workspace, see
    :func:`planner.cell.resolve_sample`). An internal fault is reported as an
    ``E_INTERNAL`` diagnostic rather than raised.
    """
    if isinstance(source, Program):
        from interpreter.program import program_to_json

        source = program_to_json(source)
    c = _Compiler(registry or default_registry(), cell, Path(base_dir) if base_dir else None,
                  Path(workspace) if workspace else None)
    try:
        result = c.run(source)
    except Exception as e:  # noqa: BLE001 - the contract is: diagnostics, never an exception
        c.err("E_INTERNAL", f"compiler fault: {type(e).__name__}: {e}")
        return CompileResult(c.diags)
    if result.program is not None:
        result.program.source = source
    return result


def compile_file(path: str | Path, *, registry: Registry | None = None) -> CompileResult:
    """Read and compile a program file; :class:`ProgramError` when it is not JSON."""
    data = read_program_json(path)
    return compile_program(data, registry=registry, base_dir=Path(path).parent)


__all__ = ["CompileResult", "Diagnostic", "Lowering", "LoweringError", "ProgramError",
           "compile_file", "compile_program"]
