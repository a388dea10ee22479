"""Simplified collision model: spheres fitted to link meshes, tools and objects.

The model is *conservative*: the union of a body's spheres contains every
point of its collision surface (not only the vertices). Each surface is cut
into small triangles; every small triangle is assigned wholly to one sphere,
and the sphere's radius is the largest distance from its centre to the
corners of its triangles. Distance to a point is convex, so its maximum over
a triangle is at a corner: the sphere then contains the whole triangle.

Curved primitives (cylinders, spheres) are triangulated *circumscribed*
(polygon faces pushed out to touch the true surface from outside), so
covering the polygon covers the primitive.

Frames: a fitted :class:`BodySpheres` gives centres in the frame of the
pinocchio joint that carries the body (``joint`` 0 is the robot base frame).
"""

from __future__ import annotations

import hashlib
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import njit

from planner.cell import BoxShape, CylinderShape, MeshShape, SphereShape


@dataclass(frozen=True)
class BodySpheres:
    """The spheres of one rigid body, in the frame of the joint that carries it."""

    name: str
    """Link, tool or object name (used in collision reports)."""
    joint: int
    """Pinocchio joint index of the arm that moves this body (0: fixed to the base)."""
    centres: np.ndarray
    """(k, 3) sphere centres in the joint frame, metres."""
    radii: np.ndarray
    """(k,) sphere radii, metres."""

    @property
    def count(self) -> int:
        """Number of spheres."""
        return int(self.radii.size)


# --------------------------------------------------------------------------- surfaces


