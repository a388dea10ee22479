"""Motions between configurations: joint lines, Cartesian lines and planned paths.

* ``joint``: the straight line in joint space, collision-checked at ``resolution``.
* ``linear``: the TCP moves on a straight line (position) with a slerp of its
  orientation; IK along the line stays on one branch; jumps, joint-limit
  crossings and singular configurations (manipulability below a threshold)
  are refused with a reason.
* ``planned``: the direct joint line if it is free (one batched check), otherwise
  OMPL RRTConnect within ``max_planning_s`` (one motion-validator call per edge),
  followed by *bounded* shortcutting (a greedy pass, then a few rounds of random
  shortcuts, stopping at the first round without gain). The sphere model is
  conservative and can close gaps the meshes leave open: an endpoint it calls
  colliding, or a search that finds nothing within half the budget, switches to a
  check that asks the meshes (coal, with the world's margin) wherever the spheres
  touch (certificate model ``"spheres+mesh"``).

Every planned search is seeded by its ``seed`` alone (see :class:`_OMPL`): the same problem
and seed give the same search, whatever the process planned before. Shortcutting is seeded
per call too. What is left to the clock is the budget: a search cut short by
``max_planning_s`` on a slower (or busier) machine may end differently.

Every result is time-parameterised against the robot's limits scaled by
``speed`` / ``acceleration`` (:mod:`planner.timing`). Failures are data: a
:class:`MotionResult` with ``ok=False`` and a ``reason`` naming what stopped it.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np
import pinocchio as pin
from pydantic import BaseModel, ConfigDict, Field

if TYPE_CHECKING:
    from planner.collision import Blocking

from planner.ik import TWO_PI, ik_numeric, ur_ik_dh_batch, ur_params
from planner.timing import (
    Trajectory,
    check_limits,
    time_parameterize,
    time_parameterize_smooth,
)

__all__ = [
    "MotionResult",
    "Trajectory",
    "TrajectoryConfig",
    "check_limits",
    "path_length",
    "plan_linear",
    "plan_motion",
    "shortcut",
]

RESOLUTION = 0.02
"""Default collision-check resolution of motions: largest joint step between checks, rad."""

LINEAR_STEP = 0.002
"""Largest TCP step between IK samples of a Cartesian line, metres."""

LINEAR_ROT_STEP = 0.01
"""Largest TCP rotation between IK samples of a Cartesian line, radians."""

JUMP_TOL = 0.1
"""A Cartesian line is refused when a joint moves more than this between samples, rad."""

BOX_MARGIN = 1.5
"""``planned`` searches first within start/goal's joint box widened by this, radians."""

BOX_SHARE = 0.2
"""Share of ``max_planning_s`` after which the search in that box gives way to the full limits."""

SPHERE_SHARE = 0.5
"""Share of ``max_planning_s`` after which the search on the sphere model alone gives way to
one that asks the meshes where the spheres touch (the conservative spheres can close gaps)."""

SHORTCUT_ROUNDS = 3
"""Rounds of random shortcutting after RRTConnect (the bound on its work)."""

SHORTCUT_CANDIDATES = 8
"""Random shortcut candidates drawn per round."""

SHORTCUT_PATIENCE = 1
"""Shortcutting stops after this many rounds in a row without a shorter path."""

RRT_RANGE = 1.5
"""RRTConnect's extension length, radians (0: OMPL's default, a fifth of the space's extent).
Shorter than OMPL's default for the ±2π UR joints: long extensions mostly collide."""

MANIPULABILITY_MIN = 1e-3
"""A Cartesian line is refused where the manipulability √det(J Jᵀ) drops below this."""


class TrajectoryConfig(BaseModel):
    """How a motion node moves: path kind, speed and checks."""

    model_config = ConfigDict(extra="forbid")

    kind: Literal["joint", "linear", "planned"] = Field(
        "joint",
        description="`joint`: straight line in joint space; `linear`: straight TCP line; "
        "`planned`: collision-free path search (direct line first) with shortcutting.",
    )
    speed: float = Field(
        1.0, gt=0, le=1, description="Fraction of the robot's joint velocity limits, in (0, 1]."
    )
    acceleration: float = Field(
        1.0, gt=0, le=1,
        description="Fraction of the robot's joint acceleration limits, in (0, 1].",
    )
    max_planning_s: float = Field(
        1.0, gt=0, description="Time budget of a `planned` search, seconds."
    )
    collision: bool = Field(
        True, description="Check the motion for collisions (turn off only for tests or recovery)."
    )
    singularity_check: bool = Field(
        True, description="Refuse `linear` motions that pass near a singular configuration."
    )


