"""Grasp candidates for MoveToPick: objects × grasps × grasp symmetries × tools.

Input is a perception result in the contract format (see
:func:`check_perception`). A grasp's ``pose`` is the TCP in the object's frame
(``T_object_tcp``); its ``symmetry`` n means the TCP may also turn about its z
by k·2π/n. A grasp names its tool; a grasp without a tool applies to every tool.

Multi-pick: with a *zoned* suction tool (a :class:`planner.cell.SuctionTool`
with ``zones``) and ``max_objects`` ≥ 2, groups of adjacent objects whose top
faces are level are picked at once, each object's centre under its own zone;
only the zones holding an object are switched on (``outputs``).

Candidates are ordered by a heuristic — larger groups first, then a score
favouring the top-most objects (less clutter above them), an approach close to
straight down, and a short reach from the current TCP — and the order is
deterministic (ties broken by object ids, grasp id, tool, symmetry). The
generator is lazy: the search evaluates IK and collision only for candidates it
reaches.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from planner.geometry import Pose, inverse, rot_z

W_TOP = 10.0
"""Score per metre of the object's top height."""
W_VERTICAL = 1.0
"""Score of a straight-down approach (cosine of the approach angle)."""
W_DISTANCE = 0.5
"""Score lost per metre between the current TCP and the grasp."""
LEVEL_TOL = 0.005
"""Top faces closer than this in height count as level (multi-pick)."""
ADJACENT_GAP = 0.02
"""Largest gap between neighbouring objects of a multi-pick group, metres."""
ZONE_COVER = 0.5
"""Smallest fraction of a zone an object of a multi-pick group must cover."""
ALIGN_TOL = 0.05
"""Largest angle (radians) between a multi-picked box's edges and the zone axes."""


class PerceptionError(ValueError):
    """A perception result that does not follow the contract; the message names the field."""


@dataclass
class GraspCandidate:
    """One way to pick: the object(s), the grasp, the tool, the TCP pose and what it attaches."""

    objects: list[dict]
    """The perception object dicts picked (one, or several for a multi-pick)."""
    grasp: str
    """Grasp id from the perception result, or ``zones:<a>+<b>`` for a generated multi-pick."""
    tool: int
    """Tool index."""
    symmetry: int
    """k of the grasp symmetry: the TCP is turned by k·2π/n about its z."""
    T_world_tcp: np.ndarray
    """TCP pose at the grasp (4x4, world)."""
    T_tcp_obj: list[np.ndarray]
    """Each picked object's pose in the TCP frame (4x4)."""
    zones: list[str] = field(default_factory=list)
    """Suction zones holding an object (zoned tools)."""
    outputs: list[int] = field(default_factory=list)
    """Digital outputs to switch on for this grasp."""
    score: float = 0.0
    """Heuristic score (higher first)."""

    @property
    def ids(self) -> list[str]:
        """Ids of the picked objects."""
        return [o["id"] for o in self.objects]


# --------------------------------------------------------------------------- validation


def pose_dict_matrix(d, where: str = "pose") -> np.ndarray:
    """4x4 of a pose dict ``{"position", "orientation"}`` (fast path).

    Raises :class:`PerceptionError` naming ``where`` when the pose is malformed.
    """
    try:
        p = d["position"]
        q = d.get("orientation", (1.0, 0.0, 0.0, 0.0))
        x, y, z = (float(c) for c in p)
        w, a, b, c = (float(v) for v in q)
    except (TypeError, KeyError, ValueError):
        raise PerceptionError(
            f"{where}: not a pose {{position: [x, y, z], orientation: [w, x, y, z]}}"
        ) from None
    n = math.sqrt(w * w + a * a + b * b + c * c)
    if not (math.isfinite(n) and abs(n - 1.0) <= 1e-3 and all(map(math.isfinite, (x, y, z)))):
        raise PerceptionError(f"{where}: orientation must be a finite unit quaternion [w, x, y, z]")
    w, a, b, c = w / n, a / n, b / n, c / n
    return np.array([
        [1 - 2 * (b * b + c * c), 2 * (a * b - w * c), 2 * (a * c + w * b), x],
        [2 * (a * b + w * c), 1 - 2 * (a * a + c * c), 2 * (b * c - w * a), y],
        [2 * (a * c - w * b), 2 * (b * c + w * a), 1 - 2 * (a * a + b * b), z],
        [0.0, 0.0, 0.0, 1.0],
    ])