def transform_points(T: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Apply a 4x4 transform to (n, 3) points."""
    return P @ T[:3, :3].T + T[:3, 3]


def shape_surface(shape, sections: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """A triangle surface that contains ``shape`` (a cell shape model or a shape dict).

    Returns ``(vertices (n, 3), faces (m, 3))`` in the shape's own frame. Boxes
    and meshes are exact; cylinders and spheres are circumscribed polyhedra.
    """
    import trimesh

    if isinstance(shape, dict):
        shape = shape_from_dict(shape)
    if isinstance(shape, BoxShape):
        m = trimesh.creation.box(extents=[2 * h for h in shape.half_extents])
        return np.asarray(m.vertices, float), np.asarray(m.faces, np.int64)
    if isinstance(shape, CylinderShape):
        m = trimesh.creation.cylinder(radius=shape.radius, height=shape.length, sections=sections)
        V = np.asarray(m.vertices, float).copy()
        V[:, :2] /= math.cos(math.pi / sections)  # faces touch the true cylinder from outside
        return V, np.asarray(m.faces, np.int64)
    if isinstance(shape, SphereShape):
        m = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        V = np.asarray(m.vertices, float)
        F = np.asarray(m.faces, np.int64)
        n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        d_min = float(np.min(np.abs(np.einsum("ij,ij->i", n, V[F[:, 0]]))))
        return V * (shape.radius / d_min), F
    if isinstance(shape, MeshShape):
        m = trimesh.load(shape.path, force="mesh")
        return np.asarray(m.vertices, float) * np.asarray(shape.scale), np.asarray(m.faces, np.int64)
    raise TypeError(f"unsupported shape {shape!r}")


def resolve_mesh(shape, source: str | None, where: str):
    """``shape`` with a mesh path made absolute from the cell file's folder (``source``);
    other shapes unchanged. Raises ValueError naming ``where`` if the file is missing."""
    if not isinstance(shape, MeshShape):
        return shape
    path = Path(shape.path)
    if not path.is_absolute() and source:
        path = Path(source).resolve().parent / path
    if not path.exists():
        raise ValueError(f"{where}: mesh file not found: {shape.path}")
    return shape.model_copy(update={"path": str(path)})


def shape_from_dict(d: dict):
    """A cell shape model from a perception-contract shape dict (``{"type": "box", ...}``)."""
    kind = d.get("type")
    if kind == "box":
        return BoxShape(half_extents=tuple(d["half_extents"]))
    if kind == "cylinder":
        return CylinderShape(radius=d["radius"], length=d["length"])
    if kind == "sphere":
        return SphereShape(radius=d["radius"])
    if kind == "mesh":
        return MeshShape(path=d["path"], scale=tuple(d.get("scale", (1.0, 1.0, 1.0))))
    raise ValueError(f"shape.type: expected box, cylinder, sphere or mesh, got {kind!r}")


def subdivide(V: np.ndarray, F: np.ndarray, h: float) -> np.ndarray:
    """Cut every triangle into congruent sub-triangles with edges ≤ ``h``: (m, 3, 3) corners."""
    tris = V[F]
    edges = np.linalg.norm(tris[:, [1, 2, 0]] - tris, axis=2).max(axis=1)
    out = []
    for n in np.unique(np.maximum(1, np.ceil(edges / h)).astype(int)):
        T = tris[np.maximum(1, np.ceil(edges / h)).astype(int) == n]
        a, b, c = T[:, 0], T[:, 1], T[:, 2]
        u = (b - a) / n
        v = (c - a) / n
        bary = []
        for i in range(n):
            for j in range(n - i):
                bary.append(((i, j), (i + 1, j), (i, j + 1)))
                if i + j < n - 1:
                    bary.append(((i + 1, j), (i + 1, j + 1), (i, j + 1)))
        ij = np.array(bary, float)  # (s, 3, 2)
        sub = (
            a[:, None, None, :]
            + ij[None, :, :, 0:1] * u[:, None, None, :]
            + ij[None, :, :, 1:2] * v[:, None, None, :]
        )
        out.append(sub.reshape(-1, 3, 3))
    return np.concatenate(out) if out else np.zeros((0, 3, 3))


# --------------------------------------------------------------------------- fitting


@njit(cache=True)
def _enclosing_centre(P, iters=100):
    """Approximate minimum enclosing ball centre (Bădoiu–Clarkson iterations)."""
    c = np.empty(3)
    for k in range(3):
        c[k] = 0.5 * (P[:, k].min() + P[:, k].max())
    for i in range(1, iters + 1):
        best = -1.0
        far = 0
        for j in range(P.shape[0]):
            dx = P[j, 0] - c[0]
            dy = P[j, 1] - c[1]
            dz = P[j, 2] - c[2]
            d = dx * dx + dy * dy + dz * dz
            if d > best:
                best = d
                far = j
        for k in range(3):
            c[k] += (P[far, k] - c[k]) / (i + 1)
    return c


def fit_spheres(
    tris: np.ndarray, k: int, iters: int = 12, slices: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Cover the triangles ``tris`` (m, 3, 3) with ``k`` spheres: ``(centres, radii)``.

    Every triangle lies wholly inside at least one returned sphere. The initial
    clusters are ``k`` slices along the principal axis; with ``slices`` they stay
    slices (good for elongated bodies), otherwise k-means moves them in 3D.
    """
    cent = tris.mean(axis=1)
    k = max(1, min(k, len(cent)))
    mean = cent.mean(axis=0)
    _, _, vt = np.linalg.svd(cent - mean, full_matrices=False)
    t = (cent - mean) @ vt[0]
    order = np.argsort(t)
    C = np.array([cent[chunk].mean(axis=0) for chunk in np.array_split(order, k)])
    for _ in range(iters):  # k-means on triangle centroids (in 1D along the axis for slices)
        if slices:
            tc = (C - mean) @ vt[0]
            lab = np.argmin(np.abs(t[:, None] - tc[None]), axis=1)
        else:
            lab = np.argmin(((cent[:, None, :] - C[None]) ** 2).sum(-1), axis=1)
        for j in range(k):
            if np.any(lab == j):
                C[j] = cent[lab == j].mean(axis=0)

    def far(C):  # (m, k): largest corner distance of each triangle from each centre
        return _far(tris, np.ascontiguousarray(C))

    D = far(C)
    lab = np.argmin(D, axis=1)
    for _ in range(4):
        for j in range(k):
            sel = lab == j
            if np.any(sel):
                P = tris[sel].reshape(-1, 3)
                # only points far from the box centre can be the farthest: keep those
                mid = 0.5 * (P.min(axis=0) + P.max(axis=0))
                dd = np.einsum("ij,ij->i", P - mid, P - mid)
                C[j] = _enclosing_centre(np.ascontiguousarray(P[dd >= 0.5 * dd.max()]))
        D = far(C)
        R = np.array([D[lab == j, j].max() if np.any(lab == j) else 0.0 for j in range(k)])
        # Move a triangle to a sphere that already contains it (never grows a radius),
        # preferring the smallest such sphere.
        cover = D <= R[None, :] + 1e-12
        score = np.where(cover, R[None, :], np.inf)
        best = np.argmin(score, axis=1)
        lab = np.where(np.isfinite(score[np.arange(len(lab)), best]), best, lab)
    D = far(C)
    R = np.array([D[lab == j, j].max() if np.any(lab == j) else -1.0 for j in range(k)])
    keep = R >= 0
    return C[keep], R[keep] + 1e-9


# --------------------------------------------------------------------------- interior cover
#
# Better than enclosing balls of surface patches (which bulge out by the patch
# radius): spheres centred *inside* the body at depth d with radius ≤ d + tol
# reach at most tol outside it. A greedy set cover picks such spheres until
# every small surface triangle is inside one; radii are then shrunk to what
# their triangles need (the containment proof above still holds).


@njit(cache=True)
def _winding(P, A, B, C):
    """Generalised winding number of the triangle surface (A, B, C) at points P."""
    out = np.zeros(P.shape[0])
    for i in range(P.shape[0]):
        w = 0.0
        for t in range(A.shape[0]):
            ax, ay, az = A[t, 0] - P[i, 0], A[t, 1] - P[i, 1], A[t, 2] - P[i, 2]
            bx, by, bz = B[t, 0] - P[i, 0], B[t, 1] - P[i, 1], B[t, 2] - P[i, 2]
            cx, cy, cz = C[t, 0] - P[i, 0], C[t, 1] - P[i, 1], C[t, 2] - P[i, 2]
            la = math.sqrt(ax * ax + ay * ay + az * az)
            lb = math.sqrt(bx * bx + by * by + bz * bz)
            lc = math.sqrt(cx * cx + cy * cy + cz * cz)
            det = ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx)
            den = (la * lb * lc + (ax * bx + ay * by + az * bz) * lc
                   + (bx * cx + by * cy + bz * cz) * la + (cx * ax + cy * ay + cz * az) * lb)
            w += 2.0 * math.atan2(det, den)
        out[i] = w / (4.0 * math.pi)
    return out


