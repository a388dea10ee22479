"""The collision world: static cell geometry, perceived objects, objects held by the tool.

Two models answer collision questions:

- **spheres** (fast, used by every check): the arm links, the active tool and
  attached objects are unions of spheres (:mod:`planner.spheres`) that contain
  their surfaces; obstacles and perceived objects are exact boxes, cylinders
  and spheres (meshes by their oriented bounding box). A configuration is free
  when every sphere is farther than ``margin`` from every obstacle it is checked
  against, and from the spheres of every self-collision partner. The kernels
  are compiled with numba (``cache=True``: the first use in a fresh
  environment compiles them, ~5 s of CPU; later processes load them from the
  cache in well under a second).
- **mesh** (independent, used by :meth:`CollisionWorld.certify`): pinocchio +
  coal on the URDF meshes, tool shapes and object shapes, with the same pairs.

Because the sphere model contains the meshes, "free" from the sphere model
implies "free" from the mesh model (the converse does not hold: the sphere
model is conservative).

Robot bodies fixed to the base are not checked against static obstacles or
objects (their relation never changes); they are checked against the moving
links (per the SRDF) and attached objects. Links moved only by the first joint
are not checked against obstacles outside the slab they sweep along that
joint's axis (e.g. the shoulder and the table it stands on): provably never
in contact.

Broadphase: each body (long links cut into chunks of neighbouring spheres) has
a bounding sphere, obstacles have bounding spheres and are grouped (a bin's
floor and walls); a sphere is only tested against an obstacle when both
bounds overlap.

Results name links, the tool (by its name), held and perceived objects (by id)
and obstacles (by their cell names).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from planner.cell import BoxShape, CylinderShape, MeshShape, Obstacle, SphereShape
from planner.geometry import Pose
from planner.grasps import half_extents
from planner.spheres import BodySpheres, fit_shape, resolve_mesh, shape_from_dict

BOX, CYLINDER, SPHERE = 0, 1, 2
_F64 = np.dtype(np.float64)
GROUP_RADIUS = 0.5
"""Largest bounding sphere (m) of an obstacle group in the broadphase."""

# --------------------------------------------------------------------------- kernels
#
# Packed layout (few arguments keep the Python → numba call cheap):
#   ih: int64 header [nj, ns, nb, no, npairs]
#   jf: float64 (nj, 15)  joint placement wrt parent: R row-major (9), p (3), unit joint axis
#                         in the joint frame (3; zero when fixed); row 0 = T_world_base.
#                         One row per pinocchio joint: T[j] is pinocchio's oMi (world frame)
#   ji: int64 (nj, 3)     parent joint, axis code, q index. Axis code: -1 fixed, 0/1/2 +x/+y/+z,
#                         3/4/5 -x/-y/-z (the same two columns mixed, swapped: a turn by -q),
#                         6 any other axis (Rodrigues about jf[j, 12:15], a few more flops)
#   sp: float64 (ns, 4)   sphere centre in its joint frame, radius
#   bi: int64 (nb, 3)     joint, first sphere, end sphere
#   bf: float64 (nb, 4)   bounding sphere of the body (centre in joint frame, radius)
#   of: float64 (no, 23)  obstacle: R_world_obs row-major (9), p (3), params (3),
#                         bounding sphere (4), bounding sphere of its group (4, on the
#                         group's first obstacle)
#   oi: int64 (no, 2)     obstacle type, end of its group (on the group's first obstacle)
#   mk: uint8 (no, nb)    1 = body b is checked against obstacle o
#   pr: int64 (npairs, 2) body pairs checked for self collision


# Hot kernels may fuse and reorder floating-point operations (about 5 % faster), but keep
# NaN and infinity semantics: no "nnan"/"ninf", so the non-finite joint guard still holds.
_FAST = {"contract", "reassoc", "nsz", "arcp"}


@njit(cache=True, nogil=True, fastmath=_FAST)
def _fk(q, jf, ji, T):
    nj = jf.shape[0]
    for j in range(nj):
        par = ji[j, 0]
        ax = ji[j, 1]
        if par < 0:
            for k in range(12):
                T[j, k] = jf[j, k]
        else:
            # M = R_par @ R_place ; p = R_par @ p_place + p_par
            for r in range(3):
                a0 = T[par, 3 * r]
                a1 = T[par, 3 * r + 1]
                a2 = T[par, 3 * r + 2]
                for c in range(3):
                    T[j, 3 * r + c] = a0 * jf[j, c] + a1 * jf[j, 3 + c] + a2 * jf[j, 6 + c]
                T[j, 9 + r] = a0 * jf[j, 9] + a1 * jf[j, 10] + a2 * jf[j, 11] + T[par, 9 + r]
        if ax >= 0:
            th = q[ji[j, 2]]
            c = math.cos(th)
            s = math.sin(th)
            if ax < 6:
                # rotate about the local ±x/±y/±z axis: mix the two other columns
                # (swapped for a negative axis: turning about -z by q is turning about z by -q)
                i0 = (ax + 1) % 3
                i1 = (ax + 2) % 3
                if ax >= 3:
                    i0, i1 = i1, i0
                for r in range(3):
                    u = T[j, 3 * r + i0]
                    v = T[j, 3 * r + i1]
                    T[j, 3 * r + i0] = c * u + s * v
                    T[j, 3 * r + i1] = -s * u + c * v
            else:
                # R @ Rot(a, q), Rot = c I + s [a]x + (1 - c) a a^T: each row u of R becomes
                # c u + s (u x a) + (1 - c) (u . a) a
                wx = jf[j, 12]
                wy = jf[j, 13]
                wz = jf[j, 14]
                for r in range(3):
                    ux = T[j, 3 * r]
                    uy = T[j, 3 * r + 1]
                    uz = T[j, 3 * r + 2]
                    d = (1.0 - c) * (ux * wx + uy * wy + uz * wz)
                    T[j, 3 * r] = c * ux + s * (uy * wz - uz * wy) + d * wx
                    T[j, 3 * r + 1] = c * uy + s * (uz * wx - ux * wz) + d * wy
                    T[j, 3 * r + 2] = c * uz + s * (ux * wy - uy * wx) + d * wz


@njit(cache=True, inline="always")
def _xf(T, j, x, y, z):
    return (
        T[j, 0] * x + T[j, 1] * y + T[j, 2] * z + T[j, 9],
        T[j, 3] * x + T[j, 4] * y + T[j, 5] * z + T[j, 10],
        T[j, 6] * x + T[j, 7] * y + T[j, 8] * z + T[j, 11],
    )


@njit(cache=True, inline="always")
def _sdf(of, oi, o, x, y, z):
    """Signed distance from a point to obstacle ``o`` (negative inside)."""
    dx = x - of[o, 9]
    dy = y - of[o, 10]
    dz = z - of[o, 11]
    lx = of[o, 0] * dx + of[o, 3] * dy + of[o, 6] * dz
    ly = of[o, 1] * dx + of[o, 4] * dy + of[o, 7] * dz
    lz = of[o, 2] * dx + of[o, 5] * dy + of[o, 8] * dz
    t = oi[o, 0]
    if t == 0:
        qx = abs(lx) - of[o, 12]
        qy = abs(ly) - of[o, 13]
        qz = abs(lz) - of[o, 14]
        m = max(qx, max(qy, qz))
        if m <= 0.0:
            return m
        qx = max(qx, 0.0)
        qy = max(qy, 0.0)
        qz = max(qz, 0.0)
        return math.sqrt(qx * qx + qy * qy + qz * qz)
    if t == 1:
        dr = math.sqrt(lx * lx + ly * ly) - of[o, 12]
        da = abs(lz) - of[o, 13]
        m = max(dr, da)
        if m <= 0.0:
            return m
        dr = max(dr, 0.0)
        da = max(da, 0.0)
        return math.sqrt(dr * dr + da * da)
    return math.sqrt(lx * lx + ly * ly + lz * lz) - of[o, 12]


@njit(cache=True, inline="always")
def _body_spheres(T, sp, bi, b, W, done):
    if done[b] != 0:
        return
    j = bi[b, 0]
    for s in range(bi[b, 1], bi[b, 2]):
        x, y, z = _xf(T, j, sp[s, 0], sp[s, 1], sp[s, 2])
        W[s, 0] = x
        W[s, 1] = y
        W[s, 2] = z
    done[b] = 1


@njit(cache=True, nogil=True, fastmath=_FAST)
def _collides(q, jf, ji, sp, bi, bf, of, oi, mk, pr, margin, T, W, BC, done):
    """True when configuration ``q`` is in collision (sphere model). Scratch: T, W, BC, done.

    A configuration with a NaN or infinite joint counts as a collision (fail safe)."""
    for i in range(q.shape[0]):
        if not abs(q[i]) < 1e6:
            return True
    _fk(q, jf, ji, T)
    nb = bi.shape[0]
    no = of.shape[0]
    for b in range(nb):
        done[b] = 0
        x, y, z = _xf(T, bi[b, 0], bf[b, 0], bf[b, 1], bf[b, 2])
        BC[b, 0] = x
        BC[b, 1] = y
        BC[b, 2] = z
    for b in range(nb):
        rb = bf[b, 3] + margin
        bx, by, bz = BC[b, 0], BC[b, 1], BC[b, 2]
        g = 0
        while g < no:  # obstacle groups: a bounding sphere each, then their members
            end = oi[g, 1]
            dx, dy, dz = bx - of[g, 19], by - of[g, 20], bz - of[g, 21]
            rr = rb + of[g, 22]
            if dx * dx + dy * dy + dz * dz >= rr * rr:
                g = end
                continue
            for o in range(g, end):
                if mk[o, b] == 0:
                    continue
                dx, dy, dz = bx - of[o, 15], by - of[o, 16], bz - of[o, 17]
                rr = rb + of[o, 18]
                if dx * dx + dy * dy + dz * dz >= rr * rr:
                    continue
                if _sdf(of, oi, o, bx, by, bz) >= rb:
                    continue
                _body_spheres(T, sp, bi, b, W, done)
                for s in range(bi[b, 1], bi[b, 2]):
                    if _sdf(of, oi, o, W[s, 0], W[s, 1], W[s, 2]) < sp[s, 3] + margin:
                        return True
            g = end
    for k in range(pr.shape[0]):
        a = pr[k, 0]
        b = pr[k, 1]
        dx = BC[a, 0] - BC[b, 0]
        dy = BC[a, 1] - BC[b, 1]
        dz = BC[a, 2] - BC[b, 2]
        rr = bf[a, 3] + bf[b, 3] + margin
        if dx * dx + dy * dy + dz * dz >= rr * rr:
            continue
        _body_spheres(T, sp, bi, a, W, done)
        _body_spheres(T, sp, bi, b, W, done)
        # spheres of b that reach a's bounding sphere, kept in the index buffer of `done`
        rba = bf[a, 3] + margin
        cnt = 0
        for t in range(bi[b, 1], bi[b, 2]):
            dx = W[t, 0] - BC[a, 0]
            dy = W[t, 1] - BC[a, 1]
            dz = W[t, 2] - BC[a, 2]
            rr = sp[t, 3] + rba
            if dx * dx + dy * dy + dz * dz < rr * rr:
                done[nb + cnt] = t
                cnt += 1
        if cnt == 0:
            continue
        rbb = bf[b, 3] + margin
        for s in range(bi[a, 1], bi[a, 2]):
            dx = W[s, 0] - BC[b, 0]
            dy = W[s, 1] - BC[b, 1]
            dz = W[s, 2] - BC[b, 2]
            rr = sp[s, 3] + rbb
            if dx * dx + dy * dy + dz * dz >= rr * rr:
                continue  # this sphere misses b's bounding sphere
            for u in range(cnt):
                t = done[nb + u]
                dx = W[s, 0] - W[t, 0]
                dy = W[s, 1] - W[t, 1]
                dz = W[s, 2] - W[t, 2]
                rr = sp[s, 3] + sp[t, 3] + margin
                if dx * dx + dy * dy + dz * dz < rr * rr:
                    return True
    return False


@njit(cache=True, nogil=True)
def _scratch(jf, sp, bi):
    nj = jf.shape[0]
    return (
        np.empty((nj, 12)),
        np.empty((sp.shape[0], 3)),
        np.empty((bi.shape[0], 3)),
        # per body "sphere centres computed" flags, then an index buffer of ns entries
        np.zeros(bi.shape[0] + sp.shape[0], dtype=np.int64),
    )


@njit(cache=True, nogil=True)
def _config_free(q, jf, ji, sp, bi, bf, of, oi, mk, pr, margin):
    T, W, BC, done = _scratch(jf, sp, bi)
    return not _collides(q, jf, ji, sp, bi, bf, of, oi, mk, pr, margin, T, W, BC, done)


@njit(cache=True, nogil=True)
def _configs_free(Q, jf, ji, sp, bi, bf, of, oi, mk, pr, margin):
    T, W, BC, done = _scratch(jf, sp, bi)
    out = np.empty(Q.shape[0], dtype=np.bool_)
    for i in range(Q.shape[0]):
        out[i] = not _collides(Q[i], jf, ji, sp, bi, bf, of, oi, mk, pr, margin, T, W, BC, done)
    return out


@njit(cache=True, nogil=True)
def _segment_free_k(q0, q1, n, jf, ji, sp, bi, bf, of, oi, mk, pr, margin, T, W, BC, done, qq):
    """Check q0 + k/n (q1 - q0) for k = 0..n, endpoints first, then by bisection."""
    d = q0.shape[0]
    for k in (0, n):
        for i in range(d):
            qq[i] = q0[i] + (q1[i] - q0[i]) * (k / n)
        if _collides(qq, jf, ji, sp, bi, bf, of, oi, mk, pr, margin, T, W, BC, done):
            return False
    s = 1
    while 2 * s < n:
        s *= 2
    while s >= 1:
        for k in range(s, n, 2 * s):
            for i in range(d):
                qq[i] = q0[i] + (q1[i] - q0[i]) * (k / n)
            if _collides(qq, jf, ji, sp, bi, bf, of, oi, mk, pr, margin, T, W, BC, done):
                return False
        s //= 2
    return True


@njit(cache=True, nogil=True)
def _path_free(P, resolution, jf, ji, sp, bi, bf, of, oi, mk, pr, margin):
    T, W, BC, done = _scratch(jf, sp, bi)
    qq = np.empty(P.shape[1])
    for i in range(P.shape[0]):  # waypoints first: cheap rejection
        if _collides(P[i], jf, ji, sp, bi, bf, of, oi, mk, pr, margin, T, W, BC, done):
            return False
    for i in range(P.shape[0] - 1):
        step = 0.0
        for j in range(P.shape[1]):
            step = max(step, abs(P[i + 1, j] - P[i, j]))
        n = max(1, int(math.ceil(step / resolution - 1e-12)))
        if not _segment_free_k(
            P[i], P[i + 1], n, jf, ji, sp, bi, bf, of, oi, mk, pr, margin, T, W, BC, done, qq
        ):
            return False
    return True


@njit(cache=True, nogil=True)
def _distances(q, jf, ji, sp, bi, bf, of, oi, mk, pr, Dbo, Dpr):
    """Sphere-model distances: Dbo[b, o] body–obstacle (inf if unchecked), Dpr[k] per pair."""
    T, W, BC, done = _scratch(jf, sp, bi)
    _fk(q, jf, ji, T)
    nb = bi.shape[0]
    for b in range(nb):
        done[b] = False
        _body_spheres(T, sp, bi, b, W, done)
    for b in range(nb):
        for o in range(of.shape[0]):
            best = np.inf
            if mk[o, b] != 0:
                for s in range(bi[b, 1], bi[b, 2]):
                    best = min(best, _sdf(of, oi, o, W[s, 0], W[s, 1], W[s, 2]) - sp[s, 3])
            Dbo[b, o] = best
    for k in range(pr.shape[0]):
        a = pr[k, 0]
        b = pr[k, 1]
        best = np.inf
        for s in range(bi[a, 1], bi[a, 2]):
            for t in range(bi[b, 1], bi[b, 2]):
                dx = W[s, 0] - W[t, 0]
                dy = W[s, 1] - W[t, 1]
                dz = W[s, 2] - W[t, 2]
                best = min(best, math.sqrt(dx * dx + dy * dy + dz * dz) - sp[s, 3] - sp[t, 3])
        Dpr[k] = best


@njit(cache=True, nogil=True)
def _min_distances(Q, jf, ji, sp, bi, bf, of, oi, mk, pr):
    """Smallest sphere-model distance over the checked pairs, per row of Q."""
    Dbo = np.empty((bi.shape[0], of.shape[0]))
    Dpr = np.empty(pr.shape[0])
    out = np.empty(Q.shape[0])
    for i in range(Q.shape[0]):
        _distances(Q[i], jf, ji, sp, bi, bf, of, oi, mk, pr, Dbo, Dpr)
        m = np.inf
        for b in range(Dbo.shape[0]):
            for o in range(Dbo.shape[1]):
                m = min(m, Dbo[b, o])
        for k in range(Dpr.shape[0]):
            m = min(m, Dpr[k])
        out[i] = m
    return out


@njit(cache=True, nogil=True)
def _fk_batch(Q, jf, ji, out):
    """World 3x4 transforms of every joint frame for each row of Q: out (N, nj, 12)."""
    T = np.empty((jf.shape[0], 12))
    for i in range(Q.shape[0]):
        _fk(Q[i], jf, ji, T)
        out[i] = T


# --------------------------------------------------------------------------- world model


@dataclass
class Certificate:
    """The safety certificate of a checked trajectory."""

    ok: bool
    """Whether every checked configuration is collision free."""
    resolution: float
    """Largest joint step between consecutive checked configurations, radians."""
    margin: float
    """Safety distance required between bodies, metres."""
    min_clearance: float
    """Smallest distance found between checked pairs, metres (negative = penetration)."""
    model: str
    """Which collision model checked it: ``"spheres"`` or ``"mesh"``."""
    checked_configs: int
    """Number of configurations checked."""
    first_collision: str | None
    """The first colliding pair and where, e.g. ``"wrist_3_link ↔ bin_wall_xp at 0.41"``
    (fraction of the path length in joint space); ``None`` when ok."""
    clearance_model: str = "spheres"
    """Which model measured ``min_clearance``: ``"mesh"`` (coal distances) or ``"spheres"``."""


@dataclass(frozen=True)
class Blocking:
    """One colliding pair, as data: ``body`` hits ``other``.

    ``body`` is a robot link, the mounted tool (by its name) or a held object (by
    id); ``other`` is what it hits: a static obstacle, a perceived or placed object
    (by id), or another robot body (self collision). Messages are made from it
    (:meth:`text`), never the reverse.
    """

    body: str
    other: str

    def text(self) -> str:
        """``"wrist_3_link ↔ bin_wall_xp"``."""
        return f"{self.body} ↔ {self.other}"


@dataclass(frozen=True)
class AttachedObject:
    """An object held by a tool: its dict, the tool index, its pose in the TCP frame and
    the names it is not checked against."""

    obj: dict
    tool: int
    T_tcp_obj: np.ndarray
    ignore: frozenset[str]


@dataclass(frozen=True)
class _Obstacle:
    name: str
    kind: int
    T: np.ndarray  # world pose, 4x4
    params: tuple[float, float, float]
    shape: object  # the cell shape model (for the mesh model)


@dataclass(frozen=True)
class _Attached:
    obj: dict
    tool: int
    T_tcp_obj: np.ndarray
    ignore: frozenset[str]
    spheres: BodySpheres


@dataclass(frozen=True)
class _Robot:
    """Per-robot constant data of the sphere model (shared by every world of a robot)."""

    jf: np.ndarray
    ji: np.ndarray
    links: list[BodySpheres]
    tools: list[BodySpheres | None]
    link_pairs: list[tuple[str, str]]
    tool_links: list[str]
    flange_joint: int
    T_joint_flange: np.ndarray
    axial: dict[str, tuple[np.ndarray, float, float]]
    """Links on the first joint: world axis, and the range of u·x over their mesh points."""


def _axial_ranges(robot, jf) -> dict[str, tuple[np.ndarray, float, float]]:
    """For links moved only by the first joint: the world range of ``u·x`` of their mesh.

    Rotation about ``u`` keeps ``u·x`` of every point: the link stays in that slab
    for any joint value, so an obstacle outside the slab (by more than the margin)
    can never touch the mesh, and the pair need not be checked.
    """
    from planner.spheres import geometry_surface, link_name, transform_points

    out: dict[str, tuple[np.ndarray, float, float]] = {}
    m = robot.model
    for g in robot.collision_model.geometryObjects:
        j = g.parentJoint
        if j == 0 or m.parents[j] != 0:
            continue
        V, _ = geometry_surface(g)
        V = transform_points(g.placement.homogeneous, V)
        T_wj = robot.T_world_base @ m.jointPlacements[j].homogeneous
        u = T_wj[:3, :3] @ jf[j, 12:15]
        proj = transform_points(T_wj, V) @ u
        name = link_name(robot, g)
        lo, hi = float(proj.min()), float(proj.max())
        if name in out:
            lo, hi = min(lo, out[name][1]), max(hi, out[name][2])
        out[name] = (u, lo, hi)
    return out


def _projection(o: _Obstacle, u: np.ndarray) -> tuple[float, float]:
    """Range of ``u·x`` over an obstacle."""
    c = float(o.T[:3, 3] @ u)
    R = o.T[:3, :3]
    if o.kind == BOX:
        e = sum(h * abs(float(u @ R[:, i])) for i, h in enumerate(o.params))
    elif o.kind == CYLINDER:
        a = abs(float(u @ R[:, 2]))
        e = o.params[1] * a + o.params[0] * math.sqrt(max(0.0, 1 - a * a))
    else:
        e = o.params[0]
    return c - e, c + e


def _chunks(b: BodySpheres, size: int = 6) -> list[BodySpheres]:
    """A body's spheres in chunks of at most ``size`` neighbours along its longest axis."""
    if b.count <= size:
        return [b]
    C = b.centres
    _, _, vt = np.linalg.svd(C - C.mean(axis=0), full_matrices=False)
    order = np.argsort((C - C.mean(axis=0)) @ vt[0])
    n = math.ceil(b.count / size)
    return [BodySpheres(b.name, b.joint, C[idx], b.radii[idx])
            for idx in np.array_split(order, n)]


