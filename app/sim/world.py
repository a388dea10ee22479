"""The simulated world: objects of a scene, the robot's joints and outputs, devices' state.

The world is plain synchronous state; the services of :mod:`app.sim.services` read
and change it. All randomness comes from one generator seeded by the scene's seed
(or the seed given), so a world is the same for the same seed and the same calls.

Simplifications, stated: objects are boxes and cylinders; released objects drop
straight down onto the highest surface under them (static obstacles and other
objects, by bounding box) with the face closest to horizontal down; one set down with
its centre past the edge of what holds it slides off that edge and falls to the surface
below (it does not tilt or roll). Geometry tests between objects use coal.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import coal
import numpy as np

from app.sim.scene import (
    BinSpawn,
    ConveyorSpawn,
    ObjectType,
    PalletSpawn,
    Scene,
    SurfaceSpawn,
)
from interpreter.protocol import PerceivedObject, PerceptionResult, now
from planner.cell import BoxShape, Cell, CylinderShape, ParallelJawTool, SuctionTool
from planner.geometry import Pose, inverse, rot_y, rot_z, translation
from planner.robot import Robot, shared_robot

log = logging.getLogger(__name__)

CLEARANCE = 0.001
"""Gap left between spawned objects and what they rest on, metres (so nothing touches)."""

SUCTION_DISTANCE = (-0.01, 0.005)
"""A suction face counts as under the cup when the TCP is this far outside it (m; negative: pressed in)."""

SUCTION_TILT = math.radians(20)
"""Largest angle between the TCP z axis and the face's inward normal for suction."""

JAW_TOLERANCE = 0.003
"""Slack of the jaw checks (opening, object between the fingers), metres."""


class SpawnError(ValueError):
    """A scene that cannot be laid out in its cell (objects do not fit)."""


@dataclass
class Attachment:
    """An object held by a tool: which tool, which output holds it, and where in the TCP frame."""

    tool: int
    port: int
    T_tcp_object: np.ndarray


@dataclass
class SimObject:
    """One object of the world."""

    id: str
    type: ObjectType
    T: np.ndarray
    attached: Attachment | None = None
    placed: bool = False
    """Set once a tool has released it (conveyors carry placed objects away)."""
    meta: dict = field(default_factory=dict)


def _coal_shape(shape: BoxShape | CylinderShape):
    if isinstance(shape, BoxShape):
        return coal.Box(*(2 * h for h in shape.half_extents))
    return coal.Cylinder(shape.radius, shape.length)


