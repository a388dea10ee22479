"""Request and response models of the HTTP API and the server's WebSocket messages.

These models are the contract with the browser: the OpenAPI document is built
from them and ``web/src/generated/api.ts`` is generated from them
(``scripts/generate.py``), so the editor never re-declares a message by hand.
What the interpreter defines is reused, not copied: the program document
(:mod:`interpreter.program`), the compiler's :class:`~interpreter.compiler.Diagnostic`,
the catalog (:mod:`interpreter.catalog`), run errors and plan failures
(:mod:`interpreter.events`).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    GetJsonSchemaHandler,
    model_validator,
)
from pydantic.json_schema import JsonSchemaValue
from pydantic_core import CoreSchema

from interpreter.catalog import Catalog
from interpreter.compiler import Diagnostic
from interpreter.events import PlanFailure, RunError
from interpreter.faults import FaultSpec
from interpreter.program import Edge, Node, Program

PROTOCOL_VERSION = 1
"""Version of the contract between server and editor (these models, the run events, the
catalog): stated in ``GET /api/catalog`` and every WebSocket's hello; the editor, which is
generated with the same number, refuses a server whose number differs. Raise it with any
change an editor built before it would misread."""


class _ProgramSchema:
    """Gives a JSON object the schema of :class:`interpreter.program.Program`."""

    def __get_pydantic_json_schema__(self, _core: CoreSchema,
                                     handler: GetJsonSchemaHandler) -> JsonSchemaValue:
        return handler(Program.__pydantic_core_schema__)


ProgramDocument = Annotated[dict[str, Any], _ProgramSchema()]
"""A program document (docs/language.md §1): described by the
:class:`~interpreter.program.Program` model, kept as the JSON the client sent or the store
holds. It is not validated against that model here: a draft the compiler reports on (no
cell, an empty routine name) is still saved and served; the compiler judges programs."""


class ProgramInfo(BaseModel):
    """One entry of the program list."""

    name: str = Field(..., description="Program name (its file name in the workspace).")
    revision: int = Field(..., description="Current revision; grows by one per save.")


class ProgramList(BaseModel):
    """The programs of the workspace."""

    programs: list[ProgramInfo] = Field(..., description="Stored programs, sorted by name.")
    workspace: str = Field(..., description="Workspace folder the programs live in.")
    default: str | None = Field(
        None, description="The program the IDE opens when its address names none.")


class StoredProgram(BaseModel):
    """A program document with its name and revision."""

    name: str = Field(..., description="Program name.")
    revision: int = Field(..., description="Revision of this version.")
    program: ProgramDocument = Field(..., description="The program document (docs/language.md §1).")


class SaveRequest(BaseModel):
    """Body of a save: the program and the revision it was edited from."""

    program: ProgramDocument = Field(..., description="The program document to store.")
    revision: int = Field(
        0, ge=0,
        description="Revision the edit started from: 0 for a new program. A stale one is refused "
                    "with 409.")


class RestoreRequest(BaseModel):
    """Body of a restore: which earlier version becomes current."""

    revision: int = Field(..., ge=1, description="The kept revision to restore.")
    base_revision: int = Field(..., ge=0, description="The current revision the client knows.")


class HistoryEntry(BaseModel):
    """One kept earlier version of a program."""

    revision: int = Field(..., description="Revision number of that version.")
    saved_at: float = Field(..., description="When it was replaced, seconds since the epoch.")
    size: int = Field(0, ge=0, description="Size of that version's file, bytes.")


class History(BaseModel):
    """Earlier versions of a program, newest first."""

    name: str = Field(..., description="Program name.")
    revision: int = Field(..., description="Current revision.")
    versions: list[HistoryEntry] = Field(..., description="Kept versions, newest first.")


class CompileResponse(BaseModel):
    """Result of compiling a posted program."""

    ok: bool = Field(..., description="True when there is no error (warnings allowed).")
    diagnostics: list[Diagnostic] = Field(..., description="Every problem found.")


class CatalogResponse(Catalog):
    """The node catalog as served: the registry's catalog and the server's protocol version."""

    protocol: int = Field(..., description="Protocol version of the server (`PROTOCOL_VERSION`).")


SOURCE_DESCRIPTION = ("Where the file comes from: `shipped` (the samples of KiloBot), "
                      "`workspace` (the workspace's folder), or the `KILOBOT_SAMPLES` folder.")


class CellInfo(BaseModel):
    """One cell on the search path (shipped, workspace, KILOBOT_SAMPLES)."""

    name: str = Field(..., description="Cell name, as programs name it (its file name).")
    source: str = Field(..., description=SOURCE_DESCRIPTION)
    description: str = Field("", description="What the cell is for.")
    robot: str = Field("", description="Robot model.")
    tools: list[str] = Field(default_factory=list, description="Tool names, in index order.")
    devices: list[str] = Field(default_factory=list,
                               description="Service ids of the cell's devices.")
    frames: list[str] = Field(
        default_factory=list,
        description="Named frames a pose may be given in: `world`, then the cell's obstacles, "
                    "bins, pallets and conveyors.")
    error: str | None = Field(
        None, description="Why programs cannot use this cell (it does not load, or its name "
                          "is taken twice); None when they can.")


class SceneInfo(BaseModel):
    """One scene on the search path (objects to place in a cell for a simulated run)."""

    name: str = Field(..., description="Scene name, as runs name it (its file name).")
    source: str = Field(..., description=SOURCE_DESCRIPTION)
    cell: str | None = Field(
        None, description="The cell the scene names as the one it is written for, if any "
                          "(it is that cell's default scene; other cells may use it too).")
    description: str = Field("", description="What the scene contains.")
    object_types: list[str] = Field(default_factory=list,
                                    description="Names of the scene's object types.")
    needs: dict[str, list[str]] = Field(
        default_factory=dict,
        description="What a cell must have for this scene: names by kind (`bin`, `pallet`, "
                    "`conveyor`, `obstacle`, `tool`).")
    cells: list[str] = Field(
        default_factory=list, description="The cells (of those listed) that have all it needs.")
    error: str | None = Field(
        None, description="Why runs cannot use this scene (it does not load, or its name is "
                          "taken twice); None when they can.")


SPEED_MIN = 0.01
"""Slowest ``speed`` of a run (a hundredth of real time), as ``time_scale`` is at most 100."""


class RunRequest(BaseModel):
    """Start a run: a program (posted or stored) against the simulated services."""

    program: ProgramDocument | None = Field(
        None, description="The program document to run (takes precedence over `program_name`).")
    program_name: str | None = Field(None, description="A stored program to run instead.")
    scene: str | None = Field(
        None, description="Scene name (`GET /api/scenes`) to simulate; it must serve the "
                          "program's cell. None: the cell's default scene.")
    seed: int = Field(0, description="Seed of the simulation.")
    speed: float | None = Field(
        None, ge=0, description="How fast simulated time runs: 1 real time, 2 twice as fast, "
                                f"0.5 half as fast (at least {SPEED_MIN}); 0 as fast as "
                                "possible (no waiting). None: real time, or `time_scale`. "
                                "Give `speed` or `time_scale`, not both.")
    time_scale: float | None = Field(
        None, ge=0, le=100,
        description="Older way to say `speed`: wall-clock seconds per simulated second (1 real "
                    "time, 0.5 twice as fast, 0 as fast as possible), i.e. 1 / `speed`. "
                    "Give `speed` or `time_scale`, not both.",
        json_schema_extra={"deprecated": True})
    preplan: bool = Field(True, description="Plan the next plan-routine while the robot moves.")
    max_steps: int | None = Field(None, ge=1, description="Stop after this many node steps.")
    faults: list[FaultSpec] = Field([], max_length=100, description=(
        "Faults to inject (docs/language.md §8 *Faults*): each names a `node` or `service`, "
        "a `kind` (`plan_failure`, `error`, `timeout`, `drop`) and `times`."))
    breakpoints: list[str] = Field([], max_length=1000, description=(
        "Node ids (or `routine/node`) the run pauses before."))

    @model_validator(mode="after")
    def _one_speed(self) -> RunRequest:
        if self.speed is not None and self.time_scale is not None:
            raise ValueError("give `speed` or `time_scale`, not both (`time_scale` is "
                             "1 / `speed`)")
        if self.speed is not None and 0 < self.speed < SPEED_MIN:
            raise ValueError(f"`speed` must be 0 (as fast as possible) or at least "
                             f"{SPEED_MIN} (got {self.speed})")
        return self

    def wall_scale(self) -> float:
        """Wall-clock seconds per simulated second the run uses (0: as fast as possible)."""
        if self.speed is not None:
            return 0.0 if self.speed == 0 else 1.0 / self.speed
        return 1.0 if self.time_scale is None else self.time_scale


class PlanRecord(BaseModel):
    """One invocation of a plan-routine during the run (docs/language.md §8 `plans`)."""

    model_config = ConfigDict(extra="allow")

    routine: str = Field(..., description="The plan-routine invoked.")
    invocation: int = Field(..., description="Its invocation number, from 1 per routine.")
    node: str | None = Field(None, description="Id of the node that invoked it.")
    planning_s: float = Field(0.0, description="Time the planner took for this plan, seconds.")
    waiting_s: float = Field(
        0.0, description="Time the run waited for the plan at the invocation, seconds.")
    preplanned: bool = Field(
        False, description="The plan was made ahead of time, while the robot moved.")
    hit: bool = Field(
        False, description="The plan made ahead was used (its inputs equalled the variables).")
    result: str = Field("ok", description="`ok` or `failed: <reason>`.")
    failure: PlanFailure | None = Field(
        None, description="Why there is no plan; None when there is one.")
    preplan_errors: list[str] = Field([], description=(
        "Each time the pre-planner could not plan this invocation ahead (the path it guessed "
        "met a fault), why; the program then planned it when it got there. Empty when it "
        "could, or did not try."))


class RobotUsage(BaseModel):
    """What the robot did during the run (docs/language.md §8 `robot`)."""

    model_config = ConfigDict(extra="allow")

    motion_s: float = Field(0.0, description="Robot motion time, seconds.")
    trajectories: int = Field(0, description="Trajectories executed.")


class ObjectCounts(BaseModel):
    """Objects the run handled (docs/language.md §8 `objects`)."""

    model_config = ConfigDict(extra="allow")

    picked: int = Field(0, description="Objects picked.")
    placed: int = Field(0, description="Objects placed.")


class SafeStateAction(BaseModel):
    """One action of the run result's `safe_state` list (docs/services.md §7)."""

    model_config = ConfigDict(extra="allow")

    device: str = Field(
        ..., description="What was driven: `robot`, `robot/output/<port>`, a device id, or "
                         "`<device>/output/<port>`.")
    action: str = Field(..., description="`stop`, `off`, `on` or `keep`.")
    ok: bool = Field(..., description="The action was done (a `keep` always is).")
    error: str | None = Field(None, description="Why it was not done; None when it was.")