def _bounding_sphere(o: _Obstacle) -> tuple[float, float, float, float]:
    c = o.T[:3, 3]
    if o.kind == BOX:
        r = float(np.linalg.norm(o.params))
    elif o.kind == CYLINDER:
        r = math.hypot(o.params[0], o.params[1])
    else:
        r = o.params[0]
    return (float(c[0]), float(c[1]), float(c[2]), r)


def _merged(a, b):
    """Smallest sphere containing spheres a and b (centre xyz, radius)."""
    dx, dy, dz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    d = math.sqrt(dx * dx + dy * dy + dz * dz)
    if d + b[3] <= a[3]:
        return a
    if d + a[3] <= b[3]:
        return b
    r = (d + a[3] + b[3]) / 2
    f = (r - a[3]) / d
    return (a[0] + dx * f, a[1] + dy * f, a[2] + dz * f, r)


def _grouped(obstacles: list[_Obstacle]):
    """Obstacles reordered into groups of neighbours (a bin's walls and floor) with the
    bounding sphere of each group: ``(obstacles, [(start, end, sphere)])``.

    One pass, largest first: each obstacle joins the first group whose bounding sphere
    it hardly enlarges (≤ 25 % over the larger of the two, and at most ``GROUP_RADIUS``),
    else starts a group. Big obstacles (a table) stay alone: a group around them would
    rarely be missed.
    """
    groups: list[tuple[list[_Obstacle], tuple]] = []
    for o in sorted(obstacles, key=lambda o: -_bounding_sphere(o)[3]):
        bs = _bounding_sphere(o)
        for i, (members, sphere) in enumerate(groups):
            m = _merged(sphere, bs)
            if m[3] <= min(GROUP_RADIUS, 1.25 * max(sphere[3], bs[3])):
                groups[i] = (members + [o], m)
                break
        else:
            groups.append(([o], bs))
    out, spans = [], []
    for members, sphere in groups:
        spans.append((len(out), len(out) + len(members), sphere))
        out += members
    return out, spans


