"""The robot of a cell: pinocchio model of the arm, joint limits, tools and their TCPs.

Model and data apart (pinocchio style): a :class:`Robot` is immutable after
loading; functions that need scratch space take or create their own
``pin.Data`` so a background planner never shares one with the interpreter.
"""

from __future__ import annotations

import math
import threading
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import pinocchio as pin

from planner.acm import CollisionMatrix, ComputedPairsWarning, collision_matrix
from planner.cell import Cell, CellError, MeshShape, RobotSpec, robot_files
from planner.ik import detect_kind


def frame_id(model: pin.Model, name: str) -> int:
    """Index of the frame called ``name``, its link's (body) frame first: a URDF may give a
    link and a joint the same name, which pinocchio's plain lookup refuses."""
    for kind in (pin.FrameType.BODY, pin.FrameType.FIXED_JOINT, pin.FrameType.OP_FRAME):
        if model.existFrame(name, kind):
            return model.getFrameId(name, kind)
    return model.getFrameId(name)

@dataclass(frozen=True, eq=False)
class Robot:
    """A cell's arm (arm joints only; gripper finger joints are locked) and its tools."""

    cell: Cell
    model: pin.Model
    collision_model: pin.GeometryModel
    visual_model: pin.GeometryModel
    srdf_path: str | None
    self_collision: CollisionMatrix | None
    """The computed disabled pairs when the cell gives no SRDF (None: the SRDF's)."""
    flange_frame: str
    kind: str
    joint_names: list[str]
    lower: np.ndarray
    upper: np.ndarray
    vmax: np.ndarray
    amax: np.ndarray
    home: np.ndarray
    T_world_base: np.ndarray
    _T_flange_tcp: list[np.ndarray] = field(repr=False)
    _flange_id: int = field(repr=False)

    @property
    def dof(self) -> int:
        """Number of arm joints."""
        return self.model.nq

    @property
    def tools(self):
        """The cell's tools, in index order."""
        return self.cell.tools

    def tool_index(self, name: str) -> int:
        """Index of the tool called ``name``."""
        for i, t in enumerate(self.cell.tools):
            if t.name == name:
                return i
        raise KeyError(f"no tool named {name!r}; tools: {[t.name for t in self.cell.tools]}")

    def T_flange_tcp(self, tool: int) -> np.ndarray:
        """The TCP of tool ``tool`` in the flange frame (a copy)."""
        return self._T_flange_tcp[tool].copy()

    def fk_flange(self, q, data: pin.Data | None = None) -> np.ndarray:
        """World pose (4x4) of the flange at joints ``q``."""
        data = data or self.model.createData()
        pin.forwardKinematics(self.model, data, np.asarray(q, dtype=float))
        T = pin.updateFramePlacement(self.model, data, self._flange_id).homogeneous
        return self.T_world_base @ T

    def fk_tcp(self, q, tool: int = 0, data: pin.Data | None = None) -> np.ndarray:
        """World pose (4x4) of tool ``tool``'s TCP at joints ``q``."""
        return self.fk_flange(q, data) @ self._T_flange_tcp[tool]

    def link_transforms(self, q, data: pin.Data | None = None) -> dict[str, np.ndarray]:
        """World pose (4x4) of every body frame of the arm at joints ``q``."""
        data = data or self.model.createData()
        pin.framesForwardKinematics(self.model, data, np.asarray(q, dtype=float))
        out = {}
        for i, f in enumerate(self.model.frames):
            if f.type == pin.FrameType.BODY:
                out[f.name] = self.T_world_base @ data.oMf[i].homogeneous
        return out

    @cached_property
    def collision_spheres(self):
        """The simplified collision model (:class:`planner.spheres.RobotSpheres`), fitted on
        first use (about 2 s for a UR5) and kept for the robot's lifetime."""
        from planner.spheres import fit_robot

        return fit_robot(self)

    def within_limits(self, q, tol: float = 1e-9) -> bool:
        """Whether ``q`` respects the joint position limits."""
        q = np.asarray(q, dtype=float)
        return bool(np.all(q >= self.lower - tol) and np.all(q <= self.upper + tol))


TWO_PI = 2 * math.pi
"""Limits given to a continuous joint: two turns each way."""

_SUPPORTED_JOINTS = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")
"""Revolute joints about any axis (pinocchio makes every axis but +x, +y, +z unaligned)."""