@dataclass
class MotionResult:
    """Outcome of planning one motion."""

    ok: bool
    """Whether a motion was found."""
    path: np.ndarray | None
    """Joint waypoints (M, dof) of the geometric path; ``None`` on failure."""
    trajectory: Trajectory | None
    """The time-parameterised trajectory; ``None`` on failure."""
    reason: str | None
    """Why it failed, e.g. ``"joint line collides: wrist_3_link ↔ screen"``; ``None`` if ok."""
    planning_s: float
    """Wall time spent planning (path and timing), seconds."""
    certificate: object | None = None
    """The collision check the path passed (``planner.collision.Certificate``), or ``None``
    when collision checking was off. Built from the checks done while planning
    (sphere model, at the motion's resolution): ``min_clearance`` is the margin, a lower
    bound; ``world.certify`` measures the real clearance."""
    kind: str = "joint"
    """The trajectory kind that produced it."""
    stats: dict = field(default_factory=dict)
    """Details: ``method`` (``direct``/``rrtconnect``), ``model`` (``spheres`` or
    ``spheres+mesh``), path length before and after shortcutting, shortcut rounds and
    time, OMPL time, time parameterisation time…"""
    blocking: Blocking | None = None
    """The colliding pair that refused it (:class:`planner.collision.Blocking`), when a
    collision did; ``reason`` is made from it."""


def path_length(path: np.ndarray) -> float:
    """Joint-space length of a polyline (sum of Euclidean segment lengths), radians."""
    path = np.asarray(path, dtype=float)
    if len(path) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


# --------------------------------------------------------------------------- helpers


def _fail(reason: str, t0: float, kind: str, blocking: Blocking | None = None,
          **stats) -> MotionResult:
    return MotionResult(False, None, None, reason, time.perf_counter() - t0, None, kind, stats,
                        blocking)


def _limits_problem(robot, q, what: str) -> str | None:
    q = np.asarray(q, dtype=float)
    if q.shape != (robot.dof,) or not np.all(np.isfinite(q)):
        return f"{what}: expected {robot.dof} finite joint values, got shape {q.shape}"
    for i, name in enumerate(robot.joint_names):
        if q[i] < robot.lower[i] - 1e-9 or q[i] > robot.upper[i] + 1e-9:
            return (
                f"{what} outside the joint limits: {name} = {q[i]:.4f} not in "
                f"[{robot.lower[i]:.4f}, {robot.upper[i]:.4f}]"
            )
    return None


def _world_for_tool(world, tool: int):
    if world is not None and getattr(world, "active_tool", tool) != tool:
        world = world.copy()
        world.set_active_tool(tool)
    return world


def _pair_text(world, q) -> str:
    pairs = world.collisions(q)
    return " ↔ ".join(pairs[0]) if pairs else "(below the margin)"


def _densify(P: np.ndarray, resolution: float) -> np.ndarray:
    """Configurations along a polyline at most ``resolution`` apart per joint (ends included)."""
    out = [P[:1]]
    for a, b in zip(P[:-1], P[1:], strict=True):
        n = max(1, math.ceil(np.abs(b - a).max() / resolution - 1e-12))
        s = np.arange(1, n + 1)[:, None] / n
        out.append(a + s * (b - a))
    return np.concatenate(out)


def _first_collision(world, P: np.ndarray, resolution: float):
    """Where along a polyline the first collision is (fraction of the configurations
    checked), its text and the pair (:class:`planner.collision.Blocking` or None)."""
    Q = _densify(P, resolution)
    free = world.configs_free(Q)
    bad = np.nonzero(~free)[0]
    if not len(bad):
        return 1.0, "(none at this resolution)", None
    i = int(bad[0])
    pairs = world.blocking(Q[i])
    text = pairs[0].text() if pairs else "(below the margin)"
    return i / max(1, len(Q) - 1), text, pairs[0] if pairs else None