@njit(cache=True)
def _depth(P, S):
    """Distance from each point of P to the nearest surface sample of S."""
    out = np.empty(P.shape[0])
    for i in range(P.shape[0]):
        best = np.inf
        for j in range(S.shape[0]):
            dx = P[i, 0] - S[j, 0]
            dy = P[i, 1] - S[j, 1]
            dz = P[i, 2] - S[j, 2]
            best = min(best, dx * dx + dy * dy + dz * dz)
        out[i] = math.sqrt(best)
    return out


@njit(cache=True)
def _far(tris, C):
    """(m, k) largest distance from each centre to the corners of each triangle."""
    out = np.empty((tris.shape[0], C.shape[0]))
    for t in range(tris.shape[0]):
        for j in range(C.shape[0]):
            best = 0.0
            for v in range(3):
                dx = tris[t, v, 0] - C[j, 0]
                dy = tris[t, v, 1] - C[j, 1]
                dz = tris[t, v, 2] - C[j, 2]
                best = max(best, dx * dx + dy * dy + dz * dz)
            out[t, j] = math.sqrt(best)
    return out


@njit(cache=True)
def _greedy_cover(tris, cand, rad, covered):
    """Pick candidate spheres (centre cand[i], radius rad[i]) covering the triangles not
    yet ``covered``; returns the picked indices (updates ``covered``)."""
    m = tris.shape[0]
    n = cand.shape[0]
    # coverage lists in CSR form
    counts = np.zeros(n, dtype=np.int64)
    cov = np.zeros((n, m), dtype=np.bool_)
    for i in range(n):
        r2 = rad[i] * rad[i]
        for t in range(m):
            ok = True
            for v in range(3):
                dx = tris[t, v, 0] - cand[i, 0]
                dy = tris[t, v, 1] - cand[i, 1]
                dz = tris[t, v, 2] - cand[i, 2]
                if dx * dx + dy * dy + dz * dz > r2:
                    ok = False
                    break
            cov[i, t] = ok
            if ok and not covered[t]:
                counts[i] += 1
    picked = []
    while True:
        best = -1
        bc = 0
        for i in range(n):
            if counts[i] > bc:
                bc = counts[i]
                best = i
        if best < 0:
            break
        picked.append(best)
        for t in range(m):
            if cov[best, t] and not covered[t]:
                covered[t] = True
                for i in range(n):
                    if cov[i, t]:
                        counts[i] -= 1
    return np.array(picked, dtype=np.int64)


