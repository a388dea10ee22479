"""Request and response models of the HTTP API and the server's WebSocket messages.

These models are the contract with the browser: the OpenAPI document is built
from them and ``web/src/generated/api.ts`` is generated from them
(``scripts/generate.py``), so the editor never re-declares a message by hand.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field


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
    program: dict[str, Any] = Field(..., description="The program document (docs/language.md §1).")


class SaveRequest(BaseModel):
    """Body of a save: the program and the revision it was edited from."""

    program: dict[str, Any] = Field(..., description="The program document to store.")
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


class History(BaseModel):
    """Earlier versions of a program, newest first."""

    name: str = Field(..., description="Program name.")
    revision: int = Field(..., description="Current revision.")
    versions: list[HistoryEntry] = Field(..., description="Kept versions, newest first.")


class Diagnostic(BaseModel):
    """One problem the compiler found (docs/language.md §7)."""

    severity: Literal["error", "warning", "info"] = Field(..., description="How bad it is.")
    code: str = Field(..., description="Stable code, e.g. `E_UNWIRED_PORT`.")
    routine: str | None = Field(None, description="Routine the problem is in.")
    node: str | None = Field(None, description="Node id the problem is at, if any.")
    port: str | None = Field(None, description="Out-port the problem is at, if any.")
    message: str = Field(..., description="What is wrong, for people.")


class CompileResponse(BaseModel):
    """Result of compiling a posted program."""

    ok: bool = Field(..., description="True when there is no error (warnings allowed).")
    diagnostics: list[Diagnostic] = Field(..., description="Every problem found.")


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


class RunRequest(BaseModel):
    """Start a run: a program (posted or stored) against the simulated services."""

    program: dict[str, Any] | None = Field(
        None, description="The program document to run (takes precedence over `program_name`).")
    program_name: str | None = Field(None, description="A stored program to run instead.")
    scene: str | None = Field(None, description="Scene name (samples/scenes) to simulate.")
    seed: int = Field(0, description="Seed of the simulation.")
    time_scale: float = Field(
        1.0, ge=0, le=100,
        description="Multiplies every simulated duration (robot motion, Wait): 1 is real time, "
                    "0.5 twice as fast, 0 as fast as possible.")
    preplan: bool = Field(True, description="Plan the next plan-routine while the robot moves.")
    max_steps: int | None = Field(None, ge=1, description="Stop after this many node steps.")


class RunResultError(BaseModel):
    """Why a run failed or was aborted (docs/language.md §8 `error`)."""

    model_config = ConfigDict(extra="allow")

    code: str = Field(..., description="Stable code, e.g. `E_UNHANDLED_EXCEPTION`, `E_ABORTED`.")
    routine: str | None = Field(None, description="Routine the error happened in, if any.")
    node: str | None = Field(None, description="Node id the error happened at, if any.")
    message: str = Field("", description="What went wrong, for people.")


class PlanOptionFailure(BaseModel):
    """Why one option of a PlannerSelect cannot be planned (none of them could)."""

    model_config = ConfigDict(extra="allow")

    select: str | None = Field(None, description="Id of the PlannerSelect node of the option.")
    option: str = Field("", description="The option (out-port) of that PlannerSelect.")
    path: list[str] = Field([], description=(
        "The options chosen from the first PlannerSelect of the plan-routine to this one."))
    node: str | None = Field(None, description="Node the planner could not satisfy, if known.")
    routine: str | None = Field(None, description="Routine of that node.")
    constraint: str = Field("", description=(
        "The constraint that could not be met; `not_tried` when the plan budget ran out first."))
    message: str = Field("", description="Why this option has no plan, for people.")


class PlanFailureInfo(BaseModel):
    """Why the planner found no plan for an invocation of a plan-routine."""

    model_config = ConfigDict(extra="allow")

    node: str | None = Field(None, description="Node the planner could not satisfy, if known.")
    routine: str | None = Field(None, description="Routine of that node.")
    constraint: str = Field("", description="The constraint that could not be met.")
    message: str = Field("", description="Why there is no plan, for people.")
    counts: dict[str, Any] = Field({}, description="Counts the planner gathered while searching.")
    options: list[PlanOptionFailure] = Field([], description=(
        "When no option of the routine's PlannerSelects can be planned (`constraint` "
        "`no_option`, `node` the first PlannerSelect): each option's own reason, one entry "
        "per path through the PlannerSelects; else empty."))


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
    failure: PlanFailureInfo | None = Field(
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


class RunResult(BaseModel):
    """The result of an ended run (docs/language.md §8), as ``app.runner.Run`` builds it.

    Keys this model does not declare are kept (``extra="allow"``). A result read back from
    the record of an aborted run has only ``status`` and ``error``; the other fields then
    hold their defaults."""

    model_config = ConfigDict(extra="allow")

    status: Literal["finished", "failed", "stopped", "aborted"] = Field(
        ..., description="How the run ended; `aborted`: the server stopped while it was going.")
    error: RunResultError | None = Field(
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


class RunInfo(BaseModel):
    """State of a run."""

    run_id: str = Field(..., description="Run id, used in every run URL.")
    status: str = Field(
        ..., description="`starting`, `running`, `paused`, `finished`, `failed`, `stopped`, or "
                         "`aborted` (the server stopped while the run was going).")
    program: str = Field(..., description="Name of the program being run.")
    scene: str | None = Field(None, description="Scene simulated.")
    events: int = Field(0, description="Events emitted so far.")
    result: RunResult | None = Field(
        None, description="The run result (docs/language.md §8) once the run has ended.")


class RunList(BaseModel):
    """Runs this server knows, newest first."""

    runs: list[RunInfo] = Field(..., description="Runs, newest first.")


class JointsResponse(BaseModel):
    """The robot's current joint positions (for "teach")."""

    joint_names: list[str] = Field(..., description="Joint names in the robot's order.")
    positions: list[float] = Field(..., description="Joint positions, radians.")
    tcp_pose: dict[str, Any] | None = Field(
        None, description="Pose of the active tool's TCP at those joints: in the world, or in "
                          "the frame asked for (then it names its `frame`).")
    source: str = Field(..., description="`run` (from the robot service) or `home` (the cell's).")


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