def read_urdf(urdf: Path, package_dirs: list[Path], where: str) -> tuple[str, str, list[Path]]:
    """Read ``urdf`` for pinocchio: ``(text as written, text to parse, collision mesh files)``.

    In the text to parse, every continuous joint is revolute over [-2π, 2π] (its
    velocity and effort limits kept), so every joint has one position value; a joint
    named like a link is renamed ``<name>_joint`` (pinocchio refuses the pair); and
    every mesh filename is an absolute path: ``package://pkg/…`` is looked up in
    ``package_dirs`` then in the URDF's folder and each of its ancestors, a relative
    path in the URDF's folder. Raises :class:`CellError` (each line prefixed
    ``where``) for an unreadable file, and naming every missing mesh and the folders
    searched for it.
    """
    if not urdf.is_file():
        raise CellError(f"{where}: file not found: {urdf}")
    try:
        text = urdf.read_text(encoding="utf-8")
        root = ET.fromstring(text)
    except (OSError, UnicodeDecodeError) as e:
        raise CellError(f"{where}: cannot read {urdf}: {e}") from None
    except ET.ParseError as e:
        raise CellError(f"{where}: {urdf} is not valid XML: {e}") from None
    if root.tag != "robot":
        raise CellError(f"{where}: {urdf} is not a URDF (its top element is <{root.tag}>)")
    links = {link.get("name") for link in root.findall("link")}
    for j in root.findall("joint"):
        if j.get("name") in links:  # pinocchio cannot lock a joint named like a link
            j.set("name", f"{j.get('name')}_joint")
        if j.get("type") == "continuous":
            j.set("type", "revolute")
            limit = j.find("limit")
            if limit is None:
                limit = ET.SubElement(j, "limit")
            limit.set("lower", repr(-TWO_PI))
            limit.set("upper", repr(TWO_PI))
            for attr in ("effort", "velocity"):
                limit.attrib.setdefault(attr, "0")
    here = urdf.resolve().parent
    roots = list(dict.fromkeys([Path(d).resolve() for d in package_dirs]
                               + [here, *here.parents]))
    problems: list[str] = []
    meshes: list[Path] = []
    for link in root.findall("link"):
        for kind in ("collision", "visual"):
            for el in link.findall(kind):
                for mesh in el.iter("mesh"):
                    name = mesh.get("filename", "")
                    found, searched = _find_mesh(name, here, roots)
                    if found is None:
                        problem = (f"{where}: mesh {name!r} of link {link.get('name')!r} not "
                                   f"found (searched: {', '.join(map(str, searched))})")
                        if not any(p.startswith(f"{where}: mesh {name!r} ") for p in problems):
                            problems.append(problem)
                        continue
                    mesh.set("filename", str(found))
                    if kind == "collision":
                        meshes.append(found)
    if problems:
        raise CellError("\n".join(problems))
    return text, ET.tostring(root, encoding="unicode"), meshes


def _find_mesh(name: str, here: Path, roots: list[Path]) -> tuple[Path | None, list[Path]]:
    """The file a URDF mesh ``filename`` names, and the folders searched."""
    if name.startswith("package://"):
        rest = name[len("package://"):]
        for d in roots:
            if (d / rest).is_file():
                return (d / rest).resolve(), roots
        return None, roots
    path = Path(name[len("file://"):] if name.startswith("file://") else name)
    path = path if path.is_absolute() else here / path
    return (path.resolve() if path.is_file() else None), [path.parent]


def _build_models(xml: str, where: str, visual: bool = True
                  ) -> tuple[pin.Model, pin.GeometryModel, pin.GeometryModel | None]:
    """The model, collision and (if ``visual``) visual geometry pinocchio builds from ``xml``."""
    try:
        full = pin.buildModelFromXML(xml)
        col = pin.buildGeomFromUrdfString(full, xml, pin.GeometryType.COLLISION)
        vis = pin.buildGeomFromUrdfString(full, xml, pin.GeometryType.VISUAL) if visual else None
    except (ValueError, RuntimeError, OSError) as e:
        raise CellError(f"{where}: pinocchio cannot build the robot: {e}") from None
    return full, col, vis


def _tool_problems(cell: Cell, src: str) -> list[str]:
    """Tool mesh files that do not exist, one line each."""
    from planner.spheres import resolve_mesh

    folder = Path(cell.source).resolve().parent if cell.source else Path.cwd()
    out = []
    for i, tool in enumerate(cell.tools):
        for k, piece in enumerate(tool.geometry):
            if not isinstance(piece.shape, MeshShape):
                continue
            try:
                resolve_mesh(piece.shape, cell.source, f"{src}: tools.{i}.geometry.{k}.shape.path")
            except ValueError as e:
                path = Path(piece.shape.path)
                out.append(f"{e} (searched: {path.parent if path.is_absolute() else folder})")
    return out


