"""Palletisation state and slot generation (mixed-case packing on a pallet).

The palletisation state is a plain JSON dict (the ``{pallet}_state`` variable),
expressed in the *pallet frame*: origin at the centre of the pallet's top
surface, x along the pallet length, z up.

```
{"pallet": "pallet",                       # cell pallet name
 "pose": {"position", "orientation"},      # pallet frame in the world (top surface centre)
 "size": [lx, ly],                         # usable top surface, metres
 "max_height": h,                          # highest allowed stack above the top surface
 "pattern": "extreme_points" | {"type": "fixed", "slots": [slot, ...]},
 "boxes": [{"id", "type", "dimensions": [dx, dy, dz],   # extents along pallet x, y, z
            "center": [x, y, z], "yaw": a}],            # box centre; yaw of the box's x axis
 "free_slots": [[x, y, z], ...]}           # extreme points: candidate min corners, sorted
```

With ``"pattern": "extreme_points"`` (the default) slots are generated for any
box size by the extreme-point heuristic: candidate min corners come from the
corners of the boxes already placed, projected down and back onto the pallet or
onto other boxes. A slot is valid when the box stays inside the pallet's
footprint and below ``max_height``, overlaps no box, and rests on the pallet or
on boxes supporting at least ``min_support`` (70 %) of its footprint. Slots are
ordered lowest layer first, then bottom-left-back (small z, then y, then x),
which keeps layers dense and volume use high. A box may be rotated by 90° about
z. A fixed pattern lists explicit slots instead; its slots are used in order, the
ones whose footprint fits the box. :func:`with_service_pattern` makes the answer of
a ``pallet_pattern`` service's ``next_slots`` the fixed pattern of a state.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np

from planner.geometry import Pose, pose_matrix, rot_z

TOL = 1e-6
MIN_SUPPORT = 0.7


class PalletError(ValueError):
    """A palletisation state that cannot be used; the message names the field."""


@dataclass(frozen=True)
class Slot:
    """One place a box can go: its min corner, footprint extents and yaw in the pallet frame."""

    corner: tuple[float, float, float]
    dimensions: tuple[float, float, float]
    yaw: float
    support: float

    @property
    def center(self) -> tuple[float, float, float]:
        """Centre of the box in the pallet frame."""
        return tuple(c + d / 2 for c, d in zip(self.corner, self.dimensions, strict=True))

    def to_json(self, state: dict) -> dict:
        """The slot as JSON, with the box's world pose (centre, yaw about the pallet's z)."""
        return {
            "pallet": state.get("pallet"),
            "corner": list(self.corner),
            "center": list(self.center),
            "dimensions": list(self.dimensions),
            "yaw": self.yaw,
            "support": round(self.support, 6),
            "pose": Pose.from_matrix(slot_world_pose(state, self)).model_dump(mode="json"),
        }


def new_state(pallet, pattern: str | dict = "extreme_points") -> dict:
    """An empty palletisation state for a cell pallet (:class:`planner.cell.Pallet`)."""
    state = {
        "pallet": pallet.name,
        "pose": pallet.pose.model_dump(mode="json"),
        "size": [float(pallet.size[0]), float(pallet.size[1])],
        "max_height": float(pallet.max_stack_height),
        "pattern": pattern,
        "boxes": [],
    }
    state["free_slots"] = _extreme_points(state)
    return state


def check_state(state: dict, where: str = "pallet state") -> None:
    """Raise :class:`PalletError` naming the field when ``state`` is malformed."""
    if not isinstance(state, dict):
        raise PalletError(f"{where}: expected a dict, got {type(state).__name__}")
    for key in ("size", "max_height", "boxes"):
        if key not in state:
            raise PalletError(f"{where}: missing field {key!r}")
    size = state["size"]
    if not (isinstance(size, list | tuple) and len(size) == 2 and all(s > 0 for s in size)):
        raise PalletError(f"{where}.size: expected [length, width] > 0, got {size!r}")
    if not state["max_height"] > 0:
        raise PalletError(f"{where}.max_height: must be > 0")
    for i, b in enumerate(state["boxes"]):
        for key in ("dimensions", "center"):
            v = b.get(key) if isinstance(b, dict) else None
            if not (isinstance(v, list | tuple) and len(v) == 3):
                raise PalletError(f"{where}.boxes.{i}.{key}: expected 3 numbers, got {v!r}")
    pattern = state.get("pattern", "extreme_points")
    if pattern != "extreme_points":
        if not (isinstance(pattern, dict) and pattern.get("type") == "fixed"
                and isinstance(pattern.get("slots"), list)):
            raise PalletError(
                f"{where}.pattern: expected 'extreme_points' or "
                f"{{'type': 'fixed', 'slots': [...]}}, got {pattern!r}"
            )
    if "pose" in state:
        try:
            Pose.model_validate(state["pose"])
        except ValueError as e:
            raise PalletError(f"{where}.pose: {e}") from None


def T_world_pallet(state: dict) -> np.ndarray:
    """The pallet frame (centre of the top surface) in the world."""
    p = state.get("pose") or {}
    return pose_matrix(p.get("position", (0, 0, 0)), p.get("orientation", (1, 0, 0, 0)))


def slot_world_pose(state: dict, slot: Slot) -> np.ndarray:
    """World pose (4x4) of the centre of a box in ``slot``, its x axis at the slot's yaw."""
    T = T_world_pallet(state).copy()
    T = T @ pose_matrix(slot.center) @ rot_z(slot.yaw)
    return T