def _certificate(world, path: np.ndarray, resolution: float):
    from planner.collision import Certificate

    P = np.asarray(path, dtype=float)
    steps = np.ceil(np.abs(np.diff(P, axis=0)).max(axis=1) / resolution - 1e-12)
    n = 1 + int(np.maximum(steps, 1).sum()) if len(P) > 1 else 1
    return Certificate(
        ok=True, resolution=resolution, margin=world.margin, min_clearance=world.margin,
        model=_model_of(world), checked_configs=n, first_collision=None,
    )


def _scaled_limits(robot, cfg: TrajectoryConfig) -> tuple[np.ndarray, np.ndarray]:
    return robot.vmax * cfg.speed, robot.amax * cfg.acceleration


def _finish(world, robot, path, cfg, t0, kind, resolution, smooth=False, **stats) -> MotionResult:
    t_timing = time.perf_counter()
    vmax, amax = _scaled_limits(robot, cfg)
    if smooth:
        traj = time_parameterize_smooth(path, vmax, amax, joint_names=robot.joint_names)
    else:
        traj = time_parameterize(path, vmax, amax, joint_names=robot.joint_names)
    cert = _certificate(world, path, resolution) if cfg.collision and world is not None else None
    stats["timing_s"] = time.perf_counter() - t_timing
    return MotionResult(True, np.asarray(path), traj, None, time.perf_counter() - t0, cert, kind,
                        stats)


# --------------------------------------------------------------------------- joint & planned


