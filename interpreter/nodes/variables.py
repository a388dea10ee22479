"""Variable nodes and the built-in functors they compile to."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field

from interpreter.expressions import (
    Expression,
    ExpressionError,
    Template,
    parse_expression,
    parse_template,
)
from interpreter.nodekit import Functor, NodeContext, NodeLookup, NodeType, Params, Port
from interpreter.nodes.control import _prepare_functor
from interpreter.variables import AVAILABLE_UPON_EXECUTION

VarName = Field(..., min_length=1, json_schema_extra={"x-choices": "variables"}, max_length=200, pattern=r"^[A-Za-z][A-Za-z0-9_]*$",
                description="Variable name (letters, digits, `_`; starts with a letter).")

# --------------------------------------------------------------------------- functors


class _VarArgs(Params):
    var: str = Field(..., json_schema_extra={"x-choices": "variables"}, min_length=1, description="Variable to write.")


class _AssignArgs(_VarArgs):
    value: str = Field(..., description="Expression whose value is stored.")


class Assign(Functor):
    """Stores the value of an expression in a variable."""

    name = "assign"
    Args = _AssignArgs

    def prepare(self) -> list[tuple[str, str]]:
        try:
            self.expr: Expression = parse_expression(self.args.value)
        except ExpressionError as e:
            return [("value", str(e))]
        return []

    def reads(self) -> set[str]:
        return set(self.expr.names) if hasattr(self, "expr") else set()

    def writes(self) -> set[str]:
        return {self.args.var}

    def __call__(self, variables: dict[str, Any]) -> dict[str, Any]:
        return {self.args.var: self.expr.evaluate(variables)}


class _IncreaseArgs(_VarArgs):
    step: int | float = Field(1, description="Amount added.")


class Increase(Functor):
    """Adds `step` to a numeric variable (a missing one counts as 0)."""

    name = "increase"
    Args = _IncreaseArgs

    def reads(self) -> set[str]:
        return {self.args.var}

    def writes(self) -> set[str]:
        return {self.args.var}

    def __call__(self, variables: dict[str, Any]) -> dict[str, Any]:
        v = variables.get(self.args.var, 0)
        if v is None:
            v = 0
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ExpressionError(f"counter {self.args.var!r} holds a {type(v).__name__}, "
                                  "not a number")
        return {self.args.var: v + self.args.step}


class Reset(Functor):
    """Sets a counter to 0."""

    name = "reset"
    Args = _VarArgs

    def writes(self) -> set[str]:
        return {self.args.var}

    def __call__(self, variables: dict[str, Any]) -> dict[str, Any]:
        return {self.args.var: 0}


class _AppendArgs(_VarArgs):
    value: str = Field(..., description="Expression whose value is appended.")


class Append(Functor):
    """Appends the value of an expression to a list variable (a missing one starts empty)."""

    name = "append"
    Args = _AppendArgs
    prepare = Assign.prepare
    reads = Assign.reads
    expr: Expression  # set by prepare (Assign's)

    def writes(self) -> set[str]:
        return {self.args.var}

    def __call__(self, variables: dict[str, Any]) -> dict[str, Any]:
        old = variables.get(self.args.var)
        if old is None:
            old = []
        if not isinstance(old, list):
            raise ExpressionError(f"{self.args.var!r} is not a list")
        if len(old) >= 100_000:
            raise ExpressionError(f"{self.args.var!r} would hold more than 100000 items")
        return {self.args.var: [*old, self.expr.evaluate(variables)]}


class _CounterArgs(Params):
    var: str = Field(..., json_schema_extra={"x-choices": "variables"}, min_length=1, description="Counter variable.")
    limit: int | str = Field(..., description="Integer, or expression giving the limit.")


class CounterBelow(Functor):
    """True while the counter is below the limit (a missing counter counts as 0)."""

    name = "counter_below"
    kind = "predicate"
    Args = _CounterArgs

    def prepare(self) -> list[tuple[str, str]]:
        self.limit: Expression | int = self.args.limit
        if isinstance(self.args.limit, str):
            try:
                self.limit = parse_expression(self.args.limit)
            except ExpressionError as e:
                return [("limit", str(e))]
        return []

    def reads(self) -> set[str]:
        lim = getattr(self, "limit", None)
        extra = lim.names if isinstance(lim, Expression) else ()
        return {self.args.var, *extra}

    def __call__(self, variables: dict[str, Any]) -> bool:
        v = variables.get(self.args.var, 0)
        limit = self.limit.evaluate(variables) if isinstance(self.limit, Expression) else self.limit
        try:
            return (v or 0) < limit
        except TypeError:
            raise ExpressionError(f"cannot compare counter {self.args.var!r} with the limit") from None


class _VarOnly(Params):
    var: str = Field(..., json_schema_extra={"x-choices": "variables"}, min_length=1, description="Variable holding a perception result.")


class HasObjects(Functor):
    """True when a perception result holds at least one object."""

    name = "has_objects"
    kind = "predicate"
    Args = _VarOnly

    def reads(self) -> set[str]:
        return {self.args.var}

    def __call__(self, variables: dict[str, Any]) -> bool:
        r = variables.get(self.args.var)
        return bool(isinstance(r, dict) and r.get("objects"))


class _InputArgs(Params):
    var: str = Field(..., json_schema_extra={"x-choices": "variables"}, min_length=1, description="Variable holding a `get_digital_input` response.")
    expected: bool = Field(True, description="The value that makes the predicate true.")


def _input_value(r: Any, var: str) -> bool:
    if isinstance(r, dict):
        r = r.get("value")
    if not isinstance(r, (bool, int)):
        raise ExpressionError(f"{var!r} holds no digital input value")
    return bool(r)


class InputEquals(Functor):
    """True when a digital input read equals `expected`."""

    name = "input_equals"
    kind = "predicate"
    Args = _InputArgs

    def reads(self) -> set[str]:
        return {self.args.var}

    def __call__(self, variables: dict[str, Any]) -> bool:
        return _input_value(variables.get(self.args.var), self.args.var) == self.args.expected


class InputHolds(InputEquals):
    """Like input_equals; simulated, it guesses that the input holds (no exception)."""

    name = "input_holds"

    def simulate(self, variables: dict[str, Any]) -> bool:
        if variables.get(self.args.var) is AVAILABLE_UPON_EXECUTION:
            return True
        return self(variables)


# --------------------------------------------------------------------------- node types


class FunctorVariableMutationParams(Params):
    functor: str = Field(..., description="Name of a registered mutation functor.")
    args: dict[str, Any] = Field(default_factory=dict, description="Arguments of the functor.")


class FunctorVariableMutation(NodeType):
    """Applies a registered Python functor to the variables (what variable sugar compiles to)."""

    type = "FunctorVariableMutation"
    family = "variables"
    title = "Functor mutation"
    Params = FunctorVariableMutationParams
    ports = (Port("next"),)
    __slots__ = ("fn",)
    fn: Functor  # set by prepare (or by the sugar lowered to it)

    def prepare(self, registry: NodeLookup) -> list[tuple[str, str, str]]:
        return _prepare_functor(self, registry, "mutation")

    def reads(self) -> set[str]:
        return self.fn.reads() if hasattr(self, "fn") else set()

    def writes(self) -> set[str]:
        return self.fn.writes() if hasattr(self, "fn") else set()

    def system_writes(self) -> set[str]:
        return self.fn.system_writes() if hasattr(self, "fn") else set()

    def execute(self, ctx: NodeContext) -> str:
        for k, v in self.fn(ctx.vars).items():
            ctx.set(k, v)
        return "next"

    def simulate(self, variables: dict[str, Any]) -> str:
        variables.update(self.fn.simulate(variables))
        return "next"


class _Sugar(NodeType):
    family = "variables"
    ports = (Port("next"),)
    sugar = True
    functor = ""
    fn: Functor  # set by prepare

    def _args(self) -> dict[str, Any]:
        raise NotImplementedError

    def _fn(self, registry: NodeLookup) -> Functor:
        cls = registry.functor(self.functor)
        assert cls is not None, f"built-in functor {self.functor!r} is not registered"
        return cls(cls.Args.model_validate(self._args()))

    def prepare(self, registry: NodeLookup) -> list[tuple[str, str, str]]:
        self.fn = self._fn(registry)
        return [("E_BAD_EXPRESSION", a, m) for a, m in self.fn.prepare()]

    def reads(self) -> set[str]:
        return self.fn.reads() if hasattr(self, "fn") else set()

    def writes(self) -> set[str]:
        return self.fn.writes() if hasattr(self, "fn") else set()

    def lower(self, b: Any) -> None:
        params = FunctorVariableMutationParams.model_construct(functor=self.functor,
                                                               args=self._args())
        impl = FunctorVariableMutation(params, node=self.node, routine=self.routine)
        impl.fn = self.fn
        n = b.add_prepared(impl)
        b.link(n, "next", "next")


class SetVariableParams(Params):
    var: str = VarName
    value: str = Field(..., description="Expression whose value is stored, e.g. `picked + 1`.")


class SetVariable(_Sugar):
    """Stores the value of an expression in a user variable (creating it)."""

    type = "SetVariable"
    title = "Set variable"
    Params = SetVariableParams
    functor = "assign"

    def _args(self) -> dict[str, Any]:
        return {"var": self.params.var, "value": self.params.value}


class IncreaseCounterParams(Params):
    counter_var: str = VarName
    step: int | float = Field(1, description="Amount added each time.")


class IncreaseCounter(_Sugar):
    """Adds `step` to a counter variable."""

    type = "IncreaseCounter"
    title = "Increase counter"
    Params = IncreaseCounterParams
    functor = "increase"

    def _args(self) -> dict[str, Any]:
        return {"var": self.params.counter_var, "step": self.params.step}


class ResetCounterParams(Params):
    counter_var: str = VarName


class ResetCounter(_Sugar):
    """Sets a counter variable to 0."""

    type = "ResetCounter"
    title = "Reset counter"
    Params = ResetCounterParams
    functor = "reset"

    def _args(self) -> dict[str, Any]:
        return {"var": self.params.counter_var}


class LogParams(Params):
    message: str = Field(..., description=(
        "Text; `{expression}` placeholders are replaced by their values (`{{` for a brace)."))
    level: Literal["debug", "info", "warning", "error"] = Field("info", description="Severity.")


class Log(NodeType):
    """Writes a message to the run's log (a `log` event)."""

    type = "Log"
    family = "variables"
    Params = LogParams
    ports = (Port("next"),)
    __slots__ = ("template",)

    def prepare(self, registry: NodeLookup) -> list[tuple[str, str, str]]:
        try:
            self.template: Template = parse_template(self.params.message)
        except ExpressionError as e:
            return [("E_BAD_EXPRESSION", "message", str(e))]
        return []

    def reads(self) -> set[str]:
        return set(self.template.names) if hasattr(self, "template") else set()

    def execute(self, ctx: NodeContext) -> str:
        ctx.log(self.params.level, self.template.render(ctx.vars), self)
        return "next"

    def simulate(self, variables: dict[str, Any]) -> str:
        return "next"


NODE_TYPES: tuple[type[NodeType], ...] = (
    SetVariable, IncreaseCounter, ResetCounter, FunctorVariableMutation, Log,
)
FUNCTORS: tuple[type[Functor], ...] = (
    Assign, Increase, Reset, Append, CounterBelow, HasObjects, InputEquals, InputHolds,
)

