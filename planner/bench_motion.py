"""Motion benchmark problem files: load, plan each problem, re-check, summarise.

File format (JSON)::

    {"robot": {"urdf": "...", "srdf": "...", "package_dirs": ["..."],
               "flange_frame": "tool0"},            # flange_frame optional
     "problems": [{"name": "p0",
                   "obstacles": [{"type": "box", "half_extents": [hx, hy, hz], "pose": POSE},
                                 {"type": "cylinder", "radius": r, "length": l, "pose": POSE},
                                 {"type": "sphere", "radius": r, "position": [x, y, z]}],
                   "start": [...], "goal": [...]}]}

``POSE`` is ``{"position": [x, y, z], "orientation": [w, x, y, z]}`` in the robot's base
frame. Relative robot paths are looked up next to the problem file, then in the
installed example-robot-data ``robots/`` folder (so a file can say
``"urdf": "ur_description/urdf/ur5_robot.urdf"``). ``robot`` may instead name a bundled
model: ``{"model": "ur5"}``.

A problem is *solved* when :func:`planner.motion.plan_motion` (kind ``planned``) returns
a path and that path passes an independent fine re-check on the meshes
(``world.certify(path, resolution, model="mesh")``).
"""

from __future__ import annotations

import statistics
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from planner.cell import (
    BoxShape,
    Camera,
    Cell,
    CellError,
    CylinderShape,
    Obstacle,
    RobotSpec,
    SphereShape,
    SuctionTool,
    format_validation_error,
    read_data_file,
    robot_data_dir,
)
from planner.geometry import Pose
from planner.motion import TrajectoryConfig, path_length, plan_motion

