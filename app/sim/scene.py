"""Scenes: the objects a simulated cell starts with, and how they are arranged.

A scene file (``scenes/*.yaml`` on the search path of :func:`planner.cell.resolve_sample`:
the shipped samples, the workspace, ``KILOBOT_SAMPLES``; YAML or JSON) is validated by
:class:`Scene`. A scene names the cell objects it uses (a bin, a pallet…), so it serves
every cell that has them (:meth:`Scene.check_cell`).
Field descriptions are the documentation (``docs/scenes.md`` is generated from them
by ``scripts/generate.py``). See :func:`load_scene`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from interpreter.protocol import Grasp, Symmetry
from planner.cell import (
    BoxShape,
    Cell,
    CellError,
    CylinderShape,
    load_sample_file,
    model_reference,
    sample_files,
)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class PoseNoise(_Strict):
    """Gaussian noise the perception service adds to every reported pose."""

    position: float = Field(0.0, ge=0, description="Standard deviation of each position coordinate, metres.")
    angle: float = Field(0.0, ge=0, description="Standard deviation of the rotation error angle, radians.")


class ServiceFault(_Strict):
    """A simulated device fault: calls of a service (or one of its methods) fail at random."""

    service: str = Field(..., min_length=1, description=(
        "Service id of the cell (`camera`, `robot`, a device id)."))
    method: str | None = Field(None, description=(
        "Only this method of the service (e.g. `capture`, `set_digital_output`); empty: "
        "every method."))
    error_probability: float = Field(0.0, ge=0.0, le=1.0, description=(
        "Probability that a call is answered with an error (code `refused`, the message "
        "saying it is a simulated fault) instead of being carried out."))
    timeout_probability: float = Field(0.0, ge=0.0, le=1.0, description=(
        "Probability that a call is never answered: the caller's timeout decides (a node's "
        "`timeout_s` of wall time, also at time scale 0; a trajectory's overrun budget)."))

    @model_validator(mode="after")
    def _at_most_one(self) -> ServiceFault:
        if self.error_probability + self.timeout_probability > 1.0 + 1e-12:
            raise ValueError("error_probability + timeout_probability is more than 1")
        return self


class ObjectType(_Strict):
    """A kind of object: its shape, mass, look and the ways a tool can hold it."""

    name: str = Field(..., description="Type name; object ids are `<name>_<n>`.")
    shape: Annotated[BoxShape | CylinderShape, Field(discriminator="type")] = Field(
        ..., description="Collision shape, centred on the object frame (cylinders along z)."
    )
    mass: float = Field(0.2, gt=0, description="Mass, kg; a tool cannot hold more than its max_payload.")
    color: tuple[float, float, float] = Field((0.8, 0.5, 0.2), description="RGB colour in [0, 1] for the 3D view.")
    symmetry: Symmetry = Field(default_factory=Symmetry, description="Rotational symmetry of the object.")
    grasps: list[Grasp] = Field(default_factory=list, description="Grasp candidates (TCP pose in the object frame).")

    @model_validator(mode="after")
    def _unique_grasps(self) -> ObjectType:
        ids = [g.id for g in self.grasps]
        dup = sorted({i for i in ids if ids.count(i) > 1})
        if dup:
            raise ValueError(f"duplicate grasp id(s): {', '.join(dup)}")
        return self

    def dimensions(self) -> tuple[float, float, float]:
        """Size of the bounding box along the object's x, y, z, metres."""
        s = self.shape
        if isinstance(s, BoxShape):
            return tuple(2 * h for h in s.half_extents)  # type: ignore[return-value]
        return (2 * s.radius, 2 * s.radius, s.length)


class Count(_Strict):
    """How many objects of one type."""

    type: str = Field(..., description="Object type name.")
    count: int = Field(..., ge=0, le=500, description="Number of objects.")