def _chain(robot) -> tuple[np.ndarray, np.ndarray]:
    """The packed kinematic chain of ``robot`` (``jf``, ``ji``: see the layout above)."""
    m = robot.model
    nj = m.njoints
    jf = np.zeros((nj, 15))
    ji = np.zeros((nj, 3), dtype=np.int64)
    jf[0, :9] = robot.T_world_base[:3, :3].reshape(-1)
    jf[0, 9:12] = robot.T_world_base[:3, 3]
    ji[0] = (-1, -1, 0)
    axes = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}
    for j in range(1, nj):
        M = m.jointPlacements[j]
        short = m.joints[j].shortname()
        if short in axes:
            code = axes[short]
            axis = np.eye(3)[code]
        elif short == "JointModelRevoluteUnaligned":
            # pinocchio makes every axis but +x/+y/+z one (-z included); it stores it normalised
            axis = np.asarray(m.joints[j].extract().axis, dtype=float)
            axis = axis / np.linalg.norm(axis)
            k = int(np.argmax(np.abs(axis)))
            code = 6
            if abs(abs(axis[k]) - 1.0) < 1e-12:  # ±x/±y/±z: the fast path
                code = k if axis[k] > 0 else k + 3
                axis = np.eye(3)[k] * np.sign(axis[k])
        else:
            raise ValueError(
                f"joint {m.names[j]!r}: unsupported joint type {short} (revolute joints only)"
            )
        jf[j, :9] = M.rotation.reshape(-1)
        jf[j, 9:12] = M.translation
        jf[j, 12:] = axis
        ji[j] = (m.parents[j], code, m.joints[j].idx_q)
    return jf, ji


