"""The node kit: everything a node author imports to define a node type.

A node type is a pydantic parameter model and a :class:`NodeType` subclass
declaring family, ports, where it is allowed, its :class:`Role` in control
flow and its capability flags (``motion``, ``is_async``, ``plan_choice``), and
its behaviour: ``execute(ctx)`` and ``simulate(vars)`` for backend primitives,
``lower(b)`` (a :class:`Lowering` builder) for sugar the compiler replaces by
primitives. ``ctx`` is a :class:`NodeContext`.

This module imports nothing else of the interpreter but the hidden-variable
prefix: the registry (:mod:`interpreter.registry`) only registers node types,
and the compiler asks the registry for them by role.
"""

from __future__ import annotations

import builtins
import enum
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import Any, ClassVar, Literal, Protocol

from pydantic import BaseModel, ConfigDict
from pydantic.json_schema import GenerateJsonSchema

from interpreter.variables import HIDDEN_PREFIX


class Role(enum.Enum):
    """What a node means for control flow. The graph cursor is the one place acting on it."""

    #: Runs (``execute`` / ``simulate``) and leaves by the port it returns.
    STEP = "step"
    #: Runs the routine named by its ``routine`` parameter, then leaves by the port named
    #: after the exit that routine left by.
    INVOKE = "invoke"
    #: Leaves the routine by the exit named by its ``name`` parameter.
    EXIT = "exit"
    #: Ends the run (``execute`` raises for a failed stop).
    STOP = "stop"


class NodeLookup(Protocol):
    """What node types need of a registry: node types and functors by name."""

    def get(self, type_name: str) -> builtins.type[NodeType] | None: ...

    def functor(self, name: str) -> builtins.type[Functor] | None: ...


class NodeContext(Protocol):
    """What a node's ``execute`` may use: the running program (an interpreter)."""

    #: The program's variables (read; write with :meth:`set`).
    vars: dict[str, Any]
    #: Wall seconds per program second (0: as fast as possible).
    time_scale: float
    #: Why the last exception port was taken (a node sets it before returning that port).
    exception: str
    #: The run's event bus (``active``, ``emit``).
    bus: Any
    #: The plan the motion nodes of the current plan-routine follow (None: no planner).
    planning: Any
    #: Objects picked and placed so far (counted by motion steps).
    picked_count: int
    placed_count: int

    def set(self, name: str, value: Any) -> None: ...

    def log(self, level: str, message: str, node: Any = None) -> None: ...

    def sleep(self, seconds: float) -> Awaitable[None]: ...

    def call(self, srv_id: str, method: str, params: dict[str, Any], timeout_s: float,
             on_progress: Callable[[dict], None] | None = None) -> Awaitable[dict[str, Any]]: ...

    def plan_choice(self, impl: NodeType) -> str: ...


@dataclass(frozen=True, slots=True)
class Port:
    """An out-port: its name and whether it is an exception port (may stay unwired)."""

    name: str
    exception: bool = False


#: Words of parameter names as the editor's form says them.
_TITLE_WORDS = {"srv": "service", "var": "variable", "jps": "joints", "tcp": "TCP",
                "io": "I/O"}
#: Unit suffixes of parameter names (``timeout_s``) and how a title shows them.
_TITLE_UNITS = {"s": "(s)", "m": "(m)", "rad": "(rad)", "kg": "(kg)"}


def param_title(name: str, *_: Any) -> str:
    """The title a parameter's form field shows: ``timeout_s`` → ``Timeout (s)``,
    ``srv_id`` → ``Service id`` (a field's own ``title`` wins)."""
    words = [w for w in name.split("_") if w]
    unit = _TITLE_UNITS.get(words[-1]) if len(words) > 1 else None
    if unit is not None:
        words = words[:-1]
    text = " ".join(_TITLE_WORDS.get(w, w) for w in words) or name
    text = text[0].upper() + text[1:]
    return f"{text} {unit}" if unit else text


class ParamsJsonSchema(GenerateJsonSchema):
    """The JSON schema of a parameter model: the fields of the models it nests (a trajectory,
    a pose, pick filters) are titled by :func:`param_title` too, not ``Max Planning S``."""

    def get_title_from_name(self, name: str) -> str:
        return param_title(name)


def params_schema(model: type[BaseModel]) -> dict[str, Any]:
    """The JSON schema the editor's form is built from (:class:`ParamsJsonSchema`)."""
    return model.model_json_schema(schema_generator=ParamsJsonSchema)