def _limit_problems(spec: RobotSpec, src: str, model: pin.Model, names: list[str], vmax: np.ndarray,
                    amax: np.ndarray, home: np.ndarray) -> list[str]:
    """Home, velocity and acceleration limits that do not fit the arm, one line each."""
    dof = model.nq
    out = []
    for fname, arr in (("home", home), ("velocity_limits", vmax), ("acceleration_limits", amax)):
        if arr.shape != (dof,):
            out.append(f"{src}: robot.{fname}: expected {dof} values for {names}, got {arr.size}")
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    if home.shape == (dof,):
        for i, v in enumerate(home):
            if not lower[i] - 1e-9 <= v <= upper[i] + 1e-9:
                out.append(f"{src}: robot.home.{i}: {v:g} is outside {names[i]}'s limits "
                           f"[{lower[i]:.2f}, {upper[i]:.2f}]")
    if not spec.velocity_limits:
        for i, v in enumerate(model.velocityLimit):
            if not (v > 0 and math.isfinite(v)):
                out.append(f"{src}: robot.velocity_limits: the URDF gives {names[i]} no "
                           f"velocity limit (got {v:g}); give velocity_limits")
    for j in range(1, model.njoints):
        short = model.joints[j].shortname()
        if short not in _SUPPORTED_JOINTS:
            out.append(f"{src}: robot.urdf: joint {model.names[j]!r}: unsupported joint type "
                       f"{short} (revolute joints only)")
    return out


def load_robot(cell: Cell) -> Robot:
    """Build the robot of ``cell``: arm model, collision/visual geometry, limits, TCPs.

    Joints beyond the arm (the Panda's fingers) are locked at their lower limit.
    Self-collision pairs come from the SRDF; without one they are computed from the
    meshes (:mod:`planner.acm`, cached) and a :class:`planner.acm.ComputedPairsWarning`
    says so. Raises :class:`planner.cell.CellError` with one line per problem, each
    naming the cell file and the field (e.g. wrong number of home joints, a missing
    mesh).
    """
    spec = cell.robot
    src = cell.source or "(cell)"
    urdf, srdf, package_dirs, flange = robot_files(spec, cell.source)
    tools = _tool_problems(cell, src)
    problems = []
    if srdf is not None and not srdf.is_file():
        problems.append(f"{src}: robot.srdf: file not found: {srdf}")
    try:
        text, xml, meshes = read_urdf(urdf, package_dirs, f"{src}: robot.urdf")
        full, full_col, vis = _build_models(xml, f"{src}: robot.urdf")
    except CellError as e:
        raise CellError("\n".join([str(e), *problems, *tools])) from None

    # Lock every joint that is not part of the arm chain up to the flange.
    if not full.existFrame(flange):
        links = [f.name for f in full.frames if f.type == pin.FrameType.BODY]
        problems.insert(0, f"{src}: robot.flange_frame: no frame {flange!r} in the URDF "
                           f"(links: {', '.join(links)})")
        raise CellError("\n".join([*problems, *tools]))
    chain = set()
    j = full.frames[frame_id(full, flange)].parentJoint
    while j > 0:
        chain.add(j)
        j = full.parents[j]
    lock = [j for j in range(1, full.njoints) if j not in chain]
    if lock:
        q_lock = pin.neutral(full)
        for j in lock:
            idx = full.joints[j].idx_q
            q_lock[idx] = full.lowerPositionLimit[idx]
        model, (col, vis) = pin.buildReducedModel(full, [full_col, vis], lock, q_lock)
    else:
        model, col = full, full_col

    names = [model.names[i] for i in range(1, model.njoints)]
    lower = np.array(model.lowerPositionLimit, dtype=float)
    upper = np.array(model.upperPositionLimit, dtype=float)
    vmax = np.array(spec.velocity_limits if spec.velocity_limits else model.velocityLimit, dtype=float)
    amax = np.array(spec.acceleration_limits, dtype=float) if spec.acceleration_limits else 4.0 * vmax
    home = np.array(spec.home, dtype=float)
    problems += _limit_problems(spec, src, model, names, vmax, amax, home)
    if problems or tools:
        raise CellError("\n".join([*problems, *tools]))

    computed = None
    col.addAllCollisionPairs()
    if srdf is not None:
        pin.removeCollisionPairs(model, col, str(srdf))
    else:
        computed = collision_matrix(text, xml, meshes, full, full_col)
        pin.removeCollisionPairsFromXML(model, col, computed.srdf())
        how = "cached" if computed.cached else f"{computed.seconds:.1f} s"
        msg = (f"{src}: robot.srdf: not given, so the self-collision pairs of {urdf.name} were "
               f"computed from its meshes, not read from an SRDF ({computed.summary()}; "
               f"{how}). `kilobot cells {src} --write-srdf OUT` writes them to an SRDF to "
               f"review and set as robot.srdf.")
        warnings.warn(msg, ComputedPairsWarning, stacklevel=2)
    kind = detect_kind(model, flange)
    return Robot(
        cell=cell,
        model=model,
        collision_model=col,
        visual_model=vis,
        srdf_path=str(srdf) if srdf is not None else None,
        self_collision=computed,
        flange_frame=flange,
        kind=kind,
        joint_names=names,
        lower=lower,
        upper=upper,
        vmax=vmax,
        amax=amax,
        home=home,
        T_world_base=spec.base_pose.matrix(),
        _T_flange_tcp=[t.tcp.matrix() for t in cell.tools],
        _flange_id=frame_id(model, flange),
    )