class SelectRequest(BaseModel):
    """Tell the 3D view which node parameter its gizmo edits."""

    cell: str = Field(..., description="Cell of the program being edited.")
    routine: str | None = Field(None, description="Routine of the selected node.")
    node: str | None = Field(None, description="Selected node id; None clears the gizmo.")
    param: str | None = Field(None, description="Parameter the gizmo edits, e.g. `target`.")
    kind: Literal["pose", "joints", "none"] = Field(
        "none", description="Whether that parameter is a pose or joint positions.")
    value: Any = Field(None, description="Its current value.")


class ErrorResponse(BaseModel):
    """Body of every 4xx answer."""

    detail: Any = Field(..., description="What was wrong with the request, for people.")


# --------------------------------------------------------------------------- WebSocket messages


class HelloMessage(BaseModel):
    """First message on every server WebSocket: protocol version and what follows."""

    type: Literal["hello"] = "hello"
    protocol: int = Field(1, description="Protocol version of the server's messages.")
    stream: str = Field(..., description="`run` or `scene`.")


class ParamEditedMessage(BaseModel):
    """The 3D gizmo moved: the selected node's parameter has a new value."""

    type: Literal["param_edited"] = "param_edited"
    routine: str | None = Field(None, description="Routine of the node.")
    node: str = Field(..., description="Node id.")
    param: str = Field(..., description="Parameter name.")
    value: Any = Field(..., description="New value (a pose, or joint positions).")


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


SERVER_MESSAGES = [HelloMessage, ParamEditedMessage, SceneStatusMessage, StreamEndMessage]
"""Messages the server sends that are not run events (run events: interpreter.events)."""
