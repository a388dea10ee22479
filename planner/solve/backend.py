"""What the search needs from IK, collision checking and path planning.

:class:`MotionBackend` is that interface; :class:`RealBackend` implements it over
:mod:`planner.ik`, :mod:`planner.collision`, :mod:`planner.motion` and
:mod:`planner.timing`. Another backend (a scripted stand-in in the tests, another
IK or motion planner) is plugged in with ``Planner(robot, backend=...)``. Worlds
are opaque to the search: it only hands them back to the backend.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from planner.grasps import object_matrix
from planner.solve.state import PlanState

if TYPE_CHECKING:
    from planner.collision import Blocking


@runtime_checkable
class MotionBackend(Protocol):
    """The geometry layer of the search: IK, collision checks, motions, world edits."""

    @property
    def ik_depends_on_seed(self) -> bool:
        """Whether the IK solutions found (not only their order) depend on the seed."""
        ...

    def begin(self) -> None:
        """Called at the start of every solve (drops the per-solve caches)."""
        ...

    def prepare(self, state: PlanState) -> None:
        """One-time work for a state before the time budget starts (e.g. sphere fits)."""
        ...

    def default_cfg(self) -> Any:
        """The trajectory config of an action without one (the search reads a config's
        ``collision`` flag; everything else about it is the backend's)."""
        ...

    def cfg_kind(self, cfg: Any) -> str:
        """``"joint"``, ``"linear"`` or ``"planned"``."""
        ...

    def linear_cfg(self, cfg: Any) -> Any:
        """The config of a straight line at the same speed as ``cfg``."""
        ...

    def direct_cfg(self, cfg: Any) -> Any:
        """The config of the direct joint line tried before planning (same speed)."""
        ...

    def world_for(self, state: PlanState) -> Any:
        """Collision world of a plan state."""
        ...

    def active_tool(self, world: Any) -> int:
        """The tool mounted in ``world``."""
        ...

    def with_tool(self, world: Any, tool: int) -> Any:
        """A copy of ``world`` with tool ``tool`` mounted."""
        ...

    def without(self, world: Any, ids: Any) -> Any:
        """A copy of ``world`` without the objects ``ids``."""
        ...

    def attach(self, world: Any, picked: list[dict], tool: int, q: Any) -> tuple[Any, Any]:
        """Attach picked objects at ``q``: (world, contact world for the lift or None)."""
        ...

    def detach(self, world: Any, placed: list[dict], q: Any) -> tuple[Any, Any]:
        """Detach placed objects: (world, contact world for the retreat or None)."""
        ...

    def start_contact(self, world: Any, q: Any) -> Any:
        """World ignoring what touches at ``q`` (a plan starting in contact), or None."""
        ...

    def ik_batch(self, Ts: list[np.ndarray], tool: int, seed: Any, max_solutions: int
                 ) -> list[list[np.ndarray]]:
        """Ranked IK solutions (within limits) per TCP pose, at most ``max_solutions``."""
        ...

    def target_check(self, world: Any, q: Any, place_end: bool, exclude: Any = ()
                     ) -> tuple[bool, dict]:
        """Whether ``q`` is free, and (a place) the pairs to ignore at the motion's end."""
        ...

    def confirm_target(self, world: Any, q: Any, exclude: Any = ()) -> bool:
        """Whether a target :meth:`target_check` refused is free on the exact model."""
        ...

    def collision_kinds(self, world: Any, q: Any) -> set[str]:
        """What a collision at ``q`` involves: ``"held"`` and/or ``"world"``."""
        ...

    def blocking_names(self, world: Any, q: Any, exclude: Any = ()) -> list[str]:
        """Names of what ``q`` collides with, for the failure counts."""
        ...

    def blocking_pairs(self, world: Any, q: Any, exclude: Any = ()) -> list[Blocking]:
        """The colliding pairs at ``q`` (closest first), leaving out the objects ``exclude``:
        what a failure shows in 3D."""
        ...

    def motion(self, world: Any, q0: Any, goal: Any, cfg: Any, tool: int, *, seed: int,
               linear: bool, start_world: Any = None, end_remove: Any = (),
               end_ignore: Any = None, contact_distance: float = 0.1, end_world: Any = None
               ) -> MotionOutcome:
        """Plan and time-parameterise a motion to joints ``goal`` (a TCP pose when
        ``linear``), with contact windows at its start and end."""
        ...

    def check_path(self, world: Any, Q: Any, start_contact: Any, contact_distance: float,
                   tool: int) -> tuple[bool, Any, str | None]:
        """Check a given joint path: (ok, certificate, blocking name)."""
        ...


@dataclass
class MotionOutcome:
    """A planned and time-parameterised motion, or why there is none."""

    ok: bool
    trajectory: Any = None
    certificate: Any = None
    end: Any = None
    blocking: str | None = None
    """What blocked the path (an obstacle, object or body name), for the failure counts."""
    reason: str = ""
    stats: dict = field(default_factory=dict)
    """The motion planner's details (:attr:`planner.motion.MotionResult.stats`)."""
    pair: Blocking | None = None
    """The colliding pair that refused the motion, when a collision did."""


class RealBackend:
    """IK, collision and motion for the solver, from :mod:`planner.ik`,
    :mod:`planner.collision`, :mod:`planner.motion` and :mod:`planner.timing`.

    ``collision_model`` names the model used during search (``"spheres"``);
    ``certify_model`` the model of the certificates (``"spheres"`` by default,
    ``"mesh"`` for an independent check, much slower).
    """

    def __init__(self, robot, *, obstacles=None, margin: float = 0.005,
                 resolution: float = 0.02, certify_model: str = "spheres"):
        from planner.collision import CollisionWorld  # numba kernels: loaded on first use

        self.robot = robot
        self.margin = margin
        self.resolution = resolution
        self.certify_model = certify_model
        self._static = CollisionWorld(robot, obstacles=obstacles, margin=margin)
        self._fitted: set[str] = set()  # object shapes whose sphere fits the template keeps
        self._ignore_cache: dict[tuple, tuple] = {}  # worlds with extra ignores, per solve

    # -- lifecycle
    def begin(self) -> None:
        """Called at the start of every solve (drops the per-solve caches)."""
        self._ignore_cache = {}

    def prepare(self, state: PlanState) -> None:
        """Fit the sphere models of object shapes not seen before (kept for later solves)."""
        objs = [o for res in state.perception.values() for o in res.get("objects", [])]
        objs += list(state.picked) + list(state.placed)
        seen = self._fitted
        new = {}
        for o in objs:
            key = repr(sorted(o.get("shape", {}).items()))
            if key not in seen:
                new[key] = o
        if not new:
            return
        w = self._static.copy()
        for key, o in new.items():
            w.attach(dict(o, id=f"__fit_{len(seen)}"), 0, np.eye(4))
            seen.add(key)
        self._keep_spheres(w)

    def default_cfg(self):
        """The default trajectory config."""
        from planner.motion import TrajectoryConfig

        return TrajectoryConfig()

    @staticmethod
    def cfg_kind(cfg) -> str:
        """``"joint"``, ``"linear"`` or ``"planned"``."""
        return cfg.kind

    # -- worlds
    def world_for(self, state: PlanState):
        """Collision world of a plan state: static + perceived + placed + attached objects."""
        w = self._static.copy()
        objs = []
        for res in state.perception.values():
            objs += list(res.get("objects", []))
        objs += [o for o in state.placed]
        w.set_objects(objs)
        w.set_active_tool(state.active_tool)
        for o in state.picked:
            w.attach(o, int(o["tool"]), np.asarray(o["T_tcp_obj"], dtype=float))
        return w

    @staticmethod
    def active_tool(world) -> int:
        """The tool mounted in ``world``."""
        return world.active_tool

    def with_tool(self, world, tool: int):
        """A copy of ``world`` with tool ``tool`` mounted."""
        w = world.copy()
        w.set_active_tool(tool)
        return w

    def without(self, world, ids):
        """A copy of ``world`` without the objects ``ids``."""
        w = world.copy()
        for i in ids:
            if i in w.object_ids:
                w.remove_object(i)
        return w

    def attach(self, world, picked: list[dict], tool: int, q):
        """Attach picked objects; returns (world, contact world for the lift)."""
        w = world.copy()
        w.set_active_tool(tool)
        for o in picked:
            w.attach(o, tool, np.asarray(o["T_tcp_obj"], dtype=float))
        self._keep_spheres(w)
        touching = self._touching(w, q, {o["id"] for o in picked})
        if not touching:
            return w, None
        c = world.copy()
        c.set_active_tool(tool)
        for o in picked:
            c.attach(o, tool, np.asarray(o["T_tcp_obj"], dtype=float),
                     ignore=touching.get(o["id"], set()))
        return w, c

    def detach(self, world, placed: list[dict], q):
        """Detach placed objects at their poses; returns (world, contact world for the retreat)."""
        w = world.copy()
        for o in placed:
            w.detach(o["id"], object_matrix(o))
        if w.config_free(q):
            return w, None
        return w, self.without(w, [o["id"] for o in placed])

    def start_contact(self, world, q):
        """World ignoring what touches at ``q`` — held objects and their supports, the robot
        and objects — or None when ``q`` is free or collides with static geometry."""
        if world.config_free(q):
            return None
        held = set(world.attached_ids)
        objects = set(world.object_ids)
        is_robot = world.is_robot_body
        ignore: dict[str, set[str]] = {}
        remove: set[str] = set()
        for a, b in world.collisions(q):
            if a in held or b in held:
                o, other = (a, b) if a in held else (b, a)
                if is_robot(other):
                    return None
                ignore.setdefault(o, set()).add(other)
            elif a in objects or b in objects:
                remove.add(a if a in objects else b)
            else:
                return None
        w = self._with_ignore(world, ignore) if ignore else world
        return self.without(w, sorted(remove)) if remove else (w if ignore else None)

    def _keep_spheres(self, w) -> None:
        # the sphere fit of an attached shape is cached per world; keep it on the template
        # world so later solves (whose worlds are copies of it) do not fit it again
        self._static.add_sphere_fits(w.sphere_fits)

    def _touching(self, w, q, ids: set[str]) -> dict[str, set[str]]:
        out: dict[str, set[str]] = {}
        if w.config_free(q):
            return out
        for a, b in w.collisions(q):
            if a in ids and b not in ids:
                out.setdefault(a, set()).add(b)
            elif b in ids and a not in ids:
                out.setdefault(b, set()).add(a)
        return out

    # -- kinematics
    @property
    def ik_depends_on_seed(self) -> bool:
        """Whether the IK solutions found (not only their order) depend on the seed."""
        return self.robot.kind != "ur"

    def ik_batch(self, Ts: list[np.ndarray], tool: int, seed, max_solutions: int
                 ) -> list[list[np.ndarray]]:
        """Ranked IK solutions (within limits) per pose: at most ``max_solutions`` distinct
        ones each, as :func:`planner.ik.ik` gives them, in one compiled batch."""
        from planner.ik import ik, ik_batch

        if not len(Ts):
            return []
        if max_solutions > 8:  # more than a batch row holds
            return [ik(self.robot, T, tool, seed, max_solutions) for T in Ts]
        Q, V = ik_batch(self.robot, np.array(Ts, dtype=float), tool, seed, max_solutions)
        # drop repeated solutions (a branch found twice), keeping the ranked order
        with np.errstate(invalid="ignore"):
            D = np.abs(Q[:, :, None, :] - Q[:, None, :, :]).max(axis=3)
        same = (D <= 1e-6) & V[:, None, :] & np.tril(np.ones(V.shape[1:] * 2, dtype=bool), -1)
        keep = V & ~same.any(axis=2)
        return [list(q[k][:max_solutions]) for q, k in zip(Q, keep, strict=True)]

    # -- checks
    def target_check(self, world, q, place_end: bool, exclude=()) -> tuple[bool, dict]:
        """Whether ``q`` is free; for a place (``place_end``), the held objects may touch
        what they are put on: returns those partners, to ignore at the end of the motion.

        ``exclude``: objects left out of the check (those a pick touches), without
        building a world without them.
        """
        if world.config_free(q):
            return True, {}
        if not place_end and not exclude:
            return False, {}
        pairs = [p for p in world.collisions(q) if not (set(p) & set(exclude))]
        if not place_end:
            return not pairs, {}
        held = set(world.attached_ids)
        is_robot = world.is_robot_body
        ignore: dict[str, set[str]] = {}
        robot_hit = False
        for a, b in pairs:
            if (a in held) != (b in held) and not (is_robot(a) or is_robot(b)):
                o, other = (a, b) if a in held else (b, a)
                ignore.setdefault(o, set()).add(other)
                continue
            robot_hit = True
        if robot_hit:
            # the sphere model is conservative: the exact shapes (coal) decide whether the
            # tool really meets its neighbours when it puts a box down between them
            w = self._with_ignore(world, ignore) if ignore else world
            if w.mesh_model().in_collision(q):
                return False, {}
        return True, ignore

    def confirm_target(self, world, q, exclude=()) -> bool:
        """Whether a target the sphere model rejects (:meth:`target_check`) is free on the
        meshes where the spheres touch (:meth:`planner.collision.CollisionWorld.exact_free`)."""
        return world.exact_free(q, ignore=exclude)

    def collision_kinds(self, world, q) -> set[str]:
        """What a collision at ``q`` involves besides the robot and static geometry:
        ``"held"`` (a held object) and/or ``"world"`` (a perceived or placed object)."""
        held = set(world.attached_ids)
        objects = set(world.object_ids)
        out: set[str] = set()
        for a, b in world.collisions(q):
            if a in held or b in held:
                out.add("held")
            if a in objects or b in objects:
                out.add("world")
        return out

    def blocking_names(self, world, q, exclude=()) -> list[str]:
        """Names of what a configuration collides with (obstacles, objects, or ``self``),
        leaving out the objects ``exclude``."""
        return sorted(set(_obstacles_at(world, q)) - set(exclude)) or ["unknown"]

    def blocking_pairs(self, world, q, exclude=()) -> list[Blocking]:
        """The colliding pairs at ``q`` (closest first), leaving out the objects ``exclude``."""
        return [b for b in world.blocking(q) if b.body not in exclude and b.other not in exclude]

    def linear_cfg(self, cfg):
        """The config of a straight line at the same speed (approach of a pick)."""
        return cfg.model_copy(update={"kind": "linear"})

    def direct_cfg(self, cfg):
        """The config of the direct joint line tried before planning (same speed)."""
        return cfg.model_copy(update={"kind": "joint"})

    def _with_ignore(self, world, ignore: dict):
        key = (id(world), tuple(sorted((k, tuple(sorted(v))) for k, v in ignore.items())))
        hit = self._ignore_cache.get(key)
        if hit is not None and hit[0] is world:
            return hit[1]
        w = world.with_ignore(ignore)
        self._ignore_cache[key] = (world, w)
        return w

    def motion(self, world, q0, goal, cfg, tool: int, *, seed: int, linear: bool,
               start_world=None, end_remove=(), end_ignore=None, contact_distance: float = 0.1,
               end_world=None) -> MotionOutcome:
        """Plan and time-parameterise a motion from ``q0`` to ``goal`` (joints, or a TCP pose
        when ``linear``) in ``world``, with contact windows.

        ``start_world`` (touching pairs ignored) applies over the first
        ``contact_distance`` of TCP travel; over the last, the objects ``end_remove``
        are left out and the held objects may touch the names in ``end_ignore``.
        The rest of the path is checked in ``world``.
        """
        from planner import motion as mo

        plan_world = start_world if start_world is not None else world
        if end_remove:
            # ``end_world`` is ``world`` without ``end_remove`` when the caller has it
            plan_world = (end_world if end_world is not None and start_world is None
                          else self.without(plan_world, end_remove))
        if end_ignore:
            plan_world = self._with_ignore(plan_world, end_ignore)
        if linear:
            res = mo.plan_linear(plan_world, self.robot, np.asarray(q0), goal, cfg, tool=tool,
                                 resolution=self.resolution)
        else:
            res = mo.plan_motion(plan_world, self.robot, np.asarray(q0), np.asarray(goal), cfg,
                                 tool=tool, seed=seed, resolution=self.resolution)
        if not res.ok:
            hit = res.blocking
            return MotionOutcome(False, reason=res.reason or "",
                                 blocking=hit.other if hit is not None else None, pair=hit)
        path = np.asarray(res.path, dtype=float)
        if plan_world is not world and cfg.collision:
            ok, blocking = self._outside_windows_free(
                world, path, tool, start_world is not None, bool(end_remove or end_ignore),
                # a window must outlast the held objects' spheres sticking out past the
                # objects (several cm for a large box), twice over along a slanted path
                max(contact_distance, 2 * world.held_reach()))
            if not ok:
                return MotionOutcome(False, reason="outside_window", blocking=blocking)
        return MotionOutcome(True, res.trajectory, res.certificate, path[-1],
                             stats=dict(res.stats))

    def _outside_windows_free(self, world, path, tool, start: bool, end: bool, d: float):
        """Whether ``path`` is free in ``world`` once out of its start/end contacts.

        The contact at the start may last until the first free configuration, the one
        at the end from the last free one, each over at most ``d`` of TCP travel. The
        sphere model answers first; only where it would refuse the path do the exact
        shapes (coal) decide, so that boxes can be packed side by side.
        """
        from planner.collision import densify

        Q, _ = densify(np.asarray(path, dtype=float), self.resolution)
        if world.path_free(Q, self.resolution):
            return True, None
        data = self.robot.model.createData()
        exact = None

        def exact_free(q) -> bool:
            nonlocal exact
            if world.config_free(q):
                return True
            if exact is None:
                exact = world.mesh_model()
            return not exact.in_collision(q)

        def travel(i: int, j: int) -> float:
            return float(np.linalg.norm(self.robot.fk_tcp(Q[i], tool, data)[:3, 3]
                                        - self.robot.fk_tcp(Q[j], tool, data)[:3, 3]))

        def check(free_at) -> tuple[bool, np.ndarray | None]:
            lo, hi = 0, len(Q)
            if start:
                while lo < hi and not free_at(Q[lo]):
                    lo += 1
                if lo > 0 and (lo == len(Q) or travel(0, lo - 1) > d):
                    return False, Q[lo - 1]
            if end:
                while hi > lo and not free_at(Q[hi - 1]):
                    hi -= 1
                if hi < len(Q) and (hi == 0 or travel(len(Q) - 1, hi) > d):
                    return False, Q[hi]
            if hi - lo < 1 or world.path_free(Q[lo:hi], self.resolution):
                return True, None
            for q in Q[lo:hi]:
                if not free_at(q):
                    return False, q
            return True, None

        ok, q_bad = check(world.config_free)
        if not ok:
            ok, q_bad = check(exact_free)
        if ok:
            return True, None
        return False, self._first_name(world, q_bad)

    @staticmethod
    def _first_name(world, q) -> str | None:
        names = _obstacles_at(world, q)
        return names[0] if names else None

    def check_path(self, world, Q, start_contact, contact_distance: float, tool: int):
        """Check a given joint path; returns (ok, certificate, blocking name)."""
        w = start_contact or world
        if not w.path_free(np.asarray(Q), self.resolution):
            return False, None, None
        if start_contact is not None:
            ok, blocking = self._outside_windows_free(world, np.asarray(Q), tool, True, False,
                                                      contact_distance)
            if not ok:
                return False, None, blocking
        Q = np.asarray(Q)
        sub = np.vstack([Q[:: max(1, len(Q) // 50)], Q[-1:]])
        cert = w.certify(sub, self.resolution, model=self.certify_model)
        return cert.ok, cert, None


def _obstacles_at(world, q) -> list[str]:
    """The obstacle side of every pair colliding at ``q``, closest first."""
    return [world.obstacle_of(b) for b in world.blocking(q)]