class NoParams(BaseModel):
    """No parameters."""

    model_config = ConfigDict(extra="forbid", field_title_generator=param_title)


class Params(BaseModel):
    """Base of parameter models: unknown parameters are errors; field titles are
    :func:`param_title`'s."""

    model_config = ConfigDict(extra="forbid", field_title_generator=param_title)


class NodeError(Exception):
    """A fault while executing a node: ends the run as ``failed`` with ``code``."""

    def __init__(self, code: str, message: str):
        super().__init__(message)
        self.code = code
        self.message = message


class NodeType:
    """Base class of node types. Subclasses set the class attributes and override methods.

    An instance is one node of a compiled program: ``self.params`` is its
    validated parameter model, ``self.node`` / ``self.routine`` name it.
    """

    #: Type name used in program files.
    type: ClassVar[str] = ""
    #: Family: control, variables, services, motion…
    family: ClassVar[str] = ""
    #: Title shown in the palette (defaults to the type name).
    title: ClassVar[str] = ""
    #: Parameter model.
    #: (`builtins.type`: the class attribute `type` above shadows the builtin here.)
    Params: ClassVar[builtins.type[BaseModel]] = NoParams
    #: Out-ports (static); see :attr:`dynamic_ports`.
    ports: ClassVar[tuple[Port, ...]] = ()
    #: ``routine_exits`` (RoutineInvoke) or ``options`` (PlannerSelect): ports from params.
    dynamic_ports: ClassVar[Literal["routine_exits", "options"] | None] = None
    #: ``any``, ``plan`` (plan-routines only), ``routine`` (ordinary routines only), ``entry``.
    allowed_in: ClassVar[str] = "any"
    #: Sugar: replaced by primitives in the compiler (:meth:`lower`).
    sugar: ClassVar[bool] = False
    #: A motion node (planned inside plan-routines).
    motion: ClassVar[bool] = False
    #: ``execute`` is a coroutine function.
    is_async: ClassVar[bool] = False
    #: For loop sugar (Repeat): the port whose paths return into the node.
    loop_port: ClassVar[str | None] = None
    #: What the node means for control flow (:class:`Role`); only the graph cursor
    #: (:mod:`interpreter.cursor`) acts on it.
    role: ClassVar[Role] = Role.STEP
    #: The planner chooses the port (PlannerSelect): a plan's choice, not ``execute``'s.
    plan_choice: ClassVar[bool] = False
    #: Entry nodes: the routine kind they start (``routine`` or ``plan``); None otherwise.
    entry_for: ClassVar[str | None] = None

    __slots__ = ("params", "node", "routine")

    def __init__(self, params: BaseModel | None = None, *, node: str = "", routine: str = ""):
        #: An instance of the subclass's ``Params`` model (``Any``: each subclass reads its own fields).
        self.params: Any = params if params is not None else self.Params()
        self.node = node
        self.routine = routine

    # -- static information for the compiler ---------------------------------------------

    def prepare(self, registry: NodeLookup) -> list[tuple[str, str, str]]:
        """Parse expressions, resolve functors…; returns ``(code, param, message)`` problems."""
        return []

    def check_cell(self, cell: Any) -> list[tuple[str, str, str]]:
        """Check parameters against the program's cell (joint count, pallet and tool names…).

        ``cell`` is a :class:`planner.cell.Cell`; returns ``(code, param, message)`` problems.
        """
        return []

    def reads(self) -> set[str]:
        """Variables this node reads (for W_READ_BEFORE_WRITE)."""
        return set()

    def writes(self) -> set[str]:
        """Variables the user asks this node to write (built-ins here: E_READONLY_VARIABLE)."""
        return set()

    def system_writes(self) -> set[str]:
        """Built-in variables this node maintains (allowed; e.g. Capture → perception)."""
        return set()

    def services(self) -> set[str]:
        """Service ids this node calls."""
        return set()

    def port_names(self) -> list[str]:
        """Static out-port names (dynamic ports are resolved by the compiler)."""
        return [p.name for p in self.ports]

    # -- behaviour -----------------------------------------------------------------------

    def execute(self, ctx: NodeContext) -> Any:
        """Run the node; returns the out-port name (a coroutine when ``is_async``)."""
        raise NotImplementedError

    def simulate(self, variables: dict[str, Any]) -> str | None:
        """Advance a shadow variable map without side effects; returns the out-port.

        Raises :class:`interpreter.variables.CannotSimulate` when the node reads a
        value only execution can produce.
        """
        raise NotImplementedError

    def lower(self, b: Lowering) -> None:
        """Sugar only: add the primitives replacing this node to ``b``."""
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"{self.type}({self.routine}/{self.node})"


