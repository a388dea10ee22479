"""The service protocol: JSON text frames over one WebSocket.

Every service outside the interpreter (perception, robot, devices) speaks it; the
simulated services of ``app/sim`` and real adapters alike. ``docs/services.md``
describes it for someone writing an adapter in another language; the models here
are the single definition.

A request ``{"id", "service", "method", "params", "ts"}`` is answered by exactly one
response with the same ``id`` carrying either ``result`` or ``error``; zero or more
progress notifications with that ``id`` may come first. A server may also send
:class:`Event` frames (no ``id``) at any time: a robot's protective or emergency stop.
"""

from __future__ import annotations

import json
import math
import re
import time
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from planner.cell import BoxShape, CylinderShape
from planner.geometry import Pose

PROTOCOL_VERSION = 1
"""Version of this protocol; offered as the WebSocket subprotocol ``kilobot.services.1``."""

SUBPROTOCOL = f"kilobot.services.{PROTOCOL_VERSION}"
"""WebSocket subprotocol name; a server selects it when the client offers it."""

MAX_FRAME_BYTES = 4 * 1024 * 1024
"""Largest request or response frame, in bytes (UTF-8). Larger requests are refused."""

ErrorCode = Literal[
    "bad_message",
    "unknown_service",
    "unknown_method",
    "bad_params",
    "refused",
    "internal",
    "timeout",
    "disconnected",
    "incomplete",
]
"""Error codes. ``timeout`` and ``disconnected`` are produced by the client itself,
``incomplete`` by the interpreter for a motion the robot answered ``completed: false``."""

ERROR_CODES: tuple[str, ...] = ErrorCode.__args__  # type: ignore[attr-defined]


def now() -> float:
    """The protocol's timestamp: seconds since the Unix epoch."""
    return time.time()


