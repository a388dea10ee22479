"""Time parameterisation of joint paths against velocity and acceleration limits.

Two shapes of path:

* a **polyline** of waypoints (joint lines, planned paths): each segment is run with a
  rest-to-rest trapezoidal profile along the segment, so the robot stays exactly on
  the collision-checked segments. (A path with corners can only be followed exactly
  with finite acceleration by stopping at the corners; this is time-optimal for it.)
* a **smooth dense** path (IK samples along a Cartesian line): one trapezoidal
  profile of the path parameter, bounded by the path's first and second derivatives.
  Between the samples the positions follow a cubic through them (C1: no kinks), so
  the finite differences of the output points agree with the velocities and
  accelerations given; the cubic stays within ``SMOOTH_DEVIATION`` of the sampled
  polyline (the one collision-checked), else the polyline itself is followed.

Output is sampled uniformly at ``dt`` ≤ 10 ms by default and checked with
:func:`check_limits` — the given velocities and accelerations *and* the finite
differences between consecutive points (of the velocities given, and of the positions
twice: what a robot controller checks) stay within the limits; if a check fails the
profile is slowed down and rebuilt.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

DEFAULT_DT = 0.008
"""Default sample period of a trajectory, seconds."""

_SAFETY = 1.0 - 1e-6  # stay just inside the limits so round-off never crosses them

SMOOTH_DEVIATION = 1e-3
"""Largest joint deviation (rad) of a smooth path's cubic from its sampled polyline; a
twentieth of the collision checks' joint resolution (0.02 rad)."""


@dataclass(eq=False)
class Trajectory:
    """A time-parameterised joint trajectory; first point at t = 0, start and end at rest."""

    joint_names: list[str]
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray

    @property
    def duration(self) -> float:
        """Time of the last point, seconds."""
        return float(self.t[-1])

    @property
    def start(self) -> np.ndarray:
        """First configuration."""
        return self.q[0]

    @property
    def end(self) -> np.ndarray:
        """Last configuration."""
        return self.q[-1]

    def __len__(self) -> int:
        return len(self.t)

    def to_wire(self) -> dict:
        """The team's wire format: ``{"joint_names", "points": [{"t", "positions", ...}]}``."""
        return {
            "joint_names": list(self.joint_names),
            "points": [
                {
                    "t": float(t),
                    "positions": q.tolist(),
                    "velocities": qd.tolist(),
                    "accelerations": qdd.tolist(),
                }
                for t, q, qd, qdd in zip(self.t, self.q, self.qd, self.qdd, strict=True)
            ],
        }

    @classmethod
    def from_wire(cls, d: dict) -> Trajectory:
        """Parse the wire format; raises ``ValueError`` naming the offending point/field."""
        if not isinstance(d, dict):
            raise ValueError("trajectory: expected an object with joint_names and points")
        names = d.get("joint_names")
        points = d.get("points")
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            raise ValueError("trajectory.joint_names: expected a list of strings")
        if not isinstance(points, list) or not points:
            raise ValueError("trajectory.points: expected a non-empty list")
        dof = len(names)
        cols: dict[str, list] = {"t": [], "positions": [], "velocities": [], "accelerations": []}
        for i, p in enumerate(points):
            if not isinstance(p, dict):
                raise ValueError(f"trajectory.points[{i}]: expected an object")
            try:
                t = float(p["t"])
            except (KeyError, TypeError, ValueError):
                raise ValueError(f"trajectory.points[{i}].t: expected a number") from None
            cols["t"].append(t)
            for key in ("positions", "velocities", "accelerations"):
                v = p.get(key, [0.0] * dof if key != "positions" else None)
                arr = np.asarray(v, dtype=float) if isinstance(v, list) else None
                if arr is None or arr.shape != (dof,) or not np.all(np.isfinite(arr)):
                    raise ValueError(
                        f"trajectory.points[{i}].{key}: expected {dof} finite numbers"
                    )
                cols[key].append(arr)
        t = np.array(cols["t"])
        if abs(t[0]) > 1e-12:
            raise ValueError("trajectory.points[0].t: the first point must be at t = 0")
        bad = np.nonzero(np.diff(t) <= 0)[0]
        if len(bad):
            raise ValueError(f"trajectory.points[{bad[0] + 1}].t: times must increase")
        return cls(
            joint_names=list(names),
            t=t,
            q=np.array(cols["positions"]),
            qd=np.array(cols["velocities"]),
            qdd=np.array(cols["accelerations"]),
        )