class BinSpawn(_Strict):
    """Objects dropped at random into a bin: flat, not overlapping, stacked where they land."""

    kind: Literal["bin"] = Field("bin", description="Spawn kind: `bin`.")
    bin: str = Field(..., description="Name of a bin of the cell.")
    objects: list[Count] = Field(..., min_length=1, description="What to drop, in this order.")
    leaning: int = Field(
        0, ge=0,
        description="How many of them (the last ones) lean against a wall with their grasp face "
        "turned to it, so no grasp is feasible until the bin is shaken.",
    )
    margin: float = Field(0.005, ge=0, description="Clearance kept to the walls, metres.")


class PalletSpawn(_Strict):
    """Equal boxes stacked on a pallet in rows × cols × layers, centred on the pallet."""

    kind: Literal["pallet"] = Field("pallet", description="Spawn kind: `pallet`.")
    pallet: str = Field(..., description="Name of a pallet of the cell.")
    type: str = Field(..., description="Object type (a box) to stack.")
    rows: int = Field(..., ge=1, description="Boxes along the pallet's x.")
    cols: int = Field(..., ge=1, description="Boxes along the pallet's y.")
    layers: int = Field(..., ge=1, description="Number of layers.")
    gap: float = Field(0.005, ge=0, description="Gap between neighbouring boxes, metres.")


class ConveyorSpawn(_Strict):
    """Boxes arriving one at a time at a conveyor's pick spot; `advance` brings the next."""

    kind: Literal["conveyor"] = Field("conveyor", description="Spawn kind: `conveyor`.")
    conveyor: str = Field(..., description="Name of a conveyor of the cell.")
    sequence: list[str] = Field(..., min_length=1, description="Object types in arrival order.")
    repeat: int = Field(1, ge=1, description="How many times the sequence is repeated.")
    spot: float = Field(0.0, description="Pick spot along the belt's x from its centre, metres.")


class SurfaceSpawn(_Strict):
    """Objects laid flat on the top of a static obstacle (a table, a station), in a grid."""

    kind: Literal["surface"] = Field("surface", description="Spawn kind: `surface`.")
    obstacle: str = Field(..., description="Name of a box obstacle of the cell (e.g. `station_a`).")
    objects: list[Count] = Field(..., min_length=1, description="What to lay out, in this order.")
    spacing: float = Field(0.02, ge=0, description="Gap between objects, metres.")


Spawn = Annotated[BinSpawn | PalletSpawn | ConveyorSpawn | SurfaceSpawn, Field(discriminator="kind")]