def urdf_collision_matrix(cell: Cell) -> CollisionMatrix:
    """The self-collision pairs of ``cell``'s URDF computed from its meshes
    (:func:`planner.acm.collision_matrix`, cached), whether or not the cell gives an SRDF."""
    src = cell.source or "(cell)"
    urdf, _, package_dirs, _ = robot_files(cell.robot, cell.source)
    text, xml, meshes = read_urdf(urdf, package_dirs, f"{src}: robot.urdf")
    full, col, _ = _build_models(xml, f"{src}: robot.urdf", visual=False)
    return collision_matrix(text, xml, meshes, full, col)


def check_cell(cell: Cell) -> list[str]:
    """Every problem that keeps ``cell``'s robot or tools from loading, one line each naming
    the cell file and the field (empty: it loads).

    Loads the robot as a run does (:func:`load_robot`: URDF, meshes, flange, home, limits,
    SRDF or computed self-collision pairs, tool meshes) and, like it, warns
    (:class:`planner.acm.ComputedPairsWarning`) when the pairs were computed. The robot
    loaded is the one :func:`shared_robot` gives runs, so checking again while editing,
    and running after checking, load nothing again.
    """
    entry = _shared_entry(cell)
    for n in entry.notes:
        warnings.warn(n, ComputedPairsWarning, stacklevel=2)
    return list(entry.problems)


def _file_stamps(cell: Cell) -> tuple[tuple[str, int], ...]:
    urdf, srdf, package_dirs, _ = robot_files(cell.robot, cell.source)
    base = Path(cell.source).resolve().parent if cell.source else Path.cwd()
    files = [Path(cell.source)] if cell.source else []
    files += [urdf, *([srdf] if srdf else []), *package_dirs]
    files += [base / t.shape.path for tool in cell.tools for t in tool.geometry
              if isinstance(t.shape, MeshShape)]
    out = []
    for f in files:
        try:
            out.append((str(f), f.stat().st_mtime_ns))
        except OSError:
            out.append((str(f), -1))
    return tuple(out)


def shared_robot(cell: Cell) -> Robot:
    """The robot of ``cell`` (:func:`load_robot`), built once per cell content and
    modification times of the files it names, then shared; :class:`CellError` when it
    cannot be loaded.

    A :class:`Robot` is immutable (every kinematics call makes its own ``pin.Data``), so
    every simulated world of a cell can use one: a run then does not load the URDF and its
    meshes again (about 0.4 s of C++ work that holds the interpreter lock, so that nothing
    else of the process runs meanwhile).
    """
    entry = _shared_entry(cell)
    if entry.robot is None:
        raise CellError("\n".join(entry.problems))
    return entry.robot


SHARED_ROBOTS = 8
"""Robots :func:`shared_robot` keeps (the least recently used is dropped)."""


@dataclass(eq=False)
class _SharedEntry:
    """One cell's loaded robot, or the problems that keep it from loading, and the
    warnings the load gave."""

    lock: threading.Lock = field(default_factory=threading.Lock)
    loaded: bool = False
    robot: Robot | None = None
    problems: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()


def _shared_entry(cell: Cell) -> _SharedEntry:
    key = (cell.model_dump_json(), _file_stamps(cell))
    with _SHARED_LOCK:
        entry = _SHARED.pop(key, None) or _SharedEntry()
        _SHARED[key] = entry  # most recently used last
        while len(_SHARED) > SHARED_ROBOTS:
            _SHARED.pop(next(iter(_SHARED)))
    with entry.lock:  # runs and checks of one cell at once load it once
        if not entry.loaded:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", ComputedPairsWarning)
                try:
                    entry.robot = load_robot(cell)
                except CellError as e:
                    entry.problems = tuple(str(e).splitlines())
            entry.notes = tuple(str(w.message) for w in caught
                                if issubclass(w.category, ComputedPairsWarning))
            entry.loaded = True
    return entry


_SHARED: dict[tuple, _SharedEntry] = {}
_SHARED_LOCK = threading.Lock()