def cover_spheres(
    tris: np.ndarray, tol: float = 0.015, max_candidates: int = 3000, surface=None
) -> tuple[np.ndarray, np.ndarray]:
    """Spheres centred inside a closed surface, each reaching at most about ``tol`` outside
    it, that together contain every triangle of ``tris`` (m, 3, 3).

    ``surface`` (the unsubdivided triangles, (n, 3, 3)) makes the inside test faster."""
    pts = tris.reshape(-1, 3)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    ext = np.maximum(hi - lo, 1e-4)
    step = max(float(np.prod(ext) / max_candidates) ** (1 / 3), 1e-3)
    axes = [np.arange(lo[i] + step / 2, hi[i], step) if ext[i] > step else
            np.array([0.5 * (lo[i] + hi[i])]) for i in range(3)]
    G = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    G = np.concatenate([G, [0.5 * (lo + hi)], [pts.mean(axis=0)]])
    big = tris if surface is None else surface
    inside = np.abs(_winding(G, big[:, 0].copy(), big[:, 1].copy(), big[:, 2].copy())) > 0.5
    if not inside.any():  # open or degenerate surface: centres anywhere in the box
        inside[:] = True
    G = G[inside]
    S = np.unique(np.round(pts, 5), axis=0)
    d = _depth(G, S)
    covered = np.zeros(len(tris), dtype=np.bool_)
    picked_c, budget, t = [], [], tol
    while not covered.all():
        idx = _greedy_cover(tris, G, d + t, covered)
        picked_c += [G[i] for i in idx]
        budget += [d[i] + t for i in idx]
        t *= 1.5
    C = np.array(picked_c)
    D = _far(tris, C)
    # each triangle goes to the nearest sphere whose budget holds it (one always does)
    lab = np.argmin(np.where(D <= np.array(budget)[None, :] + 1e-12, D, np.inf), axis=1)
    R = np.array([D[lab == j, j].max() if np.any(lab == j) else -1.0 for j in range(len(C))])
    keep = R >= 0
    return C[keep], R[keep] + 1e-9


def auto_count(points: np.ndarray, k_max: int = 12) -> int:
    """A sphere count for a body: about 2.5 spheres per thickness along its longest axis,
    at most one per 3 cm of length."""
    P = points - points.mean(axis=0)
    _, _, vt = np.linalg.svd(P, full_matrices=False)
    ext = np.ptp(P @ vt.T, axis=0)
    k = math.ceil(2.5 * ext[0] / max(ext[1], 1e-3) - 0.25)
    return int(np.clip(k, 1, min(k_max, math.ceil(ext[0] / 0.03))))


def protrusion(points: np.ndarray, C: np.ndarray, R: np.ndarray) -> float:
    """How far the spheres reach past the body's bounding box (frame axes and principal axes)."""
    P = points - points.mean(axis=0)
    _, _, vt = np.linalg.svd(P, full_matrices=False)
    worst = 0.0
    for axes in (np.eye(3), vt):
        for u in np.concatenate([axes, -axes]):
            worst = max(worst, float(np.max(C @ u + R) - np.max(points @ u)))
    return worst


FIT_VERSION = "4"
"""Bumped whenever the fitting changes: cached fits of another version are ignored."""


def cache_dir() -> Path:
    """Folder of cached sphere fits (``KILOBOT_CACHE`` overrides ``~/.cache/kilobot``)."""
    base = os.environ.get("KILOBOT_CACHE") or os.path.join(os.path.expanduser("~"), ".cache",
                                                            "kilobot")
    return Path(base) / "spheres"


def _fit_key(surfaces, *params) -> str:
    h = hashlib.sha1(FIT_VERSION.encode())
    for V, F in surfaces:
        h.update(np.ascontiguousarray(np.round(V, 9), dtype=np.float64).tobytes())
        h.update(np.ascontiguousarray(F, dtype=np.int64).tobytes())
    h.update(repr(params).encode())
    return h.hexdigest()


