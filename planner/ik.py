"""Inverse kinematics: closed form for arms with the UR layout, compiled multi-start
damped least squares for the others.

Every public function returns joint vectors within the robot's position limits. A
revolute joint value ``q`` and ``q ± 2π`` are the same pose; of those equivalents the
one nearest the seed (within limits) is returned. Solutions are ranked by Euclidean
joint distance to the seed (default: the robot's home).

UR closed form: the standard Denavit–Hartenberg chain (α = π/2, 0, 0, π/2, −π/2, 0).
Which arms have it is decided from the model alone (:func:`detect_kind`): the DH
parameters, a sign and a zero offset per joint (``θ = s·q + o``) and the two fixed
transforms that map the DH base and DH flange onto the model's root and flange frames
are derived from the joint axes at ``q = 0`` (:func:`ur_layout`), whatever fixed frames,
rotated joint origins and mounting the URDF uses, then checked against pinocchio's
forward kinematics (to 1e-9) on random configurations and by closed-form round trips.

Numeric IK (any other serial arm of revolute joints): damped least squares compiled
with numba over the collision kernels' flattened joint chain and forward kinematics
(``planner.collision._fk``), from the seed, home and seeded random starts, batched over
poses; distinct converged solutions are ranked like the closed-form ones.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import weakref
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numba import njit

from planner.collision import _fk
from planner.geometry import inverse

TWO_PI = 2.0 * math.pi
_FK_TOL = 1e-9
_GEOM_TOL = 1e-6  # axes this close to parallel / perpendicular / intersecting count as such
UR_DISTINCT = 1e-6
"""Closed-form solutions closer than this (rad, every joint) are one solution."""
NUMERIC_DISTINCT = 1e-2
"""Numeric solutions closer than this (rad, every joint) are one solution: a redundant
arm has a continuum of them, and two starts rarely converge to exactly the same one."""


@dataclass(frozen=True)
class URParams:
    """DH parameters of a UR-layout arm, its joint mapping and the frames around the chain.

    ``T_base_flange(q) = C_base @ DH(θ) @ C_flange`` with ``θ = signs·q + offsets`` and
    ``T_base_flange`` the flange in the model's root frame (pinocchio's FK).
    """

    d1: float
    a2: float
    a3: float
    d4: float
    d5: float
    d6: float
    C_base: np.ndarray
    C_flange: np.ndarray
    signs: np.ndarray
    offsets: np.ndarray
    residual: float = 0.0
    """Largest difference of the DH chain's FK from the model's seen in the check (≤ 1e-9);
    above 1e-12 (a URDF writing π/2 to 9 digits) the closed-form solutions get a Newton
    step on the model itself."""

    @property
    def C_base_inv(self) -> np.ndarray:
        """Inverse of :attr:`C_base`."""
        return inverse(self.C_base)

    @property
    def C_flange_inv(self) -> np.ndarray:
        """Inverse of :attr:`C_flange`."""
        return inverse(self.C_flange)

    def dh_angles(self, q: np.ndarray) -> np.ndarray:
        """DH joint angles ``θ = s·q + o`` of model joint values ``q`` (…, 6)."""
        return self.signs * np.asarray(q, dtype=float) + self.offsets

    def joints(self, theta: np.ndarray) -> np.ndarray:
        """Model joint values of DH angles ``theta`` (…, 6), wrapped to (-π, π]; NaN stays NaN."""
        return _wrap(self.signs * (np.asarray(theta, dtype=float) - self.offsets))


# --------------------------------------------------------------------------- UR forward (DH)


def _dh(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array(
        [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]]
    )


_ALPHA = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)


def ur_fk_dh(q, p: URParams) -> np.ndarray:
    """Forward kinematics of the bare DH chain (DH base to DH flange) at DH angles ``q``."""
    d = (p.d1, 0.0, 0.0, p.d4, p.d5, p.d6)
    a = (0.0, p.a2, p.a3, 0.0, 0.0, 0.0)
    T = np.eye(4)
    for i in range(6):
        T = T @ _dh(float(q[i]), d[i], a[i], _ALPHA[i])
    return T


# --------------------------------------------------------------------------- UR closed form


def _wrap(x):
    """Angles to (-π, π]."""
    return x - TWO_PI * np.floor((x + math.pi) / TWO_PI)


def ur_ik_dh_batch(T: np.ndarray, p: URParams) -> np.ndarray:
    """All 8 closed-form solutions (DH angles) for DH-frame poses ``T`` (N, 4, 4) → (N, 8, 6),
    NaN if none. Map them to joint values with :meth:`URParams.joints`.

    Branch order: index = 4·shoulder + 2·wrist + elbow (each 0/1).
    """
    T = np.asarray(T, dtype=float)
    n, o, a, pos = T[:, :3, 0], T[:, :3, 1], T[:, :3, 2], T[:, :3, 3]
    d1, a2, a3, d4, d5, d6 = p.d1, p.a2, p.a3, p.d4, p.d5, p.d6
    with np.errstate(invalid="ignore", divide="ignore"):
        # shoulder: s1·p5x − c1·p5y = d4 with p5 the wrist-2 centre
        p5 = pos - d6 * a
        R = np.hypot(p5[:, 0], p5[:, 1])
        ratio = d4 / R
        ratio = np.where(np.abs(ratio) <= 1.0 + 1e-12, np.clip(ratio, -1.0, 1.0), np.nan)
        phi = np.arccos(ratio)
        psi = np.arctan2(p5[:, 1], p5[:, 0])
        t1 = psi[:, None] + math.pi / 2 + np.stack([phi, -phi], axis=1)  # (N,2)
        s1, c1 = np.sin(t1), np.cos(t1)
        # wrist 2: s1·px − c1·py − d4 = d6·c5
        c5 = (pos[:, None, 0] * s1 - pos[:, None, 1] * c1 - d4) / d6
        c5 = np.where(np.abs(c5) <= 1.0 + 1e-12, np.clip(c5, -1.0, 1.0), np.nan)
        # |s5| from the orientation: atan2 stays exact at the wrist singularity, where
        # acos(c5) would turn rounding in c5 into errors of 1e-8
        nz1 = s1 * n[:, None, 0] - c1 * n[:, None, 1]
        oz1 = s1 * o[:, None, 0] - c1 * o[:, None, 1]
        abs5 = np.arctan2(np.hypot(nz1, oz1), c5)
        t5 = np.stack([abs5, -abs5], axis=2)  # (N,2,2)
        s5, c5 = np.sin(t5), np.cos(t5)
        S1, C1 = s1[:, :, None], c1[:, :, None]
        sg = np.where(s5 < 0, -1.0, 1.0)
        nz1, oz1 = nz1[:, :, None], oz1[:, :, None]
        t6 = np.arctan2(-oz1 * sg, nz1 * sg)  # free (0) at the wrist singularity
        s6, c6 = np.sin(t6), np.cos(t6)
        # frame-4 origin and x axis in the base, then in frame 1
        Nn = n[:, None, None, :]
        Oo = o[:, None, None, :]
        Aa = a[:, None, None, :]
        Pp = pos[:, None, None, :]
        p4 = Pp - d6 * Aa + d5 * (s6[..., None] * Nn + c6[..., None] * Oo)
        x4 = c5[..., None] * (c6[..., None] * Nn - s6[..., None] * Oo) - s5[..., None] * Aa
        X = C1 * p4[..., 0] + S1 * p4[..., 1]
        Y = p4[..., 2] - d1
        t234 = np.arctan2(x4[..., 2], C1 * x4[..., 0] + S1 * x4[..., 1])
        c3 = (X * X + Y * Y - a2 * a2 - a3 * a3) / (2.0 * a2 * a3)
        c3 = np.where(np.abs(c3) <= 1.0 + 1e-10, np.clip(c3, -1.0, 1.0), np.nan)
        acos3 = np.arccos(c3)
        t3 = np.stack([acos3, -acos3], axis=3)  # (N,2,2,2)
        s3 = np.sin(t3)
        t2 = np.arctan2(Y, X)[..., None] - np.arctan2(a3 * s3, a2 + a3 * c3[..., None])
        t4 = t234[..., None] - t2 - t3
    shape = t3.shape
    out = np.stack(
        [
            np.broadcast_to(t1[:, :, None, None], shape),
            t2,
            t3,
            t4,
            np.broadcast_to(t5[..., None], shape),
            np.broadcast_to(t6[..., None], shape),
        ],
        axis=-1,
    )
    return _wrap(out.reshape(len(T), 8, 6))


def ur_ik_dh(T: np.ndarray, p: URParams) -> list[list[float]]:
    """Closed-form solutions (DH angles) of one DH-frame pose in plain Python.

    Returns up to 8 solutions (unreachable branches are left out), wrapped to (-π, π].
    """
    d1, a2, a3, d4, d5, d6 = p.d1, p.a2, p.a3, p.d4, p.d5, p.d6
    (nx, ox, ax, px), (ny, oy, ay, py), (nz, oz, az, pz) = T[0].tolist(), T[1].tolist(), T[2].tolist()
    p5x, p5y = px - d6 * ax, py - d6 * ay
    R = math.hypot(p5x, p5y)
    if R < 1e-12:
        return []
    ratio = d4 / R
    if abs(ratio) > 1.0 + 1e-12:
        return []
    phi = math.acos(max(-1.0, min(1.0, ratio)))
    psi = math.atan2(p5y, p5x)
    out = []
    pi, two_pi = math.pi, TWO_PI
    sin, cos, atan2, acos = math.sin, math.cos, math.atan2, math.acos
    for t1 in (psi + pi / 2 + phi, psi + pi / 2 - phi):
        s1, c1 = sin(t1), cos(t1)
        c5 = (px * s1 - py * c1 - d4) / d6
        if abs(c5) > 1.0 + 1e-12:
            continue
        nz1, oz1 = s1 * nx - c1 * ny, s1 * ox - c1 * oy
        abs5 = atan2(math.hypot(nz1, oz1), max(-1.0, min(1.0, c5)))
        for t5 in (abs5, -abs5):
            s5, c5_ = sin(t5), cos(t5)
            sg = -1.0 if s5 < 0 else 1.0
            t6 = atan2(-oz1 * sg, nz1 * sg)
            s6, c6 = sin(t6), cos(t6)
            p4x = px - d6 * ax + d5 * (s6 * nx + c6 * ox)
            p4y = py - d6 * ay + d5 * (s6 * ny + c6 * oy)
            p4z = pz - d6 * az + d5 * (s6 * nz + c6 * oz)
            x4x = c5_ * (c6 * nx - s6 * ox) - s5 * ax
            x4y = c5_ * (c6 * ny - s6 * oy) - s5 * ay
            x4z = c5_ * (c6 * nz - s6 * oz) - s5 * az
            X = c1 * p4x + s1 * p4y
            Y = p4z - d1
            t234 = atan2(x4z, c1 * x4x + s1 * x4y)
            c3 = (X * X + Y * Y - a2 * a2 - a3 * a3) / (2.0 * a2 * a3)
            if abs(c3) > 1.0 + 1e-10:
                continue
            acos3 = acos(max(-1.0, min(1.0, c3)))
            base = atan2(Y, X)
            for t3 in (acos3, -acos3):
                t2 = base - atan2(a3 * sin(t3), a2 + a3 * c3)
                t4 = t234 - t2 - t3
                q = [t1, t2, t3, t4, t5, t6]
                out.append([x - two_pi * math.floor((x + pi) / two_pi) for x in q])
    return out


def ur_ik_flange(T_base_flange: np.ndarray, dh: URParams) -> np.ndarray:
    """All 8 closed-form solutions (joint values) for a flange pose in the model's root
    frame → (8, 6), wrapped to (-π, π].

    Rows of unreachable branches are NaN. Joint limits are not applied here.
    """
    T = dh.C_base_inv @ np.asarray(T_base_flange, dtype=float) @ dh.C_flange_inv
    return dh.joints(ur_ik_dh_batch(T[None], dh)[0])


# --------------------------------------------------------------------------- UR layout detection


def _chain_joints(model: pin.Model, flange_id: int) -> list[int]:
    """Joint ids from the root to the flange's joint."""
    out = []
    j = model.frames[flange_id].parentJoint
    while j > 0:
        out.append(j)
        j = model.parents[j]
    return out[::-1]


