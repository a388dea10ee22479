"""The cell: one workstation — robot, tools, static geometry, camera, pallets, devices.

A cell file is YAML or JSON validated by :class:`Cell`. Field descriptions are
the documentation users read (``docs/cells.md`` is generated from them by
``scripts/generate.py``). See :func:`load_cell`.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from planner.geometry import WORLD_FRAME, Pose

# --------------------------------------------------------------------------- shapes


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class BoxShape(_Strict):
    """An axis-aligned box in its own frame, centred on the frame origin."""

    type: Literal["box"] = "box"
    half_extents: tuple[float, float, float] = Field(
        ..., description="Half sizes along x, y, z in metres."
    )

    @model_validator(mode="after")
    def _positive(self) -> BoxShape:
        if any(not (h > 0 and math.isfinite(h)) for h in self.half_extents):
            raise ValueError("half_extents must be positive")
        return self


class CylinderShape(_Strict):
    """A cylinder along its frame's z axis, centred on the frame origin."""

    type: Literal["cylinder"] = "cylinder"
    radius: float = Field(..., gt=0, description="Radius in metres.")
    length: float = Field(..., gt=0, description="Length along z in metres.")


class SphereShape(_Strict):
    """A sphere centred on its frame origin."""

    type: Literal["sphere"] = "sphere"
    radius: float = Field(..., gt=0, description="Radius in metres.")


class MeshShape(_Strict):
    """A triangle mesh file (STL, OBJ, DAE…), relative paths resolved from the cell file."""

    type: Literal["mesh"] = "mesh"
    path: str = Field(..., description="Mesh file; relative to the cell file's folder.")
    scale: tuple[float, float, float] = Field((1.0, 1.0, 1.0), description="Scale per axis.")


Shape = Annotated[BoxShape | CylinderShape | SphereShape | MeshShape, Field(discriminator="type")]


class Obstacle(_Strict):
    """A static collision object of the cell (table, wall, conveyor frame…)."""

    name: str = Field(..., description="Unique name; failures and the 3D view use it.")
    shape: Shape
    pose: Pose = Field(default_factory=Pose, description="Pose of the shape in the world frame.")
    color: tuple[float, float, float] = Field(
        (0.6, 0.6, 0.65), description="RGB colour in [0, 1] for the 3D view."
    )


class ToolGeometry(_Strict):
    """One collision shape of a tool, posed relative to the robot's flange."""

    shape: Shape
    pose: Pose = Field(default_factory=Pose, description="Pose wrt the flange frame.")


# --------------------------------------------------------------------------- robot and tools

BUNDLED_ROBOTS: dict[str, dict[str, str]] = {
    "ur5": {
        "urdf": "ur_description/urdf/ur5_robot.urdf",
        "srdf": "ur_description/srdf/ur5.srdf",
        "flange": "tool0",
        "kind": "ur",
    },
    "ur10": {
        "urdf": "ur_description/urdf/ur10_robot.urdf",
        "srdf": "ur_description/srdf/ur5.srdf",
        "flange": "tool0",
        "kind": "ur",
    },
    "panda": {
        "urdf": "panda_description/urdf/panda.urdf",
        "srdf": "panda_description/srdf/panda.srdf",
        "flange": "panda_link8",
        "kind": "generic",
    },
}
"""Robots shipped by ``example-robot-data``, by the name a cell uses."""