class Functor:
    """A registered Python callable over the variable map, named by FunctorVariableMutation.

    ``kind = "mutation"``: ``__call__(vars) -> dict`` of new values.
    ``kind = "predicate"``: ``__call__(vars) -> bool`` (FunctorBranch).
    """

    name: ClassVar[str] = ""
    kind: ClassVar[Literal["mutation", "predicate"]] = "mutation"
    Args: ClassVar[type[BaseModel]] = NoParams

    def __init__(self, args: BaseModel):
        #: An instance of the subclass's ``Args`` model (``Any``: each subclass reads its own fields).
        self.args: Any = args
    def prepare(self) -> list[tuple[str, str]]:
        """Parse expressions in the arguments; returns ``(arg, message)`` problems."""
        return []

    def simulate(self, variables: dict[str, Any]) -> Any:
        """Like ``__call__`` on a shadow map; raises CannotSimulate on unknown inputs."""
        from interpreter.variables import check_simulable

        check_simulable(variables, self.reads())
        return self(variables)

    def reads(self) -> set[str]:
        """Variables read."""
        return set()

    def writes(self) -> set[str]:
        """Variables written."""
        return set()

    def system_writes(self) -> set[str]:
        """Built-in variables written (allowed only here: a user's `writes` may not)."""
        return set()

    def __call__(self, variables: dict[str, Any]) -> Any:
        raise NotImplementedError


class LoweringError(RuntimeError):
    """A sugar node produced an invalid primitive (a bug in its ``lower``)."""


class Prim:
    """A primitive produced while lowering one frontend node."""

    __slots__ = ("impl", "suffix", "links")

    def __init__(self, impl: NodeType, suffix: str):
        self.impl = impl
        self.suffix = suffix
        #: primitive port → Prim (inside the same frontend node) or str (frontend out-port).
        self.links: dict[str, Prim | str] = {}


class Lowering:
    """What a sugar node's ``lower(b)`` builds: primitives linked to each other and to its ports."""

    def __init__(self, registry: NodeLookup, routine: str, node: str):
        self.registry = registry
        self.routine = routine
        self.node = node
        self.prims: list[Prim] = []
        #: The primitive edges into the frontend node enter (default: the first added).
        self.entry: Prim | None = None
        #: For loop sugar: the primitive that edges returning from the loop body enter.
        self.back_entry: Prim | None = None

    def add(self, node_type: type[NodeType] | str, params: dict[str, Any], suffix: str = ""
            ) -> Prim:
        """Add a primitive of ``node_type`` with ``params``; returns it for :meth:`link`."""
        cls = self.registry.get(node_type) if isinstance(node_type, str) else node_type
        if cls is None:
            raise LoweringError(f"{self.node}: unknown primitive {node_type!r}")
        if cls.sugar:
            raise LoweringError(f"{self.node}: lowered to sugar {cls.type}")
        impl = cls(cls.Params.model_validate(params), node=self.node, routine=self.routine)
        problems = impl.prepare(self.registry)
        if problems:
            raise LoweringError(f"{self.node}: primitive {cls.type}: {problems}")
        if any(p.suffix == suffix for p in self.prims):
            suffix = suffix + str(len(self.prims))
        prim = Prim(impl, suffix)
        self.prims.append(prim)
        if self.entry is None:
            self.entry = prim
        return prim

    def add_prepared(self, impl: NodeType, suffix: str = "") -> Prim:
        """Add a primitive instance that is already prepared (saves parsing twice)."""
        prim = Prim(impl, suffix)
        self.prims.append(prim)
        if self.entry is None:
            self.entry = prim
        return prim

    def link(self, prim: Prim, port: str, target: Prim | str) -> None:
        """Connect ``prim``'s out-``port`` to another primitive or to a frontend out-port."""
        if port not in prim.impl.port_names():
            raise LoweringError(f"{self.node}: {prim.impl.type} has no port {port!r}")
        prim.links[port] = target

    def hidden(self, what: str) -> str:
        """Name of a hidden variable private to this node (not visible to user code)."""
        return f"{HIDDEN_PREFIX}{what}.{self.routine}.{self.node}"