class FaultFired(FaultSpec):
    """A fault of the run request, with how often it fired."""

    fired: int = Field(0, description="How many times it fired.")


class ExceptionPort(BaseModel):
    """An exception port of a node."""

    routine: str = Field(..., description="Routine of the node.")
    node: str = Field(..., description="Node id.")
    port: str = Field(..., description="The exception port.")
    times: int | None = Field(None, description="How often the run took it (`taken` only).")


class ExceptionPaths(BaseModel):
    """Which exception ports of the program a run took (coverage of its exception paths)."""

    taken: list[ExceptionPort] = Field([], description="Ports the run left a node by.")
    untaken: list[ExceptionPort] = Field([], description="Ports the run never took.")


class BreakpointsRequest(BaseModel):
    """The nodes a run pauses before (replaces the run's breakpoints)."""

    model_config = ConfigDict(extra="forbid")

    breakpoints: list[str] = Field(..., max_length=1000, description=(
        "Node ids (or `routine/node`); empty: none."))


class RunResult(BaseModel):
    """The result of an ended run (docs/language.md §8), as ``app.runner.Run`` builds it.

    Keys this model does not declare are kept (``extra="allow"``). A result read back from
    the record of an aborted run has only ``status`` and ``error``; the other fields then
    hold their defaults."""

    model_config = ConfigDict(extra="allow")

    status: Literal["finished", "failed", "stopped", "aborted"] = Field(
        ..., description="How the run ended; `aborted`: the server stopped while it was going.")
    error: RunError | None = Field(
        None, description="Why it failed or was aborted; None when it did not.")
    steps: int = Field(0, description="Node steps executed.")
    wall_s: float = Field(0.0, description="Wall-clock time of the run, seconds.")
    # Plain defaults, not default_factory: pydantic copies them per instance, and the
    # JSON schema then shows a default, so the web types mark the fields always present.
    plans: list[PlanRecord] = Field([], description="Each invocation of a plan-routine, in order.")
    robot: RobotUsage = Field(RobotUsage(), description="What the robot did.")
    objects: ObjectCounts = Field(ObjectCounts(), description="Objects picked and placed.")
    variables: dict[str, Any] = Field(
        {}, description="The program's variables at the end of the run.")
    safe_state: list[SafeStateAction] = Field(
        [], description="What a stop or failure drove to the cell's safe state "
                        "(docs/services.md §7); empty when the run finished.")
    faults: list[FaultFired] = Field([], description="The faults injected, with how often "
                                                     "each fired.")
    exception_paths: ExceptionPaths = Field(
        ExceptionPaths(), description="The program's exception ports the run took, and not.")