_pose_matrix = pose_dict_matrix


def pose_dicts_matrices(dicts: list, where) -> np.ndarray:
    """(N, 4, 4) transforms of N pose dicts in one vectorised pass.

    ``where(i)`` names the i-th pose in the error raised for a malformed one.
    """
    if not dicts:
        return np.zeros((0, 4, 4))
    try:
        P = np.array([d["position"] for d in dicts], dtype=float)
        Q = np.array([d.get("orientation", (1.0, 0.0, 0.0, 0.0)) for d in dicts], dtype=float)
        if P.shape != (len(dicts), 3) or Q.shape != (len(dicts), 4):
            raise ValueError
    except (TypeError, KeyError, ValueError, AttributeError):
        for i, d in enumerate(dicts):
            pose_dict_matrix(d, where(i))
        raise PerceptionError(f"{where(0)}: malformed poses") from None
    n = np.linalg.norm(Q, axis=1)
    bad = ~(np.isfinite(n) & (np.abs(n - 1.0) <= 1e-3) & np.all(np.isfinite(P), axis=1))
    if bad.any():
        i = int(np.argmax(bad))
        raise PerceptionError(f"{where(i)}: position must be finite and orientation a unit "
                              "quaternion [w, x, y, z]")
    w, a, b, c = (Q / n[:, None]).T
    T = np.zeros((len(dicts), 4, 4))
    T[:, 0, 0] = 1 - 2 * (b * b + c * c)
    T[:, 0, 1] = 2 * (a * b - w * c)
    T[:, 0, 2] = 2 * (a * c + w * b)
    T[:, 1, 0] = 2 * (a * b + w * c)
    T[:, 1, 1] = 1 - 2 * (a * a + c * c)
    T[:, 1, 2] = 2 * (b * c - w * a)
    T[:, 2, 0] = 2 * (a * c - w * b)
    T[:, 2, 1] = 2 * (b * c + w * a)
    T[:, 2, 2] = 1 - 2 * (a * a + b * b)
    T[:, :3, 3] = P
    T[:, 3, 3] = 1.0
    return T


@dataclass
class ParsedPerception:
    """A checked perception result with its poses as arrays."""

    objects: list[dict]
    T_world_obj: np.ndarray
    """(N, 4, 4) object poses."""
    grasp_T: list[np.ndarray]
    """Per object, (G, 4, 4) grasp poses ``T_object_tcp``."""


def parse_perception(result: dict, where: str = "perception") -> ParsedPerception:
    """Check ``result`` against the contract and parse its poses (see :func:`check_perception`)."""
    if not isinstance(result, dict):
        raise PerceptionError(f"{where}: expected a dict, got {type(result).__name__}")
    if result.get("frame", "world") != "world":
        raise PerceptionError(f"{where}.frame: only 'world' is supported, got {result['frame']!r}")
    objs = result.get("objects")
    if not isinstance(objs, list):
        raise PerceptionError(f"{where}.objects: expected a list")
    ids = set()
    for i, o in enumerate(objs):
        w = f"{where}.objects[{i}]"
        if not isinstance(o, dict):
            raise PerceptionError(f"{w}: expected a dict")
        for key in ("id", "type", "pose", "shape"):
            if key not in o:
                raise PerceptionError(f"{w}: missing {key!r}")
        if o["id"] in ids:
            raise PerceptionError(f"{w}.id: duplicate id {o['id']!r}")
        ids.add(o["id"])
        shape = o["shape"]
        if not isinstance(shape, dict) or shape.get("type") not in ("box", "cylinder", "sphere"):
            raise PerceptionError(f"{w}.shape: expected a box, cylinder or sphere shape")
        grasps = o.get("grasps", [])
        if not isinstance(grasps, list):
            raise PerceptionError(f"{w}.grasps: expected a list")
        for j, g in enumerate(grasps):
            if not isinstance(g, dict) or "id" not in g or "pose" not in g:
                raise PerceptionError(f"{w}.grasps[{j}]: needs 'id' and 'pose'")
            n = g.get("symmetry", 1)
            if not (isinstance(n, int) and n >= 1):
                raise PerceptionError(f"{w}.grasps[{j}].symmetry: expected an integer >= 1")
    T_objs = pose_dicts_matrices([o["pose"] for o in objs], lambda i: f"{where}.objects[{i}].pose")
    grasp_T = [
        pose_dicts_matrices([g["pose"] for g in o.get("grasps", [])],
                            lambda j, i=i: f"{where}.objects[{i}].grasps[{j}].pose")
        for i, o in enumerate(objs)
    ]
    return ParsedPerception(list(objs), T_objs, grasp_T)