class _Frame(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Request(_Frame):
    """A call of ``method`` on ``service``, sent by the client."""

    id: str = Field(..., min_length=1, max_length=200, description="Unique among the calls in flight on this connection; the response repeats it.")
    service: str = Field(..., min_length=1, description="Service id, e.g. `camera`, `robot`, `vibrator`.")
    method: str = Field(..., min_length=1, description="Method name, e.g. `capture`.")
    params: dict[str, Any] = Field(default_factory=dict, description="Method parameters (a JSON object).")
    ts: float = Field(default_factory=now, description="Send time, seconds since the Unix epoch.")


class ErrorBody(_Frame):
    """Why a call failed."""

    code: ErrorCode = Field(..., description="Machine-readable error code.")
    message: str = Field(..., description="Human-readable explanation naming what was wrong.")


class Response(_Frame):
    """The one answer to a request: exactly one of ``result`` and ``error``."""

    id: str | None = Field(..., description="The request's id; null only when the request's id could not be read.")
    ts: float = Field(default_factory=now, description="Send time, seconds since the Unix epoch.")
    result: dict[str, Any] | None = Field(None, description="The method's result (a JSON object).")
    error: ErrorBody | None = Field(None, description="Set instead of `result` when the call failed.")

    @model_validator(mode="after")
    def _one_of(self) -> Response:
        if (self.result is None) == (self.error is None):
            raise ValueError("a response carries exactly one of `result` and `error`")
        return self


class Progress(_Frame):
    """A progress notification for a call still running; any number may precede its response."""

    id: str = Field(..., description="The request's id.")
    ts: float = Field(default_factory=now, description="Send time, seconds since the Unix epoch.")
    progress: dict[str, Any] = Field(..., description="Method-specific progress data.")


EventKind = Literal["protective_stop", "emergency_stop", "protective_stop_cleared"]
"""Events a service reports on its own. ``protective_stop`` and ``emergency_stop`` stop
every run using the service; motion stays refused until the stop is cleared
(``robot.reset_protective_stop``), which is reported as ``protective_stop_cleared``."""

STOP_EVENTS: frozenset[str] = frozenset({"protective_stop", "emergency_stop"})
"""Events that stop the run (docs/language.md §8: status ``failed``, code ``E_ROBOT_STOP``)."""


class Event(_Frame):
    """Something a service reports on its own (not an answer to a call), sent to every client."""

    event: EventKind = Field(..., description="What happened.")
    service: str = Field(..., min_length=1, description="Service id that reports it, e.g. `robot`.")
    ts: float = Field(default_factory=now, description="Send time, seconds since the Unix epoch.")
    reason: str = Field("", description="Why, as the service tells it (e.g. `collision at wrist_3_joint`).")


def error_response(request_id: str | None, code: str, message: str) -> Response:
    """An error response."""
    return Response(id=request_id, error=ErrorBody(code=code, message=message))


def dumps(frame: BaseModel) -> str:
    """Serialise a frame to its JSON text (NaN and infinity are not allowed).

    Unset optional fields are left out, except a response's ``id`` (null when unknown).
    """
    data = frame.model_dump(mode="python", exclude_none=True)
    if isinstance(frame, Response):
        data = {"id": frame.id, **data}
    return json.dumps(data, allow_nan=False, default=_json_default)


def _json_default(o: Any) -> Any:
    if hasattr(o, "tolist"):  # numpy arrays and scalars
        return o.tolist()
    if isinstance(o, BaseModel):
        return o.model_dump(mode="json")
    raise TypeError(f"{type(o).__name__} is not JSON serialisable")


class FrameError(ValueError):
    """A frame that is not a valid protocol message; ``request_id`` is the id if readable."""

    def __init__(self, message: str, request_id: str | None = None):
        super().__init__(message)
        self.request_id = request_id


_ID_RE = re.compile(r'"id"\s*:\s*"([^"\\]{1,200})"')


def sniff_id(text: str) -> str | None:
    """The request id of a frame too large or too broken to parse, if it can be seen."""
    m = _ID_RE.search(text[:2000])
    return m.group(1) if m else None


def _validation_message(err: ValidationError, what: str) -> str:
    parts = []
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"]) or "(top level)"
        parts.append(f"{loc}: {e['msg']}")
    return f"{what}: " + "; ".join(parts)


def parse_request(text: str | bytes) -> Request:
    """Parse one request frame, raising :class:`FrameError` that names what was wrong."""
    if isinstance(text, bytes):
        raise FrameError("binary frames are not supported; send JSON text frames")
    if len(text.encode("utf-8")) > MAX_FRAME_BYTES:
        raise FrameError(f"frame exceeds the {MAX_FRAME_BYTES} byte limit", sniff_id(text))
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise FrameError(f"not valid JSON: {e}", sniff_id(text)) from None
    except RecursionError:
        raise FrameError("JSON nested too deeply", sniff_id(text)) from None
    if not isinstance(data, dict):
        raise FrameError("a request must be a JSON object")
    rid = data.get("id") if isinstance(data.get("id"), str) else None
    try:
        return Request.model_validate(data)
    except ValidationError as e:
        raise FrameError(_validation_message(e, "bad request"), rid) from None
    except RecursionError:
        raise FrameError("params nested too deeply", rid) from None


def parse_server_frame(text: str | bytes) -> Response | Progress | Event:
    """Parse a frame sent by a server (a response, a progress notification or an event)."""
    if isinstance(text, bytes):
        raise FrameError("binary frame from the server")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise FrameError(f"not valid JSON: {e}") from None
    except RecursionError:
        raise FrameError("JSON nested too deeply") from None
    if not isinstance(data, dict):
        raise FrameError("a server frame must be a JSON object")
    model: type[Response | Progress | Event] = (
        Progress if "progress" in data else Event if "event" in data else Response)
    try:
        return model.model_validate(data)
    except ValidationError as e:
        raise FrameError(_validation_message(e, f"bad {model.__name__.lower()}")) from None
    except RecursionError:
        raise FrameError(f"{model.__name__.lower()} nested too deeply") from None


# --------------------------------------------------------------------------- payload formats


class TrajectoryPoint(BaseModel):
    """One sample of a joint trajectory."""

    model_config = ConfigDict(extra="forbid")

    t: float = Field(..., description="Time from the trajectory's start, seconds; the first point has t = 0.")
    positions: list[float] = Field(..., description="Joint positions, radians, in `joint_names` order.")
    velocities: list[float] | None = Field(None, description="Joint velocities, rad/s (optional).")
    accelerations: list[float] | None = Field(None, description="Joint accelerations, rad/s² (optional).")


class Trajectory(BaseModel):
    """A time-parameterised joint trajectory (the `execute_trajectory` params)."""

    model_config = ConfigDict(extra="forbid")

    joint_names: list[str] = Field(..., description="Names of the arm joints, in the robot's order.")
    points: list[TrajectoryPoint] = Field(..., min_length=1, description="Samples, increasing in time.")

    @property
    def duration(self) -> float:
        """Time of the last point, seconds."""
        return self.points[-1].t


class Symmetry(BaseModel):
    """A rotational symmetry of an object about one of its axes."""

    model_config = ConfigDict(extra="forbid")

    axis: Literal["x", "y", "z"] = Field("z", description="Axis of the object's frame.")
    order: int = Field(1, ge=1, description="The object looks the same after turns of 2π/order.")


class Grasp(BaseModel):
    """A way to hold an object: the TCP pose in the object's frame, for one tool."""

    model_config = ConfigDict(extra="forbid")

    id: str = Field(..., description="Grasp id, unique for the object type, e.g. `g0`.")
    tool: str = Field(..., description="Name of the cell tool this grasp is for.")
    pose: Pose = Field(..., description="T_object_tcp: the TCP pose in the object's frame (TCP z points into the object).")
    symmetry: int = Field(1, ge=1, description="The TCP may also turn about its z by k·2π/symmetry.")


class PerceivedObject(BaseModel):
    """One object as the perception service reports it."""

    model_config = ConfigDict(extra="forbid")

    id: str = Field(..., description="Object id, stable while the object exists, e.g. `part_a_3`.")
    type: str = Field(..., description="Object type name of the scene.")
    dimensions: tuple[float, float, float] = Field(..., description="Size of its bounding box along its x, y, z, metres.")
    shape: BoxShape | CylinderShape = Field(..., discriminator="type", description="Collision shape, centred on the object frame.")
    pose: Pose = Field(..., description="Pose of the shape's centre in the world frame.")
    symmetry: Symmetry = Field(default_factory=Symmetry, description="Rotational symmetry of the object.")
    mass: float = Field(..., ge=0, description="Mass, kg.")
    grasps: list[Grasp] = Field(default_factory=list, description="Grasp candidates.")
    meta: dict[str, Any] = Field(default_factory=dict, description="Free-form extra data.")


class PerceptionResult(BaseModel):
    """The result of `capture`: the objects the camera sees, sorted by id."""

    model_config = ConfigDict(extra="forbid")

    frame: Literal["world"] = Field("world", description="Frame of every pose.")
    timestamp: float = Field(..., description="Time the image was taken, seconds since the Unix epoch.")
    objects: list[PerceivedObject] = Field(default_factory=list, description="Objects, sorted by id.")


def finite(values: list[float]) -> bool:
    """True if every value is a finite float."""
    return all(math.isfinite(v) for v in values)