def check_limits(traj: Trajectory, vmax, amax, *, tol: float = 1e-9) -> list[str]:
    """Violations of ``vmax`` / ``amax`` by ``traj`` (empty list: all fine).

    Checks the given velocities and accelerations, the finite differences of positions
    (velocity) and of velocities (acceleration) between consecutive points, the second
    finite differences of positions (the change of the mean velocity over the mean
    interval, as a robot controller computes it from the positions alone), increasing
    times from 0, and rest at both ends.
    """
    vmax = np.asarray(vmax, dtype=float) * (1.0 + tol)
    amax = np.asarray(amax, dtype=float) * (1.0 + tol)
    out: list[str] = []
    t, q, qd, qdd = traj.t, traj.q, traj.qd, traj.qdd
    if abs(t[0]) > 1e-12:
        out.append(f"first point at t={t[0]}, not 0")
    dt = np.diff(t)
    if np.any(dt <= 0):
        out.append("times do not increase")
        return out

    def first(mask, what):
        idx = np.argwhere(mask)
        if len(idx):
            i, j = idx[0]
            out.append(f"{what} exceeds the limit at point {i}, joint {traj.joint_names[j]}")

    first(np.abs(qd) > vmax, "velocity")
    first(np.abs(qdd) > amax, "acceleration")
    if len(t) > 1:
        first(np.abs(np.diff(q, axis=0)) > vmax * dt[:, None], "finite-difference velocity")
        first(np.abs(np.diff(qd, axis=0)) > amax * dt[:, None], "finite-difference acceleration")
    if len(t) > 2:
        vfd = np.diff(q, axis=0) / dt[:, None]
        afd = np.diff(vfd, axis=0) / (0.5 * (dt[1:] + dt[:-1]))[:, None]
        first(np.abs(afd) > amax, "position finite-difference acceleration")
    if np.abs(qd[0]).max() > 1e-12 or np.abs(qd[-1]).max() > 1e-12:
        out.append("does not start and end at rest")
    return out


# --------------------------------------------------------------------------- 1-D profile


def _trapezoid(length: float, v: float, a: float) -> tuple[float, float, float]:
    """Rest-to-rest profile over ``length`` → (accel time, cruise time, peak speed)."""
    if v * v / a >= length:
        ta = math.sqrt(length / a)
        return ta, 0.0, a * ta
    ta = v / a
    return ta, (length - v * ta) / v, v


def _eval_trapezoid(tau: np.ndarray, ta, tc, vp, a):
    """Position, speed, acceleration of trapezoids at local times ``tau`` (arrays)."""
    t2 = ta + tc
    T = t2 + ta
    tau = np.clip(tau, 0.0, T)
    s_acc = 0.5 * a * tau * tau
    s_cru = 0.5 * a * ta * ta + vp * (tau - ta)
    td = T - tau
    s_end = 0.5 * a * ta * ta + vp * tc + vp * ta - 0.5 * a * ta * ta
    s_dec = s_end - 0.5 * a * td * td
    in_acc = tau < ta
    in_dec = tau > t2
    s = np.where(in_acc, s_acc, np.where(in_dec, s_dec, s_cru))
    sd = np.where(in_acc, a * tau, np.where(in_dec, a * td, vp))
    sdd = np.where(in_acc, a, np.where(in_dec, -a, 0.0))
    return s, sd, sdd


def _n_samples(duration: float, dt: float) -> int:
    return max(1, int(math.ceil(duration / dt - 1e-9)))


# --------------------------------------------------------------------------- polylines