class Scene(_Strict):
    """The starting state of a simulated cell."""

    name: str = Field(..., description="Scene name; `kilobot sim --scene` and runs refer to it.")
    description: str = Field("", description="What this scene is for.")
    cell: str | None = Field(None, description=(
        "Optional: the cell this scene is written for; it is then that cell's default scene. "
        "It does not limit the cells the scene serves: those are every cell that has the "
        "objects its spawns name (bins, pallets, conveyors, obstacles) and the tools its "
        "grasps name."))
    seed: int = Field(0, description="Seed of every random choice (placement, noise, shaking).")
    pose_noise: PoseNoise = Field(default_factory=PoseNoise, description="Perception pose noise.")
    slip_probability: float = Field(0.0, ge=0.0, le=1.0, description=(
        "Probability that a part the tool grips slips off during the first motion after the "
        "grip (a weak vacuum seal, a part gripped off centre): it falls onto what is under it "
        "at a random moment of that motion, and the tool's sensor input goes off."))
    miss_probability: float = Field(0.0, ge=0.0, le=1.0, description=(
        "Probability that the camera leaves out an object it sees (a missed detection), "
        "drawn per object and image."))
    false_detection_rate: float = Field(0.0, ge=0.0, le=20.0, description=(
        "Mean number of objects that are not there the camera reports per image (false "
        "detections, Poisson): ids `ghost_<n>`, a random type of the scene lying flat at a "
        "random spot of a bin the scene spawns into (needs a `bin` spawn)."))
    faults: list[ServiceFault] = Field(default_factory=list, description=(
        "Simulated device faults: service calls that fail or are never answered, at random."))
    robot_speed: float = Field(1.0, gt=0.0, le=1.0, description=(
        "Speed override of the robot controller, in (0, 1]: a trajectory of duration d takes "
        "d / robot_speed of simulated time (its answer's `elapsed`), as a site's speed slider."))
    occlusion: bool = Field(False, description=(
        "Hide what the camera cannot see: an object is reported only when a point of its face "
        "towards the camera has a clear line of sight past the other objects (a part under "
        "another, a lower pallet layer). Bins, walls and the robot do not hide objects."))
    object_types: list[ObjectType] = Field(..., min_length=1, description="The kinds of objects.")
    spawns: list[Spawn] = Field(default_factory=list, description="Where objects start.")
    source: str | None = Field(None, description="Set by the loader: the file this scene came from.")

    @model_validator(mode="after")
    def _references(self) -> Scene:
        names = [t.name for t in self.object_types]
        problems = []
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            problems.append(f"duplicate object type(s): {', '.join(dup)}")
        for i, s in enumerate(self.spawns):
            used = (
                [c.type for c in s.objects] if isinstance(s, BinSpawn | SurfaceSpawn)
                else [s.type] if isinstance(s, PalletSpawn) else list(s.sequence)
            )
            for u in used:
                if u not in names:
                    problems.append(f"spawns.{i}: unknown object type {u!r}")
            if isinstance(s, BinSpawn) and s.leaning > sum(c.count for c in s.objects):
                problems.append(f"spawns.{i}: leaning is more than the number of objects")
            if isinstance(s, PalletSpawn) and not isinstance(self.object_type(s.type).shape, BoxShape):
                problems.append(f"spawns.{i}: pallet layers need a box type")
        if self.false_detection_rate > 0 and not any(isinstance(s, BinSpawn) for s in self.spawns):
            problems.append("false_detection_rate: false detections lie in a bin; the scene "
                            "has no `bin` spawn")
        if problems:
            raise ValueError("; ".join(problems))
        return self

    def object_type(self, name: str) -> ObjectType:
        """The object type called ``name``."""
        for t in self.object_types:
            if t.name == name:
                return t
        raise KeyError(name)

    def needs(self) -> dict[str, list[str]]:
        """What a cell must have for this scene: names by kind (``bin``, ``pallet``,
        ``conveyor``, ``obstacle``, ``tool``), each sorted."""
        need: dict[str, set[str]] = {k: set() for k in ("bin", "pallet", "conveyor",
                                                         "obstacle", "tool")}
        for s in self.spawns:
            if isinstance(s, BinSpawn):
                need["bin"].add(s.bin)
            elif isinstance(s, PalletSpawn):
                need["pallet"].add(s.pallet)
            elif isinstance(s, ConveyorSpawn):
                need["conveyor"].add(s.conveyor)
            else:
                need["obstacle"].add(s.obstacle)
        for t in self.object_types:
            need["tool"].update(g.tool for g in t.grasps)
        return {k: sorted(v) for k, v in need.items()}

    def check_cell(self, cell: Cell) -> list[str]:
        """Problems of using this scene with ``cell``: the objects and tools it names that the
        cell lacks (empty: the scene serves the cell)."""
        problems = []
        tools = {t.name for t in cell.tools}
        for t in self.object_types:
            for g in t.grasps:
                if g.tool not in tools:
                    problems.append(f"object type {t.name!r}: grasp {g.id!r} names tool "
                                    f"{g.tool!r}, which cell {cell.name!r} does not have")
        services = {cell.camera.id, "robot"} | {d.id for d in cell.devices}
        for i, f in enumerate(self.faults):
            if f.service not in services:
                problems.append(f"faults.{i}.service: cell {cell.name!r} has no service "
                                f"{f.service!r} (services: {', '.join(sorted(services))})")
        for i, s in enumerate(self.spawns):
            if isinstance(s, BinSpawn) and s.bin not in {b.name for b in cell.bins}:
                problems.append(f"spawns.{i}: cell {cell.name!r} has no bin {s.bin!r}")
            if isinstance(s, PalletSpawn) and s.pallet not in {p.name for p in cell.pallets}:
                problems.append(f"spawns.{i}: cell {cell.name!r} has no pallet {s.pallet!r}")
            if isinstance(s, ConveyorSpawn) and s.conveyor not in {c.name for c in cell.conveyors}:
                problems.append(f"spawns.{i}: cell {cell.name!r} has no conveyor {s.conveyor!r}")
            if isinstance(s, SurfaceSpawn):
                obs = next((o for o in cell.obstacles if o.name == s.obstacle), None)
                if obs is None:
                    problems.append(f"spawns.{i}: cell {cell.name!r} has no obstacle "
                                    f"{s.obstacle!r}")
                elif not isinstance(obs.shape, BoxShape):
                    problems.append(f"spawns.{i}: obstacle {s.obstacle!r} is not a box")
        return problems


