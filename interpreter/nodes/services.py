"""Service and device nodes: CallService and the sugar built on it."""

from __future__ import annotations

from typing import Any

from pydantic import Field

from interpreter.nodekit import Functor, NodeContext, NodeError, NodeType, Params, Port
from interpreter.rpc import ServiceError, ServiceTimeout
from interpreter.variables import AVAILABLE_UPON_EXECUTION, check_simulable, perception_var

SrvId = Field(..., min_length=1, json_schema_extra={"x-choices": "services"}, description="Service id of the cell, e.g. `camera`, `robot`.")
Timeout = Field(10.0, gt=0, le=3600, description="Seconds to wait for the answer before `timeout`.")


class CallServiceParams(Params):
    srv_id: str = SrvId
    method: str = Field(..., min_length=1, description="Method of the service, e.g. `capture`.")
    request_var: str | None = Field(None, json_schema_extra={"x-choices": "variables"}, description=(
        "Variable holding the request parameters (a dict); empty: use `request`."))
    request: dict[str, Any] = Field(default_factory=dict, description=(
        "Request parameters, used when `request_var` is empty."))
    response_save_var: str | None = Field(None, json_schema_extra={"x-choices": "variables"}, description=(
        "Variable the response is stored in; empty: the response is dropped."))
    timeout_s: float = Timeout


class CallService(NodeType):
    """Calls a method of a service; `ok` with the response saved, *error* or *timeout* else.

    The services of a cell are `camera`, `robot` and its devices (docs/language.md §9).
    """

    type = "CallService"
    family = "services"
    title = "Call service"
    Params = CallServiceParams
    ports = (Port("ok"), Port("error", exception=True), Port("timeout", exception=True))
    is_async = True

    def reads(self) -> set[str]:
        return {self.params.request_var} if self.params.request_var else set()

    def writes(self) -> set[str]:
        v = self.params.response_save_var
        if not v or v == perception_var(self.params.srv_id):
            return set()
        return {v}

    def system_writes(self) -> set[str]:
        v = self.params.response_save_var
        return {v} if v and v == perception_var(self.params.srv_id) else set()

    def services(self) -> set[str]:
        return {self.params.srv_id}

    async def execute(self, ctx: NodeContext) -> str:
        p = self.params
        req = ctx.vars.get(p.request_var) if p.request_var else p.request
        if not isinstance(req, dict):
            raise NodeError("E_BAD_REQUEST", f"request variable {p.request_var!r} does not hold "
                            f"a dict (it holds {type(req).__name__})")
        extra = {}
        if p.srv_id == "robot" and p.method == "execute_trajectory":
            extra["on_progress"] = self._progress(ctx)
        try:
            # a robot motion the robot stops short raises ServiceError `incomplete`: `error`
            result = await ctx.call(p.srv_id, p.method, req, p.timeout_s, **extra)
        except ServiceTimeout as e:
            ctx.exception = f"{p.srv_id}.{p.method}: timeout: {e.message}"
            return "timeout"
        except ServiceError as e:
            ctx.exception = f"{p.srv_id}.{p.method}: {e.code}: {e.message}"
            return "error"
        if p.response_save_var:
            ctx.set(p.response_save_var, result)
        forget_gone(ctx, result)
        return "ok"

    def _progress(self, ctx: NodeContext) -> Any:
        from interpreter.events import RobotProgress

        bus = ctx.bus

        def progress(d: Any) -> None:
            if bus.active and isinstance(d, dict):
                bus.emit(RobotProgress, routine=self.routine, node=self.node,
                         elapsed=float(d.get("t", 0.0)), fraction=float(d.get("fraction", 0.0)),
                         positions=list(d.get("positions") or []))

        return progress

    def simulate(self, variables: dict[str, Any]) -> str:
        if self.params.request_var:
            check_simulable(variables, [self.params.request_var])
        if self.params.response_save_var:
            variables[self.params.response_save_var] = AVAILABLE_UPON_EXECUTION
        predict_gone(self.params.srv_id, self.params.method, variables)
        return "ok"