class RunCounts(BaseModel):
    """What an ended run did, in numbers (from its result)."""

    steps: int = Field(0, description="Node steps executed.")
    plans: int = Field(0, description="Invocations of plan-routines.")
    picked: int = Field(0, description="Objects picked.")
    placed: int = Field(0, description="Objects placed.")


class RunSummary(BaseModel):
    """One run as listed: its state and figures, without its result."""

    run_id: str = Field(..., description="Run id, used in every run URL.")
    status: str = Field(
        ..., description="`starting`, `running`, `paused`, `finished`, `failed`, `stopped`, or "
                         "`aborted` (the server stopped while the run was going).")
    program: str = Field(..., description="Name of the program being run.")
    cell: str | None = Field(None, description="Cell the program names.")
    scene: str | None = Field(None, description="Scene simulated: the one the request named, "
                                                "else the cell's default scene (None: no scene "
                                                "serves the cell).")
    speed: float | None = Field(
        None, description="Speed of simulated time (1 real time, 0 as fast as possible); "
                          "None for runs of an older server.")
    started_at: float | None = Field(
        None, description="When the run was started, seconds since the epoch.")
    ended_at: float | None = Field(
        None, description="When it ended, seconds since the epoch; None while it is going.")
    events: int = Field(0, description="Events emitted so far.")
    counts: RunCounts | None = Field(
        None, description="What the run did; None until it has ended.")
    error_code: str | None = Field(
        None, description="Code of the run error (docs/language.md §8) when it failed or was "
                          "aborted; the message is in the result.")