def _joint_lines(model: pin.Model, joints: list[int]) -> list[tuple[np.ndarray, np.ndarray]] | str:
    """Axis line (point nearest the root origin, unit direction) of each joint at q = 0, in
    the root frame, from pinocchio's world Jacobian; a reason string if one is not revolute."""
    data = model.createData()
    pin.computeJointJacobians(model, data, pin.neutral(model))
    lines = []
    for j in joints:
        jm = model.joints[j]
        if jm.nq != 1 or jm.nv != 1:
            return f"joint {model.names[j]!r} is not a one-axis joint"
        col = pin.getJointJacobian(model, data, j, pin.ReferenceFrame.WORLD)[:, jm.idx_v]
        v, w = col[:3], col[3:]
        n = float(np.linalg.norm(w))
        if abs(n - 1.0) > 1e-9:
            return f"joint {model.names[j]!r} is not revolute"
        w = w / n
        lines.append((np.cross(w, v), w))  # v = c × w at the origin for an axis through c
    return lines


def _closest_points(c1, u1, c2, u2) -> tuple[np.ndarray, np.ndarray] | None:
    """Nearest points of two lines (unit directions); None when they are parallel."""
    w0 = c1 - c2
    b, d, e = float(u1 @ u2), float(u1 @ w0), float(u2 @ w0)
    den = 1.0 - b * b
    if den < 1e-12:
        return None
    return c1 + (b * e - d) / den * u1, c2 + (e - b * d) / den * u2