def load_scene(name_or_path: str | Path, workspace: Path | None = None) -> Scene:
    """Load and validate a scene by name (``scenes/<name>.yaml`` on the search path) or path."""
    return load_sample_file(name_or_path, "scenes", Scene, workspace)


def list_scenes(workspace: Path | None = None) -> list[Path]:
    """The scene files on the search path (shipped, workspace, ``KILOBOT_SAMPLES``)."""
    return [f.path for f in sample_files("scenes", workspace)]


def default_scene(cell: Cell, workspace: Path | None = None) -> Scene | None:
    """The scene a run of ``cell`` uses when it names none, if any serves the cell.

    Among the scenes that serve the cell (:meth:`Scene.check_cell`), one that names the
    cell in ``cell`` comes first; else the first in search-path order (shipped, workspace,
    ``KILOBOT_SAMPLES``; by file name within a folder). Files that do not load are skipped.
    """
    fitting = []
    for p in list_scenes(workspace):
        try:
            s = load_scene(p)
        except CellError:
            continue
        if not s.check_cell(cell):
            if s.cell == cell.name:
                return s
            fitting.append(s)
    return fitting[0] if fitting else None


def _docs() -> str:
    """Markdown reference of the scene format, generated from the models."""
    return model_reference(
        "Scene file reference", "app/sim/scene.py",
        "A scene file (YAML or JSON, `samples/scenes/`) gives the objects a simulated cell "
        "starts with. Units: metres, radians, kilograms; poses are "
        "`{position: [x, y, z], orientation: [w, x, y, z]}`. An object's frame is the centre of "
        "its shape; a grasp pose is the TCP pose in that frame, with the TCP's z axis pointing "
        "into the object (so a top suction grasp of a box of height h is "
        "`{position: [0, 0, h/2], orientation: [0, 1, 0, 0]}`).\n\n"
        "Spawns are placed in order with the scene's seed; objects never interpenetrate. "
        "`kilobot sim --scene NAME` serves a scene.\n\n"
        "A scene is not tied to one cell: it names the objects it uses — the bins, pallets, "
        "conveyors and obstacles of its spawns, the tools of its grasps — and serves every "
        "cell that has them. A run that names no scene takes the first scene that serves its "
        "cell (one whose `cell` names that cell first). Scene files are found like cell files: "
        "in the shipped `samples/scenes/`, the workspace's `scenes/` and the `scenes/` of "
        "every `KILOBOT_SAMPLES` folder; a name used twice is refused.",
        [Scene, PoseNoise, ServiceFault, ObjectType, Grasp, Symmetry, Count, BinSpawn, PalletSpawn,
         ConveyorSpawn, SurfaceSpawn])