def check_perception(result: dict, where: str = "perception") -> None:
    """Raise :class:`PerceptionError` naming the field when ``result`` breaks the contract.

    Contract: ``{"frame": "world", "timestamp", "objects": [{"id", "type",
    "dimensions": [x, y, z], "shape": {"type": "box", "half_extents"} |
    {"type": "cylinder", "radius", "length"}, "pose", "symmetry": {"axis": "z",
    "order"}, "mass", "grasps": [{"id", "tool", "pose", "symmetry"}], "meta"}]}``.
    """
    parse_perception(result, where)


# --------------------------------------------------------------------------- geometry helpers


def half_extents(obj: dict) -> np.ndarray:
    """Half sizes of an object's shape along its own x, y, z."""
    s = obj["shape"]
    if s["type"] == "box":
        return np.asarray(s["half_extents"], dtype=float)
    if s["type"] == "cylinder":
        r = float(s["radius"])
        return np.array([r, r, float(s["length"]) / 2])
    r = float(s["radius"])
    return np.array([r, r, r])


def object_matrix(obj: dict) -> np.ndarray:
    """World pose (4x4) of an object's centre."""
    return pose_dict_matrix(obj["pose"], f"object {obj.get('id')!r}.pose")


def top_height(obj: dict, T: np.ndarray | None = None) -> float:
    """World z of the object's highest point (of its bounding box)."""
    T = object_matrix(obj) if T is None else T
    return float(T[2, 3] + np.abs(T[2, :3]) @ half_extents(obj))