def plan_motion(world, robot, q0, target: np.ndarray, cfg: TrajectoryConfig | None = None, *,
                tool: int = 0, seed: int = 0, resolution: float = RESOLUTION) -> MotionResult:
    """Plan a motion from joints ``q0`` to joints ``target`` of kind ``cfg.kind``.

    ``world`` is a ``planner.collision.CollisionWorld`` (its active tool is taken as
    ``tool``; the world passed in is not modified). ``seed`` seeds the planner.
    For ``kind="linear"`` the TCP moves on a straight line to the pose of ``target``,
    which must then be reached on the same IK branch.
    """
    cfg = cfg or TrajectoryConfig()
    t0 = time.perf_counter()
    kind = cfg.kind
    for q, what in ((q0, "start"), (target, "target")):
        problem = _limits_problem(robot, q, what)
        if problem:
            return _fail(problem, t0, kind)
    # within 1e-9 of the limits counts as within: clip so the planner's bounds hold exactly
    q0 = np.clip(np.asarray(q0, dtype=float), robot.lower, robot.upper)
    target = np.clip(np.asarray(target, dtype=float), robot.lower, robot.upper)
    if kind == "linear":
        res = plan_linear(world, robot, q0, robot.fk_tcp(target, tool), cfg, tool=tool,
                          resolution=resolution)
        if res.ok and np.abs(res.path[-1] - target).max() > 1e-6:
            return _fail("linear: the line reaches the target pose on another IK branch or "
                         "joint turn than the target joints", t0, kind)
        return res
    world = _world_for_tool(world, tool) if cfg.collision else None
    check = world
    if world is not None:
        for q, what in ((q0, "start"), (target, "target")):
            if world.config_free(q):
                continue
            # the sphere model is conservative: ask the meshes before refusing
            if not isinstance(check, _MeshFallback):
                check = _MeshFallback(world)
            if check.config_free(q):
                continue
            from planner.collision import Blocking

            pairs = world.mesh_model().colliding_pairs(q)
            if pairs:
                hit: Blocking | None = Blocking(*pairs[0])
                pair = Blocking(*pairs[0]).text()
            else:
                spheres = world.blocking(q)
                hit = spheres[0] if spheres else None
                pair = f"closer than the margin (spheres: {_pair_text(world, q)})"
            return _fail(f"{what} in collision (meshes, margin {check.margin:g} m): {pair}",
                         t0, kind, blocking=hit)
    direct = np.stack([q0, target])
    if world is None or check.path_free(direct, resolution):
        return _finish(check, robot, direct, cfg, t0, kind, resolution, method="direct",
                       length_before=path_length(direct), length_after=path_length(direct),
                       model=_model_of(check) if check is not None else None)
    if kind == "joint":
        if not isinstance(check, _MeshFallback):  # confirm the spheres' contacts on the meshes
            check = _MeshFallback(world)
            if check.path_free(direct, resolution):
                return _finish(check, robot, direct, cfg, t0, kind, resolution, method="direct",
                               length_before=path_length(direct),
                               length_after=path_length(direct), model=_model_of(check))
        frac, pair, hit = _first_collision(world, direct, resolution)
        return _fail(f"joint line collides: {pair} at {frac:.0%} of the line", t0, kind,
                     blocking=hit)
    # planned: first in a box around start and goal (short detours, a smaller space for
    # the ±2π joints), then within the full joint limits; on the sphere model, then (when it
    # finds nothing: it closes gaps the meshes leave open) with the meshes where spheres touch
    lo = np.maximum(robot.lower, np.minimum(q0, target) - BOX_MARGIN)
    hi = np.minimum(robot.upper, np.maximum(q0, target) + BOX_MARGIN)
    stages = [(BOX_SHARE, lo, hi), (SPHERE_SHARE, robot.lower, robot.upper), (1.0, None, None)]
    if isinstance(check, _MeshFallback):  # an endpoint needs the meshes: every stage uses them
        stages = [(BOX_SHARE, lo, hi), (1.0, robot.lower, robot.upper)]
    ends = (q0, target)
    escaped = False
    if isinstance(check, _MeshFallback):
        # an endpoint only the spheres reject: step out to a configuration they call free
        # on a line the meshes call free, and search between those on the spheres alone
        rng = np.random.default_rng(seed)
        e0 = _escape(world, check, q0, robot, rng, resolution)
        e1 = _escape(world, check, target, robot, rng, resolution) if e0 is not None else None
        if e1 is not None:
            ends, escaped = (e0, e1), True
            stages = [(BOX_SHARE, lo, hi), (SPHERE_SHARE, robot.lower, robot.upper),
                      (1.0, None, None)]
            fallback, check = check, world
    raw, ompl_s = None, 0.0
    for share, a, b in stages:
        if a is None:
            check = _MeshFallback(world)
            a, b = robot.lower, robot.upper
        budget = share * cfg.max_planning_s - (time.perf_counter() - t0)
        raw, spent = _rrtconnect(check, robot, ends[0], ends[1], budget, resolution, seed, a, b)
        ompl_s += spent
        if raw is not None:
            break
    model = _model_of(fallback if escaped else check)
    if raw is None:
        return _fail(
            f"planned: no collision-free path found within {cfg.max_planning_s:g} s "
            f"(RRTConnect; sphere model, then meshes where the spheres touch)", t0, kind,
            method="rrtconnect", ompl_s=ompl_s,
        )
    before = path_length(raw)
    t_sc = time.perf_counter()
    remaining = cfg.max_planning_s - (t_sc - t0)
    path, iters = shortcut(check, raw, resolution, seed=seed, rounds=SHORTCUT_ROUNDS,
                           candidates=SHORTCUT_CANDIDATES,
                           max_s=max(0.0, min(0.05, 0.25 * remaining)))
    shortcut_s = time.perf_counter() - t_sc
    if escaped:  # the escape lines, checked with the meshes where the spheres touch
        path = _merge_close(np.concatenate([q0[None], path, target[None]]))
        raw = np.concatenate([q0[None], raw, target[None]])
        before = path_length(raw)
        check = fallback
    # No final re-check needed: every segment of the result is a checked segment (an
    # RRTConnect edge or an accepted shortcut) or a piece of one ending at a checked
    # configuration, so consecutive checked configurations stay within `resolution`.
    return _finish(check, robot, path, cfg, t0, kind, resolution, method="rrtconnect",
                   ompl_s=ompl_s, length_before=before, length_after=path_length(path),
                   waypoints_before=len(raw), shortcut_iterations=iters, shortcut_s=shortcut_s,
                   model=model)


