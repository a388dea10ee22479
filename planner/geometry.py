"""Poses and rigid transforms.

Conventions (the whole project uses them): positions in metres, angles in
radians, quaternions as ``[w, x, y, z]``, homogeneous transforms as 4x4 numpy
arrays named ``T_parent_child`` (maps coordinates in ``child`` to ``parent``).
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator


class Pose(BaseModel):
    """A rigid pose: position in metres and unit quaternion ``[w, x, y, z]``."""

    model_config = ConfigDict(extra="forbid")

    position: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.0), description="Position [x, y, z] in metres."
    )
    orientation: tuple[float, float, float, float] = Field(
        (1.0, 0.0, 0.0, 0.0), description="Unit quaternion [w, x, y, z]."
    )

    @field_validator("position")
    @classmethod
    def _finite_position(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        if not all(math.isfinite(c) for c in v):
            raise ValueError("position must be finite")
        return v

    @field_validator("orientation")
    @classmethod
    def _unit_quaternion(
        cls, v: tuple[float, float, float, float]
    ) -> tuple[float, float, float, float]:
        if not all(math.isfinite(c) for c in v):
            raise ValueError("orientation must be finite")
        n = math.sqrt(sum(c * c for c in v))
        if abs(n - 1.0) > 1e-3:
            raise ValueError(f"orientation must be a unit quaternion [w, x, y, z] (norm is {n:.4f})")
        return tuple(c / n for c in v)  # type: ignore[return-value]

    def matrix(self) -> np.ndarray:
        """The 4x4 homogeneous transform of this pose."""
        return pose_matrix(self.position, self.orientation)

    @classmethod
    def from_matrix(cls, T: np.ndarray) -> Pose:
        """The pose of a 4x4 homogeneous transform."""
        return cls(position=tuple(float(c) for c in T[:3, 3]), orientation=matrix_to_quat(T[:3, :3]))


WORLD_FRAME = "world"
"""Name of the world frame (the default frame of every pose)."""


class FramedPose(Pose):
    """A pose in a named frame of the cell: ``world`` (the default) or a cell object."""

    frame: str = Field(
        WORLD_FRAME, min_length=1, max_length=64, json_schema_extra={"x-choices": "frames"},
        description="Frame the pose is given in: `world` (the default), or the name of an "
        "obstacle, bin, pallet or conveyor of the cell (its frame: an obstacle's shape centre, "
        "a bin's inner floor centre, a pallet's top centre, a conveyor's belt centre). It is "
        "turned into a world pose with that object's pose in the cell, so moving the object in "
        "the cell file moves every pose given in its frame.")

    def in_world(self, T_world_frame: np.ndarray | None) -> Pose:
        """This pose in the world, given the pose of its frame (4x4 ``T_world_frame``)."""
        if self.frame == WORLD_FRAME:
            return Pose(position=self.position, orientation=self.orientation)
        return Pose.from_matrix(T_world_frame @ self.matrix())

    @classmethod
    def from_world(cls, pose: Pose, frame: str, T_world_frame: np.ndarray) -> FramedPose:
        """The world pose ``pose`` expressed in ``frame`` (whose world pose is ``T_world_frame``)."""
        if frame == WORLD_FRAME:
            return cls(position=pose.position, orientation=pose.orientation)
        rel = Pose.from_matrix(inverse(T_world_frame) @ pose.matrix())
        return cls(position=rel.position, orientation=rel.orientation, frame=frame)


def quat_to_matrix(q) -> np.ndarray:
    """Rotation matrix of a unit quaternion ``[w, x, y, z]``."""
    w, x, y, z = (float(c) for c in q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(R: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion ``[w, x, y, z]`` (w >= 0) of a rotation matrix."""
    R = np.asarray(R, dtype=float)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        w, x, y, z = 0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2]) * 2
        w, x, y, z = (R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] > R[2, 2]:
        s = math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2]) * 2
        w, x, y, z = (R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s
    else:
        s = math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1]) * 2
        w, x, y, z = (R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s
    n = math.sqrt(w * w + x * x + y * y + z * z)
    q = (w / n, x / n, y / n, z / n)
    return q if q[0] >= 0 else tuple(-c for c in q)  # type: ignore[return-value]


def pose_matrix(position, orientation=(1.0, 0.0, 0.0, 0.0)) -> np.ndarray:
    """4x4 transform from a position and a quaternion ``[w, x, y, z]``."""
    T = np.eye(4)
    T[:3, :3] = quat_to_matrix(orientation)
    T[:3, 3] = position
    return T


def rot_x(a: float) -> np.ndarray:
    """4x4 rotation about x by ``a`` radians."""
    c, s = math.cos(a), math.sin(a)
    T = np.eye(4)
    T[1:3, 1:3] = [[c, -s], [s, c]]
    return T


def rot_y(a: float) -> np.ndarray:
    """4x4 rotation about y by ``a`` radians."""
    c, s = math.cos(a), math.sin(a)
    T = np.eye(4)
    T[0, 0], T[0, 2], T[2, 0], T[2, 2] = c, s, -s, c
    return T


def rot_z(a: float) -> np.ndarray:
    """4x4 rotation about z by ``a`` radians."""
    c, s = math.cos(a), math.sin(a)
    T = np.eye(4)
    T[0:2, 0:2] = [[c, -s], [s, c]]
    return T


def translation(x: float, y: float, z: float) -> np.ndarray:
    """4x4 pure translation."""
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def inverse(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid 4x4 transform."""
    Ti = np.eye(4)
    R = T[:3, :3]
    Ti[:3, :3] = R.T
    Ti[:3, 3] = -R.T @ T[:3, 3]
    return Ti


def rotation_angle(R: np.ndarray) -> float:
    """Angle in radians of the rotation matrix ``R``."""
    c = (np.trace(R[:3, :3]) - 1.0) / 2.0
    return math.acos(max(-1.0, min(1.0, c)))