class RunInfo(RunSummary):
    """State of a run, with its result once it has ended."""

    result: RunResult | None = Field(
        None, description="The run result (docs/language.md §8) once the run has ended.")


class RunList(BaseModel):
    """A page of the runs this server knows, newest first."""

    runs: list[RunSummary] = Field(..., description="Runs, newest first (going ones included).")
    total: int = Field(..., description="Runs this server knows in all.")
    offset: int = Field(..., description="Runs skipped before this page.")
    limit: int = Field(..., description="Most runs a page holds.")


class JointsResponse(BaseModel):
    """The robot's current joint positions (for "teach")."""

    joint_names: list[str] = Field(..., description="Joint names in the robot's order.")
    positions: list[float] = Field(..., description="Joint positions, radians.")
    tcp_pose: dict[str, Any] | None = Field(
        None, description="Pose of the active tool's TCP at those joints: in the world, or in "
                          "the frame asked for (then it names its `frame`).")
    source: str = Field(..., description="`run` (from the robot service) or `home` (the cell's).")


class TeachResponse(BaseModel):
    """Where the robot is now, and the target poses taught from it (``GET /api/scene/teach``)."""

    joint_names: list[str] = Field(..., description="Joint names in the robot's order.")
    positions: list[float] = Field(..., description="Joint positions now, radians.")
    tcp_pose: dict[str, Any] = Field(..., description=(
        "Pose of the active tool's TCP: in the world, or in the frame asked for (then it "
        "names its `frame`)."))
    object_pose: dict[str, Any] | None = Field(None, description=(
        "Pose for an object target (*Move object to pose*), in the same frame: the held "
        "object's pose, else the TCP pose with the grasp of the object type undone (never "
        "the tool's orientation as the object's); None when there is no grasp to undo."))
    object_from: str = Field("", description="Where `object_pose` comes from, or why there is none.")
    source: Literal["run", "home"] = Field(..., description=(
        "`run`: the robot of the run going on this cell; `home`: no run goes, the robot "
        "is at the cell's home (where a run starts)."))
    run_id: str | None = Field(None, description="The going run read, for `source` `run`.")