def fit_surfaces(
    name: str,
    joint: int,
    surfaces: list[tuple[np.ndarray, np.ndarray]],
    k: int | None = None,
    h: float = 0.015,
    tol: float = 0.02,
    k_max: int = 8,
    cover_max: int = 0,
    cache: bool = True,
) -> BodySpheres:
    """Fit one body's spheres to surfaces ``[(vertices, faces)]`` already in the joint frame.

    With ``k``: exactly ``k`` clustered spheres. Without: clustered fits from
    :func:`auto_count` up to ``k_max`` spheres, stopping when they reach at most
    ``tol`` past the body's bounding box; if none does, an interior cover
    (:func:`cover_spheres`) when it needs at most ``cover_max`` spheres (0: never;
    the cover is tighter but needs 3–10× more spheres). Fits are
    cached on disk (:func:`cache_dir`), keyed by the surfaces and the parameters.
    """
    key = _fit_key(surfaces, k, h, tol, k_max, cover_max)
    path = cache_dir() / f"{key}.npz"
    if cache and path.exists():
        try:
            with np.load(path) as z:
                return BodySpheres(name=name, joint=joint, centres=z["c"], radii=z["r"])
        except (OSError, ValueError, KeyError):
            pass  # unreadable cache entry: refit
    tris = np.concatenate([subdivide(V, F, h) for V, F in surfaces])
    pts = tris.reshape(-1, 3)
    if k is not None:
        C, R = fit_spheres(tris, k)
    else:
        best, stale = None, 0
        for kk in range(min(auto_count(pts), k_max), k_max + 1):
            stale += 1
            for slices in (True, False):
                C, R = fit_spheres(tris, kk, slices=slices)
                score = protrusion(pts, C, R)
                if best is None or score < best[0] - 1e-3:
                    best, stale = (score, C, R), 0
            if best[0] <= tol or stale >= 3:
                break
        if best[0] > tol and cover_max > 0:
            orig = np.concatenate([V[F] for V, F in surfaces])
            C2, R2 = cover_spheres(tris, tol, surface=orig)
            if len(C2) <= cover_max and protrusion(pts, C2, R2) < best[0]:
                best = (0.0, C2, R2)
        C, R = best[1], best[2]
    if cache:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
            np.savez(tmp, c=C, r=R)
            os.replace(tmp, path)
        except OSError:
            pass  # a read-only home only costs the refit next time
    return BodySpheres(name=name, joint=joint, centres=C, radii=R)