def _boxes(state: dict) -> list[tuple[np.ndarray, np.ndarray]]:
    out = []
    for b in state["boxes"]:
        c = np.asarray(b["center"], dtype=float)
        d = np.asarray(b["dimensions"], dtype=float)
        out.append((c - d / 2, c + d / 2))
    return out


def _overlap_1d(a0, a1, b0, b1) -> float:
    return max(0.0, min(a1, b1) - max(a0, b0))


def _fits(state: dict, boxes, corner, dims, min_support: float) -> float | None:
    """Support fraction when a box with ``dims`` at ``corner`` is a valid placement, else None."""
    lx, ly = state["size"]
    x, y, z = corner
    dx, dy, dz = dims
    if x < -lx / 2 - TOL or y < -ly / 2 - TOL or z < -TOL:
        return None
    if x + dx > lx / 2 + TOL or y + dy > ly / 2 + TOL or z + dz > state["max_height"] + TOL:
        return None
    lo = np.array(corner)
    hi = lo + np.array(dims)
    for b0, b1 in boxes:
        if (
            _overlap_1d(lo[0], hi[0], b0[0], b1[0]) > TOL
            and _overlap_1d(lo[1], hi[1], b0[1], b1[1]) > TOL
            and _overlap_1d(lo[2], hi[2], b0[2], b1[2]) > TOL
        ):
            return None
    if z <= TOL:
        return 1.0
    area = 0.0
    for b0, b1 in boxes:
        if abs(b1[2] - z) <= 1e-4:
            area += (_overlap_1d(lo[0], hi[0], b0[0], b1[0])
                     * _overlap_1d(lo[1], hi[1], b0[1], b1[1]))
    support = float(area / (dx * dy))
    return support if support >= min_support - TOL else None


def _project(boxes, p, axis: int, size, ) -> list[float]:
    """Move point ``p`` along -axis until it meets a box face, the pallet edge or the floor."""
    q = list(p)
    limit = 0.0 if axis == 2 else -size[axis] / 2
    best = limit
    others = [i for i in range(3) if i != axis]
    for b0, b1 in boxes:
        inside = all(b0[i] - TOL <= p[i] < b1[i] - TOL for i in others)
        if inside and b1[axis] <= p[axis] + TOL:
            best = max(best, b1[axis])
    q[axis] = best
    return q