class ViewCamera(BaseModel):
    """The camera of one browser showing the 3D view."""

    client: int = Field(..., description="The 3D view's id for that browser.")
    position: list[float] = Field(..., description="Camera position in the world, metres.")
    look_at: list[float] = Field(..., description="The point the camera looks at, metres.")
    up: list[float] = Field(..., description="The world direction shown upwards.")
    fov: float = Field(..., description="Vertical field of view, radians.")
    aspect: float = Field(..., description="Width of the view divided by its height.")


class ViewsResponse(BaseModel):
    """Where each browser's 3D view looks from (to place or check things on screen)."""

    views: list[ViewCamera]


class BaseStep(BaseModel):
    """One step towards the TCP pose an offset is relative to, as the program states it."""

    kind: Literal["pose", "object", "joints", "offset"] = Field(..., description=(
        "`pose`: a TCP target (a pose, may name its `frame`); `object`: an object target "
        "(the TCP holds the object by its grasp); `joints`: joint positions; `offset`: a "
        "Relative move's offset from the step before, in `frame`."))
    value: Any = Field(..., description="The step's pose, joints or offset.")
    frame: Literal["tool", "world"] = Field("tool", description="Frame of an `offset` step.")
    object_type: str | None = Field(None, description=(
        "For an `object` step: the object type whose grasp holds it (None: the scene's first)."))


class RelativeTarget(BaseModel):
    """An offset parameter (a Relative move's): what it is relative to."""

    frame: Literal["tool", "world"] = Field("tool", description=(
        "`tool`: the offset is in the TCP frame of the base; `world`: a translation along "
        "world axes and a rotation about the TCP point in world axes."))
    base: list[BaseStep] = Field([], description=(
        "The steps from the last target the program fixes to the pose the offset is "
        "relative to, oldest first (the previous motion nodes); when the first is an "
        "`offset` or there is none, they start from the robot's TCP now."))