CERTIFY_RESOLUTION = 0.005
"""Joint step of the independent mesh re-check of every returned path, radians."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class ProblemRobot(_Strict):
    """The robot of a problem file: a URDF + SRDF, or a bundled model."""

    urdf: str | None = Field(None, description="URDF path (relative: next to the file, then "
                             "example-robot-data's robots folder).")
    srdf: str | None = Field(None, description="SRDF with the disabled collision pairs.")
    package_dirs: list[str] = Field(default_factory=list,
                                    description="Folders `package://` URIs resolve in.")
    flange_frame: str | None = Field(None, description="Flange frame (default: `tool0` if "
                                     "present, else the last frame on the last joint).")
    model: str | None = Field(None, description="Bundled robot name instead of a URDF, e.g. `ur5`.")


class BoxObstacle(_Strict):
    """A box obstacle."""

    type: Literal["box"]
    half_extents: tuple[float, float, float] = Field(..., description="Half sizes, metres.")
    pose: Pose = Field(default_factory=Pose, description="Pose of the box centre.")


class CylinderObstacle(_Strict):
    """A cylinder obstacle (axis along its z)."""

    type: Literal["cylinder"]
    radius: float = Field(..., gt=0, description="Radius, metres.")
    length: float = Field(..., gt=0, description="Length along z, metres.")
    pose: Pose = Field(default_factory=Pose, description="Pose of the cylinder centre.")


class SphereObstacle(_Strict):
    """A sphere obstacle."""

    type: Literal["sphere"]
    radius: float = Field(..., gt=0, description="Radius, metres.")
    position: tuple[float, float, float] = Field(..., description="Centre, metres.")


ProblemObstacle = Annotated[BoxObstacle | CylinderObstacle | SphereObstacle,
                            Field(discriminator="type")]


class Problem(_Strict):
    """One planning problem: obstacles, start and goal joints."""

    name: str = Field(..., description="Problem name, shown in the results.")
    obstacles: list[ProblemObstacle] = Field(default_factory=list, description="Obstacles.")
    start: list[float] = Field(..., description="Start joints, radians.")
    goal: list[float] = Field(..., description="Goal joints, radians.")


class ProblemFile(_Strict):
    """A motion benchmark problem file."""

    robot: ProblemRobot
    problems: list[Problem] = Field(..., min_length=1, description="The problems.")


@dataclass
class ProblemResult:
    """The outcome of one problem."""

    name: str
    solved: bool
    planning_s: float
    path_length: float | None
    waypoints: int | None
    method: str | None = None
    reason: str | None = None
    length_before: float | None = None
    certified: bool | None = None

    def wire(self) -> dict:
        """The per-problem object of the ``--json`` document."""
        return {"name": self.name, "solved": self.solved, "planning_s": self.planning_s,
                "path_length": self.path_length, "waypoints": self.waypoints}


def load_problems(path: str | Path) -> ProblemFile:
    """Read and validate a problem file; ``CellError`` with the file and field on bad input."""
    path = Path(path)
    data = read_data_file(path)
    try:
        return ProblemFile.model_validate(data)
    except ValidationError as e:
        raise CellError(format_validation_error(e, str(path))) from None


def _resolve(p: str, base: Path) -> str:
    q = Path(p)
    if q.is_absolute():
        return str(q)
    for root in (base, robot_data_dir() / "example-robot-data" / "robots"):
        if (root / q).exists():
            return str(root / q)
    raise CellError(f"robot file not found: {p} (looked next to the problem file and in "
                    f"example-robot-data's robots folder)")


def _flange_and_home(urdf: str, flange: str | None) -> tuple[str, list[float]]:
    """The flange frame (given, ``tool0``, or the last frame on the last joint) and a home
    configuration of the arm joints up to it (zeros, clipped to the limits)."""
    import pinocchio as pin

    model = pin.buildModelFromUrdf(urdf)
    if flange is None:
        if model.existFrame("tool0"):
            flange = "tool0"
        else:
            last = model.njoints - 1
            flange = [f.name for f in model.frames if f.parentJoint == last][-1]
    if not model.existFrame(flange):
        raise CellError(f"robot.flange_frame: no frame {flange!r} in {urdf}")
    from planner.robot import frame_id

    home, j = [], model.frames[frame_id(model, flange)].parentJoint
    while j > 0:
        idx = model.joints[j].idx_q
        for k in reversed(range(idx, idx + model.joints[j].nq)):
            home.append(min(max(0.0, model.lowerPositionLimit[k]), model.upperPositionLimit[k]))
        j = model.parents[j]
    return flange, home[::-1]


def problem_robot(pf: ProblemFile, source: str | Path):
    """The :class:`planner.robot.Robot` of a problem file (one tool without geometry)."""
    from planner.robot import load_robot

    base = Path(source).resolve().parent
    spec = pf.robot
    tool = SuctionTool(name="flange", size=(0.01, 0.01))
    if spec.model:
        from planner.cell import robot_files

        try:
            rs = RobotSpec(model=spec.model, home=[0.0], flange_frame=spec.flange_frame)
        except ValidationError as e:
            raise CellError(format_validation_error(e, f"{source}: robot")) from None
        urdf, _, _, flange = robot_files(rs)
        rs = rs.model_copy(update={"home": _flange_and_home(str(urdf), flange)[1]})
    else:
        if not spec.urdf:
            raise CellError(f"{source}: robot: give `urdf` (and `srdf`) or `model`")
        urdf = _resolve(spec.urdf, base)
        srdf = _resolve(spec.srdf, base) if spec.srdf else None
        dirs = [_resolve(d, base) for d in spec.package_dirs] or [str(robot_data_dir())]
        flange, home = _flange_and_home(urdf, spec.flange_frame)
        rs = RobotSpec(urdf=urdf, srdf=srdf, package_dirs=dirs, flange_frame=flange, home=home)
    cell = Cell(name="bench", robot=rs, tools=[tool], source=str(source),
                camera=Camera(pose=Pose(position=(0.0, 0.0, 2.0))))
    try:
        return load_robot(cell)
    except CellError as e:
        raise CellError(f"{source}: robot: {e}") from None


def _obstacles(problem: Problem) -> list[Obstacle]:
    out = []
    for i, o in enumerate(problem.obstacles):
        name = f"obstacle_{i}_{o.type}"
        if isinstance(o, BoxObstacle):
            out.append(Obstacle(name=name, shape=BoxShape(half_extents=o.half_extents), pose=o.pose))
        elif isinstance(o, CylinderObstacle):
            out.append(Obstacle(name=name, shape=CylinderShape(radius=o.radius, length=o.length),
                                pose=o.pose))
        else:
            out.append(Obstacle(name=name, shape=SphereShape(radius=o.radius),
                                pose=Pose(position=o.position)))
    return out


def mesh_recheck(world, path: np.ndarray, resolution: float = CERTIFY_RESOLUTION
                 ) -> tuple[bool, str | None]:
    """Independent re-check of a joint path on the meshes (pinocchio + coal), no margin.

    Every configuration at most ``resolution`` rad apart is checked for contact on the
    URDF meshes (SRDF-filtered self pairs, obstacles as exact primitives). Returns
    ``(free, first collision or None)``.
    """
    from planner.collision import _densify

    mesh = world.mesh_model()
    Q, frac = _densify(np.asarray(path, dtype=float), resolution)
    for q, f in zip(Q, frac, strict=True):
        if mesh.in_collision(q):
            pairs = mesh.colliding_pairs(q)
            pair = " ↔ ".join(pairs[0]) if pairs else "?"
            return False, f"{pair} at {f:.2f}"
    return True, None


def prepare_world(world) -> None:
    """Finish building ``world`` before timing: pack its collision arrays (which the
    world otherwise does lazily on its first check). Planning times then measure
    planning, as for a world that serves many motions, not the world's construction."""
    world.configs_free(np.empty((0, world.robot.dof)))