class RobotSpec(_Strict):
    """The arm: a bundled model by name, or a URDF + SRDF of your own."""

    model: str | None = Field(
        None, description=f"Bundled robot name: one of {', '.join(BUNDLED_ROBOTS)}."
    )
    urdf: str | None = Field(
        None, description="URDF path (instead of `model`). Its relative mesh paths are read "
        "from its own folder; `package://` ones from `package_dirs`, then its folder and each "
        "folder above. Continuous joints get limits of ±2π.")
    srdf: str | None = Field(
        None, description="SRDF path with the disabled self-collision pairs. Without it they "
        "are computed from the URDF's meshes (cached, with a warning); `kilobot cells CELL "
        "--write-srdf OUT` writes them to an SRDF to review and use here.")
    package_dirs: list[str] = Field(
        default_factory=list, description="Folders that `package://` URIs are resolved in."
    )
    flange_frame: str | None = Field(
        None, description="Frame the tools are mounted on (default: the bundled model's)."
    )
    base_pose: Pose = Field(default_factory=Pose, description="Pose of the robot base in the world.")
    home: list[float] = Field(..., description="Home joint positions in radians.")
    velocity_limits: list[float] | None = Field(
        None, description="Joint velocity limits in rad/s (default: the URDF's)."
    )
    acceleration_limits: list[float] | None = Field(
        None, description="Joint acceleration limits in rad/s² (default: 4 × velocity limits)."
    )

    @model_validator(mode="after")
    def _one_source(self) -> RobotSpec:
        if self.model is None and self.urdf is None:
            raise ValueError("give either `model` (a bundled robot) or `urdf` + `srdf`")
        if self.model is not None and self.urdf is not None:
            raise ValueError("give `model` or `urdf`, not both")
        if self.model is not None and self.model not in BUNDLED_ROBOTS:
            raise ValueError(
                f"unknown bundled robot {self.model!r}; known: {', '.join(BUNDLED_ROBOTS)}"
            )
        if self.urdf is not None and self.flange_frame is None:
            raise ValueError("a custom `urdf` needs `flange_frame`")
        for name in ("velocity_limits", "acceleration_limits"):
            lim = getattr(self, name)
            if lim is not None and any(not (v > 0 and math.isfinite(v)) for v in lim):
                raise ValueError(f"{name} must be positive")
        if not all(math.isfinite(v) for v in self.home):
            raise ValueError("home must be finite")
        return self


class SuctionZone(_Strict):
    """A separately switched part of a suction cup, for picking several objects at once."""

    name: str = Field(..., description="Zone name, e.g. `left`.")
    offset: tuple[float, float] = Field(
        ..., description="Centre of the zone in the TCP's x-y plane, metres."
    )
    size: tuple[float, float] = Field(..., description="Zone size along TCP x and y, metres.")
    output: int = Field(..., ge=0, description="Digital output that switches this zone.")


class _ToolBase(_Strict):
    name: str = Field(..., description="Tool name, unique in the cell.")
    tcp: Pose = Field(
        default_factory=Pose, description="Tool centre point wrt the flange; z points out of the tool."
    )
    geometry: list[ToolGeometry] = Field(
        default_factory=list, description="Collision shapes of the tool, wrt the flange."
    )
    outputs: list[int] = Field(
        default_factory=list,
        description="Digital outputs that drive the tool (on = grip). Setting any of them on attaches objects at the TCP.",
    )
    max_payload: float = Field(10.0, gt=0, description="Largest mass the tool can hold, kg.")


class SuctionTool(_ToolBase):
    """A vacuum suction cup (or pad)."""

    kind: Literal["suction"] = "suction"
    size: tuple[float, float] = Field(
        ..., description="Suction area along TCP x and y, metres."
    )
    zones: list[SuctionZone] = Field(
        default_factory=list, description="Zones for multi-pick; empty means one zone."
    )


class ParallelJawTool(_ToolBase):
    """A two-finger parallel-jaw gripper closing along TCP y."""

    kind: Literal["parallel_jaw"] = "parallel_jaw"
    max_opening: float = Field(..., gt=0, description="Largest finger opening, metres.")
    min_opening: float = Field(0.0, ge=0, description="Smallest finger opening, metres.")
    finger_depth: float = Field(0.03, gt=0, description="How far the fingers reach past the TCP, metres.")


Tool = Annotated[SuctionTool | ParallelJawTool, Field(discriminator="kind")]


# --------------------------------------------------------------------------- cell furniture