def _extreme_points(state: dict) -> list[list[float]]:
    """Candidate min corners, sorted lowest layer first, then bottom-left-back."""
    lx, ly = state["size"]
    size = (lx, ly, state["max_height"])
    boxes = _boxes(state)
    pts = {(-lx / 2, -ly / 2, 0.0)}
    for b0, b1 in boxes:
        corners = [(b1[0], b0[1], b0[2]), (b0[0], b1[1], b0[2]), (b0[0], b0[1], b1[2])]
        for axis_pt, p in enumerate(corners):
            pts.add(tuple(p))
            for axis in range(3):
                if axis != axis_pt:
                    pts.add(tuple(_project(boxes, p, axis, size)))
            if axis_pt != 2:
                # down onto whatever supports it, then back along both horizontal axes
                down = _project(boxes, p, 2, size)
                for axis in (0, 1):
                    if axis != axis_pt:
                        pts.add(tuple(_project(boxes, down, axis, size)))
    out = []
    for p in pts:
        if p[0] > lx / 2 - TOL or p[1] > ly / 2 - TOL or p[2] > state["max_height"] - TOL:
            continue
        if any(all(b0[i] - TOL < p[i] < b1[i] - TOL for i in range(3)) for b0, b1 in boxes):
            continue
        out.append([round(float(c), 9) for c in p])
    out.sort(key=lambda c: (round(c[2], 6), round(c[1], 6), round(c[0], 6)))
    return out


def candidate_slots(
    state: dict,
    box_dimensions,
    *,
    allow_rotation: bool = True,
    min_support: float = MIN_SUPPORT,
    limit: int | None = None,
) -> list[Slot]:
    """Valid slots for a box of ``box_dimensions`` ([x, y, z] in its own frame, z up).

    Yaw 0 puts the box's x along the pallet's x; yaw π/2 (when ``allow_rotation``)
    swaps the footprint. Ordered lowest layer first, then bottom-left-back, yaw 0
    before π/2; at most ``limit`` slots.
    """
    check_state(state)
    dx, dy, dz = (float(v) for v in box_dimensions)
    if min(dx, dy, dz) <= 0:
        raise PalletError(f"box dimensions must be positive, got {list(box_dimensions)!r}")
    orientations = [(0.0, (dx, dy, dz))]
    if allow_rotation and abs(dx - dy) > TOL:
        orientations.append((math.pi / 2, (dy, dx, dz)))
    boxes = _boxes(state)
    out: list[Slot] = []
    pattern = state.get("pattern", "extreme_points")
    if pattern == "extreme_points":
        points = state.get("free_slots") or _extreme_points(state)
        for p in points:
            for yaw, dims in orientations:
                s = _fits(state, boxes, p, dims, min_support)
                if s is not None:
                    out.append(Slot(tuple(float(c) for c in p), dims, yaw, s))
        out.sort(key=lambda s: (round(s.corner[2], 6), round(s.corner[1], 6),
                                round(s.corner[0], 6), s.yaw))
    else:
        for i, sl in enumerate(pattern["slots"]):
            if sl.get("used"):
                continue
            yaw = float(sl.get("yaw", 0.0))
            dims = (dy, dx, dz) if abs(math.sin(yaw)) > 0.5 else (dx, dy, dz)
            want = sl.get("dimensions")
            if want is not None and any(abs(a - b) > 1e-3
                                        for a, b in zip(want, dims, strict=False)):
                continue
            c = [float(v) for v in sl["center"]]
            corner = (c[0] - dims[0] / 2, c[1] - dims[1] / 2, c[2] - dims[2] / 2)
            s = _fits(state, boxes, corner, dims, min_support)
            if s is None:
                raise PalletError(f"pallet state.pattern.slots.{i}: slot is not valid for a "
                                  f"box of {list(box_dimensions)}")
            out.append(Slot(corner, dims, yaw, s))
    return out[:limit] if limit is not None else out


def place_box(state: dict, slot: Slot, box_id: str, box_type: str = "") -> dict:
    """A new state with a box placed in ``slot`` (the input state is not changed)."""
    new = copy.deepcopy(state)
    new["boxes"].append({
        "id": box_id,
        "type": box_type,
        "dimensions": [float(v) for v in slot.dimensions],
        "center": [float(v) for v in slot.center],
        "yaw": float(slot.yaw),
    })
    pattern = new.get("pattern", "extreme_points")
    if isinstance(pattern, dict):
        for sl in pattern["slots"]:
            c = np.asarray(sl["center"], dtype=float)
            if not sl.get("used") and np.allclose(c, slot.center, atol=1e-4):
                sl["used"] = True  # every slot there: a pattern may offer it turned too
    new["free_slots"] = _extreme_points(new)
    return new


