"""Inverse kinematics: closed form for UR-type arms, damped least squares for the others.

Every public function returns joint vectors within the robot's position limits. A
revolute joint value ``q`` and ``q ± 2π`` are the same pose; of those equivalents the
one nearest the seed (within limits) is returned. Solutions are ranked by Euclidean
joint distance to the seed (default: the robot's home).

UR closed form: the standard Denavit–Hartenberg chain (α = π/2, 0, 0, π/2, −π/2, 0).
Its parameters and the two fixed transforms that map the DH base and DH flange onto
the URDF's base and flange frames are read from the pinocchio model and verified
against pinocchio's forward kinematics once per robot (:func:`ur_params`).
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numba import njit

from planner.geometry import inverse

TWO_PI = 2.0 * math.pi
_FK_TOL = 1e-9


@dataclass(frozen=True)
class URParams:
    """DH parameters of a UR arm and the fixed frames around the DH chain.

    ``T_base_flange(q) = C_base @ DH(q) @ C_flange`` with ``T_base_flange`` the flange
    in the model's root frame (pinocchio's FK).
    """

    d1: float
    a2: float
    a3: float
    d4: float
    d5: float
    d6: float
    C_base: np.ndarray
    C_flange: np.ndarray

    @property
    def C_base_inv(self) -> np.ndarray:
        """Inverse of :attr:`C_base`."""
        return inverse(self.C_base)

    @property
    def C_flange_inv(self) -> np.ndarray:
        """Inverse of :attr:`C_flange`."""
        return inverse(self.C_flange)


# --------------------------------------------------------------------------- UR forward (DH)


def _dh(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array(
        [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]]
    )


_ALPHA = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)


def ur_fk_dh(q, p: URParams) -> np.ndarray:
    """Forward kinematics of the bare DH chain (DH base to DH flange), for checks."""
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
    """All 8 closed-form solutions for DH-frame poses ``T`` (N, 4, 4) → (N, 8, 6), NaN if none.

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
        acos5 = np.arccos(c5)
        t5 = np.stack([acos5, -acos5], axis=2)  # (N,2,2)
        s5, c5 = np.sin(t5), np.cos(t5)
        S1, C1 = s1[:, :, None], c1[:, :, None]
        sg = np.where(s5 < 0, -1.0, 1.0)
        nz1 = S1 * n[:, None, None, 0] - C1 * n[:, None, None, 1]
        oz1 = S1 * o[:, None, None, 0] - C1 * o[:, None, None, 1]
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
    """Closed-form solutions of one DH-frame pose in plain Python (fast for a single pose).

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
        acos5 = acos(max(-1.0, min(1.0, c5)))
        nz1, oz1 = s1 * nx - c1 * ny, s1 * ox - c1 * oy
        for t5 in (acos5, -acos5):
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
    """All 8 closed-form solutions for a flange pose in the model's root frame → (8, 6).

    Rows of unreachable branches are NaN. Joint limits are not applied here.
    """
    T = dh.C_base_inv @ np.asarray(T_base_flange, dtype=float) @ dh.C_flange_inv
    return ur_ik_dh_batch(T[None], dh)[0]


_UR_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def ur_params(robot) -> URParams:
    """DH parameters of a UR-type ``robot``, read from its model and verified against FK.

    Raises ``ValueError`` if the model does not have the UR joint layout.
    """
    cached = _UR_CACHE.get(robot)
    if cached is not None:
        return cached
    m = robot.model
    if m.nq != 6 or m.njoints != 7:
        raise ValueError(f"closed-form UR IK needs 6 revolute joints, model has nq={m.nq}")
    tr = [m.jointPlacements[j].translation for j in range(1, 7)]
    fl = m.frames[m.getFrameId(robot.flange_frame)]
    if fl.parentJoint != 6:
        raise ValueError(f"flange frame {robot.flange_frame!r} is not on the last joint")
    d1 = float(tr[0][2])
    a2 = -float(tr[2][2])
    a3 = -float(tr[3][2])
    d4 = float(tr[1][1] + tr[2][1] + tr[4][1])
    d5 = float(tr[5][2])
    d6 = float(np.linalg.norm(fl.placement.translation))
    data = m.createData()

    def fk(q):
        pin.forwardKinematics(m, data, q)
        return pin.updateFramePlacement(m, data, m.getFrameId(robot.flange_frame)).homogeneous

    rng = np.random.default_rng(0)
    qs = [rng.uniform(-np.pi, np.pi, 6) for _ in range(5)]
    for rz in (math.pi, 0.0):
        C_base = np.eye(4)
        C_base[:2, :2] = [[math.cos(rz), -math.sin(rz)], [math.sin(rz), math.cos(rz)]]
        p0 = URParams(d1, a2, a3, d4, d5, d6, C_base, np.eye(4))
        C_flange = inverse(ur_fk_dh(np.zeros(6), p0)) @ inverse(C_base) @ fk(np.zeros(6))
        p = URParams(d1, a2, a3, d4, d5, d6, C_base, C_flange)
        if all(np.abs(C_base @ ur_fk_dh(q, p) @ C_flange - fk(q)).max() < _FK_TOL for q in qs):
            _UR_CACHE[robot] = p
            return p
    raise ValueError("the model does not match the UR DH layout; use the numeric IK")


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


def _rank(robot, Q: np.ndarray, seed: np.ndarray, max_solutions: int) -> list[np.ndarray]:
    Q, valid = nearest_equivalents(robot, Q, seed)
    Q = Q[valid]
    if len(Q) == 0:
        return []
    d = np.linalg.norm(Q - seed, axis=1)
    order = np.argsort(d, kind="stable")
    out: list[np.ndarray] = []
    for i in order:
        if all(np.abs(Q[i] - s).max() > 1e-6 for s in out):
            out.append(Q[i])
            if len(out) >= max_solutions:
                break
    return out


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
        acos5 = math.acos(max(-1.0, min(1.0, c5)))
        nz1, oz1 = s1 * nx - c1 * ny, s1 * ox - c1 * oy
        for i5 in range(2):
            t5 = acos5 if i5 == 0 else -acos5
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
def _rank_nb(sols, n, seed, lo, hi, max_solutions, out):  # pragma: no cover (compiled)
    """Nearest 2π-equivalents within limits, sorted by distance to ``seed``, deduplicated."""
    dof = sols.shape[1]
    d = np.empty(n)
    adj = np.empty((n, dof))
    m = 0
    for i in range(n):
        ok = True
        d2 = 0.0
        for j in range(dof):
            x = sols[i, j]
            v = x + TWO_PI * np.round((seed[j] - x) / TWO_PI)
            if v > hi[j] + 1e-9:
                v -= TWO_PI
            elif v < lo[j] - 1e-9:
                v += TWO_PI
            if v < lo[j] - 1e-9 or v > hi[j] + 1e-9:
                ok = False
                break
            v = min(max(v, lo[j]), hi[j])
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
                diff = max(diff, abs(adj[i, j] - out[e, j]))
            if diff < 1e-6:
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
def _ur_ik_ranked_nb(T_world_tcp, L, R, dh, seed, lo, hi, max_solutions, out):  # pragma: no cover
    T = L @ np.ascontiguousarray(T_world_tcp) @ R
    raw = np.empty((8, 6))
    n = _ur_ik_nb(T, dh[0], dh[1], dh[2], dh[3], dh[4], dh[5], raw)
    return _rank_nb(raw, n, seed, lo, hi, max_solutions, out)


@njit(cache=True, nogil=True)
def _ur_ik_batch_nb(Ts, L, R, dh, seed, lo, hi, out, valid):  # pragma: no cover
    buf = np.empty((8, 6))
    for i in range(Ts.shape[0]):
        k = _ur_ik_ranked_nb(Ts[i], L, R, dh, seed, lo, hi, 8, buf)
        for j in range(8):
            valid[i, j] = j < k
            for c in range(6):
                out[i, j, c] = buf[j, c] if j < k else np.nan


# --------------------------------------------------------------------------- public API


def ik(robot, T_world_tcp: np.ndarray, tool: int = 0, seed: np.ndarray | None = None,
       max_solutions: int = 8) -> list[np.ndarray]:
    """Joint solutions placing tool ``tool``'s TCP at ``T_world_tcp`` (4x4, world frame).

    Solutions are within joint limits, each joint taken as the 2π-equivalent nearest
    ``seed`` (default: home), ranked by joint distance to the seed. Empty when the pose
    is out of reach. UR-type arms use the closed form (all branches); other arms
    use :func:`ik_numeric`.
    """
    if robot.kind == "ur":
        ctx = _ur_context(robot, tool)
        s = ctx.home_arr if seed is None else np.asarray(seed, dtype=float)
        out = np.empty((8, 6))
        k = _ur_ik_ranked_nb(np.asarray(T_world_tcp, dtype=float), ctx.L, ctx.R, ctx.dh, s,
                             ctx.lo_exact, ctx.hi_exact, max_solutions, out)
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
        )
        per_robot[tool] = ctx
    return ctx


def ik_batch(robot, Ts: np.ndarray, tool: int = 0, seed: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray]:
    """IK of many TCP poses ``Ts`` (N, 4, 4) → ``(sols (N, 8, dof), valid (N, 8))``.

    Per pose, valid (distinct) solutions come first, ranked by distance to ``seed``; the
    rest is NaN. UR arms are solved in one compiled loop; other arms pose by pose.
    """
    seed = _default_seed(robot, seed)
    Ts = np.asarray(Ts, dtype=float).reshape(-1, 4, 4)
    n = len(Ts)
    if robot.kind == "ur":
        ctx = _ur_context(robot, tool)
        out = np.empty((n, 8, 6))
        valid = np.empty((n, 8), dtype=np.bool_)
        _ur_ik_batch_nb(np.ascontiguousarray(Ts), ctx.L, ctx.R, ctx.dh,
                        np.ascontiguousarray(seed, dtype=float), ctx.lo_exact, ctx.hi_exact,
                        out, valid)
        return out, valid
    Tb = inverse(robot.T_world_base) @ Ts @ inverse(robot.T_flange_tcp(tool))
    out = np.full((n, 8, robot.dof), np.nan)
    valid = np.zeros((n, 8), dtype=bool)
    for i in range(n):
        sols = ik_numeric(robot, Tb[i], seed, 8)
        for j, q in enumerate(sols):
            out[i, j] = q
            valid[i, j] = True
    return out, valid


def ik_numeric(robot, T_base_flange: np.ndarray, seed: np.ndarray, max_solutions: int = 8, *,
               starts: int = 12, iterations: int = 100, tol: float = 1e-10,
               rng_seed: int = 0) -> list[np.ndarray]:
    """Damped-least-squares IK from several starts (the seed first, then seeded random ones).

    ``T_base_flange`` is the flange in the model's root frame. Returns distinct
    solutions within limits whose FK error is below ``tol`` (twist norm), ranked by
    distance to ``seed``.
    """
    m = robot.model
    data = m.createData()
    fid = robot._flange_id
    target = pin.SE3(np.asarray(T_base_flange, dtype=float))
    rng = np.random.default_rng(rng_seed)
    lo, hi = robot.lower, robot.upper
    found: list[np.ndarray] = []
    for k in range(starts):
        if k == 0:
            q = np.clip(seed, lo, hi)
        elif k == 1:
            q = robot.home.copy()
        else:
            q = rng.uniform(lo, hi)
        for _ in range(iterations):
            pin.forwardKinematics(m, data, q)
            cur = pin.updateFramePlacement(m, data, fid)
            iMd = cur.actInv(target)
            err = pin.log6(iMd).vector
            if np.linalg.norm(err) < tol:
                break
            J = pin.computeFrameJacobian(m, data, q, fid, pin.ReferenceFrame.LOCAL)
            J = -pin.Jlog6(iMd.inverse()) @ J
            lam = 1e-6 + 1e-2 * min(1.0, float(np.linalg.norm(err)))
            dq = -J.T @ np.linalg.solve(J @ J.T + lam * lam * np.eye(6), err)
            step = np.abs(dq).max()
            if step > 0.5:
                dq *= 0.5 / step
            q = np.clip(q + dq, lo, hi)
        else:
            pin.forwardKinematics(m, data, q)
            cur = pin.updateFramePlacement(m, data, fid)
            if np.linalg.norm(pin.log6(cur.actInv(target)).vector) >= tol:
                continue
        found.append(q.copy())
        if len(found) >= max_solutions:
            break
    if not found:
        return []
    return _rank(robot, np.array(found), seed, max_solutions)