class Camera(_Strict):
    """The camera of the perception service; it sees objects inside its view cone."""

    id: str = Field("camera", description="Service id of the perception service.")
    pose: Pose = Field(
        ..., description="Camera pose in the world; it looks along its +z axis."
    )
    fov: tuple[float, float] = Field(
        (1.0, 0.8), description="Horizontal and vertical field of view, radians."
    )
    range: tuple[float, float] = Field((0.2, 3.0), description="Near and far limits, metres.")


class Bin(_Strict):
    """An open box that objects lie in; its floor and four walls become obstacles."""

    name: str = Field(..., description="Bin name; scenes place objects `in` it.")
    pose: Pose = Field(..., description="Pose of the centre of the bin's inner floor.")
    inner_size: tuple[float, float, float] = Field(..., description="Inner length, width, height.")
    wall: float = Field(0.01, gt=0, description="Wall and floor thickness, metres.")


class Pallet(_Strict):
    """A pallet that boxes are stacked on."""

    name: str = Field(..., description="Pallet name; PalletizationMove and scenes refer to it.")
    pose: Pose = Field(..., description="Pose of the centre of the pallet's top surface.")
    size: tuple[float, float] = Field(..., description="Length and width of the top, metres.")
    height: float = Field(0.14, gt=0, description="Height of the pallet itself, metres.")
    max_stack_height: float = Field(1.2, gt=0, description="Highest allowed stack, metres.")


class Conveyor(_Strict):
    """A belt conveyor: boxes arrive at (or leave from) its pick/place spot."""

    name: str = Field(..., description="Conveyor name.")
    pose: Pose = Field(..., description="Pose of the centre of the belt surface.")
    size: tuple[float, float] = Field(..., description="Belt length (along x) and width.")
    height: float = Field(0.8, gt=0, description="Height of the belt above the floor.")


class Device(_Strict):
    """An external device reached as a service."""

    id: str = Field(..., description="Service id, e.g. `vibrator`.")
    kind: Literal["vibrator", "conveyor", "pallet_pattern", "io"] = Field(
        ..., description="What the simulated service behind this id does."
    )
    target: str | None = Field(
        None, description="The bin, conveyor or pallet the device acts on."
    )


OutputSafe = Literal["keep", "off", "on"]
DeviceSafe = Literal["off", "keep"]


class SafeState(_Strict):
    """Where outputs and devices go when a run stops, fails, loses a service or the server
    shuts down: the runtime drives every output the run switched and every device the run
    called to this state (best effort, each call with a short timeout; a run that finishes
    is left as its program left it), always stops the robot's motion, and records each
    action in the run result's `safe_state` (docs/services.md §7)."""

    outputs: dict[int, OutputSafe] = Field(default_factory=dict, description=(
        "Per robot digital output (port number): `keep` (leave it as it is, e.g. the suction "
        "of a held part, so it is not dropped), `off` or `on`. Outputs not listed follow "
        "`default_output`."))
    default_output: OutputSafe = Field("keep", description=(
        "Safe state of robot outputs not listed in `outputs`."))
    devices: dict[str, DeviceSafe] = Field(default_factory=dict, description=(
        "Per device id: `off` (a vibrator or conveyor is stopped, an `io` device's outputs "
        "the run switched on are switched off) or `keep`. Devices not listed are `off`."))

    def output(self, port: int) -> str:
        """The safe state of robot output ``port``."""
        return self.outputs.get(port, self.default_output)

    def device(self, srv_id: str) -> str:
        """The safe state of device ``srv_id``."""
        return self.devices.get(srv_id, "off")