def robot_collision_data(robot) -> _Robot:
    """The sphere model and kinematic chain of ``robot`` (fitted once, kept on the robot)."""
    cached = robot.__dict__.get("_collision_data")
    if cached is not None:
        return cached
    rs = robot.collision_spheres
    jf, ji = _chain(robot)
    f = robot.model.frames[robot._flange_id]
    data = _Robot(
        jf=jf,
        ji=ji,
        links=rs.links,
        tools=rs.tools,
        link_pairs=rs.link_pairs,
        tool_links=rs.tool_links,
        flange_joint=rs.flange_joint,
        T_joint_flange=f.placement.homogeneous.copy(),
        axial=_axial_ranges(robot, jf),
    )
    robot.__dict__["_collision_data"] = data
    return data


def _shape_params(shape) -> tuple[int, tuple[float, float, float], object]:
    if isinstance(shape, BoxShape):
        return BOX, tuple(float(h) for h in shape.half_extents), shape
    if isinstance(shape, CylinderShape):
        return CYLINDER, (shape.radius, shape.length / 2, 0.0), shape
    if isinstance(shape, SphereShape):
        return SPHERE, (shape.radius, 0.0, 0.0), shape
    raise TypeError(shape)


def _mesh_obb(shape: MeshShape) -> tuple[np.ndarray, tuple[float, float, float]]:
    """An oriented box (principal axes of the vertices) containing a mesh: its pose in the
    mesh frame and half extents."""
    import trimesh

    m = trimesh.load(shape.path, force="mesh")
    V = np.asarray(m.vertices, float) * np.asarray(shape.scale)
    mean = V.mean(axis=0)
    _, _, vt = np.linalg.svd(V - mean, full_matrices=False)
    R = vt.T
    if np.linalg.det(R) < 0:
        R[:, 2] = -R[:, 2]
    L = (V - mean) @ R
    lo, hi = L.min(axis=0), L.max(axis=0)
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = mean + R @ ((lo + hi) / 2)
    return T, tuple(float(max(e, 1e-6)) for e in (hi - lo) / 2)


def _obstacle(name: str, shape, T: np.ndarray) -> _Obstacle:
    if isinstance(shape, MeshShape):
        T_shape_box, half = _mesh_obb(shape)
        return _Obstacle(name, BOX, T @ T_shape_box, half, shape)
    kind, params, _ = _shape_params(shape)
    return _Obstacle(name, kind, np.asarray(T, float), params, shape)


def _object_shape(obj: dict, where: str):
    if not isinstance(obj, dict):
        raise ValueError(f"{where}: expected an object dict, got {type(obj).__name__}")
    if "id" not in obj:
        raise ValueError(f"{where}: object has no 'id'")
    shape = obj.get("shape")
    if not isinstance(shape, dict):
        raise ValueError(f"{where} ({obj['id']}): 'shape' must be a dict with a 'type'")
    try:
        return shape_from_dict(shape)
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"{where} ({obj['id']}): shape: {e}") from None


def _object_pose(obj: dict, where: str) -> np.ndarray:
    try:
        return Pose(**obj["pose"]).matrix()
    except Exception as e:  # pydantic or key errors: name the object
        raise ValueError(f"{where} ({obj.get('id')}): pose: {e}") from None


def _sphere_key(shape) -> tuple:
    return (type(shape).__name__, tuple(shape.model_dump().items()))