def time_parameterize(path, vmax, amax, *, dt: float = DEFAULT_DT,
                      joint_names: list[str] | None = None) -> Trajectory:
    """Time-parameterise a polyline of waypoints ``path`` (N, dof), stopping at each corner.

    ``vmax`` / ``amax`` (dof,) are the limits to respect (already scaled by the motion's
    ``speed`` / ``acceleration``). Collinear interior waypoints are merged so the robot
    only stops where the path turns. Returns samples every ≤ ``dt`` seconds; the first
    point is ``path[0]``, the last ``path[-1]``, both at rest.
    """
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or len(path) < 1:
        raise ValueError(f"time_parameterize: expected a (N, dof) path, got shape {path.shape}")
    vmax = np.asarray(vmax, dtype=float) * _SAFETY
    amax = np.asarray(amax, dtype=float) * _SAFETY
    dof = path.shape[1]
    names = joint_names or [f"joint_{i}" for i in range(dof)]
    if vmax.shape != (dof,) or amax.shape != (dof,) or np.any(vmax <= 0) or np.any(amax <= 0):
        raise ValueError("time_parameterize: vmax and amax need one positive value per joint")
    wps = _corners(path)
    if len(wps) == 1:
        z = np.zeros((1, dof))
        return Trajectory(names, np.zeros(1), wps.copy(), z, z.copy())
    deltas = np.diff(wps, axis=0)  # (S, dof)
    absd = np.abs(deltas)
    with np.errstate(divide="ignore", over="ignore"):  # a tiny step: no limit, inf
        vs = np.min(np.where(absd > 0, vmax / absd, np.inf), axis=1)
        as_ = np.min(np.where(absd > 0, amax / absd, np.inf), axis=1)
    prof = [_trapezoid(1.0, v, a) for v, a in zip(vs, as_, strict=True)]
    ta = np.array([p[0] for p in prof])
    tc = np.array([p[1] for p in prof])
    vp = np.array([p[2] for p in prof])
    seg_T = 2 * ta + tc
    starts = np.concatenate([[0.0], np.cumsum(seg_T)])
    total = float(starts[-1])
    n = _n_samples(total, dt)
    t = np.linspace(0.0, total, n + 1)
    k = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(seg_T) - 1)
    s, sd, sdd = _eval_trapezoid(t - starts[k], ta[k], tc[k], vp[k], as_[k])
    q = wps[k] + s[:, None] * deltas[k]
    qd = sd[:, None] * deltas[k]
    qdd = sdd[:, None] * deltas[k]
    q[0], q[-1] = wps[0], wps[-1]
    qd[0] = qd[-1] = 0.0
    return Trajectory(names, t, q, qd, qdd)


def _corners(path: np.ndarray) -> np.ndarray:
    """Waypoints without repeats and without interior points on a straight joint line."""
    keep = [path[0]]
    for p in path[1:]:
        if np.abs(p - keep[-1]).max() > 1e-12:
            keep.append(p)
    if len(keep) <= 2:
        return np.array(keep)
    out = [keep[0]]
    for i in range(1, len(keep) - 1):
        a = keep[i] - out[-1]
        b = keep[i + 1] - keep[i]
        cos = float(a @ b) / (np.linalg.norm(a) * np.linalg.norm(b))
        if cos < 1.0 - 1e-12:
            out.append(keep[i])
    out.append(keep[-1])
    return np.array(out)


# --------------------------------------------------------------------------- smooth paths