def run_problems(path: str | Path, *, cfg: TrajectoryConfig | None = None, certify: str = "mesh",
                 certify_resolution: float = CERTIFY_RESOLUTION, seed: int = 0,
                 progress=None) -> list[ProblemResult]:
    """Plan every problem of the file at ``path`` (kind ``planned``) and re-check each path.

    ``certify``: ``"mesh"`` — :func:`mesh_recheck` (contact on the meshes);
    ``"certificate"`` — ``world.certify(path, resolution, model="mesh")`` (also requires
    the world's margin in coal distance; slower); ``"none"`` — trust the planner.
    One untimed warm-up plan runs first (JIT compilation, imports); every world is built
    and packed (:func:`prepare_world`) before the timed plans, and every path is
    re-checked after all plans (``progress`` is called during the re-checks).
    """
    from planner.collision import CollisionWorld

    if certify not in ("mesh", "certificate", "none"):
        raise ValueError(f"certify: expected mesh, certificate or none, got {certify!r}")
    pf = load_problems(path)
    robot = problem_robot(pf, path)
    cfg = cfg or TrajectoryConfig(kind="planned")
    worlds = []
    for i, p in enumerate(pf.problems):
        where = f"{path}: problems[{i}] ({p.name})"
        for what, q in (("start", p.start), ("goal", p.goal)):
            if len(q) != robot.dof:
                raise CellError(f"{where}.{what}: expected {robot.dof} joint values, got {len(q)}")
        world = CollisionWorld(robot, obstacles=_obstacles(p))
        prepare_world(world)
        worlds.append(world)
    p0 = pf.problems[0]
    plan_motion(worlds[0].copy(), robot, np.array(p0.start), np.array(p0.goal), cfg, seed=seed)
    # every plan first, then every re-check: a mesh re-check between two plans leaves the
    # next one measurably slower (about 0.6 ms here: cold caches), which is not planning
    results = [plan_motion(world, robot, np.array(p.start), np.array(p.goal), cfg,
                           seed=seed + i)
               for i, (p, world) in enumerate(zip(pf.problems, worlds, strict=True))]
    out = []
    for p, world, res in zip(pf.problems, worlds, results, strict=True):
        r = ProblemResult(p.name, False, res.planning_s, None, None, res.stats.get("method"),
                          res.reason)
        if res.ok:
            r.path_length = path_length(res.path)
            r.waypoints = len(res.path)
            r.length_before = res.stats.get("length_before")
            if certify == "mesh":
                ok, first = mesh_recheck(world, res.path, certify_resolution)
            elif certify == "certificate":
                cert = world.certify(res.path, certify_resolution, model="mesh")
                ok, first = cert.ok, cert.first_collision
            else:
                ok, first = True, None
            r.certified = ok if certify != "none" else None
            r.solved = ok
            if not ok:
                r.reason = f"mesh re-check failed: {first}"
        out.append(r)
        if progress:
            progress(r)
    return out


def summary(results: list[ProblemResult]) -> dict:
    """The ``--json`` document: per-problem results, solved count, median planning time."""
    return {
        "problems": [r.wire() for r in results],
        "solved": sum(r.solved for r in results),
        "median_planning_s": statistics.median(r.planning_s for r in results) if results else 0.0,
    }