class CollisionWorld:
    """A robot among static obstacles, perceived objects and objects held by its tools.

    Cheap to :meth:`copy`; a copy shares the robot model and the packed arrays
    until it changes. Not thread-safe: give each thread its own copy.
    """

    def __init__(self, robot, obstacles: list[Obstacle] | None = None, margin: float = 0.005):
        """World of ``robot`` among ``obstacles`` (default: ``robot.cell.all_obstacles()``).

        ``margin`` (metres) is the distance every body must keep from every other.
        """
        if not (margin >= 0 and math.isfinite(margin)):
            raise ValueError(f"margin: must be a finite distance ≥ 0, got {margin}")
        self.robot = robot
        self.margin = float(margin)
        self._shape = (robot.dof,)
        self._r = robot_collision_data(robot)
        obstacles = robot.cell.all_obstacles() if obstacles is None else obstacles
        source = robot.cell.source
        self._static: list[_Obstacle] = [
            _obstacle(o.name, resolve_mesh(o.shape, source, f"obstacle {o.name!r}"),
                      o.pose.matrix())
            for o in obstacles
        ]
        self._static_names = frozenset(o.name for o in self._static)
        self._objects: dict[str, tuple[dict, _Obstacle]] = {}
        self._attached: dict[str, _Attached] = {}
        self._sphere_cache: dict[tuple, BodySpheres] = {}
        self._tool = 0
        self._pack: tuple | None = None
        self._pruned: dict[tuple[str, str], float] = {}
        self._names: tuple[list[str], list[str], list[tuple[int, int]]] | None = None
        self._mesh = None
        self._confirm = None  # mesh model, margin data and pair index of exact_free

    # ------------------------------------------------------------------ state

    def copy(self) -> CollisionWorld:
        """An independent world with the same contents (shares immutable data)."""
        w = CollisionWorld.__new__(CollisionWorld)
        w.__dict__.update(self.__dict__)
        w._objects = dict(self._objects)
        w._attached = dict(self._attached)
        w._mesh = None  # a mesh model refers to its world: each copy builds its own
        w._confirm = None
        return w

    def _changed(self) -> None:
        self._pack = None
        self._names = None
        self._mesh = None
        self._confirm = None

    @property
    def active_tool(self) -> int:
        """Index of the tool mounted on the flange."""
        return self._tool

    def set_active_tool(self, tool: int) -> None:
        """Mount tool ``tool``: its geometry becomes part of the robot."""
        if not 0 <= tool < len(self.robot.cell.tools):
            raise ValueError(f"tool: no tool {tool}; the cell has {len(self.robot.cell.tools)}")
        self._tool = int(tool)
        self._changed()

    @property
    def obstacle_names(self) -> list[str]:
        """Static obstacle names, then perceived object ids."""
        return [o.name for o in self._static] + list(self._objects)

    @property
    def object_ids(self) -> list[str]:
        """Ids of the perceived objects in the world (not attached)."""
        return list(self._objects)

    @property
    def attached_ids(self) -> list[str]:
        """Ids of the objects held by a tool."""
        return list(self._attached)

    def attached(self, obj_id: str) -> AttachedObject:
        """The held object ``obj_id`` (KeyError naming it when no tool holds it)."""
        if obj_id not in self._attached:
            raise KeyError(f"attached: no attached object {obj_id!r}")
        a = self._attached[obj_id]
        return AttachedObject(a.obj, a.tool, a.T_tcp_obj, a.ignore)

    def is_robot_body(self, name: str) -> bool:
        """Whether a name of a colliding pair is a robot body (a link or the mounted tool),
        not an obstacle, object or held object."""
        return name not in self._static_names and name not in self._objects \
            and name not in self._attached

    def with_ignore(self, ignore: dict[str, set[str]]) -> CollisionWorld:
        """A copy in which each held object ``ignore`` names is, in addition, not checked
        against the names given for it (e.g. what it is put down on)."""
        w = self.copy()
        for oid, names in ignore.items():
            a = w.attached(oid)
            w.detach(oid)
            w.attach(a.obj, a.tool, a.T_tcp_obj, ignore=set(names) | set(a.ignore))
        return w

    @property
    def sphere_fits(self) -> dict[tuple, BodySpheres]:
        """The sphere fits of object shapes this world has made, by shape (read only)."""
        return self._sphere_cache

    def add_sphere_fits(self, fits: dict[tuple, BodySpheres]) -> None:
        """Keep sphere fits made by another world of the same robot (copies of this world
        made later then do not fit those shapes again)."""
        if fits is not self._sphere_cache:
            self._sphere_cache = {**self._sphere_cache, **fits}

    def held_reach(self) -> float:
        """How far the sphere model of the held objects reaches past the objects, metres
        (margin included; 0 when nothing is held)."""
        out = 0.0
        for a in self._attached.values():
            he = half_extents(a.obj)
            base = self._sphere_cache.get(_sphere_key(_object_shape(a.obj, "attached")))
            if base is not None and len(base.radii):
                reach = np.abs(base.centres) + base.radii[:, None] - he
                out = max(out, float(reach.max()) + self.margin)
        return out

    def set_objects(self, objects: list[dict]) -> None:
        """Replace the perceived objects (perception-contract dicts: ``id``, ``shape``, ``pose``)."""
        new: dict[str, tuple[dict, _Obstacle]] = {}
        for i, obj in enumerate(objects):
            where = f"objects[{i}]"
            shape = _object_shape(obj, where)
            if obj["id"] in new or obj["id"] in self._attached:
                raise ValueError(f"{where}: duplicate object id {obj['id']!r}")
            new[obj["id"]] = (obj, _obstacle(obj["id"], shape, _object_pose(obj, where)))
        self._objects = new
        self._changed()

    def add_object(self, obj: dict) -> None:
        """Add (or replace, by id) one perceived object."""
        shape = _object_shape(obj, "add_object")
        if obj["id"] in self._attached:
            raise ValueError(f"add_object ({obj['id']}): that object is attached to a tool")
        self._objects[obj["id"]] = (obj, _obstacle(obj["id"], shape, _object_pose(obj, "add_object")))
        self._changed()

    def remove_object(self, obj_id: str) -> None:
        """Remove a perceived object (KeyError naming it if it is not in the world)."""
        if obj_id not in self._objects:
            raise KeyError(f"remove_object: no object {obj_id!r} in the world")
        del self._objects[obj_id]
        self._changed()

    def attach(
        self,
        obj: dict,
        tool: int,
        T_tcp_obj: np.ndarray,
        ignore: set[str] | frozenset[str] | None = None,
    ) -> None:
        """Attach ``obj`` to tool ``tool`` at ``T_tcp_obj`` (object pose in the TCP frame).

        The object moves with the TCP and leaves the world's objects. It is checked
        against static geometry, other objects and the arm links, but not the tool
        holding it nor the link the tool is mounted on, nor the names in ``ignore``
        (e.g. the neighbours it is lifted from, for a short lift).
        """
        shape = _object_shape(obj, "attach")
        if not 0 <= tool < len(self.robot.cell.tools):
            raise ValueError(f"attach ({obj['id']}): no tool {tool}")
        T_tcp_obj = np.asarray(T_tcp_obj, float)
        if T_tcp_obj.shape != (4, 4):
            raise ValueError(f"attach ({obj['id']}): T_tcp_obj must be 4x4")
        key = _sphere_key(shape)
        base = self._sphere_cache.get(key)
        if base is None:
            base = fit_shape(obj["id"], 0, shape, np.eye(4))
            self._sphere_cache = {**self._sphere_cache, key: base}
        T = self._r.T_joint_flange @ self.robot.T_flange_tcp(tool) @ T_tcp_obj
        sph = BodySpheres(
            name=obj["id"],
            joint=self._r.flange_joint,
            centres=base.centres @ T[:3, :3].T + T[:3, 3],
            radii=base.radii,
        )
        self._objects.pop(obj["id"], None)
        self._attached[obj["id"]] = _Attached(obj, tool, T_tcp_obj, frozenset(ignore or ()), sph)
        self._changed()

    def detach(self, obj_id: str, T_world_obj: np.ndarray | None = None, q=None) -> dict:
        """Release an attached object; returns its dict (with the new pose when known).

        With ``T_world_obj`` (or ``q``, the joints at release, from which the pose is
        computed) the object goes back into the world as a perceived object at that
        pose; with neither it leaves the world.
        """
        if obj_id not in self._attached:
            raise KeyError(f"detach: no attached object {obj_id!r}")
        a = self._attached.pop(obj_id)
        obj = dict(a.obj)
        if T_world_obj is None and q is not None:
            T_world_obj = self.robot.fk_tcp(q, a.tool) @ a.T_tcp_obj
        if T_world_obj is not None:
            p = Pose.from_matrix(np.asarray(T_world_obj, float))
            obj["pose"] = {"position": list(p.position), "orientation": list(p.orientation)}
            self._objects[obj_id] = (obj, _obstacle(obj_id, _object_shape(obj, "detach"),
                                                    np.asarray(T_world_obj, float)))
        self._changed()
        return obj

    # ------------------------------------------------------------------ packing

    def _bodies(self) -> list[tuple[BodySpheres, str, frozenset[str]]]:
        """Bodies in kernel order (held objects, tool, then links from the flange down:
        the likeliest to collide first) with their role and ignored names."""
        out = [(a.spheres, "attached", a.ignore) for a in self._attached.values()]
        t = self._r.tools[self._tool]
        if t is not None:
            out.append((t, "tool", frozenset()))
        out += [(b, "link", frozenset()) for b in reversed(self._r.links)]
        return out

    def _packed(self):
        if self._pack is not None:
            return self._pack
        r = self._r
        bodies = self._bodies()
        obstacles, groups = _grouped(self._static + [e for _, e in self._objects.values()])
        # Kernel bodies: long bodies are cut into chunks of a few neighbouring spheres, each
        # with its own bounding sphere (a tighter first test than the whole link's).
        chunks: list[tuple[int, BodySpheres]] = []  # (logical body, chunk)
        for i, (b, _, _) in enumerate(bodies):
            chunks += [(i, c) for c in _chunks(b)]
        nb, no = len(chunks), len(obstacles)
        sp = np.concatenate(
            [np.hstack([c.centres, c.radii[:, None]]) for _, c in chunks]
        ).astype(float)
        bi = np.zeros((nb, 3), dtype=np.int64)
        bf = np.zeros((nb, 4))
        k = 0
        for i, (_, b) in enumerate(chunks):
            bi[i] = (b.joint, k, k + b.count)
            c = 0.5 * (b.centres.min(axis=0) + b.centres.max(axis=0))
            bf[i, :3] = c
            bf[i, 3] = float(np.max(np.linalg.norm(b.centres - c, axis=1) + b.radii))
            k += b.count
        of = np.zeros((no, 23))
        oi = np.zeros((no, 2), dtype=np.int64)
        for i, o in enumerate(obstacles):
            of[i, :9] = o.T[:3, :3].reshape(-1)
            of[i, 9:12] = o.T[:3, 3]
            of[i, 12:15] = o.params
            of[i, 15:19] = _bounding_sphere(o)
            oi[i, 0] = o.kind
        for start, end, sphere in groups:
            oi[start, 1] = end
            of[start, 19:23] = sphere
        mk_logical = np.zeros((no, len(bodies)), dtype=np.uint8)
        pruned: dict[tuple[str, str], float] = {}
        for i, (b, role, ignore) in enumerate(bodies):
            if b.joint == 0:
                continue  # fixed to the base: never moves relative to the cell
            ax = r.axial.get(b.name) if role == "link" else None
            for o, ob in enumerate(obstacles):
                mk_logical[o, i] = ob.name not in ignore
                if ax is not None:
                    lo, hi = _projection(ob, ax[0])
                    if lo > ax[2] + self.margin or hi < ax[1] - self.margin:
                        mk_logical[o, i] = 0  # never reachable: see _axial_ranges
                        pruned[(b.name, ob.name)] = max(lo - ax[2], ax[1] - hi)
        mk = np.ascontiguousarray(mk_logical[:, [i for i, _ in chunks]])
        index = {b.name: i for i, (b, role, _) in enumerate(bodies) if role == "link"}
        pairs: list[tuple[int, int]] = []
        for a, b in r.link_pairs:
            pairs.append((index[a], index[b]))
        for i, (b, role, ignore) in enumerate(bodies):
            if role == "tool":
                pairs += [(index[n], i) for n in r.tool_links]
            elif role == "attached":
                # not the tool, nor links on the flange joint, nor other held objects:
                # none of those move relative to it
                for j, (lb, lrole, _) in enumerate(bodies):
                    if lrole == "link" and lb.joint != b.joint and lb.name not in ignore:
                        pairs.append((j, i))
        of_body: dict[int, list[int]] = {}
        for k, (i, _) in enumerate(chunks):
            of_body.setdefault(i, []).append(k)
        kpairs = [(ca, cb) for a, b in pairs for ca in of_body[a] for cb in of_body[b]]
        pr = np.array(kpairs, dtype=np.int64).reshape(-1, 2)
        self._pack = (r.jf, r.ji, sp, bi, bf, of, oi, mk, pr)
        self._names = ([c.name for _, c in chunks], [o.name for o in obstacles], kpairs)
        self._pruned = pruned
        return self._pack

    # ------------------------------------------------------------------ checks

    def _q(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (self.robot.dof,):
            raise ValueError(f"q: expected {self.robot.dof} joint values, got shape {q.shape}")
        return q

    def config_free(self, q) -> bool:
        """Whether configuration ``q`` is collision free (sphere model, with the margin).

        Joint limits are not checked here (see ``Robot.within_limits``); a non-finite
        joint value counts as a collision."""
        p = self._pack or self._packed()
        if type(q) is not np.ndarray or q.dtype != _F64 or q.shape != self._shape:
            q = self._q(q)
        return _config_free(q, *p, self.margin)

    def configs_free(self, Q: np.ndarray) -> np.ndarray:
        """Batched :meth:`config_free`: ``(N, dof)`` → bool ``(N,)``."""
        Q = np.ascontiguousarray(Q, dtype=np.float64)
        if Q.ndim != 2 or Q.shape[1] != self.robot.dof:
            raise ValueError(f"Q: expected shape (N, {self.robot.dof}), got {Q.shape}")
        return _configs_free(Q, *(self._pack or self._packed()), self.margin)

    def segment_free(self, q0, q1, resolution: float = 0.02) -> bool:
        """Whether the joint-space line q0 → q1 is free, checked at most ``resolution`` rad apart."""
        return self.path_free(np.stack([self._q(q0), self._q(q1)]), resolution)

    def path_free(self, path: np.ndarray, resolution: float = 0.02) -> bool:
        """Whether a piecewise-linear joint path ``(M, dof)`` is free at ``resolution`` rad."""
        P = np.ascontiguousarray(path, dtype=np.float64)
        if P.ndim != 2 or P.shape[1] != self.robot.dof or P.shape[0] < 1:
            raise ValueError(f"path: expected shape (M ≥ 1, {self.robot.dof}), got {P.shape}")
        if not resolution > 0:
            raise ValueError(f"resolution: must be > 0 rad, got {resolution}")
        return _path_free(P, float(resolution), *(self._pack or self._packed()), self.margin)

    def _distance_tables(self, q):
        p = self._packed()
        nb, no = p[3].shape[0], p[5].shape[0]
        Dbo = np.empty((nb, no))
        Dpr = np.empty(p[8].shape[0])
        _distances(self._q(q), *p, Dbo, Dpr)
        return Dbo, Dpr

    def named_distances(self, q) -> dict[tuple[str, str], float]:
        """Sphere-model distance of every checked pair at ``q``: ``{(body, other): metres}``
        (body: link, tool or held object; other: obstacle, object id or body)."""
        Dbo, Dpr = self._distance_tables(q)
        bodies, obstacles, pairs = self._names
        out: dict[tuple[str, str], float] = {}
        for b, o in zip(*np.nonzero(np.isfinite(Dbo)), strict=True):
            key = (bodies[b], obstacles[o])
            out[key] = min(out.get(key, math.inf), float(Dbo[b, o]))
        for k, (a, b) in enumerate(pairs):
            key = (bodies[a], bodies[b])
            out[key] = min(out.get(key, math.inf), float(Dpr[k]))
        return out

    def contact_pairs(self, q) -> list[tuple[str, str]]:
        """Named pairs closer than the margin at ``q`` on the sphere model, unordered and
        without repeats (a cheaper :meth:`collisions`, for confirming contacts on the
        meshes). A non-finite joint gives ``[("joints", "not finite")]``."""
        return sorted(self._contacts(self._q(q)))

    def _contacts(self, q: np.ndarray) -> set[tuple[str, str]]:
        if not np.all(np.isfinite(q)):
            return {("joints", "not finite")}
        p = self._pack or self._packed()
        Dbo = np.empty((p[3].shape[0], p[5].shape[0]))
        Dpr = np.empty(p[8].shape[0])
        _distances(q, *p, Dbo, Dpr)
        bodies, obstacles, pairs = self._names
        b_i, o_i = np.nonzero(Dbo < self.margin)
        out = {(bodies[b], obstacles[o]) for b, o in zip(b_i.tolist(), o_i.tolist(), strict=True)}
        for k in np.nonzero(Dpr < self.margin)[0].tolist():
            a, b = pairs[k]
            out.add((bodies[a], bodies[b]))
        return out

    def exact_free(self, q, ignore=()) -> bool:
        """Whether ``q`` is free, the sphere model's contacts confirmed on the meshes.

        The sphere model first; where it reports contacts, each such pair (and only those:
        the spheres contain the meshes, so every mesh contact is a sphere contact) is asked
        on the meshes (coal) with the world's margin. Exact where the sphere model is
        conservative, at the cost of a few coal calls for a configuration it rejects. A
        sphere contact with no mesh pair to ask counts as a collision. Contacts of a name
        in ``ignore`` (e.g. the objects a pick touches) are left out.
        """
        q = self._q(q)
        if self.config_free(q):
            return True
        contacts = self._contacts(q)
        if ignore:
            contacts = {p for p in contacts if not (set(p) & set(ignore))}
        if self._confirm is None:
            import pinocchio as pin

            mesh = self.mesh_model()
            data = mesh.geom.createData()
            for req in data.collisionRequests:
                req.security_margin = self.margin  # "collision" = closer than the margin
            by_pair: dict[tuple[str, str], list[int]] = {}
            for k, (a, b) in enumerate(mesh.pair_names):
                by_pair.setdefault((a, b), []).append(k)
                by_pair.setdefault((b, a), []).append(k)
            self._confirm = (pin, mesh.geom, data, by_pair, self.robot.model.createData())
        pin, geom, data, by_pair, pdata = self._confirm
        ks: list[int] = []
        for pair in contacts:
            k = by_pair.get(pair)
            if k is None:
                return False
            ks += k
        pin.updateGeometryPlacements(self.robot.model, pdata, geom, data, q)
        return not any(pin.computeCollision(geom, data, k) for k in ks)

    def _pair_distances(self, q) -> list[tuple[float, str, str]]:
        return [(d, a, b) for (a, b), d in self.named_distances(q).items()]

    def collisions(self, q) -> list[tuple[str, str]]:
        """Named pairs closer than the margin at ``q`` (sphere model), closest first."""
        d = [x for x in self._pair_distances(q) if x[0] < self.margin]
        return [(a, b) for _, a, b in sorted(d)]

    def blocking(self, q) -> list[Blocking]:
        """What collides at ``q`` (sphere model, closer than the margin), closest first, as
        :class:`Blocking` pairs (``body`` a robot body or held object)."""
        return [Blocking(a, b) for a, b in self.collisions(q)]

    def obstacle_of(self, b: Blocking) -> str:
        """The obstacle side of a colliding pair, as failures name it: the obstacle or
        object, else the held object involved, else ``"self"`` (the robot against itself)."""
        held = self._attached
        for name in (b.other, b.body):
            if not self.is_robot_body(name) and name not in held:
                return name
        if b.body in held:
            return b.body
        return b.other if b.other in held else "self"

    def first_blocking(self, path, resolution: float) -> tuple[float, Blocking | None]:
        """Where along a joint path the first collision is (fraction of the path length in
        joint space) and which pair; ``(1.0, None)`` when none is found at ``resolution``."""
        Q, s = densify(np.asarray(path, dtype=float), resolution)
        bad = np.nonzero(~self.configs_free(Q))[0]
        if not len(bad):
            return 1.0, None
        pairs = self.blocking(Q[int(bad[0])])
        return float(s[int(bad[0])]), pairs[0] if pairs else None

    def clearance(self, q) -> float:
        """Smallest sphere-model distance at ``q`` between checked pairs, metres (< 0: overlap).

        A lower bound of the true (mesh) clearance; ``config_free`` ⇔ clearance ≥ margin.
        """
        d = self._pair_distances(q)
        return min((x[0] for x in d), default=math.inf)

    def sphere_transforms(self, q) -> tuple[list[str], np.ndarray]:
        """World centres and radii of every body sphere at ``q``: ``(body per sphere, (n, 4))``."""
        p = self._packed()
        jf, ji, sp, bi = p[0], p[1], p[2], p[3]
        T = np.empty((1, jf.shape[0], 12))
        _fk_batch(self._q(q)[None], jf, ji, T)
        out = np.empty((sp.shape[0], 4))
        names = []
        for b in range(bi.shape[0]):
            Tj = T[0, bi[b, 0]]
            R, t = Tj[:9].reshape(3, 3), Tj[9:]
            s0, s1 = bi[b, 1], bi[b, 2]
            out[s0:s1, :3] = sp[s0:s1, :3] @ R.T + t
            out[s0:s1, 3] = sp[s0:s1, 3]
            names += [self._names[0][b]] * (s1 - s0)
        return names, out

    # ------------------------------------------------------------------ certificates

    def certify(self, path, resolution: float = 0.005, model: str = "mesh") -> Certificate:
        """Check a joint path finely and return its :class:`Certificate`.

        ``model="mesh"``: an independent check with coal on the meshes (collision
        at every configuration, min clearance from coal distances). ``"spheres"``:
        the simplified model (clearance from the sphere model).
        """
        P = np.atleast_2d(np.asarray(path, dtype=np.float64))
        if P.ndim != 2 or P.shape[1] != self.robot.dof:
            raise ValueError(f"path: expected shape (M, {self.robot.dof}), got {P.shape}")
        if not resolution > 0:
            raise ValueError(f"resolution: must be > 0 rad, got {resolution}")
        if model not in ("mesh", "spheres"):
            raise ValueError(f"model: expected 'mesh' or 'spheres', got {model!r}")
        Q, s = densify(P, resolution)
        first = None
        if model == "spheres":
            D = _min_distances(np.ascontiguousarray(Q), *self._packed())
            bad = np.nonzero(D < self.margin)[0]
            if len(bad):
                m = min(self._pair_distances(Q[bad[0]]))
                first = f"{m[1]} ↔ {m[2]} at {s[bad[0]]:.2f}"
            return Certificate(first is None, resolution, self.margin, float(D.min()),
                               "spheres", len(Q), first, "spheres")
        mesh = self.mesh_model()
        bounds = []
        for q, frac in zip(Q, s, strict=True):
            if first is None and mesh.in_collision(q):
                pair = mesh.colliding_pairs(q)[0]
                first = f"{pair[0]} ↔ {pair[1]} at {frac:.2f}"
            bounds.append(mesh.lower_bounds(q))
        # Exact minimum with few coal calls: visit configurations by their sphere bound and
        # stop when no remaining one can beat the best distance measured.
        best = math.inf
        for i in np.argsort([b.min() for b in bounds]):
            if bounds[i].min() >= best:
                break
            best = mesh.min_distance(Q[i], below=best, lb=bounds[i])
        return Certificate(first is None, resolution, self.margin, best, "mesh", len(Q), first,
                           "mesh")

    def mesh_model(self) -> MeshModel:
        """The independent mesh model (pinocchio + coal) of this world's current contents."""
        if self._mesh is None:
            self._mesh = MeshModel(self)
        return self._mesh


def densify(P: np.ndarray, resolution: float) -> tuple[np.ndarray, np.ndarray]:
    """Configurations along a joint path at most ``resolution`` apart per joint (ends
    included), and their fraction of the path length."""
    if len(P) == 1:
        return P.copy(), np.zeros(1)
    seg = np.abs(np.diff(P, axis=0)).max(axis=1)
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
    total = cum[-1] if cum[-1] > 0 else 1.0
    Q, S = [P[0]], [0.0]
    for i in range(len(P) - 1):
        n = max(1, math.ceil(seg[i] / resolution - 1e-12))
        for k in range(1, n + 1):
            t = k / n
            Q.append(P[i] + t * (P[i + 1] - P[i]))
            S.append((cum[i] + t * (cum[i + 1] - cum[i])) / total)
    return np.array(Q), np.array(S)


_densify = densify  # the name older callers import


# --------------------------------------------------------------------------- mesh model


@dataclass
class MeshModel:
    """pinocchio + coal model of a world: URDF meshes, tool shapes, objects, same pairs."""

    world: CollisionWorld
    geom: object = field(init=False)
    names: list[str] = field(init=False)
    pair_names: list[tuple[str, str]] = field(init=False)
    """Owner names (body, obstacle or object) of each collision pair of ``geom``."""

    def __post_init__(self):
        import coal
        import pinocchio as pin

        w = self.world
        robot = w.robot
        r = w._r
        gm = pin.GeometryModel()
        owner: list[str] = []  # body / obstacle name of each geometry object
        for g in robot.collision_model.geometryObjects:
            gm.addGeometryObject(g.copy())
            owner.append(robot.model.frames[g.parentFrame].name)
        n_links = len(owner)

        def coal_shape(shape):
            if isinstance(shape, BoxShape):
                return coal.Box(*[2 * h for h in shape.half_extents])
            if isinstance(shape, CylinderShape):
                return coal.Cylinder(shape.radius, shape.length)
            if isinstance(shape, SphereShape):
                return coal.Sphere(shape.radius)
            if isinstance(shape, MeshShape):
                import trimesh

                m = trimesh.load(shape.path, force="mesh")
                V = np.asarray(m.vertices, float) * np.asarray(shape.scale)
                bvh = coal.BVHModelOBBRSS()
                bvh.beginModel(len(m.faces), len(V))
                bvh.addVertices(V)
                bvh.addTriangles(np.asarray(m.faces, dtype=np.int64))
                bvh.endModel()
                return bvh
            raise TypeError(shape)

        fj = r.flange_joint
        T_base_world = np.linalg.inv(robot.T_world_base)
        tool = robot.cell.tools[w._tool]
        tool_ids = []
        for i, piece in enumerate(tool.geometry):
            M = pin.SE3(r.T_joint_flange @ piece.pose.matrix())
            shape = resolve_mesh(piece.shape, robot.cell.source,
                                 f"tools.{w._tool}.geometry.{i}")
            go = pin.GeometryObject(f"{tool.name}_{i}", fj, robot._flange_id, M,
                                    coal_shape(shape))
            tool_ids.append(gm.addGeometryObject(go))
            owner.append(tool.name)
        att_ids: dict[str, int] = {}
        for oid, a in w._attached.items():
            M = pin.SE3(r.T_joint_flange @ robot.T_flange_tcp(a.tool) @ a.T_tcp_obj)
            go = pin.GeometryObject(f"{oid}", fj, robot._flange_id, M,
                                    coal_shape(_object_shape(a.obj, "attached")))
            att_ids[oid] = gm.addGeometryObject(go)
            owner.append(oid)
        obs_ids = []
        obstacles = w._static + [e for _, e in w._objects.values()]
        for o in obstacles:
            M = pin.SE3(T_base_world @ o.T) if not isinstance(o.shape, MeshShape) else None
            if M is None:  # mesh obstacle: its own frame, not the OBB's
                M = pin.SE3(T_base_world @ o.T @ np.linalg.inv(_mesh_obb(o.shape)[0]))
            go = pin.GeometryObject(f"obstacle:{o.name}", 0, 0, M, coal_shape(o.shape))
            obs_ids.append(gm.addGeometryObject(go))
            owner.append(o.name)

        def add(i, j):
            gm.addCollisionPair(pin.CollisionPair(min(i, j), max(i, j)))

        link_idx: dict[str, list[int]] = {}
        for i in range(n_links):
            link_idx.setdefault(owner[i], []).append(i)
        joint_of = {owner[i]: robot.collision_model.geometryObjects[i].parentJoint
                    for i in range(n_links)}
        for a, b in r.link_pairs:
            for i in link_idx[a]:
                for j in link_idx[b]:
                    add(i, j)
        for t in tool_ids:
            for n in r.tool_links:
                for i in link_idx[n]:
                    add(i, t)
        for oid, k in att_ids.items():
            ign = w._attached[oid].ignore
            for n, ids in link_idx.items():
                if joint_of[n] != fj and n not in ign:
                    for i in ids:
                        add(i, k)
        moving = [i for i in range(n_links) if joint_of[owner[i]] != 0] + tool_ids
        for o_i, o in zip(obs_ids, obstacles, strict=True):
            for i in moving:
                add(i, o_i)
            for oid, k in att_ids.items():
                if o.name not in w._attached[oid].ignore:
                    add(k, o_i)
        self.geom = gm
        self.names = owner
        self.pair_names = [(owner[p.first], owner[p.second]) for p in gm.collisionPairs]
        self._data = gm.createData()
        self._pdata = robot.model.createData()
        self._pin = pin

    def in_collision(self, q) -> bool:
        """Whether any checked pair collides at ``q`` (coal, meshes)."""
        pin = self._pin
        return bool(pin.computeCollisions(self.world.robot.model, self._pdata, self.geom,
                                          self._data, np.asarray(q, float), True))

    def colliding_pairs(self, q) -> list[tuple[str, str]]:
        """Every colliding pair at ``q``, by body / obstacle name."""
        pin = self._pin
        pin.computeCollisions(self.world.robot.model, self._pdata, self.geom, self._data,
                              np.asarray(q, float), False)
        out = []
        for k, p in enumerate(self.geom.collisionPairs):
            if self._data.collisionResults[k].isCollision():
                pair = (self.names[p.first], self.names[p.second])
                if pair not in out:
                    out.append(pair)
        return out

    def lower_bounds(self, q) -> np.ndarray:
        """Per mesh pair, a lower bound of its coal distance at ``q`` from the sphere model
        (``-inf`` where the spheres touch: the bound holds for positive distances only)."""
        named = self.world.named_distances(np.asarray(q, float))
        pruned = self.world._pruned
        lb = np.empty(len(self.geom.collisionPairs))
        for k, (a, b) in enumerate(self.pair_names):
            d = named.get((a, b), named.get((b, a)))
            if d is None:
                d = pruned.get((a, b), -math.inf)
            lb[k] = d
        lb[lb <= 0] = -math.inf
        return lb

    def min_distance(self, q, below: float = math.inf, lb: np.ndarray | None = None) -> float:
        """Smallest coal distance over the checked pairs at ``q`` (< 0: penetration), or
        ``below`` if every pair is at least that far.

        Exact, but only pairs whose sphere-model lower bound (:meth:`lower_bounds`) is
        below the best found so far are measured with coal.
        """
        pin = self._pin
        q = np.asarray(q, float)
        lb = self.lower_bounds(q) if lb is None else lb
        pin.updateGeometryPlacements(self.world.robot.model, self._pdata, self.geom, self._data, q)
        best = below
        for k in np.argsort(lb):
            if lb[k] >= best:
                break
            d = pin.computeDistance(self.geom, self._data, int(k)).min_distance
            best = min(best, d)
        return best

    def min_distance_pair(self, q) -> tuple[float, tuple[str, str]]:
        """Smallest coal distance at ``q`` over every checked pair, and that pair (slow)."""
        pin = self._pin
        pin.computeDistances(self.world.robot.model, self._pdata, self.geom, self._data,
                             np.asarray(q, float))
        best, pair = math.inf, ("", "")
        for k, p in enumerate(self.geom.collisionPairs):
            d = self._data.distanceResults[k].min_distance
            if d < best:
                best, pair = d, (self.names[p.first], self.names[p.second])
        return best, pair