class Cell(_Strict):
    """One workstation."""

    name: str = Field(..., description="Cell name; programs name it in `cell`.")
    description: str = Field("", description="What this cell is for.")
    robot: RobotSpec
    tools: list[Tool] = Field(..., min_length=1, description="Tools; index 0 is active at start.")
    obstacles: list[Obstacle] = Field(default_factory=list, description="Static collision objects.")
    bins: list[Bin] = Field(default_factory=list)
    pallets: list[Pallet] = Field(default_factory=list)
    conveyors: list[Conveyor] = Field(default_factory=list)
    camera: Camera
    devices: list[Device] = Field(default_factory=list)
    safe_state: SafeState = Field(default_factory=SafeState, description=(
        "Safe state of outputs and devices, applied when a run stops, fails, loses a "
        "service or the server shuts down (defaults: devices off, outputs kept)."))
    source: str | None = Field(None, description="Set by the loader: the file this cell came from.")

    @model_validator(mode="after")
    def _unique_names(self) -> Cell:
        problems: list[str] = []
        for what, items in (
            ("tool", [t.name for t in self.tools]),
            ("obstacle/bin/pallet/conveyor", [o.name for o in self.obstacles]
             + [b.name for b in self.bins] + [p.name for p in self.pallets]
             + [c.name for c in self.conveyors]),
            ("device", [d.id for d in self.devices] + [self.camera.id, "robot"]),
        ):
            dup = sorted({n for n in items if items.count(n) > 1})
            if dup:
                problems.append(f"duplicate {what} name(s): {', '.join(dup)}")
        objects = [o.name for o in self.obstacles] + [b.name for b in self.bins] + [
            p.name for p in self.pallets] + [c.name for c in self.conveyors]
        if WORLD_FRAME in objects:
            problems.append(f"{WORLD_FRAME!r} is the name of the world frame; give the object "
                            "another name")
        targets = {b.name for b in self.bins} | {p.name for p in self.pallets} | {
            c.name for c in self.conveyors
        }
        for d in self.devices:
            if d.target is not None and d.target not in targets:
                problems.append(f"device {d.id!r} targets unknown {d.target!r}")
        for sid in self.safe_state.devices:
            if sid not in {d.id for d in self.devices}:
                problems.append(f"safe_state.devices: no device {sid!r} in the cell (devices: "
                                f"{', '.join(d.id for d in self.devices) or 'none'})")
        if problems:
            raise ValueError("; ".join(problems))
        return self

    def frames(self) -> dict[str, Pose]:
        """The named frames of the cell, each as its pose in the world.

        ``world``, and every obstacle (the centre of its shape), bin (the centre of its
        inner floor), pallet (the centre of its top) and conveyor (the centre of its
        belt). A pose in a program may be given in one of them (its ``frame``).
        """
        out = {WORLD_FRAME: Pose()}
        named: list[Obstacle | Bin | Pallet | Conveyor] = [
            *self.obstacles, *self.bins, *self.pallets, *self.conveyors]
        for o in named:
            out[o.name] = o.pose
        return out

    def tool(self, name: str):
        """The tool called ``name``."""
        for t in self.tools:
            if t.name == name:
                return t
        raise KeyError(name)

    def all_obstacles(self) -> list[Obstacle]:
        """Every static collision object, with bins, pallets and conveyors expanded into boxes."""
        from planner.geometry import pose_matrix

        out = list(self.obstacles)

        def child(name: str, base: Pose, offset, half, color) -> Obstacle:
            T = base.matrix() @ pose_matrix(offset)
            return Obstacle(
                name=name, shape=BoxShape(half_extents=half), pose=Pose.from_matrix(T), color=color
            )

        for b in self.bins:
            lx, ly, lz = b.inner_size
            w = b.wall
            brown = (0.45, 0.5, 0.6)
            out.append(child(f"{b.name}_floor", b.pose, (0, 0, -w / 2), (lx / 2 + w, ly / 2 + w, w / 2), brown))
            out.append(child(f"{b.name}_wall_xp", b.pose, (lx / 2 + w / 2, 0, lz / 2), (w / 2, ly / 2 + w, lz / 2), brown))
            out.append(child(f"{b.name}_wall_xn", b.pose, (-lx / 2 - w / 2, 0, lz / 2), (w / 2, ly / 2 + w, lz / 2), brown))
            out.append(child(f"{b.name}_wall_yp", b.pose, (0, ly / 2 + w / 2, lz / 2), (lx / 2, w / 2, lz / 2), brown))
            out.append(child(f"{b.name}_wall_yn", b.pose, (0, -ly / 2 - w / 2, lz / 2), (lx / 2, w / 2, lz / 2), brown))
        for p in self.pallets:
            lx, ly = p.size
            out.append(child(p.name, p.pose, (0, 0, -p.height / 2), (lx / 2, ly / 2, p.height / 2), (0.7, 0.55, 0.35)))
        for c in self.conveyors:
            lx, ly = c.size
            out.append(child(c.name, c.pose, (0, 0, -0.05), (lx / 2, ly / 2, 0.05), (0.25, 0.25, 0.28)))
        return out