def forget_gone(ctx: NodeContext, result: Any) -> None:
    """Drop from `placed_objects` the objects a device reports gone from the cell.

    A conveyor's `advance` answers `carried_away: [ids]`, a pallet's `reset` answers
    `removed: [ids]`; without this the planner would keep avoiding boxes long gone.
    """
    if not isinstance(result, dict):
        return
    gone = set()
    for key in ("carried_away", "removed"):
        ids = result.get(key)
        if isinstance(ids, list):
            gone |= {i for i in ids if isinstance(i, str)}
    placed = ctx.vars.get("placed_objects")
    if gone and isinstance(placed, list):
        keep = [o for o in placed if not (isinstance(o, dict) and o.get("id") in gone)]
        if len(keep) != len(placed):
            ctx.set("placed_objects", keep)


def predict_gone(srv_id: str, method: str, variables: dict[str, Any]) -> None:
    """What :func:`forget_gone` will do, as far as it can be known before the call.

    A conveyor's `advance` carries away what was placed on its belt: those objects leave
    `placed_objects` in the shadow too, so a plan made ahead still matches. Any other
    call that may remove objects (a pallet's `reset`) makes `placed_objects` known only
    upon execution.
    """
    env = variables.get("static_env")
    placed = variables.get("placed_objects")
    if not isinstance(env, dict) or not isinstance(placed, list):
        return
    dev = next((d for d in env.get("devices") or [] if d.get("id") == srv_id), None)
    if dev is None:
        return
    if dev.get("kind") == "pallet_pattern" and method == "reset":
        variables["placed_objects"] = AVAILABLE_UPON_EXECUTION
        return
    if dev.get("kind") != "conveyor" or method != "advance":
        return
    belts = env.get("conveyors") or []
    belt = next((c for c in belts if c.get("name") == dev.get("target")), None)
    if belt is None and len(belts) == 1:
        belt = belts[0]
    if belt is None:
        variables["placed_objects"] = AVAILABLE_UPON_EXECUTION
        return
    import numpy as np

    from planner.geometry import Pose, inverse

    T_belt_world = inverse(Pose.model_validate(belt["pose"]).matrix())
    half = np.asarray(belt["size"], dtype=float) / 2

    def on_belt(o: Any) -> bool:
        try:
            p = T_belt_world @ np.append(np.asarray(o["pose"]["position"], dtype=float), 1.0)
        except (KeyError, TypeError, ValueError):
            return False
        return bool(np.all(np.abs(p[:2]) <= half) and 0 <= p[2] <= 1.0)

    keep = [o for o in placed if not on_belt(o)]
    if len(keep) != len(placed):
        variables["placed_objects"] = keep


class CaptureParams(Params):
    srv_id: str = Field("camera", json_schema_extra={"x-choices": "services"}, min_length=1, description="Perception service id.")
    timeout_s: float = Timeout


class Capture(NodeType):
    """Takes an image: the perception result goes into `{srv_id}_perception`.

    Leaves through `ok` when objects were seen, `no_objects` when none were.
    """

    type = "Capture"
    family = "services"
    Params = CaptureParams
    ports = (Port("ok"), Port("no_objects"), Port("error", exception=True),
             Port("timeout", exception=True))
    sugar = True

    def system_writes(self) -> set[str]:
        return {perception_var(self.params.srv_id)}

    def services(self) -> set[str]:
        return {self.params.srv_id}

    def lower(self, b: Any) -> None:
        var = perception_var(self.params.srv_id)
        call = b.add(CallService, {"srv_id": self.params.srv_id, "method": "capture",
                                   "response_save_var": var, "timeout_s": self.params.timeout_s})
        check = b.add("FunctorBranch", {"functor": "has_objects", "args": {"var": var}}, "objects")
        b.link(call, "ok", check)
        b.link(call, "error", "error")
        b.link(call, "timeout", "timeout")
        b.link(check, "true", "ok")
        b.link(check, "false", "no_objects")


class SetDigitalOutputParams(Params):
    port: int = Field(..., ge=0, le=1023, description="Digital output number of the robot.")
    value: bool = Field(..., description="Level to set (true = on).")
    timeout_s: float = Timeout