def box_grid(half_extents, k_max: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """The tightest grid cover of a box with at most ``k_max`` spheres: the box cut into
    ``nx × ny × nz`` equal cells, each inside the sphere through its corners (so the union
    contains the box), the counts chosen for the least :func:`protrusion`."""
    h = np.asarray(half_extents, dtype=float)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    best = None
    for nx in range(1, k_max + 1):
        for ny in range(1, k_max // nx + 1):
            for nz in range(1, k_max // (nx * ny) + 1):
                n = np.array([nx, ny, nz])
                cell = 2 * h / n
                axes = [-h[i] + cell[i] * (np.arange(n[i]) + 0.5) for i in range(3)]
                C = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
                R = np.full(len(C), 0.5 * float(np.linalg.norm(cell)) + 1e-9)
                score = protrusion(corners, C, R)
                if best is None or score < best[0] - 1e-9:
                    best = (score, C, R)
    return best[1], best[2]


def fit_shape(name: str, joint: int, shape, T_joint_shape: np.ndarray, k: int | None = None):
    """Fit spheres to one primitive or mesh shape posed at ``T_joint_shape``.

    A box gets the better (least :func:`protrusion`) of the clustered fit and the grid
    cover of :func:`box_grid`."""
    V, F = shape_surface(shape)
    h = 0.01 if not isinstance(shape, BoxShape | CylinderShape | SphereShape) else 0.005
    V = transform_points(T_joint_shape, V)
    fit = fit_surfaces(name, joint, [(V, F)], k=k, h=h)
    if isinstance(shape, BoxShape) and k is None:
        C, R = box_grid(shape.half_extents)
        C = transform_points(T_joint_shape, C)
        if protrusion(V, C, R) < protrusion(V, fit.centres, fit.radii) - 1e-6:
            return BodySpheres(name=name, joint=joint, centres=C, radii=R)
    return fit


# --------------------------------------------------------------------------- robot


def geometry_surface(geom) -> tuple[np.ndarray, np.ndarray]:
    """Triangles of a pinocchio geometry object's coal geometry, in its own frame."""
    import coal

    g = geom.geometry
    if isinstance(g, coal.BVHModelBase):
        V = np.array(g.vertices(), float)
        F = np.array([[g.tri_indices(i)[j] for j in range(3)] for i in range(g.num_tris)])
        return V * np.asarray(geom.meshScale), F
    if isinstance(g, coal.Box):
        return shape_surface(BoxShape(half_extents=tuple(float(h) for h in g.halfSide)))
    if isinstance(g, coal.Cylinder):
        return shape_surface(CylinderShape(radius=g.radius, length=2 * g.halfLength))
    if isinstance(g, coal.Sphere):
        return shape_surface(SphereShape(radius=g.radius))
    if isinstance(g, coal.Capsule):
        r, hl = g.radius, g.halfLength
        Vc, Fc = shape_surface(CylinderShape(radius=r, length=2 * hl))
        Vs, Fs = shape_surface(SphereShape(radius=r))
        top, bot = Vs + [0, 0, hl], Vs - [0, 0, hl]
        V = np.concatenate([Vc, top, bot])
        F = np.concatenate([Fc, Fs + len(Vc), Fs + len(Vc) + len(Vs)])
        return V, F
    raise TypeError(f"{geom.name}: unsupported collision geometry {type(g).__name__}")


def link_name(robot, geom) -> str:
    """The link (body frame) name of a collision geometry object."""
    return robot.model.frames[geom.parentFrame].name


def fit_robot_links(robot) -> list[BodySpheres]:
    """One :class:`BodySpheres` per link of the robot's collision model (all its geometries)."""
    by_link: dict[str, tuple[int, list]] = {}
    for g in robot.collision_model.geometryObjects:
        V, F = geometry_surface(g)
        V = transform_points(g.placement.homogeneous, V)
        name = link_name(robot, g)
        by_link.setdefault(name, (g.parentJoint, []))[1].append((V, F))
    return [fit_surfaces(n, j, surfs) for n, (j, surfs) in by_link.items()]


def fit_tool(robot, tool: int) -> BodySpheres | None:
    """The spheres of tool ``tool``'s geometry, in the frame of the joint carrying the flange."""
    t = robot.cell.tools[tool]
    if not t.geometry:
        return None
    f = robot.model.frames[robot._flange_id]
    T_joint_flange = f.placement.homogeneous
    surfs = []
    for i, piece in enumerate(t.geometry):
        shape = resolve_mesh(piece.shape, robot.cell.source, f"tools.{tool}.geometry.{i}")
        V, F = shape_surface(shape)
        surfs.append((transform_points(T_joint_flange @ piece.pose.matrix(), V), F))
    return fit_surfaces(t.name, f.parentJoint, surfs, h=0.005)


@dataclass(frozen=True)
class RobotSpheres:
    """The simplified collision model of a robot and its tools."""

    links: list[BodySpheres]
    """One entry per link with collision geometry."""
    tools: list[BodySpheres | None]
    """Per tool index: its spheres (``None`` when the tool has no geometry)."""
    link_pairs: list[tuple[str, str]]
    """Link pairs checked for self collision (SRDF-enabled, not on one joint, not adjacent)."""
    tool_links: list[str]
    """Links a tool (and so any tool) is checked against."""
    flange_joint: int
    """Joint carrying the flange (tools and attached objects ride on it)."""

    @property
    def count(self) -> int:
        """Number of link spheres (tools not counted)."""
        return sum(b.count for b in self.links)


def _adjacent(model, ja: int, jb: int) -> bool:
    return ja == jb or model.parents[ja] == jb or model.parents[jb] == ja


def checked_link_pairs(robot) -> list[tuple[str, str]]:
    """Self-collision link pairs: enabled by the SRDF, minus links on one or adjacent joints."""
    col = robot.collision_model
    joint_of = {link_name(robot, g): g.parentJoint for g in col.geometryObjects}
    out: list[tuple[str, str]] = []
    for p in col.collisionPairs:
        a = link_name(robot, col.geometryObjects[p.first])
        b = link_name(robot, col.geometryObjects[p.second])
        if _adjacent(robot.model, joint_of[a], joint_of[b]):
            continue
        if (a, b) not in out and (b, a) not in out:
            out.append((a, b))
    return out


def tool_checked_links(robot) -> list[str]:
    """Links a tool is checked against: every SRDF partner of the links on the flange joint."""
    flange_joint = robot.model.frames[robot._flange_id].parentJoint
    joint_of = {link_name(robot, g): g.parentJoint for g in robot.collision_model.geometryObjects}
    on_flange = {n for n, j in joint_of.items() if j == flange_joint}
    out: list[str] = []
    for a, b in checked_link_pairs(robot):
        for x, y in ((a, b), (b, a)):
            if x in on_flange and y not in on_flange and y not in out:
                out.append(y)
    return sorted(out, key=lambda n: joint_of[n])


def fit_robot(robot) -> RobotSpheres:
    """Fit the simplified (sphere) collision model of ``robot`` and all its tools."""
    return RobotSpheres(
        links=fit_robot_links(robot),
        tools=[fit_tool(robot, i) for i in range(len(robot.cell.tools))],
        link_pairs=checked_link_pairs(robot),
        tool_links=tool_checked_links(robot),
        flange_joint=robot.model.frames[robot._flange_id].parentJoint,
    )