ESCAPE_RADII = (0.05, 0.1, 0.2, 0.35)
"""Joint-space radii (rad) searched, in turn, for a configuration next to an endpoint that
the sphere model calls free (the endpoint itself being free only on the meshes)."""

ESCAPE_SAMPLES = 24
"""Random configurations drawn per escape radius."""


def _escape(world, fallback, q, robot, rng, resolution: float):
    """``q`` itself when the sphere model calls it free; else the nearest of a few random
    configurations around it that the sphere model calls free and that the joint line from
    ``q`` reaches free of mesh contact (``fallback``); ``None`` when none is found."""
    if world.config_free(q):
        return q
    for r in ESCAPE_RADII:
        C = np.clip(q + rng.uniform(-r, r, (ESCAPE_SAMPLES, q.size)), robot.lower, robot.upper)
        C = C[world.configs_free(C)]
        for c in C[np.argsort(np.abs(C - q).max(axis=1))]:
            if fallback.path_free(np.stack([q, c]), resolution):
                return c
    return None


def _model_of(check) -> str:
    """The collision model a check used: ``"spheres+mesh"`` or ``"spheres"``."""
    return _MeshFallback.model if isinstance(check, _MeshFallback) else "spheres"


class _MeshFallback:
    """Validity on the sphere model, and on the meshes where the spheres touch.

    A configuration is free when the (conservative) sphere model says so, or else when
    none of the pairs the spheres find in contact is closer than the world's margin on
    the meshes (:meth:`planner.collision.CollisionWorld.exact_free`). Paths are checked
    at the resolution asked for: one batched sphere check, then the meshes for the
    configurations the spheres reject.
    """

    model = "spheres+mesh"

    def __init__(self, world):
        if isinstance(world, _MeshFallback):
            world = world.world
        self.world = world
        self.margin = world.margin
        self.mesh_checks = 0

    def mesh_free(self, q) -> bool:
        """Whether the sphere model's contacts at ``q`` are all farther than the margin on
        the meshes."""
        self.mesh_checks += 1
        return self.world.exact_free(q)

    def config_free(self, q) -> bool:
        """Sphere model first, the meshes when it reports a collision."""
        return self.world.config_free(q) or self.mesh_free(q)

    def configs_free(self, Q) -> np.ndarray:
        """Batched :meth:`config_free`."""
        free = self.world.configs_free(Q)
        for i in np.nonzero(~free)[0]:
            free[i] = self.mesh_free(Q[i])
        return free

    def path_free(self, path, resolution: float = RESOLUTION) -> bool:
        """Whether a polyline is free at ``resolution`` (configurations as :func:`_densify`)."""
        P = np.asarray(path, dtype=float)
        Q = _densify(P, resolution) if len(P) > 1 else P
        for i in np.nonzero(~self.world.configs_free(Q))[0]:
            if not self.mesh_free(Q[i]):
                return False
        return True

    def segment_free(self, q0, q1, resolution: float = RESOLUTION) -> bool:
        """Whether the joint line q0 → q1 is free at ``resolution``."""
        return self.path_free(np.stack([q0, q1]), resolution)


class _OMPL:
    """OMPL's random numbers, seeded per search.

    The 2.x bindings offer no per-planner random source (RRTConnect draws from a state
    sampler the state space allocates, and a Python sampler cannot be installed there).
    But every OMPL random generator takes its seed, when it is created, from one
    process-global seed generator, and ``RNG.setSeed`` re-seeds that generator even after
    the first use (OMPL then logs an error that sampling will not be deterministic,
    which holds only for generators already made). So each search seeds it with its own
    ``seed`` and then creates every OMPL object it uses (space, sampler, planner): the
    same seed gives the same generators, whatever the process ran before. ``lock`` makes
    the seeding and the search one step when several threads of a process plan.
    """

    validator = None
    lock = threading.Lock()