def time_parameterize_smooth(samples, vmax, amax, *, dt: float = DEFAULT_DT,
                             joint_names: list[str] | None = None) -> Trajectory:
    """Time-parameterise a dense sampling ``samples`` (N, dof) of a smooth path, without stops.

    The path parameter follows one trapezoidal profile bounded by the path's first and
    second derivatives. Positions between samples follow the cubic Hermite curve through
    them with central-difference tangents, so the positions, velocities and
    accelerations of the output agree (a polyline's kinks at the samples would make the
    positions' finite differences jump far above the accelerations given where the
    samples' spacing changes fast, e.g. near a singularity); where that cubic would leave
    the sampled polyline by more than ``SMOOTH_DEVIATION``, the polyline is followed
    instead. The result is checked with :func:`check_limits` and slowed down until it
    passes.
    """
    samples = np.asarray(samples, dtype=float)
    if samples.ndim != 2 or len(samples) < 2:
        return time_parameterize(samples, vmax, amax, dt=dt, joint_names=joint_names)
    vmax0 = np.asarray(vmax, dtype=float) * _SAFETY
    amax0 = np.asarray(amax, dtype=float) * _SAFETY
    dof = samples.shape[1]
    names = joint_names or [f"joint_{i}" for i in range(dof)]
    d1 = np.diff(samples, axis=0)  # chord per unit of s (s = sample index)
    m = np.gradient(samples, axis=0)  # tangents at the samples, per unit of s
    p0, p1, m0, m1 = samples[:-1], samples[1:], m[:-1], m[1:]
    # second derivative of each segment's cubic at its two ends (it is linear in between)
    c0 = 6 * d1 - 4 * m0 - 2 * m1
    c1 = -6 * d1 + 2 * m0 + 4 * m1
    F = np.array([0.25, 0.5, 0.75])[:, None, None]
    mid_d = _hermite(F, p0, p1, m0, m1, 1)  # first derivative inside the segments
    mid_q = _hermite(F, p0, p1, m0, m1, 0)
    deviation = float(np.abs(mid_q - (p0 + F * d1)).max()) if len(d1) else 0.0
    cubic = deviation <= SMOOTH_DEVIATION
    if cubic:
        m1b = np.maximum(np.abs(m).max(axis=0), np.abs(mid_d).max(axis=(0, 1)))
        m2b = np.maximum(np.abs(c0).max(axis=0), np.abs(c1).max(axis=0))
    else:  # the polyline: kinks at the samples, bounded by the second differences
        d2 = np.zeros_like(samples)
        d2[1:-1] = np.diff(samples, n=2, axis=0)
        m1b = np.abs(d1).max(axis=0)
        m2b = np.abs(d2).max(axis=0)
    length = float(len(samples) - 1)
    scale = 1.0
    for _ in range(40):
        vm, am = vmax0 * scale, amax0 * scale * scale
        with np.errstate(divide="ignore"):
            sd_max = np.min(np.where(m1b > 0, vm / m1b, np.inf))
            sd_max = min(sd_max, np.min(np.where(m2b > 0, np.sqrt(0.5 * am / m2b), np.inf)))
            if not cubic:  # a kink within one sample period changes the velocity at once
                sd_max = min(sd_max, np.min(np.where(m2b > 0, am * dt / m2b, np.inf)))
            sdd_max = np.min(np.where(m1b > 0, (am - m2b * sd_max**2) / m1b, np.inf))
        if not np.isfinite(sd_max):
            return time_parameterize(samples[:1], vmax, amax, dt=dt, joint_names=names)
        ta, tc, vp = _trapezoid(length, sd_max, sdd_max)
        total = 2 * ta + tc
        n = _n_samples(total, dt)
        t = np.linspace(0.0, total, n + 1)
        s, sd, sdd = _eval_trapezoid(t, ta, tc, vp, sdd_max)
        k = np.clip(np.floor(s).astype(int), 0, len(samples) - 2)
        f = (s - k)[:, None]
        if cubic:
            seg = (samples[k], samples[k + 1], m[k], m[k + 1])
            q = _hermite(f, *seg, 0)
            qp = _hermite(f, *seg, 1)
            qpp = _hermite(f, *seg, 2)
        else:
            q = samples[k] + f * d1[k]
            qs = np.gradient(samples, axis=0)
            qp = qs[k] + f * (qs[k + 1] - qs[k])
            qpp = d2[k] + f * (d2[k + 1] - d2[k])
        qd = qp * sd[:, None]
        qdd = qp * sdd[:, None] + qpp * (sd * sd)[:, None]
        q[0], q[-1] = samples[0], samples[-1]
        qd[0] = qd[-1] = 0.0
        traj = Trajectory(names, t, q, qd, qdd)
        if not check_limits(traj, vmax, amax):
            return traj
        scale *= 0.9
    raise RuntimeError("time_parameterize_smooth: could not meet the limits")


def _hermite(f, p0, p1, m0, m1, order: int):
    """The cubic Hermite curve from ``p0`` to ``p1`` with tangents ``m0``/``m1`` (per unit of
    ``f`` in [0, 1]) at ``f``: its value (``order`` 0) or first or second derivative."""
    if order == 0:
        f2 = f * f
        f3 = f2 * f
        return ((2 * f3 - 3 * f2 + 1) * p0 + (f3 - 2 * f2 + f) * m0
                + (-2 * f3 + 3 * f2) * p1 + (f3 - f2) * m1)
    if order == 1:
        f2 = f * f
        return ((6 * f2 - 6 * f) * (p0 - p1) + (3 * f2 - 4 * f + 1) * m0
                + (3 * f2 - 2 * f) * m1)
    return (12 * f - 6) * (p0 - p1) + (6 * f - 4) * m0 + (6 * f - 2) * m1