# --------------------------------------------------------------------------- loading


class CellError(ValueError):
    """A cell file that cannot be loaded; the message names the file and the field."""


def samples_dir() -> Path:
    """The folder of shipped samples (``samples/`` of the repository)."""
    return Path(__file__).resolve().parent.parent / "samples"


def default_workspace() -> Path:
    """``KILOBOT_WORKSPACE`` if set, else ``kilobot/`` in the user's data folder."""
    env = os.environ.get("KILOBOT_WORKSPACE")
    if env:
        return Path(env).expanduser()
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "kilobot"


SAMPLE_SUFFIXES = (".yaml", ".yml", ".json")
"""File suffixes of cell and scene files."""

_UNIQUE = ("names must be unique across the shipped samples, the workspace and "
           "KILOBOT_SAMPLES: rename one")


@dataclass(frozen=True)
class SampleFile:
    """One cell or scene file on the search path."""

    name: str
    """The name programs and runs use: the file name without its suffix."""
    path: Path
    """The file."""
    source: str
    """Where it comes from: ``shipped``, ``workspace``, or the ``KILOBOT_SAMPLES`` folder."""


def sample_roots(workspace: Path | None = None) -> list[tuple[str, Path]]:
    """The folders searched for cells and scenes, in order, each with its source label.

    The shipped ``samples/``, the workspace (``workspace``, default
    :func:`default_workspace`), then every folder of ``KILOBOT_SAMPLES``
    (``os.pathsep``-separated). Each holds ``cells/`` and ``scenes/`` (and, for sample
    folders, ``programs/``). A folder given twice is searched once.
    """
    roots = [("shipped", samples_dir()),
             ("workspace", Path(workspace).expanduser() if workspace else default_workspace())]
    for part in os.environ.get("KILOBOT_SAMPLES", "").split(os.pathsep):
        if part.strip():
            d = Path(part).expanduser()
            roots.append((str(d), d))
    out, seen = [], set()
    for label, d in roots:
        key = d.resolve()
        if key not in seen:
            seen.add(key)
            out.append((label, d))
    return out


def sample_files(kind: str, workspace: Path | None = None) -> list[SampleFile]:
    """Every file of ``<root>/<kind>/`` (``kind``: ``cells`` or ``scenes``) on the search path.

    In search-path order, by file name within a folder. Names are not made unique here:
    :func:`resolve_sample` refuses a name that two files share.
    """
    out = []
    for label, root in sample_roots(workspace):
        d = root / kind
        if not d.is_dir():
            continue
        out += [SampleFile(p.stem, p, label) for p in sorted(d.iterdir())
                if p.suffix in SAMPLE_SUFFIXES and p.is_file()]
    return out


def duplicate_of(f: SampleFile, files: list[SampleFile]) -> str | None:
    """Why ``f`` cannot be named (another file of ``files`` has its name), or None."""
    others = [g for g in files if g.name == f.name and g.path != f.path]
    if not others:
        return None
    return (f"the name {f.name!r} is also used by "
            + ", ".join(f"{g.path} ({g.source})" for g in others) + f"; {_UNIQUE}")