def violations(state: dict, min_support: float = MIN_SUPPORT) -> list[str]:
    """Every packing rule the boxes of ``state`` break (empty when the packing is valid)."""
    out = []
    boxes = _boxes(state)
    for i, (b, (lo, hi)) in enumerate(zip(state["boxes"], boxes, strict=True)):
        others = boxes[:i] + boxes[i + 1:]
        below = [bx for bx in others if bx[1][2] <= lo[2] + 1e-4]
        if _fits(state, others, tuple(lo), tuple(hi - lo), 0.0) is None:
            out.append(f"box {b.get('id')}: overlaps another box or leaves the pallet bounds")
        elif _fits(state, below, tuple(lo), tuple(hi - lo), min_support) is None:
            out.append(f"box {b.get('id')}: supported on less than {min_support:.0%}")
    return out


def utilisation(state: dict) -> float:
    """Box volume divided by the volume of the pallet's footprint up to the top of the stack."""
    boxes = _boxes(state)
    if not boxes:
        return 0.0
    top = max(b1[2] for _, b1 in boxes)
    vol = sum(float(np.prod(b1 - b0)) for b0, b1 in boxes)
    return vol / (state["size"][0] * state["size"][1] * top)


def with_service_pattern(state: dict, answer: dict, where: str = "pattern") -> dict:
    """A copy of ``state`` whose pattern is the slots a ``pallet_pattern`` service answered.

    ``answer`` is the result of its ``next_slots`` method: ``{"pallet", "box_size",
    "slots": [{"pose", ...}]}``, box-centre poses in the world, lowest first. Each slot
    becomes a fixed slot in the pallet frame for a box of ``box_size`` (along the
    pallet's x, y, z), offered for the box as held and turned by 90° about z (a box
    held the other way round fits the footprint turned). Slots where a box of the state already is are marked used.
    Raises :class:`PalletError` naming ``where`` when the answer is not such a result
    or is for another pallet.
    """
    check_state(state)
    if not isinstance(answer, dict) or not isinstance(answer.get("slots"), list):
        raise PalletError(f"{where}: expected the answer of a pallet_pattern service's "
                          f"next_slots (with 'slots'), got {type(answer).__name__}")
    name = answer.get("pallet")
    if name is not None and state.get("pallet") is not None and name != state["pallet"]:
        raise PalletError(f"{where}.pallet: the slots are for pallet {name!r}, not "
                          f"{state['pallet']!r}")
    size = answer.get("box_size")
    try:
        dims = [float(v) for v in size] if isinstance(size, list | tuple) else []
    except (TypeError, ValueError):
        dims = []
    if len(dims) != 3 or not all(math.isfinite(v) and v > 0 for v in dims):
        raise PalletError(f"{where}.box_size: expected 3 sizes > 0, got {size!r}")
    T_pw = np.linalg.inv(T_world_pallet(state))
    boxes = _boxes(state)
    slots = []
    for i, sl in enumerate(answer["slots"]):
        try:
            T = T_pw @ Pose.model_validate(sl["pose"]).matrix()
        except (KeyError, TypeError, ValueError):
            raise PalletError(f"{where}.slots.{i}.pose: expected a pose") from None
        c = T[:3, 3]
        used = any(np.all(c > lo - TOL) and np.all(c < hi + TOL) for lo, hi in boxes)
        yaw = math.atan2(T[1, 0], T[0, 0])
        for turn in (0.0, math.pi / 2):
            # the slot's footprint stays the pattern's; the box is turned in it
            slots.append({"center": [float(v) for v in c], "yaw": yaw + turn,
                          "dimensions": list(dims), "used": used})
    new = copy.deepcopy(state)
    new["pattern"] = {"type": "fixed", "slots": slots}
    return new