def _intersection(l1, l2) -> np.ndarray | None:
    pts = _closest_points(l1[0], l1[1], l2[0], l2[1])
    if pts is None or np.linalg.norm(pts[0] - pts[1]) > _GEOM_TOL:
        return None
    return 0.5 * (pts[0] + pts[1])


def _foot(p, line) -> np.ndarray:
    c, u = line
    return c + float((p - c) @ u) * u


def _angle(xa, xb, z) -> float:
    """Angle from ``xa`` to ``xb`` about ``z`` (all unit, ``xa``, ``xb`` ⟂ ``z``)."""
    return math.atan2(float(np.cross(xa, xb) @ z), float(xa @ xb))


def _unit(v) -> np.ndarray:
    return v / np.linalg.norm(v)


def _dh_from_lines(lines, s, T0_flange) -> URParams | str:
    """The UR DH chain through the joint axis lines, with axis signs ``s`` for joints 1, 2,
    5 and 6 (joints 3 and 4 follow joint 2: α2 = α3 = 0)."""
    w = [u for _, u in lines]
    z = [s[0] * w[0], s[1] * w[1], None, None, s[2] * w[4], s[3] * w[5]]
    signs = [s[0], s[1], 0.0, 0.0, s[2], s[3]]
    for i in (2, 3):
        signs[i] = 1.0 if float(w[i] @ z[1]) > 0 else -1.0
        z[i] = signs[i] * w[i]
    L = [(lines[i][0], z[i]) for i in range(6)]
    # origin of the DH base: the root origin's foot on the first axis
    O0 = _foot(np.zeros(3), L[0])
    P01 = _intersection(L[0], L[1])
    P34 = _intersection(L[3], L[4])
    P45 = _intersection(L[4], L[5])
    if P01 is None or P34 is None or P45 is None:
        return "joint axes 1-2, 4-5 or 5-6 do not intersect"
    x1 = _unit(np.cross(z[0], z[1]))  # α1 = +π/2
    x0 = x1  # the DH base's x axis: the first joint's offset is 0
    d1 = float((P01 - O0) @ z[0])
    org, x, a = [P01], [x1], []
    theta0 = [0.0]
    for i in (2, 3):  # parallel axes: common normal through the previous origin (d = 0)
        F = _foot(org[-1], L[i])
        v = F - org[-1]
        length = float(np.linalg.norm(v))
        if length < _GEOM_TOL:
            return f"joint axes {i} and {i + 1} coincide"
        xi = v / length
        th = _angle(x[-1], xi, z[i - 1])
        if abs(th) > math.pi / 2:  # the other normal direction keeps the offset small
            xi, length, th = -xi, -length, _wrap(th + math.pi)
        org.append(F)
        x.append(xi)
        a.append(length)
        theta0.append(th)
    d4 = float((P34 - org[-1]) @ z[3])
    x4 = _unit(np.cross(z[3], z[4]))  # α4 = +π/2
    theta0.append(_angle(x[-1], x4, z[3]))
    d5 = float((P45 - P34) @ z[4])
    x5 = _unit(np.cross(z[5], z[4]))  # α5 = −π/2
    theta0.append(_angle(x4, x5, z[4]))
    theta0.append(0.0)  # the DH flange's x axis at q = 0: x5
    d6 = float((T0_flange[:3, 3] - P45) @ z[5])
    if abs(d6) < 0.05:  # the DH flange is a point on the last axis; the closed form divides by d6
        d6 = 0.1
    C_base = np.eye(4)
    C_base[:3, 0], C_base[:3, 1], C_base[:3, 2], C_base[:3, 3] = x0, np.cross(z[0], x0), z[0], O0
    sg, off = np.array(signs), np.array(theta0)
    p0 = URParams(d1, a[0], a[1], d4, d5, d6, C_base, np.eye(4), sg, off)
    C_flange = inverse(C_base @ ur_fk_dh(off, p0)) @ T0_flange
    return URParams(d1, a[0], a[1], d4, d5, d6, C_base, C_flange, sg, off)


def _verify(p: URParams, fk, lo: np.ndarray, hi: np.ndarray) -> float | None:
    """The largest difference of the DH chain's FK from the model's on seeded random
    configurations, or None if above 1e-9 or if the closed form misses a configuration."""
    rng = np.random.default_rng(0)
    lo = np.maximum(lo, -math.pi)
    hi = np.minimum(hi, math.pi)
    worst = 0.0
    for k in range(12):
        q = rng.uniform(lo, hi)
        T = fk(q)
        err = float(np.abs(p.C_base @ ur_fk_dh(p.dh_angles(q), p) @ p.C_flange - T).max())
        if not err <= _FK_TOL:
            return None
        worst = max(worst, err)
        th = p.dh_angles(q)
        if k >= 4 or abs(math.sin(th[4])) < 1e-2 or abs(math.sin(th[2])) < 1e-2:
            continue
        # a gross miss means the closed form does not fit these parameters' signs
        Q = ur_ik_flange(T, p)
        d = np.abs(_wrap(Q - q)).max(axis=1)
        if not np.where(np.isnan(d), np.inf, d).min() < 1e-5:
            return None
    return worst


