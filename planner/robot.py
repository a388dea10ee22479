"""The robot of a cell: pinocchio model of the arm, joint limits, tools and their TCPs.

Model and data apart (pinocchio style): a :class:`Robot` is immutable after
loading; functions that need scratch space take or create their own
``pin.Data`` so a background planner never shares one with the interpreter.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import pinocchio as pin

from planner.cell import BUNDLED_ROBOTS, Cell, CellError, robot_files


@dataclass(frozen=True, eq=False)
class Robot:
    """A cell's arm (arm joints only; gripper finger joints are locked) and its tools."""

    cell: Cell
    model: pin.Model
    collision_model: pin.GeometryModel
    visual_model: pin.GeometryModel
    srdf_path: str | None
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


def load_robot(cell: Cell) -> Robot:
    """Build the robot of ``cell``: arm model, collision/visual geometry, limits, TCPs.

    Joints beyond the arm (the Panda's fingers) are locked at their lower limit.
    Raises :class:`planner.cell.CellError` naming the field when the cell's
    robot section does not fit the model (e.g. wrong number of home joints).
    """
    spec = cell.robot
    urdf, srdf, package_dirs, flange = robot_files(spec, cell.source)
    if not urdf.exists():
        raise CellError(f"{cell.source}: robot.urdf: file not found: {urdf}")
    dirs = [str(d) for d in package_dirs]
    full, col, vis = pin.buildModelsFromUrdf(str(urdf), package_dirs=dirs)
    if srdf is not None and srdf.exists():
        col.addAllCollisionPairs()
        pin.removeCollisionPairs(full, col, str(srdf))

    # Lock every joint that is not part of the arm chain up to the flange.
    if not full.existFrame(flange):
        raise CellError(f"{cell.source}: robot.flange_frame: no frame {flange!r} in the URDF")
    chain = set()
    j = full.frames[full.getFrameId(flange)].parentJoint
    while j > 0:
        chain.add(j)
        j = full.parents[j]
    lock = [j for j in range(1, full.njoints) if j not in chain]
    if lock:
        q_lock = pin.neutral(full)
        for j in lock:
            idx = full.joints[j].idx_q
            q_lock[idx] = full.lowerPositionLimit[idx]
        model, (col, vis) = pin.buildReducedModel(full, [col, vis], lock, q_lock)
    else:
        model = full

    dof = model.nq
    names = [model.names[i] for i in range(1, model.njoints)]
    lower = np.array(model.lowerPositionLimit, dtype=float)
    upper = np.array(model.upperPositionLimit, dtype=float)
    vmax = np.array(spec.velocity_limits if spec.velocity_limits else model.velocityLimit, dtype=float)
    amax = np.array(spec.acceleration_limits, dtype=float) if spec.acceleration_limits else 4.0 * vmax
    home = np.array(spec.home, dtype=float)
    for fname, arr in (("home", home), ("velocity_limits", vmax), ("acceleration_limits", amax)):
        if arr.shape != (dof,):
            raise CellError(
                f"{cell.source}: robot.{fname}: expected {dof} values for {names}, got {arr.size}"
            )
    if not np.all((home >= lower - 1e-9) & (home <= upper + 1e-9)):
        raise CellError(f"{cell.source}: robot.home: outside the joint limits")
    kind = BUNDLED_ROBOTS[spec.model]["kind"] if spec.model else "generic"
    return Robot(
        cell=cell,
        model=model,
        collision_model=col,
        visual_model=vis,
        srdf_path=str(srdf) if srdf is not None else None,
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
        _flange_id=model.getFrameId(flange),
    )