class SelectRequest(BaseModel):
    """Tell the 3D view which node parameter its gizmo edits."""

    cell: str = Field(..., description="Cell of the program being edited.")
    routine: str | None = Field(None, description="Routine of the selected node.")
    node: str | None = Field(None, description="Selected node id; None clears the gizmo.")
    param: str | None = Field(None, description="Parameter the gizmo edits, e.g. `target`.")
    kind: Literal["pose", "joints", "none"] = Field(
        "none", description="Whether that parameter is a pose or joint positions.")
    value: Any = Field(None, description="Its current value.")
    relative: RelativeTarget | None = Field(None, description=(
        "For an offset (kind `pose`): what it is relative to — the gizmo is drawn at the "
        "base moved by the offset, and a drag writes the offset back. None: an absolute pose."))
    variable: str | None = Field(None, description=(
        "When the value is a variable's (a node's `target_var`): its name. The gizmo edits "
        "the variable's initial value, and `param_edited` names it."))


class ReachRequest(BaseModel):
    """Is a target reachable by the cell's robot (IK)?"""

    cell: str = Field(..., description="Cell whose robot is asked.")
    value: Any = Field(..., description="The target: a pose (may name its `frame`).")
    target: Literal["tcp", "object"] = Field("tcp", description=(
        "`tcp`: a pose of the TCP; `object`: a pose of the held object (the TCP holds it by "
        "its grasp)."))
    object_type: str | None = Field(None, description="For `object`: the type whose grasp is used.")
    scene: str | None = Field(None, description="Scene whose object types' grasps are used.")
    relative: RelativeTarget | None = Field(None, description=(
        "For an offset: what it is relative to (then `value` is the offset)."))


class ReachResponse(BaseModel):
    """The answer of the cell's robot's inverse kinematics for a target."""

    reachable: bool = Field(..., description="Whether the robot can put its TCP there (IK, "
                                             "within the joint limits).")
    solutions: int = Field(0, description="Number of IK solutions found (at most 8).")
    message: str = Field("", description="The answer in words.")
    tcp_pose: dict[str, Any] | None = Field(None, description="The TCP pose asked of the IK, world.")


class ErrorDetail(BaseModel):
    """What was wrong with a request: a code, a message for people, where, and more fields
    some errors add (e.g. `diagnostics`, `current_revision`, `available`, `errors`)."""

    model_config = ConfigDict(extra="allow")

    code: str = Field(..., description="What kind of error, for programs: e.g. `not_found`, "
                                       "`invalid_request`, `unknown_scene`, `compile_errors`.")
    message: str = Field(..., description="What was wrong, for people.")
    where: str | None = Field(
        None, description="The part of the request at fault, e.g. `body.scene` or "
                          "`path.run_id`; None when it is not one part.")


class ErrorResponse(BaseModel):
    """Body of every 4xx and 5xx answer."""

    detail: ErrorDetail = Field(..., description="What was wrong.")


ERROR_CODES = {400: "bad_request", 401: "unauthorized", 403: "forbidden", 404: "not_found",
               405: "method_not_allowed", 409: "conflict", 413: "too_large",
               421: "misdirected_request", 422: "invalid_request", 429: "too_many_requests",
               500: "internal_error", 503: "unavailable", 507: "insufficient_storage"}
"""The ``code`` of an error answer that names none, by HTTP status."""


def error_code(status: int) -> str:
    """The ``code`` of an error answer that names none: :data:`ERROR_CODES`, else ``http_<status>``."""
    return ERROR_CODES.get(status, f"http_{status}")


def error_detail(status: int, detail: Any, where: str | None = None) -> dict[str, Any]:
    """The ``detail`` of an error answer (:class:`ErrorDetail`) from what was raised: a
    message, or a dict with a ``message`` and maybe a ``code``, a ``where`` and more fields."""
    if isinstance(detail, dict):
        extra = {k: v for k, v in detail.items() if k not in ("code", "message", "where")}
        return {"code": str(detail.get("code") or error_code(status)),
                "message": str(detail.get("message") or error_code(status).replace("_", " ")),
                "where": detail.get("where", where), **extra}
    return {"code": error_code(status), "message": str(detail), "where": where}


