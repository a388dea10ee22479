"""Control nodes: entries and exits, routine invocation, branches, loops, Wait, Stop."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, field_validator

from interpreter.expressions import Expression, ExpressionError, parse_expression
from interpreter.nodekit import (
    Functor,
    NodeContext,
    NodeError,
    NodeLookup,
    NodeType,
    Params,
    Port,
    Role,
)
from interpreter.variables import check_simulable


class RoutineEntry(NodeType):
    """Where an ordinary routine starts. Every routine has exactly one entry."""

    type = "RoutineEntry"
    family = "control"
    title = "Routine entry"
    ports = (Port("next"),)
    allowed_in = "entry"
    entry_for = "routine"

    def execute(self, ctx: NodeContext) -> str:
        return "next"

    def simulate(self, variables: dict[str, Any]) -> str:
        return "next"


class PlanRoutineEntry(RoutineEntry):
    """Where a plan-routine starts: the planner plans from here to a RoutineExit at once.

    The routine may set `plan_budget_s` (beside `kind: plan`): the time the planner may
    take for one invocation (see *Plan budget* at the top of this page).
    """

    type = "PlanRoutineEntry"
    title = "Plan-routine entry"
    entry_for = "plan"


class RoutineExitParams(Params):
    name: str = Field("done", min_length=1, description=(
        "Exit name: the invoking RoutineInvoke node leaves through the port of this name. "
        "In `main`, reaching any exit ends the run as finished."))


class RoutineExit(NodeType):
    """Leaves the routine; the caller continues at its port named like this exit."""

    type = "RoutineExit"
    family = "control"
    title = "Routine exit"
    Params = RoutineExitParams
    role = Role.EXIT

    def execute(self, ctx: NodeContext) -> str:
        return self.params.name  # the interpreter pops the call stack

    def simulate(self, variables: dict[str, Any]) -> str:
        return self.params.name


class RoutineInvokeParams(Params):
    routine: str = Field(..., json_schema_extra={"x-choices": "routines"}, min_length=1, description="Name of the routine to run.")


class RoutineInvoke(NodeType):
    """Runs another routine and continues at the port named after the exit it left by.

    Invoking a plan-routine plans it as a whole first; if no plan is found the node
    leaves through *PlanFailure*.
    """

    type = "RoutineInvoke"
    family = "control"
    title = "Invoke routine"
    Params = RoutineInvokeParams
    dynamic_ports = "routine_exits"
    role = Role.INVOKE

    def execute(self, ctx: NodeContext) -> None:
        return None  # the interpreter pushes the call stack

    def simulate(self, variables: dict[str, Any]) -> None:
        return None


class BranchParams(Params):
    condition: str = Field(..., description=(
        "Expression; the node leaves through `true` when it holds, else `false`. "
        "Example: `picked < max_picks`."))


class Branch(NodeType):
    """Two-way branch on an expression over the variables."""

    type = "Branch"
    family = "control"
    Params = BranchParams
    ports = (Port("true"), Port("false"))
    __slots__ = ("expr",)

    def prepare(self, registry: NodeLookup) -> list[tuple[str, str, str]]:
        try:
            self.expr: Expression = parse_expression(self.params.condition)
        except ExpressionError as e:
            return [("E_BAD_EXPRESSION", "condition", str(e))]
        return []

    def reads(self) -> set[str]:
        return set(self.expr.names) if hasattr(self, "expr") else set()

    def execute(self, ctx: NodeContext) -> str:
        return "true" if self.expr.evaluate(ctx.vars) else "false"

    def simulate(self, variables: dict[str, Any]) -> str:
        check_simulable(variables, self.expr.names)
        return "true" if self.expr.evaluate(variables) else "false"


class If(NodeType):
    """Same as Branch (sugar): `true` when the condition holds, else `false`."""

    type = "If"
    family = "control"
    Params = BranchParams
    ports = (Port("true"), Port("false"))
    sugar = True

    def prepare(self, registry: NodeLookup) -> list[tuple[str, str, str]]:
        try:
            self.names = parse_expression(self.params.condition).names
        except ExpressionError as e:
            return [("E_BAD_EXPRESSION", "condition", str(e))]
        return []

    def reads(self) -> set[str]:
        return set(getattr(self, "names", ()))

    def lower(self, b: Any) -> None:
        n = b.add(Branch, self.params.model_dump())
        b.link(n, "true", "true")
        b.link(n, "false", "false")


class FunctorBranchParams(Params):
    functor: str = Field(..., description="Name of a registered predicate functor.")
    args: dict[str, Any] = Field(default_factory=dict, description="Arguments of the functor.")


def _prepare_functor(node: Any, registry: NodeLookup, kind: str) -> list[tuple[str, str, str]]:
    cls = registry.functor(node.params.functor)
    if cls is None:
        return [("E_BAD_PARAM", "functor", f"unknown functor {node.params.functor!r}")]
    if cls.kind != kind:
        return [("E_BAD_PARAM", "functor",
                 f"functor {cls.name!r} is a {cls.kind}, this node needs a {kind}")]
    from pydantic import ValidationError

    try:
        args = cls.Args.model_validate(node.params.args)
    except ValidationError as e:
        return [("E_BAD_PARAM", "args." + ".".join(str(x) for x in err["loc"]), err["msg"])
                for err in e.errors()]
    node.fn = cls(args)
    return [("E_BAD_EXPRESSION", f"args.{a}", m) for a, m in node.fn.prepare()]


class FunctorBranch(NodeType):
    """Two-way branch on a registered predicate functor (what If/CounterBranch compile to)."""

    type = "FunctorBranch"
    family = "control"
    title = "Functor branch"
    Params = FunctorBranchParams
    ports = (Port("true"), Port("false"))
    __slots__ = ("fn",)
    fn: Functor  # set by prepare


    def prepare(self, registry: NodeLookup) -> list[tuple[str, str, str]]:
        return _prepare_functor(self, registry, "predicate")

    def reads(self) -> set[str]:
        return self.fn.reads() if hasattr(self, "fn") else set()

    def execute(self, ctx: NodeContext) -> str:
        return "true" if self.fn(ctx.vars) else "false"

    def simulate(self, variables: dict[str, Any]) -> str:
        return "true" if self.fn.simulate(variables) else "false"


class CounterBranchParams(Params):
    counter_var: str = Field(..., json_schema_extra={"x-choices": "variables"}, min_length=1, description="Counter variable to compare.")
    limit: int | str = Field(..., description=(
        "Leave through `below` while the counter is below this; an integer or an expression."))


class CounterBranch(NodeType):
    """Leaves through `below` while `counter_var < limit`, else through `reached`."""

    type = "CounterBranch"
    family = "control"
    title = "Counter branch"
    Params = CounterBranchParams
    ports = (Port("below"), Port("reached"))
    sugar = True

    def prepare(self, registry: NodeLookup) -> list[tuple[str, str, str]]:
        self.names = {self.params.counter_var}
        if isinstance(self.params.limit, str):
            try:
                self.names |= parse_expression(self.params.limit).names
            except ExpressionError as e:
                return [("E_BAD_EXPRESSION", "limit", str(e))]
        return []

    def reads(self) -> set[str]:
        return set(getattr(self, "names", ()))

    def lower(self, b: Any) -> None:
        n = b.add(FunctorBranch, {"functor": "counter_below", "args": {
            "var": self.params.counter_var, "limit": self.params.limit}})
        b.link(n, "true", "below")
        b.link(n, "false", "reached")


class RepeatParams(Params):
    times: int = Field(..., ge=0, le=1_000_000_000, description="How often to run the body.")


class Repeat(NodeType):
    """Runs the `body` branch `times` times, then leaves through `done`.

    The body's last edge goes back into this node. Entering from elsewhere starts
    counting afresh.
    """

    type = "Repeat"
    family = "control"
    Params = RepeatParams
    ports = (Port("body"), Port("done"))
    sugar = True
    loop_port = "body"

    def lower(self, b: Any) -> None:
        var = b.hidden("repeat")
        init = b.add("FunctorVariableMutation", {"functor": "reset", "args": {"var": var}},
                     "init")
        check = b.add(FunctorBranch, {"functor": "counter_below", "args": {
            "var": var, "limit": self.params.times}}, "check")
        inc = b.add("FunctorVariableMutation", {"functor": "increase", "args": {"var": var}},
                    "inc")
        b.link(init, "next", check)
        b.link(check, "true", inc)
        b.link(check, "false", "done")
        b.link(inc, "next", "body")
        b.entry = init
        b.back_entry = check


class PlannerSelectParams(Params):
    options: list[str] = Field(..., min_length=1, description=(
        "Names of the alternatives; one port each. The planner picks the one it can plan."))

    @field_validator("options")
    @classmethod
    def _unique(cls, v: list[str]) -> list[str]:
        if len(set(v)) != len(v):
            raise ValueError("options must be unique")
        if any(not o for o in v):
            raise ValueError("options must be non-empty names")
        return v


class PlannerSelect(NodeType):
    """Alternatives inside a plan-routine: the planner chooses which port the path takes."""

    type = "PlannerSelect"
    family = "control"
    title = "Planner select"
    Params = PlannerSelectParams
    dynamic_ports = "options"
    allowed_in = "plan"
    plan_choice = True

    def port_names(self) -> list[str]:
        return list(self.params.options)

    def execute(self, ctx: NodeContext) -> str:
        return ctx.plan_choice(self)

    def simulate(self, variables: dict[str, Any]) -> str:
        return self.params.options[0]


class WaitParams(Params):
    seconds: float = Field(..., ge=0, le=86400, description="How long to wait, seconds.")


class Wait(NodeType):
    """Waits, then continues (scaled by the run's time scale; stopping interrupts it)."""

    type = "Wait"
    family = "control"
    Params = WaitParams
    ports = (Port("next"),)
    is_async = True

    async def execute(self, ctx: NodeContext) -> str:
        await ctx.sleep(self.params.seconds)
        return "next"

    def simulate(self, variables: dict[str, Any]) -> str:
        return "next"


class StopParams(Params):
    status: Literal["finished", "failed"] = Field(
        "finished", description="How the run ends: `finished` or `failed`.")
    message: str = Field("", max_length=10000, description="Why; shown in the run result.")


class Stop(NodeType):
    """Ends the whole run at once, with the given status."""

    type = "Stop"
    family = "control"
    Params = StopParams
    role = Role.STOP

    def execute(self, ctx: NodeContext) -> None:
        if self.params.status == "failed":
            raise NodeError("E_STOP", self.params.message or "stopped by a Stop node")
        return None

    def simulate(self, variables: dict[str, Any]) -> None:
        return None


NODE_TYPES: tuple[type[NodeType], ...] = (
    RoutineEntry, PlanRoutineEntry, RoutineExit, RoutineInvoke, Branch, If, FunctorBranch,
    CounterBranch, Repeat, PlannerSelect, Wait, Stop,
)
FUNCTORS: tuple = ()