def _motion_validator_class():
    """An OMPL ``MotionValidator`` checking a whole edge with one batched ``path_free``
    (defined once: creating a bound subclass costs more than a search's setup)."""
    if _OMPL.validator is None:
        from ompl import base as ob

        class SegmentValidator(ob.MotionValidator):
            path_free = None
            joints = range(0)
            resolution = RESOLUTION

            def checkMotion(self, s1, s2) -> bool:  # noqa: N802 (OMPL's name)
                # indexing joint by joint: a slice of an OMPL state is several times slower
                r = self.joints
                return bool(self.path_free(np.array([[s1[i] for i in r], [s2[i] for i in r]]),
                                           self.resolution))

        _OMPL.validator = SegmentValidator
    return _OMPL.validator


def _rrtconnect(check, robot, q0, q1, budget_s: float, resolution: float, seed: int, lo, hi):
    from ompl import util as ou

    t0 = time.perf_counter()
    if budget_s <= 0:
        return None, 0.0
    with _OMPL.lock:
        ou.setLogLevel(ou.LOG_NONE)  # the "already started" error of a re-seed: see _OMPL
        ou.RNG.setSeed((int(seed) & 0x7FFFFFFF) + 1)  # OMPL refuses seed 0
        ou.setLogLevel(ou.LOG_WARN)
        return _rrtconnect_seeded(check, robot, q0, q1, budget_s, resolution, lo, hi, t0)