def _footprint_in(T_frame_obj: np.ndarray, he: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """x-y bounds in a frame of an object's bounding box (given its pose in that frame)."""
    ext = np.abs(T_frame_obj[:3, :3]) @ he
    c = T_frame_obj[:3, 3]
    return c[:2] - ext[:2], c[:2] + ext[:2]


def _zone_rect(zone) -> tuple[np.ndarray, np.ndarray]:
    o = np.asarray(zone.offset, dtype=float)
    h = np.asarray(zone.size, dtype=float) / 2
    return o - h, o + h


def zones_under(tool, T_tcp_obj: np.ndarray, obj: dict, min_fraction: float = 0.1) -> list:
    """Zones of a zoned tool covered by the object's top footprint for at least ``min_fraction``."""
    lo, hi = _footprint_in(T_tcp_obj, half_extents(obj))
    out = []
    for z in tool.zones:
        zlo, zhi = _zone_rect(z)
        ov = np.clip(np.minimum(hi, zhi) - np.maximum(lo, zlo), 0, None)
        if ov[0] * ov[1] >= min_fraction * z.size[0] * z.size[1]:
            out.append(z)
    return out


# --------------------------------------------------------------------------- generation


@dataclass
class CandidateCounts:
    """How many candidates the filters removed, by reason (for failure reports)."""

    total_objects: int = 0
    filtered: dict[str, int] = field(default_factory=dict)

    def drop(self, reason: str, n: int = 1) -> None:
        """Count ``n`` candidates removed for ``reason``."""
        self.filtered[reason] = self.filtered.get(reason, 0) + n


def _tilt_ok(T_world_tcp: np.ndarray, max_tilt: float | None) -> bool:
    if max_tilt is None:
        return True
    return math.acos(max(-1.0, min(1.0, -float(T_world_tcp[2, 2])))) <= max_tilt + 1e-9


def _score_many(T_wt: np.ndarray, tops: np.ndarray, p_now: np.ndarray | None) -> np.ndarray:
    vertical = -T_wt[:, 2, 2]
    dist = 0.0 if p_now is None else np.linalg.norm(T_wt[:, :3, 3] - p_now, axis=1)
    return W_TOP * tops + W_VERTICAL * vertical - W_DISTANCE * dist


def _inverse_many(T: np.ndarray) -> np.ndarray:
    Ti = np.zeros_like(T)
    Rt = np.swapaxes(T[:, :3, :3], 1, 2)
    Ti[:, :3, :3] = Rt
    Ti[:, :3, 3] = -np.einsum("nij,nj->ni", Rt, T[:, :3, 3])
    Ti[:, 3, 3] = 1.0
    return Ti


def single_candidates(parsed: ParsedPerception, keep: list[int], tools: list,
                      tool_filter: str | None, max_tilt: float | None, counts: CandidateCounts,
                      p_now: np.ndarray | None = None) -> list[GraspCandidate]:
    """One candidate per object × grasp × grasp symmetry × tool that passes the filters.

    ``keep`` are the indices of the objects of ``parsed`` that passed the type filter.
    """
    names = [t.name for t in tools]
    rows = []  # (object index, grasp index, tool index, k, n)
    mats = []
    for oi in keep:
        o = parsed.objects[oi]
        mass = float(o.get("mass", 0.0))
        for gi, g in enumerate(o.get("grasps", [])):
            tname = g.get("tool")
            n = int(g.get("symmetry", 1))
            if tname is None:
                tidx = list(range(len(tools)))
            elif tname in names:
                tidx = [names.index(tname)]
            else:
                counts.drop("unknown_tool", n)
                continue
            if tool_filter is not None:
                kept = [i for i in tidx if names[i] == tool_filter]
                counts.drop("tool_filter", (len(tidx) - len(kept)) * n)
                tidx = kept
            for ti in tidx:
                if mass > tools[ti].max_payload:
                    counts.drop("payload", n)
                    continue
                for k in range(n):
                    rows.append((oi, gi, ti, k, n))
                    T = parsed.grasp_T[oi][gi]
                    mats.append(T @ rot_z(2 * math.pi * k / n) if k else T)
    if not rows:
        return []
    T_ot = np.array(mats)
    oidx = np.array([r[0] for r in rows])
    T_wt = parsed.T_world_obj[oidx] @ T_ot
    T_to = _inverse_many(T_ot)
    if max_tilt is not None:
        ok = np.arccos(np.clip(-T_wt[:, 2, 2], -1, 1)) <= max_tilt + 1e-9
        counts.drop("tilt", int((~ok).sum()))
    else:
        ok = np.ones(len(rows), dtype=bool)
    tops = _tops(parsed)[oidx]
    scores = _score_many(T_wt, tops, p_now)
    out = []
    for r, (oi, gi, ti, k, _n) in enumerate(rows):
        if not ok[r]:
            continue
        o = parsed.objects[oi]
        tool = tools[ti]
        zones = zones_under(tool, T_to[r], o) if getattr(tool, "zones", None) else []
        outputs = sorted({z.output for z in zones}) if zones else list(tool.outputs)
        out.append(GraspCandidate(
            objects=[o], grasp=str(o["grasps"][gi]["id"]), tool=ti, symmetry=k,
            T_world_tcp=T_wt[r], T_tcp_obj=[T_to[r]], zones=[z.name for z in zones],
            outputs=outputs, score=float(scores[r]),
        ))
    return out


def _tops(parsed: ParsedPerception) -> np.ndarray:
    he = np.array([half_extents(o) for o in parsed.objects]).reshape(-1, 3)
    T = parsed.T_world_obj
    return T[:, 2, 3] + np.einsum("nj,nj->n", np.abs(T[:, 2, :3]), he)


def _vertical_box(o: dict) -> bool:
    """Whether one of the object's axes is vertical (its top face is level)."""
    T = object_matrix(o)
    return o["shape"]["type"] in ("box", "cylinder") and float(np.max(np.abs(T[2, :3]))) > 0.999


def multi_candidates(objects: list[dict], tools: list, tool_filter: str | None,
                     min_objects: int, max_objects: int, max_tilt: float | None,
                     counts: CandidateCounts) -> list[GraspCandidate]:
    """Groups of 2..max_objects adjacent level objects under distinct zones of a zoned tool.

    The TCP points straight down onto the level top faces; its x axis runs from
    the group's first object to its last (both directions are tried: symmetry
    0 and 1). The i-th object (sorted along that axis) must have its centre
    inside the i-th chosen zone (zones sorted along the TCP x) and cover at
    least ``ZONE_COVER`` of it, and neighbours may be at most ``ADJACENT_GAP``
    apart.
    """
    out = []
    flat = [o for o in objects if _vertical_box(o)]
    tops = {o["id"]: top_height(o) for o in flat}
    for ti, tool in enumerate(tools):
        zones = sorted(getattr(tool, "zones", []) or [], key=lambda z: (z.offset[0], z.offset[1]))
        if len(zones) < 2 or (tool_filter is not None and tool.name != tool_filter):
            continue
        if not _tilt_ok(np.diag([1.0, -1.0, -1.0, 1.0]), max_tilt):
            continue
        for k in range(min(max_objects, len(zones)), max(2, min_objects) - 1, -1):
            for group in itertools.combinations(flat, k):
                h = [tops[o["id"]] for o in group]
                if max(h) - min(h) > LEVEL_TOL:
                    continue
                if sum(float(o.get("mass", 0.0)) for o in group) > tool.max_payload:
                    counts.drop("payload")
                    continue
                for zsel in itertools.combinations(zones, k):
                    out.extend(_group_grasps(group, zsel, tool, ti, max(h)))
    return out


def _group_grasps(group, zsel, tool, ti: int, top: float) -> list[GraspCandidate]:
    centres = np.array([object_matrix(o)[:3, 3] for o in group])
    zc = np.array([z.offset for z in zsel], dtype=float)
    out = []
    # order the objects along the line through the two farthest centres
    d = centres[:, None, :2] - centres[None, :, :2]
    i, j = np.unravel_index(np.argmax(np.einsum("ijk,ijk->ij", d, d)), d.shape[:2])
    axis = centres[j, :2] - centres[i, :2]
    if np.linalg.norm(axis) < 1e-6:
        return out
    axis = axis / np.linalg.norm(axis)
    zaxis = zc[-1] - zc[0]
    if np.linalg.norm(zaxis) < 1e-6:
        return out
    zang = math.atan2(zaxis[1], zaxis[0])
    for sym, sign in enumerate((1.0, -1.0)):
        ax = sign * axis
        order = np.argsort(centres[:, :2] @ ax, kind="stable")
        # TCP z down: x along the zone axis mapped onto the object axis
        # TCP z down (a half turn about x), turned about world z so that the zone axis
        # (at angle zang in the TCP's x-y plane, mirrored by the half turn) meets ax
        yaw = math.atan2(ax[1], ax[0]) + zang
        T = rot_z(yaw) @ np.diag([1.0, -1.0, -1.0, 1.0])
        R2 = T[:2, :2]
        mid_obj = centres[order, :2].mean(axis=0)
        mid_zone = zc.mean(axis=0)
        T[:2, 3] = mid_obj - R2 @ mid_zone
        T[2, 3] = top
        Ti = inverse(T)
        ok = True
        T_tos = []
        prev_hi = None
        for zone, oi in zip(zsel, order, strict=True):
            T_to = Ti @ object_matrix(group[oi])
            if group[oi]["shape"]["type"] == "box":
                # the box edges must run along the zones (a quarter turn either way is fine)
                yaw = math.atan2(T_to[1, 0], T_to[0, 0]) % (math.pi / 2)
                if min(yaw, math.pi / 2 - yaw) > ALIGN_TOL:
                    ok = False
                    break
            lo, hi = _zone_rect(zone)
            c = T_to[:2, 3]
            if not (np.all(c >= lo - 1e-9) and np.all(c <= hi + 1e-9)):
                ok = False
                break
            olo, ohi = _footprint_in(T_to, half_extents(group[oi]))
            ov = np.clip(np.minimum(ohi, hi) - np.maximum(olo, lo), 0, None)
            if ov[0] * ov[1] < ZONE_COVER * zone.size[0] * zone.size[1]:
                ok = False
                break
            # neighbours along the zone axis (TCP x after the half turn keeps x)
            if prev_hi is not None and olo[0] - prev_hi > ADJACENT_GAP:
                ok = False
                break
            prev_hi = ohi[0]
            T_tos.append(T_to)
        if not ok:
            continue
        objs = [group[oi] for oi in order]
        out.append(GraspCandidate(
            objects=objs, grasp="zones:" + "+".join(z.name for z in zsel), tool=ti,
            symmetry=sym, T_world_tcp=T, T_tcp_obj=T_tos, zones=[z.name for z in zsel],
            outputs=sorted({z.output for z in zsel}),
        ))
    return out


def generate_candidates(
    perception: dict,
    tools: list,
    *,
    types: list[str] | None = None,
    min_objects: int = 1,
    max_objects: int = 1,
    tool: str | None = None,
    max_tilt: float | None = None,
    T_world_tcp_now: np.ndarray | None = None,
    where: str = "perception",
    parsed: ParsedPerception | None = None,
) -> tuple[list[GraspCandidate], CandidateCounts]:
    """All pick candidates passing the filters, best first, and what the filters removed.

    ``tools`` is the cell's tool list (:attr:`planner.cell.Cell.tools`). Raises
    :class:`PerceptionError` naming the field of a malformed perception result.
    ``parsed`` is ``parse_perception(perception)`` when the caller has it already.
    """
    parsed = parsed if parsed is not None else parse_perception(perception, where)
    if tool is not None and tool not in [t.name for t in tools]:
        raise PerceptionError(
            f"{where}: filter tool {tool!r} is not a tool of the cell "
            f"({', '.join(t.name for t in tools)})"
        )
    counts = CandidateCounts(total_objects=len(parsed.objects))
    keep = list(range(len(parsed.objects)))
    if types is not None:
        keep = [i for i in keep if parsed.objects[i]["type"] in types]
        counts.drop("type_filter", len(parsed.objects) - len(keep))
    p_now = None if T_world_tcp_now is None else np.asarray(T_world_tcp_now)[:3, 3]
    cands: list[GraspCandidate] = []
    if max_objects >= 2:
        multi = multi_candidates([parsed.objects[i] for i in keep], tools, tool, min_objects,
                                 max_objects, max_tilt, counts)
        if multi:
            tops = np.array([max(top_height(o) for o in c.objects) for c in multi])
            sc = _score_many(np.array([c.T_world_tcp for c in multi]), tops, p_now)
            for c, v in zip(multi, sc, strict=True):
                c.score = float(v)
        cands += multi
    if min_objects <= 1:
        cands += single_candidates(parsed, keep, tools, tool, max_tilt, counts, p_now)
    cands.sort(key=lambda c: (-len(c.objects), -round(c.score, 9), c.ids, c.grasp, c.tool,
                              c.symmetry))
    return cands, counts


def iter_candidates(*args, **kwargs) -> Iterator[GraspCandidate]:
    """Lazy form of :func:`generate_candidates` (candidates only)."""
    cands, _ = generate_candidates(*args, **kwargs)
    yield from cands


# --------------------------------------------------------------------------- synthetic scenes


def _pose_json(T: np.ndarray) -> dict:
    return Pose.from_matrix(T).model_dump(mode="json")


def suction_top_grasps(obj_half_extents, tool_name: str, n: int = 16) -> list[dict]:
    """``n`` suction grasps on an object's top face (contract format), for scenes and tests.

    The first half approaches straight down at a grid of points on the top face,
    the rest tilted by 0.35 rad towards ±x/±y. Each has grasp symmetry 1.
    """
    hx, hy, hz = (float(v) for v in obj_half_extents)
    down = np.diag([1.0, -1.0, -1.0, 1.0])  # TCP z into the object
    out = []
    offsets = [(0, 0), (0.4, 0), (-0.4, 0), (0, 0.4), (0, -0.4), (0.4, 0.4), (-0.4, -0.4),
               (0.4, -0.4)]
    tilts = [(0.35, 0), (-0.35, 0), (0, 0.35), (0, -0.35)]
    i = 0
    while len(out) < n:
        ox, oy = offsets[i % len(offsets)]
        yaw = (i // len(offsets)) * math.pi / 2
        T = np.eye(4)
        T[:3, 3] = (ox * hx, oy * hy, hz)
        if len(out) >= n // 2:
            tx, ty = tilts[(len(out) - n // 2) % len(tilts)]
            from planner.geometry import rot_x, rot_y

            T = T @ rot_x(tx) @ rot_y(ty) @ down @ rot_z(yaw)
        else:
            T = T @ down @ rot_z(yaw)
        out.append({"id": f"g{len(out)}", "tool": tool_name, "pose": _pose_json(T), "symmetry": 1})
        i += 1
    return out


def synthetic_bin_perception(cell, n_objects: int = 20, grasps_per_object: int = 16,
                             seed: int = 0, bin_name: str | None = None,
                             tool_name: str | None = None) -> dict:
    """A perception result (contract format) of boxes lying in one of a cell's bins.

    Objects are laid out on a jittered grid on the bin floor (a second layer
    when they do not fit in one), sorted by id. Deterministic for a seed.
    """
    rng = np.random.default_rng(seed)
    b = cell.bins[0] if bin_name is None else next(x for x in cell.bins if x.name == bin_name)
    tool_name = tool_name or cell.tools[0].name
    T_bin = b.pose.matrix()
    lx, ly, _ = b.inner_size
    cols = max(1, round(lx / 0.08))
    rows = max(1, round(ly / 0.075))
    kinds = [("part_a", (0.025, 0.018, 0.015)), ("part_b", (0.022, 0.022, 0.02))]
    objects = []
    for i in range(n_objects):
        layer, cell_i = divmod(i, cols * rows)
        r, c = divmod(cell_i, cols)
        typ, he = kinds[i % len(kinds)]
        x = -lx / 2 + (c + 0.5) * lx / cols + rng.uniform(-0.003, 0.003)
        y = -ly / 2 + (r + 0.5) * ly / rows + rng.uniform(-0.003, 0.003)
        z = he[2] + layer * 0.045
        T = T_bin @ np.array([[1, 0, 0, x], [0, 1, 0, y], [0, 0, 1, z], [0, 0, 0, 1.0]])
        T = T @ rot_z(float(rng.uniform(-math.pi, math.pi)))
        objects.append({
            "id": f"{typ}_{i:02d}", "type": typ, "dimensions": [2 * v for v in he],
            "shape": {"type": "box", "half_extents": list(he)}, "pose": _pose_json(T),
            "symmetry": {"axis": "z", "order": 2 if he[0] != he[1] else 4}, "mass": 0.1,
            "grasps": suction_top_grasps(he, tool_name, grasps_per_object), "meta": {},
        })
    objects.sort(key=lambda o: o["id"])
    return {"frame": "world", "timestamp": 0.0, "objects": objects}