# --------------------------------------------------------------------------- WebSocket messages


class HelloMessage(BaseModel):
    """First message on every server WebSocket: protocol version and what follows."""

    type: Literal["hello"] = "hello"
    protocol: int = Field(PROTOCOL_VERSION,
                          description="Protocol version of the server (`PROTOCOL_VERSION`).")
    stream: str = Field(..., description="`run` or `scene`.")


class ParamEditedMessage(BaseModel):
    """The 3D gizmo moved: the selected node's parameter has a new value."""

    type: Literal["param_edited"] = "param_edited"
    routine: str | None = Field(None, description="Routine of the node.")
    node: str = Field(..., description="Node id.")
    param: str = Field(..., description="Parameter name.")
    value: Any = Field(..., description="New value (a pose, or joint positions).")
    variable: str | None = Field(None, description=(
        "Set when the gizmo edits a variable (the node's `target_var`): the new value is that "
        "variable's initial value, not the parameter's."))


class SceneStatusMessage(BaseModel):
    """State of the 3D scene (cell shown, run followed)."""

    type: Literal["scene_status"] = "scene_status"
    cell: str | None = Field(None, description="Cell shown.")
    run_id: str | None = Field(None, description="Run the robot follows, if any.")


class StreamEndMessage(BaseModel):
    """Last message of a run's event stream."""

    type: Literal["stream_end"] = "stream_end"
    run_id: str = Field(..., description="The run.")
    status: str = Field(..., description="Final status.")


SERVER_MESSAGES: list[type[BaseModel]] = [HelloMessage, ParamEditedMessage,
                                         SceneStatusMessage, StreamEndMessage]
"""Messages the server sends that are not run events (run events: interpreter.events)."""


class TemplateInfo(BaseModel):
    """A shipped application a new program can start from (*New* in the IDE)."""

    name: str = Field(..., description="Template name (the sample program it is).")
    title: str = Field(..., description="What the IDE calls it, e.g. `Bin picking`.")
    description: str = Field("", description="What the program does, in one line.")
    cell: str = Field(..., description="The cell it runs on.")
    scene: str | None = Field(
        None, description="The scene a run of it uses by default (its cell's default scene).")
    error: str | None = Field(
        None, description="Why the template cannot be used (its program or cell does not load).")


class TemplateList(BaseModel):
    """The templates *New* offers (besides an empty program), in the order offered."""

    templates: list[TemplateInfo] = Field(..., description="The templates.")


class TemplateProgram(BaseModel):
    """A template's program document."""

    name: str = Field(..., description="Template name.")
    program: ProgramDocument = Field(..., description="The program document (docs/language.md §1).")


class SnippetBody(BaseModel):
    """A snippet as saved: some nodes and the edges between them."""

    description: str = Field("", max_length=500, description="What the snippet does, in a line.")
    nodes: list[Node] = Field(..., min_length=1, max_length=200, description=(
        "Its nodes (no entry node); positions are relative to where it is inserted."))
    edges: list[Edge] = Field(default_factory=list, max_length=400,
                              description="Edges between its nodes.")


class SnippetDocument(SnippetBody):
    """A stored snippet."""

    name: str = Field(..., description="Snippet name.")


class SnippetInfo(BaseModel):
    """A snippet as listed."""

    name: str = Field(..., description="Snippet name.")
    description: str = Field("", description="What the snippet does.")
    nodes: int = Field(..., description="How many nodes it holds.")
    types: list[str] = Field(..., description="The node types it holds.")


class SnippetList(BaseModel):
    """The workspace's snippets, by name."""

    snippets: list[SnippetInfo] = Field(..., description="The snippets.")