def _rrtconnect_seeded(check, robot, q0, q1, budget_s: float, resolution: float, lo, hi,
                       t0: float):
    """The search of :func:`_rrtconnect`, once OMPL is seeded (every OMPL object made here)."""
    from ompl import base as ob
    from ompl import geometric as og

    dof = robot.dof
    space = ob.RealVectorStateSpace(dof)
    bounds = ob.RealVectorBounds(dof)
    for i in range(dof):
        bounds.setLow(i, float(lo[i]))
        bounds.setHigh(i, float(hi[i]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    config_free = check.config_free
    path_free = check.path_free

    joints = range(dof)

    def valid(state) -> bool:
        return bool(config_free(np.array([state[i] for i in joints])))

    ss.setStateValidityChecker(valid)
    si = ss.getSpaceInformation()

    mv = _motion_validator_class()(si)
    mv.path_free, mv.joints, mv.resolution = path_free, range(dof), resolution
    si.setMotionValidator(mv)
    start, goal = space.allocState(), space.allocState()
    for i in range(dof):
        start[i] = float(q0[i])
        goal[i] = float(q1[i])
    ss.setStartAndGoalStates(start, goal)
    planner = og.RRTConnect(si)
    if RRT_RANGE > 0:
        planner.setRange(RRT_RANGE)
    ss.setPlanner(planner)
    ss.setup()
    status = ss.solve(ob.timedPlannerTerminationCondition(float(budget_s)))
    ok = bool(status) and ss.haveExactSolutionPath()
    path = None
    if ok:
        p = ss.getSolutionPath()
        path = np.array([p.getState(i)[0:dof] for i in range(p.getStateCount())])
    return path, time.perf_counter() - t0


def shortcut(world, path: np.ndarray, resolution: float = RESOLUTION, *, seed: int = 0,
             rounds: int = SHORTCUT_ROUNDS, candidates: int = SHORTCUT_CANDIDATES,
             max_s: float = 0.05) -> tuple[np.ndarray, int]:
    """Shorten a collision-free polyline with bounded random shortcuts.

    First drops every waypoint whose neighbours see each other (greedy), then runs
    at most ``rounds`` rounds: each draws ``candidates`` random pairs of points on the
    path and applies the free shortcut with the largest gain (segments checked in
    order of gain, each check stopping at its first collision); it stops early after
    ``SHORTCUT_PATIENCE`` rounds in a row without a gain. ``max_s`` is a safety stop (the iteration bound
    decides in normal operation, so results do not depend on machine speed).
    Returns ``(path, rounds_run)``; the caller re-checks the result.
    """
    P = np.asarray(path, dtype=float)
    t_end = time.perf_counter() + max_s
    # greedy vertex reduction: from each kept point, jump to the farthest visible one
    out = [P[0]]
    i = 0
    while i < len(P) - 1:
        j = len(P) - 1
        while j > i + 1 and not world.segment_free(P[i], P[j], resolution):
            j -= 1
        out.append(P[j])
        i = j
    P = np.array(out)
    rng = np.random.default_rng(seed)
    done = idle = 0
    for _ in range(rounds):
        if len(P) < 3 or idle >= SHORTCUT_PATIENCE or time.perf_counter() > t_end:
            break
        done += 1
        idle += 1
        seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        total = cum[-1]
        s = np.sort(rng.uniform(0.0, total, (candidates, 2)), axis=1)
        ka = np.minimum(np.maximum(np.searchsorted(cum, s[:, 0], side="right") - 1, 0), len(seg) - 1)
        kb = np.minimum(np.maximum(np.searchsorted(cum, s[:, 1], side="right") - 1, 0), len(seg) - 1)
        keep = kb > ka
        if not np.any(keep):
            continue
        s, ka, kb = s[keep], ka[keep], kb[keep]
        fa = ((s[:, 0] - cum[ka]) / seg[ka])[:, None]
        fb = ((s[:, 1] - cum[kb]) / seg[kb])[:, None]
        qa = P[ka] + fa * (P[ka + 1] - P[ka])
        qb = P[kb] + fb * (P[kb + 1] - P[kb])
        gain = (s[:, 1] - s[:, 0]) - np.linalg.norm(qb - qa, axis=1)
        # best gain first; each check stops at its first collision
        for c in np.argsort(-gain):
            if not gain[c] > 1e-6:
                break
            if world.segment_free(qa[c], qb[c], resolution):
                P = np.concatenate([P[: ka[c] + 1], qa[c][None], qb[c][None], P[kb[c] + 1:]])
                idle = 0
                break
    return _merge_close(P), done


def _merge_close(P: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    keep = [P[0]]
    for p in P[1:]:
        if np.abs(p - keep[-1]).max() > tol:
            keep.append(p)
    if len(keep) == 1:
        keep.append(P[-1])
    return np.array(keep)


# --------------------------------------------------------------------------- Cartesian line


def _interpolate_poses(T0: np.ndarray, T1: np.ndarray, n: int) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n)
    p = T0[:3, 3] + s[:, None] * (T1[:3, 3] - T0[:3, 3])
    w = pin.log3(T0[:3, :3].T @ T1[:3, :3])
    out = np.tile(np.eye(4), (n, 1, 1))
    for k in range(n):
        out[k, :3, :3] = T0[:3, :3] @ pin.exp3(s[k] * w)
    out[:, :3, 3] = p
    return out


def _manipulability(robot, Q: np.ndarray) -> np.ndarray:
    m = robot.model
    data = m.createData()
    fid = robot._flange_id
    out = np.empty(len(Q))
    for k, q in enumerate(Q):
        J = pin.computeFrameJacobian(m, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        out[k] = math.sqrt(max(0.0, float(np.linalg.det(J @ J.T))))
    return out


def _line_ik_ur(robot, Ts_world_tcp: np.ndarray, tool: int, q0: np.ndarray):
    """IK along a line on q0's closed-form branch, unwrapped continuously from q0."""
    p = ur_params(robot)
    L = p.C_base_inv @ np.linalg.inv(robot.T_world_base)
    R = np.linalg.inv(robot.T_flange_tcp(tool)) @ p.C_flange_inv
    raw = p.joints(ur_ik_dh_batch(L @ Ts_world_tcp @ R, p))  # (n, 8, 6), branch-indexed
    first = raw[0]
    d = np.abs((first - q0 + math.pi) % TWO_PI - math.pi).max(axis=1)
    d = np.where(np.isnan(d), np.inf, d)
    b = int(np.argmin(d))
    if not d[b] < 1e-5:
        return None, "the start configuration does not match the closed-form IK"
    Q = raw[:, b, :]
    bad = np.nonzero(np.isnan(Q).any(axis=1))[0]
    if len(bad):
        return Q[: bad[0]], f"the line leaves the reachable workspace at {bad[0] / (len(Q) - 1):.0%}"
    Q = np.unwrap(np.concatenate([q0[None], Q[1:]]), axis=0)
    return Q, None


def _line_ik_numeric(robot, Ts_world_tcp: np.ndarray, tool: int, q0: np.ndarray):
    Tb = np.linalg.inv(robot.T_world_base) @ Ts_world_tcp @ np.linalg.inv(robot.T_flange_tcp(tool))
    Q = [q0]
    for k in range(1, len(Tb)):
        sols = ik_numeric(robot, Tb[k], Q[-1], 1, starts=1, iterations=50)
        if not sols:
            return np.array(Q), f"IK fails along the line at {k / (len(Tb) - 1):.0%}"
        Q.append(sols[0])
    return np.array(Q), None


def plan_linear(world, robot, q0, T_target_tcp: np.ndarray, cfg: TrajectoryConfig | None = None,
                *, tool: int = 0, resolution: float = RESOLUTION) -> MotionResult:
    """Move tool ``tool``'s TCP on a straight line from its pose at ``q0`` to ``T_target_tcp``.

    Position is interpolated linearly and orientation by slerp; IK follows the start
    configuration's branch. Refused (``ok=False`` with a reason) when the line leaves the
    workspace, a joint would jump or leave its limits, the arm passes near a singularity
    (``cfg.singularity_check``) or collides (``cfg.collision``).
    """
    cfg = cfg or TrajectoryConfig(kind="linear")
    t0 = time.perf_counter()
    kind = "linear"
    problem = _limits_problem(robot, q0, "start")
    if problem:
        return _fail(problem, t0, kind)
    q0 = np.asarray(q0, dtype=float)
    T1 = np.asarray(T_target_tcp, dtype=float)
    if T1.shape != (4, 4) or not np.all(np.isfinite(T1)):
        return _fail("linear: target pose must be a finite 4x4 transform", t0, kind)
    T0 = robot.fk_tcp(q0, tool)
    dist = float(np.linalg.norm(T1[:3, 3] - T0[:3, 3]))
    ang = float(np.linalg.norm(pin.log3(T0[:3, :3].T @ T1[:3, :3])))
    n = 1 + max(1, math.ceil(dist / LINEAR_STEP), math.ceil(ang / LINEAR_ROT_STEP))
    Ts = _interpolate_poses(T0, T1, n)
    if robot.kind == "ur":
        Q, why = _line_ik_ur(robot, Ts, tool, q0)
    else:
        Q, why = _line_ik_numeric(robot, Ts, tool, q0)
    if why:
        return _fail(f"linear: {why}", t0, kind)
    step = np.abs(np.diff(Q, axis=0))
    if len(step):
        k, j = np.unravel_index(int(np.argmax(step)), step.shape)
        if step[k, j] > JUMP_TOL:
            return _fail(
                f"linear: joint {robot.joint_names[j]} jumps {step[k, j]:.2f} rad at "
                f"{k / (len(Q) - 1):.0%} of the line (branch change or singularity)", t0, kind,
            )
    out = np.nonzero((Q < robot.lower - 1e-9) | (Q > robot.upper + 1e-9))
    if len(out[0]):
        k, j = out[0][0], out[1][0]
        return _fail(f"linear: joint {robot.joint_names[j]} leaves its limits at "
                     f"{k / (len(Q) - 1):.0%} of the line", t0, kind)
    if cfg.singularity_check:
        w = _manipulability(robot, Q)
        k = int(np.argmin(w))
        if w[k] < MANIPULABILITY_MIN:
            return _fail(
                f"linear: passes near a singularity (manipulability {w[k]:.1e} < "
                f"{MANIPULABILITY_MIN:.0e}) at {k / (len(Q) - 1):.0%} of the line", t0, kind,
            )
    world = _world_for_tool(world, tool) if cfg.collision else None
    check = world
    if world is not None and not world.path_free(Q, resolution):
        check = _MeshFallback(world)  # the sphere model is conservative: ask the meshes
        if not check.path_free(Q, resolution):
            frac, pair, hit = _first_collision(world, Q, resolution)
            return _fail(f"linear: line collides: {pair} at {frac:.0%} of the line", t0, kind,
                         blocking=hit)
    return _finish(check, robot, Q, cfg, t0, kind, resolution, smooth=True, method="linear",
                   samples=len(Q), length_before=path_length(Q), length_after=path_length(Q),
                   model=_model_of(check) if check is not None else None)