def _coal_tf(T: np.ndarray):
    return coal.Transform3s(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


def half_extents_world(shape, R: np.ndarray) -> np.ndarray:
    """Half sizes along the world axes of ``shape`` rotated by ``R`` (its bounding box)."""
    if isinstance(shape, BoxShape):
        return np.abs(R) @ np.asarray(shape.half_extents)
    if isinstance(shape, CylinderShape):
        a = R[:, 2]
        return shape.radius * np.sqrt(np.clip(1 - a * a, 0, 1)) + shape.length / 2 * np.abs(a)
    if hasattr(shape, "radius"):  # sphere
        return np.full(3, shape.radius)
    raise TypeError(f"no extents for {type(shape).__name__}")


SIGHT_START = 0.002
"""A line of sight starts this far (metres) off the seen object's surface."""
SIGHT_RADIUS = 0.0005
"""Radius (metres) of the capsule that stands for a line of sight in coal's tests."""


def _segment_frame(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """A frame at the middle of segment a–b with its z axis along it (coal capsules lie on z)."""
    z = (b - a) / np.linalg.norm(b - a)
    x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:3, 3] = (a + b) / 2
    return T


def _aabb(shape, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    e = half_extents_world(shape, T[:3, :3])
    return T[:3, 3] - e, T[:3, 3] + e


def _xy_overlap(a, b, shrink: float = 0.0) -> float:
    """Overlap area of the x-y projections of two boxes ``(lo, hi)``."""
    dx = min(a[1][0], b[1][0]) - max(a[0][0], b[0][0]) - shrink
    dy = min(a[1][1], b[1][1]) - max(a[0][1], b[0][1]) - shrink
    return dx * dy if dx > 0 and dy > 0 else 0.0


class World:
    """Objects, robot state and device state of one simulated cell."""

    def __init__(self, cell: Cell, scene: Scene | None = None, *, seed: int | None = None,
                 robot: Robot | None = None):
        if scene is not None:
            problems = scene.check_cell(cell)
            if problems:
                raise SpawnError(f"scene {scene.name!r} does not serve cell {cell.name!r}: "
                                 + "; ".join(problems))
        self.cell = cell
        self.scene = scene
        self.seed = seed if seed is not None else (scene.seed if scene else 0)
        self.robot = robot or shared_robot(cell)
        self.rng = np.random.default_rng(self.seed)
        self.joints = np.array(self.robot.home, dtype=float)
        self.outputs: dict[int, bool] = {}
        self.objects: dict[str, SimObject] = {}
        self.removed: list[str] = []
        self.captures = 0
        #: lose_held() found nothing held: what is gripped next slips off.
        self._lose_next = False
        self._counters: dict[str, int] = {}
        self._statics = []  # (name, shape, T, aabb)
        for o in cell.all_obstacles():
            if isinstance(o.shape, BoxShape | CylinderShape) or o.shape.type == "sphere":
                T = o.pose.matrix()
                self._statics.append((o.name, o.shape, T, _aabb(o.shape, T)))
        self.ground = min((s[3][1][2] for s in self._statics), default=0.0)
        self.conveyor_queue: dict[str, deque[str]] = {c.name: deque() for c in cell.conveyors}
        self.conveyor_spot: dict[str, float] = {c.name: 0.0 for c in cell.conveyors}
        self.carried_away: dict[str, int] = {c.name: 0 for c in cell.conveyors}
        if scene is not None:
            for spawn in scene.spawns:
                self._spawn(spawn)

    # ------------------------------------------------------------------ basics

    def object_pose(self, obj: SimObject) -> np.ndarray:
        """World pose (4x4) of ``obj``; attached objects follow their tool's TCP."""
        if obj.attached is None:
            return obj.T
        return self.robot.fk_tcp(self.joints, obj.attached.tool) @ obj.attached.T_tcp_object

    def free_objects(self) -> list[SimObject]:
        """Objects not held by a tool, sorted by id."""
        return [o for _, o in sorted(self.objects.items()) if o.attached is None]

    def attached_to(self, port: int) -> list[str]:
        """Ids of the objects held through output ``port``."""
        return sorted(o.id for o in self.objects.values() if o.attached and o.attached.port == port)

    def _new_id(self, type_name: str) -> str:
        n = self._counters.get(type_name, 0)
        self._counters[type_name] = n + 1
        return f"{type_name}_{n}"

    def _add(self, otype: ObjectType, T: np.ndarray, **meta) -> SimObject:
        obj = SimObject(self._new_id(otype.name), otype, T, meta=dict(meta))
        self.objects[obj.id] = obj
        return obj

    def collides(self, shape, T: np.ndarray, *, skip: set[str] = frozenset(),
                 statics: bool = True) -> str | None:
        """Name of an object (or static obstacle) ``shape`` at ``T`` penetrates, else None."""
        a = _coal_shape(shape)
        ta = _coal_tf(T)
        lo, hi = _aabb(shape, T)
        req = coal.CollisionRequest()
        for o in self.free_objects():
            if o.id in skip:
                continue
            olo, ohi = _aabb(o.type.shape, o.T)
            if np.any(olo > hi) or np.any(ohi < lo):
                continue
            if coal.collide(a, ta, _coal_shape(o.type.shape), _coal_tf(o.T), req, coal.CollisionResult()):
                return o.id
        if statics:
            for name, s, Ts, (slo, shi) in self._statics:
                if np.any(slo > hi) or np.any(shi < lo):
                    continue
                if coal.collide(a, ta, _coal_shape(s), _coal_tf(Ts), req, coal.CollisionResult()):
                    return name
        return None

    def interpenetrations(self) -> list[tuple[str, str]]:
        """Pairs (object, object-or-obstacle) that penetrate each other; empty in a sane world."""
        out = []
        objs = self.free_objects()
        for i, o in enumerate(objs):
            hit = self.collides(o.type.shape, o.T, skip={p.id for p in objs[: i + 1]})
            if hit is not None:
                out.append((o.id, hit))
        return out

    # ------------------------------------------------------------------ spawning

    def _spawn(self, spawn) -> None:
        assert self.scene is not None
        if isinstance(spawn, BinSpawn):
            types = [self.scene.object_type(c.type) for c in spawn.objects for _ in range(c.count)]
            objs = [self._add(t, np.eye(4)) for t in types]
            lean = objs[len(objs) - spawn.leaning:] if spawn.leaning else []
            for o in lean:
                self._place_leaning(o, spawn.bin, spawn.margin)
            for o in objs[: len(objs) - spawn.leaning]:
                self._place_in_bin(o, spawn.bin, spawn.margin)
        elif isinstance(spawn, PalletSpawn):
            self._spawn_pallet(spawn)
        elif isinstance(spawn, ConveyorSpawn):
            q = self.conveyor_queue[spawn.conveyor]
            q.extend(list(spawn.sequence) * spawn.repeat)
            self.conveyor_spot[spawn.conveyor] = spawn.spot
            self.conveyor_bring_next(spawn.conveyor)
        elif isinstance(spawn, SurfaceSpawn):
            self._spawn_surface(spawn)

    def _bin(self, name: str):
        return next(b for b in self.cell.bins if b.name == name)

    def _place_in_bin(self, obj: SimObject, bin_name: str, margin: float, tries: int = 400) -> None:
        """Drop ``obj`` flat at a random free spot of the bin, preferring low ones."""
        b = self._bin(bin_name)
        Tb = b.pose.matrix()
        lx, ly, lz = b.inner_size
        shape = obj.type.shape
        best = None
        found = 0
        for _ in range(tries):
            yaw = float(self.rng.uniform(-math.pi, math.pi))
            R = (Tb @ rot_z(yaw))[:3, :3]
            Rl = rot_z(yaw)[:3, :3]
            e = half_extents_world(shape, Rl)
            if e[0] * 2 + 2 * margin > lx or e[1] * 2 + 2 * margin > ly:
                continue
            x = float(self.rng.uniform(-lx / 2 + e[0] + margin, lx / 2 - e[0] - margin))
            y = float(self.rng.uniform(-ly / 2 + e[1] + margin, ly / 2 - e[1] - margin))
            T = np.eye(4)
            T[:3, :3] = R
            T[:3, 3] = (Tb @ np.array([x, y, 0.0, 1.0]))[:3]
            z = self._support_height(shape, T, below=math.inf, skip={obj.id}, flat_only=True)
            T[2, 3] = z + half_extents_world(shape, R)[2] + CLEARANCE
            if T[2, 3] - Tb[2, 3] > lz * 1.5:
                continue
            if self.collides(shape, T, skip={obj.id}) is not None:
                continue
            found += 1
            if best is None or T[2, 3] < best[2, 3]:
                best = T
            if found >= 12:
                break
        if best is None:
            raise SpawnError(f"no free place for {obj.id} in bin {bin_name!r}")
        obj.T = best

    def _place_leaning(self, obj: SimObject, bin_name: str, margin: float, tries: int = 200) -> None:
        """Lean ``obj`` against a bin wall with its +z face (the grasp face) turned to the wall."""
        b = self._bin(bin_name)
        Tb = b.pose.matrix()
        lx, ly, _ = b.inner_size
        shape = obj.type.shape
        for _ in range(tries):
            k = int(self.rng.integers(4))
            phi = k * math.pi / 2  # outward wall normal direction in the bin frame
            tilt = float(self.rng.uniform(math.radians(70), math.radians(80)))
            Rl = rot_z(phi) @ rot_y(tilt)
            e = half_extents_world(shape, Rl[:3, :3])
            half_n, half_t = (lx / 2, ly / 2) if k % 2 == 0 else (ly / 2, lx / 2)
            e_n, e_t = (e[0], e[1]) if k % 2 == 0 else (e[1], e[0])
            if e_t * 2 > 2 * half_t - 2 * margin:
                continue
            n_pos = half_n - e_n - CLEARANCE
            t_pos = float(self.rng.uniform(-half_t + e_t + margin, half_t - e_t - margin))
            local = np.array([n_pos, t_pos]) if k % 2 == 0 else np.array([t_pos, n_pos])
            if k >= 2:
                local = -local
            T = Tb @ translation(local[0], local[1], e[2] + CLEARANCE) @ Rl
            if self.collides(shape, T, skip={obj.id}) is not None:
                continue
            obj.T = T
            obj.meta["leaning"] = True
            return
        raise SpawnError(f"no wall place for leaning {obj.id} in bin {bin_name!r}")

    def _spawn_pallet(self, spawn: PalletSpawn) -> None:
        assert self.scene is not None
        p = next(p for p in self.cell.pallets if p.name == spawn.pallet)
        otype = self.scene.object_type(spawn.type)
        hx, hy, hz = otype.shape.half_extents  # type: ignore[union-attr]
        sx, sy = 2 * hx + spawn.gap, 2 * hy + spawn.gap
        if spawn.rows * sx - spawn.gap > p.size[0] + 1e-9 or spawn.cols * sy - spawn.gap > p.size[1] + 1e-9:
            raise SpawnError(f"{spawn.rows}×{spawn.cols} boxes of {spawn.type!r} do not fit on {p.name!r}")
        if spawn.layers * (2 * hz + CLEARANCE) > p.max_stack_height:
            raise SpawnError(f"{spawn.layers} layers of {spawn.type!r} exceed {p.name!r}'s max_stack_height")
        Tp = p.pose.matrix()
        for layer in range(spawn.layers):
            for i in range(spawn.rows):
                for j in range(spawn.cols):
                    x = (i - (spawn.rows - 1) / 2) * sx
                    y = (j - (spawn.cols - 1) / 2) * sy
                    z = layer * (2 * hz + CLEARANCE) + hz + CLEARANCE
                    self._add(otype, Tp @ translation(x, y, z), pallet=p.name, layer=layer)

    def _spawn_surface(self, spawn: SurfaceSpawn) -> None:
        assert self.scene is not None
        obs = next(o for o in self.cell.obstacles if o.name == spawn.obstacle)
        hx, hy, hz = obs.shape.half_extents  # type: ignore[union-attr]
        To = obs.pose.matrix()
        types = [self.scene.object_type(c.type) for c in spawn.objects for _ in range(c.count)]
        x, y, row_h = -hx + spawn.spacing, -hy + spawn.spacing, 0.0
        for t in types:
            d = t.dimensions()
            if x + d[0] > hx - spawn.spacing + 1e-9:
                x, y, row_h = -hx + spawn.spacing, y + row_h + spawn.spacing, 0.0
            if x + d[0] > hx + 1e-9 or y + d[1] > hy - spawn.spacing + 1e-9:
                raise SpawnError(f"the objects do not fit on {spawn.obstacle!r}")
            T = To @ translation(x + d[0] / 2, y + d[1] / 2, hz + d[2] / 2 + CLEARANCE)
            self._add(t, T, surface=spawn.obstacle)
            x += d[0] + spawn.spacing
            row_h = max(row_h, d[1])

    def _support_height(self, shape, T: np.ndarray, *, below: float, skip: set[str],
                        flat_only: bool = False) -> float:
        """Top z of the highest static obstacle or free object under ``shape`` at ``T``'s x-y.

        Only surfaces whose top is at most ``below`` count (things beneath the object);
        with ``flat_only``, leaning objects are no support (nothing is stacked on them).
        """
        lo, hi = _aabb(shape, T)
        fp = (lo, hi)
        best = self.ground
        for _, _, _, bb in self._statics:
            if bb[1][2] <= below and _xy_overlap(fp, bb, 1e-4) > 0:
                best = max(best, float(bb[1][2]))
        for o in self.free_objects():
            if o.id in skip or (flat_only and o.meta.get("leaning")):
                continue
            bb = _aabb(o.type.shape, o.T)
            if bb[1][2] <= below and _xy_overlap(fp, bb, 1e-4) > 0:
                best = max(best, float(bb[1][2]))
        return best

    def reshuffle_bin(self, bin_name: str) -> list[str]:
        """New random flat, non-overlapping poses for the free objects in ``bin_name``."""
        b = self._bin(bin_name)
        Tbi = inverse(b.pose.matrix())
        lx, ly, lz = b.inner_size
        inside = []
        for o in self.free_objects():
            p = (Tbi @ np.append(o.T[:3, 3], 1.0))[:3]
            if abs(p[0]) <= lx / 2 and abs(p[1]) <= ly / 2 and -0.01 <= p[2] <= lz * 2:
                inside.append(o)
        saved = {o.id: o.T for o in inside}
        for o in inside:  # take them out, then drop them back one by one
            del self.objects[o.id]
        try:
            for o in inside:
                self.objects[o.id] = o
                self._place_in_bin(o, bin_name, 0.005)
        except SpawnError:
            for o in inside:
                o.T = saved[o.id]
                self.objects[o.id] = o
            raise
        for o in inside:
            o.meta.pop("leaning", None)
        return [o.id for o in inside]

    # ------------------------------------------------------------------ conveyor

    def _conveyor(self, name: str):
        return next(c for c in self.cell.conveyors if c.name == name)

    def on_conveyor(self, name: str) -> list[SimObject]:
        """Free objects resting on the belt of conveyor ``name``."""
        c = self._conveyor(name)
        Tci = inverse(c.pose.matrix())
        out = []
        for o in self.free_objects():
            p = (Tci @ np.append(o.T[:3, 3], 1.0))[:3]
            if abs(p[0]) <= c.size[0] / 2 and abs(p[1]) <= c.size[1] / 2 and 0 <= p[2] <= 1.0:
                out.append(o)
        return out

    def conveyor_bring_next(self, name: str) -> str | None:
        """Bring the next queued box to the pick spot if the spot is free; its id, else None."""
        q = self.conveyor_queue[name]
        if not q or self.at_pick_spot(name) is not None:
            return None
        assert self.scene is not None
        otype = self.scene.object_type(q[0])
        c = self._conveyor(name)
        T = c.pose.matrix() @ translation(self.conveyor_spot[name], 0, 0)
        T[2, 3] += half_extents_world(otype.shape, T[:3, :3])[2] + CLEARANCE
        hit = self.collides(otype.shape, T)
        if hit is not None:
            log.info("conveyor %s: pick spot blocked by %s", name, hit)
            return None
        q.popleft()
        return self._add(otype, T, conveyor=name).id

    def at_pick_spot(self, name: str) -> str | None:
        """Id of the arrived (not yet placed) box on conveyor ``name``, if any."""
        for o in self.on_conveyor(name):
            if not o.placed and o.meta.get("conveyor") == name:
                return o.id
        return None

    def conveyor_advance(self, name: str) -> dict:
        """Carry placed objects away and bring the next box to the pick spot."""
        gone = [o.id for o in self.on_conveyor(name) if o.placed]
        for i in gone:
            del self.objects[i]
            self.removed.append(i)
        self.carried_away[name] += len(gone)
        arrived = self.conveyor_bring_next(name)
        return {"carried_away": gone, "arrived": arrived, **self.conveyor_status(name)}

    def conveyor_status(self, name: str) -> dict:
        """What is on the belt and what is still to come."""
        return {
            "conveyor": name,
            "at_pick_spot": self.at_pick_spot(name),
            "on_belt": [o.id for o in self.on_conveyor(name)],
            "queued": len(self.conveyor_queue[name]),
            "carried_away_total": self.carried_away[name],
        }

    # ------------------------------------------------------------------ pallets

    def pallet_objects(self, name: str) -> list[SimObject]:
        """Free objects standing on (the stack of) pallet ``name``."""
        p = next(p for p in self.cell.pallets if p.name == name)
        Tpi = inverse(p.pose.matrix())
        out = []
        for o in self.free_objects():
            q = (Tpi @ np.append(o.T[:3, 3], 1.0))[:3]
            if abs(q[0]) <= p.size[0] / 2 and abs(q[1]) <= p.size[1] / 2 and 0 <= q[2] <= p.max_stack_height:
                out.append(o)
        return out

    def pallet_slots(self, name: str, box_size, gap: float = 0.005) -> dict:
        """Free slot poses of a rows × cols layer pattern of ``box_size`` boxes on pallet ``name``.

        A slot is free where the box fits on the current stack there: the surface under
        it is flat (everything under its footprint tops out at the same height) and
        covers at least 70 % of it, and the box stays under ``max_stack_height``.
        """
        p = next(p for p in self.cell.pallets if p.name == name)
        bx, by, bz = (float(v) for v in box_size)
        rows, cols = int((p.size[0] + gap) // (bx + gap)), int((p.size[1] + gap) // (by + gap))
        Tp = p.pose.matrix()
        top0 = Tp[2, 3]
        stack = [_aabb(o.type.shape, o.T) for o in self.pallet_objects(name)]
        slots = []
        for i in range(rows):
            for j in range(cols):
                x = (i - (rows - 1) / 2) * (bx + gap)
                y = (j - (cols - 1) / 2) * (by + gap)
                c = (Tp @ np.array([x, y, 0, 1.0]))[:3]
                fp = (c - [bx / 2, by / 2, 0], c + [bx / 2, by / 2, 0])
                under = [(bb, _xy_overlap(fp, bb, 1e-4)) for bb in stack]
                under = [(bb, a) for bb, a in under if a > 0]
                if not under:
                    z = top0
                else:
                    z = max(bb[1][2] for bb, _ in under)
                    flat = sum(a for bb, a in under if abs(bb[1][2] - z) < 0.005)
                    if any(bb[1][2] < z - 0.005 for bb, _ in under) or flat < 0.7 * bx * by:
                        continue
                if z - top0 + bz > p.max_stack_height + 1e-9:
                    continue
                layer = round((z - top0) / bz) if bz > 0 else 0
                pose = Pose.from_matrix(Tp @ translation(x, y, z - top0 + bz / 2))
                slots.append({"row": i, "col": j, "layer": int(layer), "pose": pose.model_dump(mode="json")})
        slots.sort(key=lambda s: (s["pose"]["position"][2], s["row"], s["col"]))
        return {"pallet": name, "box_size": [bx, by, bz], "pattern": {"rows": rows, "cols": cols},
                "slots": slots}

    def clear_pallet(self, name: str) -> list[str]:
        """Take every object off pallet ``name`` (a fresh pallet); their ids."""
        gone = [o.id for o in self.pallet_objects(name)]
        for i in gone:
            del self.objects[i]
            self.removed.append(i)
        return gone

    # ------------------------------------------------------------------ tools

    def _tool_of_port(self, port: int) -> int | None:
        for i, t in enumerate(self.cell.tools):
            if port in t.outputs or (isinstance(t, SuctionTool) and any(z.output == port for z in t.zones)):
                return i
        return None

    def set_output(self, port: int, value: bool) -> dict:
        """Switch digital output ``port``; a tool's output attaches (on) or releases (off) objects."""
        self.outputs[port] = bool(value)
        tool = self._tool_of_port(port)
        attached: list[str] = []
        released: list[str] = []
        if tool is not None:
            if value:
                attached = self._grip(tool, port)
            else:
                released = self._release(port)
        return {"port": port, "value": bool(value), "attached": attached, "released": released}

    def holding(self, port: int) -> bool:
        """The tool's vacuum/grip sensor on input ``port``: true while something is held through it."""
        return bool(self.attached_to(port))

    def would_hold(self, tool_i: int, port: int, T_tcp: np.ndarray) -> list[str]:
        """Ids of the free objects tool ``tool_i`` would grip through output ``port`` with its
        TCP at ``T_tcp`` (world 4x4), within the tool's payload, in id order.

        Suction: the cup (or, for zoned cups, each zone driven by ``port``) lies on a flat
        face within a few mm (:data:`SUCTION_DISTANCE`), tilted at most :data:`SUCTION_TILT`;
        a plain cup must lie wholly on the face, a zone must be at least half covered.
        Jaw: the point ``finger_depth / 2`` ahead of the TCP is inside the object and the
        object's width across the fingers (TCP y) is within the jaw's opening range.
        """
        tool = self.cell.tools[tool_i]
        load = sum(o.type.mass for o in self.objects.values() if o.attached and o.attached.tool == tool_i)
        reach = float(np.linalg.norm(tool.size)) if isinstance(tool, SuctionTool) else tool.max_opening
        reach += tool.finger_depth if isinstance(tool, ParallelJawTool) else 0.02
        out = []
        for o in self.free_objects():
            lo, hi = _aabb(o.type.shape, o.T)
            if np.any(T_tcp[:3, 3] < lo - reach) or np.any(T_tcp[:3, 3] > hi + reach):
                continue
            if isinstance(tool, SuctionTool):
                ok = self._suction_holds(tool, port, T_tcp, o)
            else:
                ok = self._jaw_holds(tool, T_tcp, o)
            if not ok:
                continue
            if load + o.type.mass > tool.max_payload + 1e-9:
                log.info("%s too heavy for %s (payload %.2f kg)", o.id, tool.name, tool.max_payload)
                continue
            load += o.type.mass
            out.append(o.id)
        return out

    def _grip(self, tool_i: int, port: int) -> list[str]:
        T_tcp = self.robot.fk_tcp(self.joints, tool_i)
        picked = self.would_hold(tool_i, port, T_tcp)
        p = self.scene.slip_probability if self.scene is not None else 0.0
        lose = self._lose_next and bool(picked)  # an injected drop (lose_held)
        if lose:
            self._lose_next = False
        for oid in picked:
            o = self.objects[oid]
            o.attached = Attachment(tool_i, port, inverse(T_tcp) @ o.T)
            if lose:
                o.meta["slip_at"] = 0.5
            elif p > 0 and self.rng.random() < p:  # it will slip during the next motion
                o.meta["slip_at"] = float(self.rng.uniform(0.2, 0.8))
        return picked

    def slips(self) -> list[tuple[str, float]]:
        """Held objects that will slip off during the next motion, with the fraction of that
        motion at which they do (:attr:`app.sim.scene.Scene.slip_probability`)."""
        return sorted((o.id, o.meta["slip_at"]) for o in self.objects.values()
                      if o.attached is not None and "slip_at" in o.meta)

    def slip(self, oid: str) -> None:
        """``oid`` slips off its tool where it is now and falls onto what is under it."""
        o = self.objects[oid]
        o.meta.pop("slip_at", None)
        if o.attached is None:
            return
        T = self.object_pose(o)
        o.attached = None
        o.T = self._settle(o, T)
        log.info("%s slipped off the tool", oid)

    def lose_held(self) -> None:
        """A fault injected on purpose: what the tools hold slips off during the next motion;
        when they hold nothing, what they grip next does."""
        held = [o for o in self.objects.values() if o.attached is not None]
        for o in held:
            o.meta["slip_at"] = 0.5
        self._lose_next = not held

    def moved(self) -> None:
        """A motion ended: parts gripped before it no longer slip (only the first motion)."""
        for o in self.objects.values():
            o.meta.pop("slip_at", None)

    def _suction_holds(self, tool: SuctionTool, port: int, T_tcp: np.ndarray, o: SimObject) -> bool:
        zones = [(z.offset, z.size, 0.5) for z in tool.zones if z.output == port]
        if not tool.zones:
            zones = [((0.0, 0.0), tool.size, 1.0)]
        T_o_tcp = inverse(o.T) @ T_tcp
        d = T_o_tcp[:3, 2]
        shape = o.type.shape
        if isinstance(shape, BoxShape):
            faces = [(ax, sg) for ax in range(3) for sg in (1, -1)]
        else:
            faces = [(2, 1), (2, -1)]
        u = np.linspace(-0.5, 0.5, 11)
        gu, gv = (a.ravel() for a in np.meshgrid(u, u))
        for (ox, oy), (sx, sy), need in zones:
            centre = (T_o_tcp @ np.array([ox, oy, 0, 1.0]))[:3]
            for ax, sg in faces:
                n = np.zeros(3)
                n[ax] = sg
                dn = float(n @ d)
                if dn > -math.cos(SUCTION_TILT):
                    continue
                h = shape.half_extents[ax] if isinstance(shape, BoxShape) else shape.length / 2
                s = float(centre @ n) - h
                if not (SUCTION_DISTANCE[0] <= s <= SUCTION_DISTANCE[1]):
                    continue
                # sample points of the cup / zone in the object frame, projected along
                # the TCP z onto the face plane
                pts = np.stack([ox + sx * gu, oy + sy * gv, np.zeros_like(gu), np.ones_like(gu)])
                pts = (T_o_tcp @ pts)[:3].T
                p = pts + ((h - pts @ n) / dn)[:, None] * d
                if isinstance(shape, BoxShape):
                    others = [k for k in range(3) if k != ax]
                    ok = np.all(np.abs(p[:, others]) <= np.asarray(shape.half_extents)[others] + 0.002, axis=1)
                else:
                    ok = np.hypot(p[:, 0], p[:, 1]) <= shape.radius + 0.002
                if ok.mean() >= need - 1e-9:
                    return True
        return False

    def _jaw_holds(self, tool: ParallelJawTool, T_tcp: np.ndarray, o: SimObject) -> bool:
        T_o_tcp = inverse(o.T) @ T_tcp
        p = (T_o_tcp @ np.array([0, 0, tool.finger_depth / 2, 1.0]))[:3]
        shape = o.type.shape
        tol = JAW_TOLERANCE
        if isinstance(shape, BoxShape):
            inside = all(abs(p[k]) <= shape.half_extents[k] + tol for k in range(3))
            u = np.abs(T_o_tcp[:3, 1])
            width = 2 * float(u @ np.asarray(shape.half_extents))
        else:
            inside = math.hypot(p[0], p[1]) <= shape.radius + tol and abs(p[2]) <= shape.length / 2 + tol
            a = T_o_tcp[2, 1]  # TCP y along the cylinder axis
            width = 2 * (shape.radius * math.sqrt(max(0.0, 1 - a * a)) + shape.length / 2 * abs(a))
        return inside and tool.min_opening - tol <= width <= tool.max_opening + tol

    def put(self, otype: ObjectType, T: np.ndarray) -> np.ndarray:
        """Let go of a new object of ``otype`` at world pose ``T``: it comes to rest as a
        released object does (on the surface beneath, :meth:`_settle`) and stays in the
        world; returns its resting pose (4x4)."""
        obj = self._add(otype, T)
        obj.placed = True
        obj.T = self._settle(obj, np.asarray(T, dtype=float))
        return obj.T

    def _release(self, port: int) -> list[str]:
        out = []
        for oid in self.attached_to(port):
            o = self.objects[oid]
            T = self.object_pose(o)
            o.attached = None
            o.placed = True
            o.T = self._settle(o, T)
            out.append(oid)
        return out

    def _settle(self, o: SimObject, T: np.ndarray) -> np.ndarray:
        """Where ``o`` released at ``T`` comes to rest: nearest-to-flat, on the surface beneath."""
        R = T[:3, :3]
        k = int(np.argmax(np.abs(R[2, :])))  # object axis closest to vertical
        up = np.zeros(3)
        up[k] = 1.0
        target = np.array([0, 0, 1.0]) * np.sign(R[2, k])
        v = R @ up
        axis = np.cross(v, target)
        s, c = np.linalg.norm(axis), float(v @ target)
        if s > 1e-9:
            axis = axis / s
            ang = math.atan2(s, c)
            K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
            Rc = np.eye(3) + math.sin(ang) * K + (1 - math.cos(ang)) * K @ K
            R = Rc @ R
        Tn = np.eye(4)
        Tn[:3, :3] = R
        Tn[:3, 3] = T[:3, 3]
        e = half_extents_world(o.type.shape, R)
        bottom = T[2, 3] - e[2]
        for _ in range(4):  # tipped off an edge: it comes to rest on what is below
            z = self._support_height(o.type.shape, Tn, below=bottom + 0.02, skip={o.id})
            Tn[2, 3] = z + e[2] + CLEARANCE
            shift = self._tip_off(o.type.shape, Tn, z, skip={o.id})
            if shift is None:
                break
            Tn[:2, 3] += shift
            bottom = z - 0.02  # it falls past the surface it slid off
        return Tn

    def _supports(self, shape, T: np.ndarray, z: float, skip: set[str]) -> list:
        """Bounding boxes of the surfaces at height ``z`` under ``shape`` at ``T`` (its contacts)."""
        fp = _aabb(shape, T)
        boxes = [bb for *_, bb in self._statics]
        boxes += [_aabb(b.type.shape, b.T) for b in self.free_objects() if b.id not in skip]
        return [bb for bb in boxes if abs(bb[1][2] - z) < 1e-3 and _xy_overlap(fp, bb, 1e-4) > 0]

    def _tip_off(self, shape, T: np.ndarray, z: float, skip: set[str]) -> np.ndarray | None:
        """The x-y slide that takes ``shape`` resting at ``T`` off its supports when its centre
        is not over them, else None.

        The supported region is the bounding rectangle of the contact patches (a footprint
        bridging two supports stands). An object whose centre is outside it tips over the
        edge nearest its centre; it is moved just clear of those supports, to fall further.
        """
        supports = self._supports(shape, T, z, skip)
        if not supports or z <= self.ground + 1e-9:
            return None
        fp_lo, fp_hi = _aabb(shape, T)
        lo = np.min([np.maximum(fp_lo[:2], bb[0][:2]) for bb in supports], axis=0)
        hi = np.max([np.minimum(fp_hi[:2], bb[1][:2]) for bb in supports], axis=0)
        c = T[:2, 3]
        out = np.maximum(lo - c, 0.0) + np.minimum(hi - c, 0.0)  # centre → region, per axis
        if not np.any(np.abs(out) > 1e-9):
            return None
        k = int(np.argmax(np.abs(out)))  # the axis it tips across
        direction = -np.sign(out[k])
        if direction > 0:
            d = max(bb[1][k] for bb in supports) - fp_lo[k]
        else:
            d = fp_hi[k] - min(bb[0][k] for bb in supports)
        shift = np.zeros(2)
        shift[k] = direction * (d + CLEARANCE)
        return shift

    # ------------------------------------------------------------------ perception

    def _sight_points(self, o: SimObject, eye: np.ndarray) -> list[np.ndarray]:
        """Points of ``o``'s face that turns most towards ``eye``: its centre and four points
        halfway to its corners (a cylinder counts as its bounding box)."""
        shape = o.type.shape
        he = np.asarray(shape.half_extents if isinstance(shape, BoxShape)
                        else (shape.radius, shape.radius, shape.length / 2), dtype=float)
        R, c = o.T[:3, :3], o.T[:3, 3]
        d = R.T @ (eye - c)  # the eye in the object's frame
        k = int(np.argmax(np.abs(d) / np.maximum(he, 1e-9)))
        centre = np.zeros(3)
        centre[k] = math.copysign(he[k], d[k])
        u, v = [i for i in range(3) if i != k]
        pts = [centre]
        for su, sv in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
            q = centre.copy()
            q[u] += 0.5 * su * he[u]
            q[v] += 0.5 * sv * he[v]
            pts.append(q)
        return [R @ q + c for q in pts]

    def _occluders(self) -> list[tuple[str, Any, Any, np.ndarray, np.ndarray]]:
        """Every object as an occluder: id, coal shape, coal transform, bounding box."""
        out = []
        for b in self.objects.values():
            T = self.object_pose(b)
            out.append((b.id, _coal_shape(b.type.shape), _coal_tf(T), *_aabb(b.type.shape, T)))
        return out

    def visible(self, o: SimObject, occluders: list | None = None) -> bool:
        """Whether the camera sees a point of ``o`` past every other object (coal segment
        tests); ``occluders``: :meth:`_occluders`, when several objects are tested at once."""
        eye = self.cell.camera.pose.matrix()[:3, 3]
        others = [x for x in (occluders if occluders is not None else self._occluders())
                  if x[0] != o.id]
        req = coal.CollisionRequest()
        for p in self._sight_points(o, eye):
            ray = eye - p
            start = p + ray / float(np.linalg.norm(ray)) * SIGHT_START  # off its own surface
            lo, hi = np.minimum(start, eye), np.maximum(start, eye)
            seg = seg_tf = None
            for _, shape, tf, blo, bhi in others:
                if np.any(bhi < lo) or np.any(blo > hi):
                    continue  # its bounding box is off the line of sight
                if seg is None:
                    seg = coal.Capsule(SIGHT_RADIUS, float(np.linalg.norm(eye - start)))
                    seg_tf = _coal_tf(_segment_frame(start, eye))
                if coal.collide(seg, seg_tf, shape, tf, req, coal.CollisionResult()):
                    break
            else:
                return True
        return False

    def capture(self) -> PerceptionResult:
        """What the camera sees now: free objects whose centre is inside its view cone (and,
        with the scene's ``occlusion``, that other objects do not hide)."""
        cam = self.cell.camera
        Tci = inverse(cam.pose.matrix())
        occluders = self._occluders() if self.scene and self.scene.occlusion else None
        noise = self.scene.pose_noise if self.scene else None
        rng = np.random.default_rng([self.seed, self.captures])
        self.captures += 1
        out = []
        for o in self.free_objects():
            p = (Tci @ np.append(o.T[:3, 3], 1.0))[:3]
            if not (cam.range[0] <= p[2] <= cam.range[1]):
                continue
            if abs(math.atan2(p[0], p[2])) > cam.fov[0] / 2 or abs(math.atan2(p[1], p[2])) > cam.fov[1] / 2:
                continue
            if occluders is not None and not self.visible(o, occluders):
                continue
            T = o.T.copy()
            if noise and (noise.position > 0 or noise.angle > 0):
                T[:3, 3] += rng.normal(0.0, noise.position, 3)
                axis = rng.normal(size=3)
                axis /= np.linalg.norm(axis) or 1.0
                ang = float(rng.normal(0.0, noise.angle))
                K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
                T[:3, :3] = (np.eye(3) + math.sin(ang) * K + (1 - math.cos(ang)) * K @ K) @ T[:3, :3]
            t = o.type
            out.append(PerceivedObject(
                id=o.id, type=t.name, dimensions=t.dimensions(), shape=t.shape,
                pose=Pose.from_matrix(T), symmetry=t.symmetry, mass=t.mass,
                grasps=list(t.grasps), meta={"color": list(t.color)},
            ))
        return PerceptionResult(timestamp=now(), objects=out)

    # ------------------------------------------------------------------ snapshot

    def snapshot(self) -> dict:
        """The whole world as JSON-able data (objects with true poses, robot state)."""
        objs = []
        for oid, o in sorted(self.objects.items()):
            a = o.attached
            objs.append({
                "id": oid, "type": o.type.name, "pose": Pose.from_matrix(self.object_pose(o)).model_dump(mode="json"),
                "attached": None if a is None else {"tool": self.cell.tools[a.tool].name, "port": a.port},
                "placed": o.placed,
            })
        return {"joints": [float(v) for v in self.joints],
                "digital_outputs": {str(k): v for k, v in sorted(self.outputs.items())},
                "objects": objs}