class SetDigitalOutput(NodeType):
    """Sets a digital output of the robot (e.g. suction on/off); *error* if the robot refuses."""

    type = "SetDigitalOutput"
    family = "services"
    title = "Set digital output"
    Params = SetDigitalOutputParams
    ports = (Port("next"), Port("error", exception=True))
    sugar = True

    def services(self) -> set[str]:
        return {"robot"}

    def lower(self, b: Any) -> None:
        call = b.add(CallService, {"srv_id": "robot", "method": "set_digital_output",
                                   "request": {"port": self.params.port,
                                               "value": self.params.value},
                                   "timeout_s": self.params.timeout_s})
        b.link(call, "ok", "next")
        b.link(call, "error", "error")
        b.link(call, "timeout", "error")


class CheckDigitalInputParams(Params):
    port: int = Field(..., ge=0, le=1023, description="Digital input number of the robot.")
    expected: bool = Field(True, description="Leave through `true` when the input has this level.")
    timeout_s: float = Timeout


class CheckDigitalInput(NodeType):
    """Reads a digital input of the robot: `true` when it equals `expected`, else `false`."""

    type = "CheckDigitalInput"
    family = "services"
    title = "Check digital input"
    Params = CheckDigitalInputParams
    ports = (Port("true"), Port("false"))
    sugar = True

    def services(self) -> set[str]:
        return {"robot"}

    def lower(self, b: Any) -> None:
        var = b.hidden("input")
        call = b.add(CallService, {"srv_id": "robot", "method": "get_digital_input",
                                   "request": {"port": self.params.port},
                                   "response_save_var": var, "timeout_s": self.params.timeout_s})
        check = b.add("FunctorBranch", {"functor": "input_equals", "args": {
            "var": var, "expected": self.params.expected}}, "check")
        b.link(call, "ok", check)
        b.link(check, "true", "true")
        b.link(check, "false", "false")


class DetectObjectFallingParams(Params):
    port: int = Field(..., ge=0, le=1023, description=(
        "Digital input that is on while the tool holds the object (vacuum or force sensor)."))
    timeout_s: float = Timeout


class DetectObjectFalling(NodeType):
    """Checks that the tool still holds the object: `ok`, or *dropped* when the input is off.

    Dropped, the active tool's objects leave `picked_objects` (the program no longer holds
    them), so a retry perceives and plans for the part again where it fell.
    """

    type = "DetectObjectFalling"
    family = "services"
    title = "Detect object falling"
    Params = DetectObjectFallingParams
    ports = (Port("ok"), Port("dropped", exception=True))
    sugar = True

    def services(self) -> set[str]:
        return {"robot"}

    def lower(self, b: Any) -> None:
        var = b.hidden("input")
        call = b.add(CallService, {"srv_id": "robot", "method": "get_digital_input",
                                   "request": {"port": self.params.port},
                                   "response_save_var": var, "timeout_s": self.params.timeout_s})
        check = b.add("FunctorBranch", {"functor": "input_holds", "args": {"var": var}}, "check")
        release = b.add("FunctorVariableMutation", {"functor": "release_held", "args": {}},
                        "release")
        b.link(call, "ok", check)
        b.link(check, "true", "ok")
        b.link(check, "false", release)
        b.link(release, "next", "dropped")

    def system_writes(self) -> set[str]:
        return {"picked_objects"}


class ReleaseHeld(Functor):
    """The active tool holds nothing any more: its objects leave `picked_objects`."""

    name = "release_held"
    kind = "mutation"

    def reads(self) -> set[str]:
        return {"picked_objects", "active_tool"}

    def system_writes(self) -> set[str]:
        return {"picked_objects"}

    def __call__(self, variables: dict[str, Any]) -> dict[str, Any]:
        tool = variables.get("active_tool") or 0
        held = variables.get("picked_objects") or []
        return {"picked_objects": [o for o in held
                                   if not (isinstance(o, dict) and o.get("tool", 0) == tool)]}


NODE_TYPES: tuple[type[NodeType], ...] = (
    CallService, Capture, SetDigitalOutput, CheckDigitalInput, DetectObjectFalling,
)
FUNCTORS: tuple = (ReleaseHeld,)