def robot_data_dir() -> Path:
    """``share/`` of the installed example-robot-data (holds ``example-robot-data/robots``)."""
    import cmeel
    import pinocchio  # noqa: F401  (imports cmeel, which puts its prefix on sys.path)

    return Path(cmeel.__file__).resolve().parent.parent / "cmeel.prefix" / "share"


def format_validation_error(err: ValidationError, source: str) -> str:
    """One line per problem, each naming the field path, e.g. ``tools.0.size``."""
    lines = []
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"]) or "(top level)"
        lines.append(f"{source}: {loc}: {e['msg']}")
    return "\n".join(lines)


def read_data_file(path: Path) -> object:
    """Parse a YAML or JSON file (by suffix), raising :class:`CellError` naming the file."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise CellError(f"{path}: cannot read: {e.strerror}") from None
    try:
        return json.loads(text) if path.suffix == ".json" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as e:
        raise CellError(f"{path}: not valid {'JSON' if path.suffix == '.json' else 'YAML'}: {e}") from None


def resolve_sample(name_or_path: str, kind: str, workspace: Path | None = None) -> Path:
    """A cell or scene file by name (``ur5_bin``) on the search path, or a path as given.

    The search path is :func:`sample_roots`: the shipped samples, the workspace, then
    ``KILOBOT_SAMPLES``. A name is never shadowed: when two files on the path share it,
    :class:`CellError` names both (a program must mean the same cell wherever it runs).
    """
    p = Path(name_or_path)
    if p.suffix in SAMPLE_SUFFIXES and p.exists():
        return p
    files = sample_files(kind, workspace)
    found = [f for f in files if f.name == name_or_path]
    if len(found) > 1:
        raise CellError(f"{kind[:-1]} {name_or_path!r} is ambiguous: "
                        + " and ".join(f"{f.path} ({f.source})" for f in found) + f"; {_UNIQUE}")
    if found:
        return found[0].path
    where = ", ".join(f"{root / kind}/" for _, root in sample_roots(workspace))
    raise CellError(f"no {kind[:-1]} named {name_or_path!r} (looked in {where} and as a path)")


def load_sample_file(name_or_path: str | Path, kind: str, model: type[BaseModel],
                     workspace: Path | None = None):
    """Load a ``<kind>/`` file by name on the search path (or a path); validate it with ``model``.

    The model gets the file's path as ``source``. Raises :class:`CellError` naming the
    file and, for invalid content, every bad field.
    """
    path = resolve_sample(str(name_or_path), kind, workspace)
    data = read_data_file(path)
    if not isinstance(data, dict):
        raise CellError(f"{path}: a {kind[:-1]} file must be a mapping at the top level")
    try:
        return model.model_validate({**data, "source": str(path)})
    except ValidationError as e:
        raise CellError(format_validation_error(e, str(path))) from None


def load_cell(name_or_path: str | Path, workspace: Path | None = None) -> Cell:
    """Load and validate a cell by name (``cells/<name>.yaml`` on the search path) or path."""
    return load_sample_file(name_or_path, "cells", Cell, workspace)


def list_cells(workspace: Path | None = None) -> list[Path]:
    """The cell files on the search path: shipped, workspace, ``KILOBOT_SAMPLES``.

    See :func:`sample_files` for their names and sources.
    """
    return [f.path for f in sample_files("cells", workspace)]


def robot_files(spec: RobotSpec, cell_source: str | None = None) -> tuple[Path, Path, list[Path], str]:
    """URDF, SRDF, package dirs and flange frame of a cell's robot."""
    if spec.model is not None:
        b = BUNDLED_ROBOTS[spec.model]
        share = robot_data_dir()
        robots = share / "example-robot-data" / "robots"
        return robots / b["urdf"], robots / b["srdf"], [share], spec.flange_frame or b["flange"]
    base = Path(cell_source).parent if cell_source else Path.cwd()

    def rel(p: str) -> Path:
        q = Path(p)
        return q if q.is_absolute() else base / q

    assert spec.urdf is not None and spec.flange_frame is not None
    srdf = rel(spec.srdf) if spec.srdf else None
    return rel(spec.urdf), srdf, [rel(d) for d in spec.package_dirs], spec.flange_frame  # type: ignore[return-value]