def _ur_layout(model: pin.Model, flange_frame: str) -> URParams | str:
    from planner.robot import frame_id

    if not model.existFrame(flange_frame):
        return f"no frame {flange_frame!r}"
    fid = frame_id(model, flange_frame)
    joints = _chain_joints(model, fid)
    if model.nq != 6 or model.nv != 6 or len(joints) != 6:
        return f"the closed form needs a chain of 6 revolute joints (nq={model.nq})"
    if [model.joints[j].idx_q for j in joints] != list(range(6)):
        return "the arm joints are not in chain order"
    lines = _joint_lines(model, joints)
    if isinstance(lines, str):
        return lines
    w = [u for _, u in lines]
    perpendicular = abs(w[0] @ w[1]) < _GEOM_TOL and abs(w[3] @ w[4]) < _GEOM_TOL and abs(
        w[4] @ w[5]) < _GEOM_TOL
    parallel = all(np.linalg.norm(np.cross(w[1], w[i])) < _GEOM_TOL for i in (2, 3))
    if not (perpendicular and parallel):
        return "the joint axes do not have the UR layout (1⟂2, 2∥3∥4, 4⟂5, 5⟂6)"
    data = model.createData()

    def fk(q):
        pin.forwardKinematics(model, data, np.asarray(q, dtype=float))
        return pin.updateFramePlacement(model, data, fid).homogeneous.copy()

    T0 = fk(np.zeros(6))
    lo = np.array(model.lowerPositionLimit, dtype=float)
    hi = np.array(model.upperPositionLimit, dtype=float)
    why = "the model does not match the UR DH chain to 1e-9"
    for s in itertools.product((1.0, -1.0), repeat=4):
        p = _dh_from_lines(lines, s, T0)
        if isinstance(p, str):
            return p
        residual = _verify(p, fk, lo, hi)
        if residual is not None:
            return dataclasses.replace(p, residual=residual)
    return why


def ur_layout(model: pin.Model, flange_frame: str) -> URParams | None:
    """The UR DH chain of ``model`` up to ``flange_frame``, or None if the arm does not have it.

    Derived from the joint axes at ``q = 0`` (fixed frames, rotated joint origins, axis
    sign flips, joint zero offsets and any mounting allowed) and verified against
    pinocchio's FK to 1e-9.
    """
    p = _ur_layout(model, flange_frame)
    return p if isinstance(p, URParams) else None


def detect_kind(model: pin.Model, flange_frame: str) -> str:
    """``"ur"`` when the arm up to ``flange_frame`` has the UR layout (closed-form IK),
    else ``"generic"`` (numeric IK)."""
    return "ur" if ur_layout(model, flange_frame) is not None else "generic"


_UR_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def ur_params(robot) -> URParams:
    """The UR DH chain of ``robot`` (:func:`ur_layout`), kept for the robot's lifetime.

    Raises ``ValueError`` with the reason if the model does not have the UR layout.
    """
    cached = _UR_CACHE.get(robot)
    if cached is not None:
        return cached
    p = _ur_layout(robot.model, robot.flange_frame)
    if isinstance(p, str):
        raise ValueError(f"no closed-form UR IK: {p}; use the numeric IK")
    _UR_CACHE[robot] = p
    return p


# --------------------------------------------------------------------------- limits and ranking


def _default_seed(robot, seed) -> np.ndarray:
    return np.asarray(robot.home if seed is None else seed, dtype=float)


