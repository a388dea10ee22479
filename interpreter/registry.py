"""The registry of node types and functors, and the catalog.

Node types are defined with the node kit (:mod:`interpreter.nodekit`: base
classes, ports, roles, the lowering builder); the registry only registers
them and answers lookups, by name or by role. Family modules live in
:mod:`interpreter.nodes`; each exposes ``NODE_TYPES`` and ``FUNCTORS``, and
:func:`default_registry` registers every such module it finds, so adding a
family (motion, picking…) needs no edit here or in the compiler.

:meth:`Registry.catalog` is the contract served at ``GET /api/catalog``; the
palette, parameter forms, ``docs/nodes.md`` and the JSON schemas come from it.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
from collections.abc import Iterable
from functools import cache
from typing import Any

from pydantic import BaseModel

from interpreter.nodekit import Functor, NodeType, Role, params_schema

CATALOG_VERSION = 1
ALLOWED_IN = ("any", "plan", "routine", "entry")
DYNAMIC_PORTS = (None, "routine_exits", "options")


class RegistrationError(ValueError):
    """Node types or functors that cannot be registered; lists every problem."""

    def __init__(self, problems: list[str]):
        super().__init__("invalid node type registration:\n  " + "\n  ".join(problems))
        self.problems = problems


def _doc(cls: type) -> str:
    return inspect.cleandoc(cls.__doc__ or "").strip()


def _overrides(cls: type, base: type, name: str) -> bool:
    return getattr(cls, name, None) is not getattr(base, name, None)


class Registry:
    """Node types and functors by name. Build one with :func:`default_registry`."""

    def __init__(self) -> None:
        self._types: dict[str, type[NodeType]] = {}
        self._functors: dict[str, type[Functor]] = {}
        self._families: list[str] = []

    # -- registration ---------------------------------------------------------------------

    def register(self, node_types: Iterable[type[NodeType]] = (),
                 functors: Iterable[type[Functor]] = ()) -> None:
        """Register node types and functors; :class:`RegistrationError` lists all problems."""
        node_types, functors = list(node_types), list(functors)
        problems: list[str] = []
        seen: dict[str, type] = {}
        for cls in node_types:
            problems += self._check_type(cls)
            name = getattr(cls, "type", "")
            if name in self._types or name in seen:
                problems.append(f"{name}: duplicate node type ({cls.__qualname__})")
            seen[name] = cls
        fseen: set[str] = set()
        for f in functors:
            problems += self._check_functor(f)
            if f.name in self._functors or f.name in fseen:
                problems.append(f"functor {f.name}: duplicate name ({f.__qualname__})")
            fseen.add(f.name)
        if problems:
            raise RegistrationError(problems)
        for cls in node_types:
            self._types[cls.type] = cls
            if cls.family not in self._families:
                self._families.append(cls.family)
        for f in functors:
            self._functors[f.name] = f

    @staticmethod
    def _check_type(cls: Any) -> list[str]:
        name = getattr(cls, "type", None) or getattr(cls, "__name__", repr(cls))
        if not (isinstance(cls, type) and issubclass(cls, NodeType)):
            return [f"{name}: not a NodeType subclass"]
        out = []
        if not cls.type or not isinstance(cls.type, str):
            out.append(f"{cls.__qualname__}: missing `type` name")
        if not cls.family:
            out.append(f"{name}: missing `family`")
        if not (isinstance(cls.Params, type) and issubclass(cls.Params, BaseModel)):
            out.append(f"{name}: `Params` is not a pydantic model")
        if not _doc(cls):
            out.append(f"{name}: missing docstring (it is the node's documentation)")
        names = [p.name for p in cls.ports]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            out.append(f"{name}: port clash: {', '.join(dup)} declared twice")
        if cls.allowed_in not in ALLOWED_IN:
            out.append(f"{name}: allowed_in must be one of {ALLOWED_IN}")
        if cls.dynamic_ports not in DYNAMIC_PORTS:
            out.append(f"{name}: dynamic_ports must be one of {DYNAMIC_PORTS}")
        if cls.sugar:
            if not _overrides(cls, NodeType, "lower"):
                out.append(f"{name}: sugar node type without `lower`")
        else:
            for m in ("execute", "simulate"):
                if not _overrides(cls, NodeType, m):
                    out.append(f"{name}: missing method `{m}`")
            if cls.is_async and _overrides(cls, NodeType, "execute") and not (
                inspect.iscoroutinefunction(cls.execute)
            ):
                out.append(f"{name}: is_async but `execute` is not a coroutine function")
        if cls.loop_port is not None and cls.loop_port not in names:
            out.append(f"{name}: loop_port {cls.loop_port!r} is not one of its ports")
        return out

    @staticmethod
    def _check_functor(f: Any) -> list[str]:
        if not (isinstance(f, type) and issubclass(f, Functor)):
            return [f"{f!r}: not a Functor subclass"]
        out = []
        if not f.name:
            out.append(f"{f.__qualname__}: missing functor `name`")
        if f.kind not in ("mutation", "predicate"):
            out.append(f"functor {f.name}: kind must be mutation or predicate")
        if not _overrides(f, Functor, "__call__"):
            out.append(f"functor {f.name}: missing `__call__`")
        if not _doc(f):
            out.append(f"functor {f.name}: missing docstring")
        return out

    def extended(self, node_types: Iterable[type[NodeType]] = (),
                 functors: Iterable[type[Functor]] = ()) -> Registry:
        """A copy of this registry with more node types and functors."""
        r = Registry()
        r._types = dict(self._types)
        r._functors = dict(self._functors)
        r._families = list(self._families)
        r.register(node_types, functors)
        return r

    # -- lookup ---------------------------------------------------------------------------

    def get(self, type_name: str) -> type[NodeType] | None:
        """The node type called ``type_name``, or None."""
        return self._types.get(type_name)

    def __contains__(self, type_name: object) -> bool:
        return type_name in self._types

    def node_types(self) -> list[type[NodeType]]:
        """Every registered node type, in registration order."""
        return list(self._types.values())

    def by_role(self, role: Role) -> type[NodeType]:
        """The primitive node type playing ``role`` (INVOKE, EXIT or STOP), for the compiler."""
        for cls in self._types.values():
            if cls.role is role and not cls.sugar:
                return cls
        raise LookupError(f"no node type plays role {role.name}")

    def entry(self, kind: str) -> type[NodeType]:
        """The node type that starts a routine of ``kind`` (``routine`` or ``plan``)."""
        for cls in self._types.values():
            if cls.entry_for == kind:
                return cls
        raise LookupError(f"no node type starts a {kind}")

    def functor(self, name: str) -> type[Functor] | None:
        """The functor called ``name``, or None."""
        return self._functors.get(name)

    def functors(self) -> list[type[Functor]]:
        """Every registered functor."""
        return list(self._functors.values())

    @property
    def families(self) -> list[str]:
        """Family names in registration order."""
        return list(self._families)

    # -- catalog --------------------------------------------------------------------------

    def catalog(self) -> dict[str, Any]:
        """The node catalog (contract of ``GET /api/catalog``)."""
        return {
            "version": CATALOG_VERSION,
            "families": self.families,
            "node_types": [self.describe(c) for c in self._types.values()],
            "functors": [
                {"name": f.name, "kind": f.kind, "doc": _doc(f),
                 "args_schema": params_schema(f.Args)}
                for f in self._functors.values()
            ],
        }

    @staticmethod
    def describe(cls: type[NodeType]) -> dict[str, Any]:
        """The catalog entry of one node type."""
        return {
            "type": cls.type,
            "family": cls.family,
            "title": cls.title or cls.type,
            "doc": _doc(cls),
            "ports": [{"name": p.name, "exception": p.exception} for p in cls.ports],
            "dynamic_ports": cls.dynamic_ports,
            "params_schema": params_schema(cls.Params),
            "allowed_in": cls.allowed_in,
            "sugar": cls.sugar,
            "motion": cls.motion,
        }


def family_modules() -> list[str]:
    """Module names of the node families under :mod:`interpreter.nodes`."""
    import interpreter.nodes as pkg

    return [f"interpreter.nodes.{m.name}" for m in sorted(pkgutil.iter_modules(pkg.__path__),
                                                           key=lambda m: m.name)
            if not m.name.startswith("_")]


_FAMILY_ORDER = ("control", "variables", "services")


@cache
def default_registry() -> Registry:
    """Every node type and functor of the family modules (built once; treat as read-only)."""
    mods = family_modules()
    mods.sort(key=lambda m: (_FAMILY_ORDER.index(m.rsplit(".", 1)[1])
                             if m.rsplit(".", 1)[1] in _FAMILY_ORDER else len(_FAMILY_ORDER), m))
    types: list[type[NodeType]] = []
    functors: list[type[Functor]] = []
    for name in mods:
        mod = importlib.import_module(name)
        types += list(getattr(mod, "NODE_TYPES", ()))
        functors += list(getattr(mod, "FUNCTORS", ()))
    r = Registry()
    r.register(types, functors)
    return r


def catalog() -> dict[str, Any]:
    """The catalog of the default registry."""
    return default_registry().catalog()


def node_reference() -> str:
    """``docs/nodes.md``: the node reference, generated from the registry."""
    from interpreter.program import DEFAULT_PLAN_BUDGET_S
    from planner.geometry import FramedPose

    reg = default_registry()
    lines = ["# Node reference", "",
             "Generated from the node registry (`interpreter/nodes/`) by `scripts/generate.py`;",
             "do not edit. Ports in *italics* are exception ports: they may stay unwired, and an",
             "unwired exception ends the run as `failed`.", "",
             "**Poses and frames.** A pose parameter (`FramedPose`) is "
             "`{\"position\": [x, y, z], \"orientation\": [w, x, y, z], \"frame\": name}` in "
             "metres and a unit quaternion; `frame` may be left out. "
             + (FramedPose.model_fields["frame"].description or "")
             + " The compiler refuses a frame the program's cell does not have (`E_BAD_PARAM`, "
             "naming the node and the field, e.g. `target.frame`); a pose in a variable "
             "(`target_var`) is resolved when it is planned. The 3D view shows such a pose in "
             "its frame and a drag of the gizmo writes it back relative to that frame.", "",
             "**Plan budget.** A plan-routine (`kind: plan`) may set `plan_budget_s`, the time "
             f"the planner may take for one invocation, seconds (default "
             f"{DEFAULT_PLAN_BUDGET_S:g} s). A plan not found within it fails: the invoking "
             "RoutineInvoke leaves through *PlanFailure*, the reason naming the budget.", ""]
    for fam in reg.families:
        lines += [f"## {fam.capitalize()}", ""]
        for cls in reg.node_types():
            if cls.family != fam:
                continue
            flags = []
            if cls.sugar:
                flags.append("sugar")
            if cls.motion:
                flags.append("motion")
            if cls.allowed_in != "any":
                flags.append(f"allowed in: {cls.allowed_in}")
            lines.append(f"### {cls.type}" + (f" ({', '.join(flags)})" if flags else ""))
            lines += ["", _doc(cls), ""]
            ports = [f"*{p.name}*" if p.exception else f"`{p.name}`" for p in cls.ports]
            if cls.dynamic_ports == "routine_exits":
                ports.append("one per exit of the invoked routine (+ *PlanFailure* for plan-routines)")
            elif cls.dynamic_ports == "options":
                ports.append("one per option")
            lines += [f"Ports: {', '.join(ports) if ports else '—'}", ""]
            schema = cls.Params.model_json_schema()
            props = schema.get("properties", {})
            if props:
                lines += ["| parameter | type | default | description |", "|---|---|---|---|"]
                required = set(schema.get("required", []))
                for pname, prop in props.items():
                    typ = _schema_type(prop)
                    default = "required" if pname in required else f"`{_json(prop.get('default'))}`"
                    desc = (prop.get("description") or "").replace("|", "\\|").replace("\n", " ")
                    lines.append(f"| `{pname}` | {typ} | {default} | {desc} |")
                lines.append("")
    lines += ["## Functors", "",
              "Named by `FunctorVariableMutation` (mutations) and `FunctorBranch` (predicates).", ""]
    for f in reg.functors():
        args = ", ".join(f"`{a}`" for a in f.Args.model_json_schema().get("properties", {}))
        lines.append(f"- `{f.name}` ({f.kind}; args: {args or '—'}): {_doc(f)}")
    lines.append("")
    return "\n".join(lines)


def _json(v: Any) -> str:
    import json

    return json.dumps(v)


def _schema_type(prop: dict[str, Any]) -> str:
    if "type" in prop:
        return str(prop["type"])
    if "anyOf" in prop:
        return " \\| ".join(_schema_type(p) for p in prop["anyOf"])
    if "enum" in prop:
        return " \\| ".join(f"`{v}`" for v in prop["enum"])
    if "$ref" in prop:
        return prop["$ref"].rsplit("/", 1)[-1]
    if "const" in prop:
        return f"`{prop['const']}`"
    return "any"