def _type_name(ann) -> str:
    """A short readable name of a field's type for the docs."""
    import re
    import typing

    if typing.get_origin(ann) is typing.Literal:
        return " or ".join(f"`{json.dumps(a)}`" for a in typing.get_args(ann))
    text = ann.__name__ if isinstance(ann, type) else str(ann)
    text = re.sub(r"typing\.Annotated\[(.*), FieldInfo\(.*?\)\]", r"\1", text)
    text = re.sub(r"\b(?:[a-z_]+\.)+([A-Za-z_]+)", r"\1", text)
    return text.replace("NoneType", "null").replace("|", "or")


def model_reference(title: str, source: str, intro: str, models: list[type[BaseModel]]) -> str:
    """Markdown reference of a file format: one table of fields per pydantic model.

    Used by ``scripts/generate.py`` for ``docs/cells.md`` and ``docs/scenes.md``.
    """
    out = [f"# {title}", "", f"Generated by `scripts/generate.py` from `{source}`; do not edit.",
           "", intro, ""]
    for m in models:
        out += [f"## `{m.__name__}`", "", (m.__doc__ or "").strip(), "",
                "| field | type | default | meaning |", "|---|---|---|---|"]
        for fname, f in m.model_fields.items():
            if fname == "source":
                continue
            default = "required" if f.is_required() else (
                "—" if f.default_factory is not None else f"`{json.dumps(f.default)}`")
            desc = (f.description or "").replace("|", "/")
            out.append(f"| `{fname}` | {_type_name(f.annotation)} | {default} | {desc} |")
        out.append("")
    return "\n".join(out)


def _docs() -> str:
    """Markdown reference of the cell format, generated from the models."""
    return model_reference(
        "Cell file reference", "planner/cell.py",
        "A cell file (YAML or JSON) describes one workstation. Units: metres, radians, "
        "seconds; poses are `{position: [x, y, z], orientation: [w, x, y, z]}` in the world "
        "frame unless a field says otherwise. See `samples/cells/` for complete examples.\n\n"
        "**Where cells are found.** A program names its cell by file name (`ur5_bin` for "
        "`ur5_bin.yaml`). The name is looked up in the shipped `samples/cells/`, then in the "
        "workspace's `cells/` (`KILOBOT_WORKSPACE` or `kilobot serve --workspace`), then in the "
        "`cells/` of every folder of `KILOBOT_SAMPLES` (separated by `:`, on Windows `;`). "
        "A name is never shadowed: a name that two files have is refused, "
        "naming both, so a program means the same cell wherever it runs — give your cell a "
        "name of its own. `kilobot cells`, `GET /api/cells` and the IDE list every cell with "
        "its source (`shipped`, `workspace` or the folder).\n\n"
        "**Named frames.** Every obstacle, bin, pallet and conveyor is also a frame a pose in "
        "a program may be given in (`frame: tray`): an obstacle's frame is its shape's centre, "
        "a bin's the centre of its inner floor, a pallet's the centre of its top, a conveyor's "
        "the centre of its belt. Moving the object in the cell file moves those targets with "
        "it. `world` is the world frame; no object may be called so.",
        [Cell, RobotSpec, SuctionTool, ParallelJawTool, SuctionZone, ToolGeometry, Obstacle,
         Bin, Pallet, Conveyor, Camera, Device, SafeState, BoxShape, CylinderShape, SphereShape, MeshShape,
         Pose])