def nearest_equivalents(robot, Q: np.ndarray, seed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Map each row of ``Q`` (…, dof) to its 2π-equivalent nearest ``seed`` within limits.

    Returns ``(Q_adjusted, valid)``; rows with a joint that has no equivalent within
    limits (or NaN) are invalid and left as NaN.
    """
    lo, hi = robot.lower - 1e-9, robot.upper + 1e-9
    k = np.round((seed - Q) / TWO_PI)
    with np.errstate(invalid="ignore"):
        best = Q + TWO_PI * k
        # the nearest equivalent may be out of limits; then step one period towards them
        best = np.where(best > hi, best - TWO_PI, best)
        best = np.where(best < lo, best + TWO_PI, best)
        ok = (best >= lo) & (best <= hi)
    valid = np.all(ok, axis=-1)
    best = np.where(valid[..., None], np.clip(best, robot.lower, robot.upper), np.nan)
    return best, valid


# --------------------------------------------------------------------------- compiled kernels


@njit(cache=True, nogil=True)
def _ur_ik_nb(T, d1, a2, a3, d4, d5, d6, out):  # pragma: no cover (compiled)
    """Closed form of one DH-frame pose into ``out`` (8, 6); returns the number found."""
    nx, ox, ax, px = T[0, 0], T[0, 1], T[0, 2], T[0, 3]
    ny, oy, ay, py = T[1, 0], T[1, 1], T[1, 2], T[1, 3]
    nz, oz, az, pz = T[2, 0], T[2, 1], T[2, 2], T[2, 3]
    p5x, p5y = px - d6 * ax, py - d6 * ay
    R = math.hypot(p5x, p5y)
    if R < 1e-12:
        return 0
    ratio = d4 / R
    if abs(ratio) > 1.0 + 1e-12:
        return 0
    phi = math.acos(max(-1.0, min(1.0, ratio)))
    psi = math.atan2(p5y, p5x)
    pi = math.pi
    n = 0
    for i1 in range(2):
        t1 = psi + pi / 2 + (phi if i1 == 0 else -phi)
        s1, c1 = math.sin(t1), math.cos(t1)
        c5 = (px * s1 - py * c1 - d4) / d6
        if abs(c5) > 1.0 + 1e-12:
            continue
        nz1, oz1 = s1 * nx - c1 * ny, s1 * ox - c1 * oy
        abs5 = math.atan2(math.hypot(nz1, oz1), max(-1.0, min(1.0, c5)))
        for i5 in range(2):
            t5 = abs5 if i5 == 0 else -abs5
            s5, c5_ = math.sin(t5), math.cos(t5)
            sg = -1.0 if s5 < 0 else 1.0
            t6 = math.atan2(-oz1 * sg, nz1 * sg)
            s6, c6 = math.sin(t6), math.cos(t6)
            p4x = px - d6 * ax + d5 * (s6 * nx + c6 * ox)
            p4y = py - d6 * ay + d5 * (s6 * ny + c6 * oy)
            p4z = pz - d6 * az + d5 * (s6 * nz + c6 * oz)
            x4x = c5_ * (c6 * nx - s6 * ox) - s5 * ax
            x4y = c5_ * (c6 * ny - s6 * oy) - s5 * ay
            x4z = c5_ * (c6 * nz - s6 * oz) - s5 * az
            X = c1 * p4x + s1 * p4y
            Y = p4z - d1
            t234 = math.atan2(x4z, c1 * x4x + s1 * x4y)
            c3 = (X * X + Y * Y - a2 * a2 - a3 * a3) / (2.0 * a2 * a3)
            if abs(c3) > 1.0 + 1e-10:
                continue
            acos3 = math.acos(max(-1.0, min(1.0, c3)))
            base = math.atan2(Y, X)
            for i3 in range(2):
                t3 = acos3 if i3 == 0 else -acos3
                t2 = base - math.atan2(a3 * math.sin(t3), a2 + a3 * c3)
                t4 = t234 - t2 - t3
                out[n, 0], out[n, 1], out[n, 2] = t1, t2, t3
                out[n, 3], out[n, 4], out[n, 5] = t4, t5, t6
                for j in range(6):
                    x = out[n, j]
                    out[n, j] = x - TWO_PI * math.floor((x + pi) / TWO_PI)
                n += 1
    return n


@njit(cache=True, nogil=True)
def _nearest_nb(x, seed, lo, hi):  # pragma: no cover (compiled)
    """The 2π-equivalent of ``x`` nearest ``seed`` within [lo, hi], or NaN if none."""
    if not x == x:
        return np.nan
    v = x + TWO_PI * np.round((seed - x) / TWO_PI)
    if v > hi + 1e-9:
        v -= TWO_PI
    elif v < lo - 1e-9:
        v += TWO_PI
    if v < lo - 1e-9 or v > hi + 1e-9:
        return np.nan
    return min(max(v, lo), hi)


@njit(cache=True, nogil=True)
def _angle_diff_nb(a, b):  # pragma: no cover (compiled)
    """|a − b| up to whole turns: a joint at x and at x + 2π is one solution (the pose is
    the same); when both are within limits and as near the seed, either may come out."""
    d = a - b
    return abs(d - TWO_PI * np.round(d / TWO_PI))


@njit(cache=True, nogil=True)
def _rank_nb(sols, n, seed, lo, hi, max_solutions, sep, out):  # pragma: no cover (compiled)
    """Nearest 2π-equivalents within limits, sorted by distance to ``seed``, deduplicated
    (rows closer than ``sep`` in every joint, up to whole turns, are one); returns the
    number written to ``out``."""
    dof = sols.shape[1]
    d = np.empty(n)
    adj = np.empty((n, dof))
    m = 0
    for i in range(n):
        ok = True
        d2 = 0.0
        for j in range(dof):
            v = _nearest_nb(sols[i, j], seed[j], lo[j], hi[j])
            if not v == v:
                ok = False
                break
            adj[m, j] = v
            d2 += (v - seed[j]) * (v - seed[j])
        if ok:
            d[m] = d2
            m += 1
    order = np.argsort(d[:m], kind="mergesort")
    k = 0
    for oi in range(m):
        i = order[oi]
        dup = False
        for e in range(k):
            diff = 0.0
            for j in range(dof):
                diff = max(diff, _angle_diff_nb(adj[i, j], out[e, j]))
            if diff < sep:
                dup = True
                break
        if dup:
            continue
        out[k, :] = adj[i, :]
        k += 1
        if k >= max_solutions:
            break
    return k


@njit(cache=True, nogil=True)
def _ur_ik_ranked_nb(T_world_tcp, L, R, dh, so, seed, lo, hi, max_solutions, out, pol, Cb, Cf,
                     jf, ji, qr, fl_row, fl):  # pragma: no cover (compiled)
    """Closed form, joint values, (``pol``: a Newton step on the model), ranking."""
    T = L @ np.ascontiguousarray(T_world_tcp) @ R
    raw = np.empty((8, 6))
    n = _ur_ik_nb(T, dh[0], dh[1], dh[2], dh[3], dh[4], dh[5], raw)
    for i in range(n):  # DH angles to joint values
        for j in range(6):
            raw[i, j] = so[0, j] * (raw[i, j] - so[1, j])
    if pol:
        _polish_nb(Cb @ T @ Cf, raw, n, jf, ji, qr, fl_row, fl)
    return _rank_nb(raw, n, seed, lo, hi, max_solutions, UR_DISTINCT, out)


@njit(cache=True, nogil=True)
def _ur_ik_batch_nb(Ts, L, R, dh, so, seed, lo, hi, out, valid, pol, Cb, Cf, jf, ji, qr, fl_row,
                    fl):  # pragma: no cover (compiled)
    buf = np.empty((8, 6))
    for i in range(Ts.shape[0]):
        k = _ur_ik_ranked_nb(Ts[i], L, R, dh, so, seed, lo, hi, 8, buf, pol, Cb, Cf, jf, ji, qr,
                             fl_row, fl)
        for j in range(8):
            valid[i, j] = j < k
            for c in range(6):
                out[i, j, c] = buf[j, c] if j < k else np.nan


# --------------------------------------------------------------------------- numeric kernels
#
# The chain is the collision kernels' layout (planner.collision): jf (nr, 12) placement of
# each row wrt its parent row (R row-major, p), ji (nr, 3) parent row, local axis (0 x,
# 1 y, 2 z, -1 fixed), q index; row 0 is the model root. A joint about any other axis
# (-x, -y, -z included) is two rows: the rotation about a local z, then a fixed row
# turning z back onto it; so only the +x/+y/+z axis codes are used, the Jacobian reads
# the axis as a column of T, and the axis columns (12:15) of the collision layout are
# not needed.
# qr (dof, 2): row and local axis of each joint value (row -1: not moving the flange);
# fl (12): the flange wrt row fl_row.


@njit(cache=True, nogil=True)
def _log3_nb(R, out):  # pragma: no cover (compiled)
    """Rotation vector of the 3x3 rotation ``R`` into ``out[3:6]``."""
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    c = min(1.0, max(-1.0, c))
    vx, vy, vz = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]
    th = math.acos(c)
    if th < 1e-5:
        f = 0.5 + th * th / 12.0
        out[3], out[4], out[5] = f * vx, f * vy, f * vz
    elif th < math.pi - 1e-5:
        f = th / (2.0 * math.sin(th))
        out[3], out[4], out[5] = f * vx, f * vy, f * vz
    else:  # near π the antisymmetric part vanishes: the axis from R + Rᵀ = 2aaᵀ(1 − c) + 2cI
        k = 0
        if R[1, 1] > R[k, k]:
            k = 1
        if R[2, 2] > R[k, k]:
            k = 2
        ak = math.sqrt(max(0.0, (R[k, k] - c) / (1.0 - c)))
        a = np.empty(3)
        for i in range(3):
            a[i] = ak if i == k else (R[i, k] + R[k, i]) / (2.0 * (1.0 - c) * ak)
        if a[0] * vx + a[1] * vy + a[2] * vz < 0.0:
            th = -th
        out[3], out[4], out[5] = th * a[0], th * a[1], th * a[2]


@njit(cache=True, nogil=True)
def _pose_error_nb(target, T, fl_row, fl, Rf, pf, Re, e):  # pragma: no cover (compiled)
    """Flange pose (Rf, pf) from the chain transforms T and its error ``e`` (position,
    rotation vector, base frame) to ``target`` (4x4); returns the error norm."""
    r = fl_row
    for i in range(3):
        for j in range(3):
            Rf[i, j] = T[r, 3 * i] * fl[j] + T[r, 3 * i + 1] * fl[3 + j] + T[r, 3 * i + 2] * fl[6 + j]
        pf[i] = T[r, 3 * i] * fl[9] + T[r, 3 * i + 1] * fl[10] + T[r, 3 * i + 2] * fl[11] + T[r, 9 + i]
    for i in range(3):
        e[i] = target[i, 3] - pf[i]
        for j in range(3):
            Re[i, j] = target[i, 0] * Rf[j, 0] + target[i, 1] * Rf[j, 1] + target[i, 2] * Rf[j, 2]
    _log3_nb(Re, e)
    s = 0.0
    for i in range(6):
        s += e[i] * e[i]
    return math.sqrt(s)


@njit(cache=True, nogil=True)
def _jacobian_nb(T, qr, pf, J):  # pragma: no cover (compiled)
    """Geometric Jacobian (linear velocity of the flange point ``pf``, angular velocity;
    base frame) from the chain transforms ``T``."""
    for k in range(J.shape[1]):
        r = qr[k, 0]
        if r < 0:
            for i in range(6):
                J[i, k] = 0.0
            continue
        ax = qr[k, 1]
        wx, wy, wz = T[r, ax], T[r, 3 + ax], T[r, 6 + ax]
        dx, dy, dz = pf[0] - T[r, 9], pf[1] - T[r, 10], pf[2] - T[r, 11]
        J[0, k] = wy * dz - wz * dy
        J[1, k] = wz * dx - wx * dz
        J[2, k] = wx * dy - wy * dx
        J[3, k], J[4, k], J[5, k] = wx, wy, wz


@njit(cache=True, nogil=True)
def _dls_step_nb(J, e, lam, A, y, dq):  # pragma: no cover (compiled)
    """``dq = Jᵀ (J Jᵀ + λ² I)⁻¹ e``, by Cholesky (the 6x6 matrix is positive definite)."""
    dof = J.shape[1]
    for i in range(6):
        for j in range(i + 1):
            s = 0.0
            for k in range(dof):
                s += J[i, k] * J[j, k]
            A[i, j] = s
        A[i, i] += lam * lam
    for j in range(6):
        s = A[j, j]
        for k in range(j):
            s -= A[j, k] * A[j, k]
        d = math.sqrt(s)
        A[j, j] = d
        for i in range(j + 1, 6):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / d
    for i in range(6):
        s = e[i]
        for k in range(i):
            s -= A[i, k] * y[k]
        y[i] = s / A[i, i]
    for i in range(5, -1, -1):
        s = y[i]
        for k in range(i + 1, 6):
            s -= A[k, i] * y[k]
        y[i] = s / A[i, i]
    for k in range(dof):
        s = 0.0
        for i in range(6):
            s += J[i, k] * y[i]
        dq[k] = s


@njit(cache=True, nogil=True)
def _dls_nb(target, q, jf, ji, qr, fl_row, fl, lo, hi, wrap, iterations, tol, T, J, A, e, y,
            dq, Rf, pf, Re):  # pragma: no cover (compiled)
    """Damped least squares from ``q`` (updated in place) to ``target``; True if the pose
    error fell below ``tol``. Joints spanning a full turn wrap, the others are clipped."""
    dof = q.shape[0]
    for it in range(iterations + 1):
        _fk(q, jf, ji, T)
        err = _pose_error_nb(target, T, fl_row, fl, Rf, pf, Re, e)
        if err < tol:
            return True
        if it == iterations or not err == err:
            return False
        _jacobian_nb(T, qr, pf, J)
        lam = 1e-6 + 1e-2 * min(1.0, err)
        # joints at a limit that the step pushes further out are taken out of J and the
        # step solved again (a clipped joint would otherwise stall the others)
        for _ in range(dof):
            _dls_step_nb(J, e, lam, A, y, dq)
            more = False
            for k in range(dof):
                if not wrap[k] and ((q[k] <= lo[k] and dq[k] < 0.0) or (q[k] >= hi[k] and dq[k] > 0.0)):
                    for i in range(6):
                        J[i, k] = 0.0
                    more = True
            if not more:
                break
        step = 0.0
        for k in range(dof):
            step = max(step, abs(dq[k]))
        scale = 0.5 / step if step > 0.5 else 1.0
        for k in range(dof):
            v = q[k] + scale * dq[k]
            if wrap[k]:
                while v > hi[k]:
                    v -= TWO_PI
                while v < lo[k]:
                    v += TWO_PI
            else:
                v = min(max(v, lo[k]), hi[k])
            q[k] = v
    return False


@njit(cache=True, nogil=True)
def _numeric_ik_nb(Ts, starts, jf, ji, qr, fl_row, fl, seed, lo, hi, wrap, iterations, tol,
                   max_solutions, out, counts):  # pragma: no cover (compiled)
    """Multi-start IK of each base-frame flange pose ``Ts[i]``: up to ``max_solutions``
    distinct solutions into ``out[i]``, ranked by distance to ``seed``; their number in
    ``counts[i]``. Starts are tried in order until enough distinct solutions are found."""
    dof = starts.shape[1]
    T = np.empty((jf.shape[0], 12))
    J = np.empty((6, dof))
    A = np.empty((6, 6))
    e = np.empty(6)
    y = np.empty(6)
    dq = np.empty(dof)
    Rf = np.empty((3, 3))
    pf = np.empty(3)
    Re = np.empty((3, 3))
    q = np.empty(dof)
    found = np.empty((starts.shape[0], dof))
    for i in range(Ts.shape[0]):
        n = 0
        for s in range(starts.shape[0]):
            q[:] = starts[s]
            if not _dls_nb(Ts[i], q, jf, ji, qr, fl_row, fl, lo, hi, wrap, iterations, tol,
                           T, J, A, e, y, dq, Rf, pf, Re):
                continue
            ok = True
            for j in range(dof):
                q[j] = _nearest_nb(q[j], seed[j], lo[j], hi[j])
                if not q[j] == q[j]:
                    ok = False
            if not ok:
                continue
            new = True
            for f in range(n):
                diff = 0.0
                for j in range(dof):
                    diff = max(diff, _angle_diff_nb(found[f, j], q[j]))
                if diff < NUMERIC_DISTINCT:
                    new = False
                    break
            if new:
                found[n, :] = q
                n += 1
                if n >= max_solutions:
                    break
        counts[i] = _rank_nb(found, n, seed, lo, hi, max_solutions, NUMERIC_DISTINCT, out[i])


@njit(cache=True, nogil=True)
def _polish_nb(Tb, sols, n, jf, ji, qr, fl_row, fl):  # pragma: no cover (compiled)
    """One Newton step on the model for each closed-form solution of an arm that is a UR
    to within 1e-9 only (from ~1e-10 to rounding); kept when it reduces the pose error.
    Limits are applied afterwards."""
    dof = sols.shape[1]
    T = np.empty((jf.shape[0], 12))
    J = np.empty((6, dof))
    A = np.empty((6, 6))
    e = np.empty(6)
    y = np.empty(6)
    dq = np.empty(dof)
    Rf = np.empty((3, 3))
    pf = np.empty(3)
    Re = np.empty((3, 3))
    q = np.empty(dof)
    for i in range(n):
        _fk(sols[i], jf, ji, T)
        before = _pose_error_nb(Tb, T, fl_row, fl, Rf, pf, Re, e)
        if before < 1e-14:
            continue
        _jacobian_nb(T, qr, pf, J)
        _dls_step_nb(J, e, 1e-9, A, y, dq)
        for k in range(dof):
            q[k] = sols[i, k] + dq[k]
        _fk(q, jf, ji, T)
        if _pose_error_nb(Tb, T, fl_row, fl, Rf, pf, Re, e) < before:
            sols[i] = q


# --------------------------------------------------------------------------- numeric chain


@dataclass(frozen=True)
class _NumericChain:
    jf: np.ndarray
    ji: np.ndarray
    qr: np.ndarray
    fl_row: int
    fl: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    wrap: np.ndarray
    sample_lo: np.ndarray
    sample_hi: np.ndarray


def _rotation_to(a: np.ndarray) -> np.ndarray:
    """A rotation taking the z axis onto the unit vector ``a``."""
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, a)
    s, c = float(np.linalg.norm(v)), float(a @ z)
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    return pin.exp3(v / s * math.atan2(s, c))


def numeric_chain(model: pin.Model, flange_id: int) -> _NumericChain:
    """The flattened joint chain of ``model`` (root frame) for the compiled numeric IK.

    Raises ``ValueError`` for a joint that is not revolute with one degree of freedom.
    """
    axes = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}
    jf, ji = [np.r_[np.eye(3).ravel(), np.zeros(3)]], [(-1, -1, 0)]
    out_row = {0: 0}
    qr = np.full((model.nq, 2), -1, dtype=np.int64)
    for j in range(1, model.njoints):
        M, jm = model.jointPlacements[j], model.joints[j]
        short, par = jm.shortname(), out_row[model.parents[j]]
        if short in axes:
            jf.append(np.r_[M.rotation.ravel(), M.translation])
            ji.append((par, axes[short], jm.idx_q))
            out_row[j] = len(jf) - 1
            qr[jm.idx_q] = (len(jf) - 1, axes[short])
        elif short == "JointModelRevoluteUnaligned":
            G = _rotation_to(np.asarray(jm.extract().axis, dtype=float))
            jf.append(np.r_[(M.rotation @ G).ravel(), M.translation])
            ji.append((par, 2, jm.idx_q))
            qr[jm.idx_q] = (len(jf) - 1, 2)
            jf.append(np.r_[G.T.ravel(), np.zeros(3)])
            ji.append((len(jf) - 2, -1, 0))
            out_row[j] = len(jf) - 1
        else:
            raise ValueError(
                f"joint {model.names[j]!r}: unsupported joint type {short} (revolute joints only)"
            )
    f = model.frames[flange_id]
    moving = set(_chain_joints(model, flange_id))
    for j in range(1, model.njoints):
        if j not in moving:
            qr[model.joints[j].idx_q, 0] = -1
    lo = np.array(model.lowerPositionLimit, dtype=float)
    hi = np.array(model.upperPositionLimit, dtype=float)
    return _NumericChain(
        jf=np.ascontiguousarray(jf, dtype=float),
        ji=np.ascontiguousarray(ji, dtype=np.int64),
        qr=qr,
        fl_row=out_row[f.parentJoint],
        fl=np.r_[f.placement.rotation.ravel(), f.placement.translation],
        lo=lo,
        hi=hi,
        wrap=(hi - lo) >= TWO_PI - 1e-9,
        sample_lo=np.maximum(lo, -TWO_PI),
        sample_hi=np.minimum(hi, TWO_PI),
    )


_NUM_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _numeric(robot) -> _NumericChain:
    ch = _NUM_CACHE.get(robot)
    if ch is None:
        ch = numeric_chain(robot.model, robot._flange_id)
        _NUM_CACHE[robot] = ch
    return ch


def _starts(robot, ch: _NumericChain, seed: np.ndarray, starts: int, rng_seed: int) -> np.ndarray:
    """The seed (clipped to the limits), home, then seeded uniform random configurations."""
    rng = np.random.default_rng(rng_seed)
    S = np.empty((max(1, starts), robot.dof))
    S[0] = np.clip(seed, ch.lo, ch.hi)
    if starts > 1:
        S[1] = robot.home
    if starts > 2:
        S[2:] = rng.uniform(ch.sample_lo, ch.sample_hi, (starts - 2, robot.dof))
    return S


def _numeric_batch(robot, Tb: np.ndarray, seed: np.ndarray, max_solutions: int, starts: int,
                   iterations: int, tol: float, rng_seed: int) -> tuple[np.ndarray, np.ndarray]:
    ch = _numeric(robot)
    seed = np.ascontiguousarray(seed, dtype=float)
    S = _starts(robot, ch, seed, starts, rng_seed)
    n = len(Tb)
    out = np.full((n, max(1, max_solutions), robot.dof), np.nan)
    counts = np.zeros(n, dtype=np.int64)
    _numeric_ik_nb(np.ascontiguousarray(Tb, dtype=float), S, ch.jf, ch.ji, ch.qr, ch.fl_row,
                   ch.fl, seed, ch.lo, ch.hi, ch.wrap, iterations, tol, max_solutions, out,
                   counts)
    return out, counts


# --------------------------------------------------------------------------- public API


def ik(robot, T_world_tcp: np.ndarray, tool: int = 0, seed: np.ndarray | None = None,
       max_solutions: int = 8) -> list[np.ndarray]:
    """Joint solutions placing tool ``tool``'s TCP at ``T_world_tcp`` (4x4, world frame).

    Solutions are within joint limits, each joint taken as the 2π-equivalent nearest
    ``seed`` (default: home), ranked by joint distance to the seed. Empty when the pose
    is out of reach. UR-layout arms use the closed form (all branches); other arms
    use :func:`ik_numeric`.
    """
    if robot.kind == "ur":
        ctx = _ur_context(robot, tool)
        s = ctx.home_arr if seed is None else np.asarray(seed, dtype=float)
        out = np.empty((8, 6))
        k = _ur_ik_ranked_nb(np.asarray(T_world_tcp, dtype=float), ctx.L, ctx.R, ctx.dh, ctx.so,
                             s, ctx.lo_exact, ctx.hi_exact, max_solutions, out, *ctx.args())
        return list(out[:k])
    seed = _default_seed(robot, seed)
    T_base_flange = (
        inverse(robot.T_world_base) @ np.asarray(T_world_tcp, float) @ inverse(robot.T_flange_tcp(tool))
    )
    return ik_numeric(robot, T_base_flange, seed, max_solutions)


@dataclass(frozen=True)
class _URContext:
    p: URParams
    L: np.ndarray  # DH base <- world
    R: np.ndarray  # TCP -> DH flange
    lo_exact: np.ndarray
    hi_exact: np.ndarray
    home_arr: np.ndarray
    dh: np.ndarray
    so: np.ndarray  # (2, 6): joint signs, zero offsets
    polish: bool
    chain: _NumericChain

    def args(self) -> tuple:
        """The polishing arguments of the compiled closed form."""
        c = self.chain
        return (self.polish, self.p.C_base, self.p.C_flange, c.jf, c.ji, c.qr, c.fl_row, c.fl)


_CTX_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _ur_context(robot, tool: int) -> _URContext:
    per_robot = _CTX_CACHE.setdefault(robot, {})
    ctx = per_robot.get(tool)
    if ctx is None:
        p = ur_params(robot)
        ctx = _URContext(
            p=p,
            L=p.C_base_inv @ inverse(robot.T_world_base),
            R=inverse(robot.T_flange_tcp(tool)) @ p.C_flange_inv,
            lo_exact=np.ascontiguousarray(robot.lower, dtype=float),
            hi_exact=np.ascontiguousarray(robot.upper, dtype=float),
            home_arr=np.ascontiguousarray(robot.home, dtype=float),
            dh=np.array([p.d1, p.a2, p.a3, p.d4, p.d5, p.d6]),
            so=np.ascontiguousarray([p.signs, p.offsets], dtype=float),
            polish=p.residual > 1e-12,
            chain=_numeric(robot),
        )
        per_robot[tool] = ctx
    return ctx


def ik_batch(robot, Ts: np.ndarray, tool: int = 0, seed: np.ndarray | None = None,
             max_solutions: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """IK of many TCP poses ``Ts`` (N, 4, 4) → ``(sols (N, 8, dof), valid (N, 8))``.

    Per pose, valid (distinct) solutions come first, ranked by distance to ``seed``; the
    rest is NaN. One compiled loop over the poses, closed form or numeric. At most
    ``max_solutions`` (≤ 8) are valid per pose: the same solutions as :func:`ik` gives
    pose by pose (the numeric starts stop once that many are found).
    """
    seed = _default_seed(robot, seed)
    Ts = np.asarray(Ts, dtype=float).reshape(-1, 4, 4)
    n = len(Ts)
    k = min(8, max(0, int(max_solutions)))
    if robot.kind == "ur":
        ctx = _ur_context(robot, tool)
        out = np.empty((n, 8, 6))
        valid = np.empty((n, 8), dtype=np.bool_)
        _ur_ik_batch_nb(np.ascontiguousarray(Ts), ctx.L, ctx.R, ctx.dh, ctx.so,
                        np.ascontiguousarray(seed, dtype=float), ctx.lo_exact, ctx.hi_exact,
                        out, valid, *ctx.args())
        if k < 8:  # valid rows come first: keep the k best
            out[:, k:] = np.nan
            valid[:, k:] = False
        return out, valid
    Tb = inverse(robot.T_world_base) @ Ts @ inverse(robot.T_flange_tcp(tool))
    out = np.full((n, 8, robot.dof), np.nan)
    counts = np.zeros(n, dtype=np.int64)
    if k > 0:
        sols, counts = _numeric_batch(robot, Tb, seed, k, 32, 40, 1e-10, 0)
        out[:, :k] = sols
    return out, np.arange(8)[None, :] < counts[:, None]


def ik_numeric(robot, T_base_flange: np.ndarray, seed: np.ndarray, max_solutions: int = 8, *,
               starts: int = 32, iterations: int = 40, tol: float = 1e-10,
               rng_seed: int = 0) -> list[np.ndarray]:
    """Damped-least-squares IK from several starts (the seed, home, then seeded random ones),
    compiled; deterministic for a given ``rng_seed``.

    ``T_base_flange`` is the flange in the model's root frame. Returns distinct
    solutions (:data:`NUMERIC_DISTINCT`) within limits whose pose error is below ``tol``
    (position in metres and rotation vector, combined norm), ranked by distance to
    ``seed``. Starts are tried in order until ``max_solutions`` are found.
    """
    out, counts = _numeric_batch(robot, np.asarray(T_base_flange, dtype=float)[None],
                                 _default_seed(robot, seed), max_solutions, starts, iterations,
                                 tol, rng_seed)
    return list(out[0, : counts[0]])
