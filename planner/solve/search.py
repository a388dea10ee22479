"""The search: depth-first over the actions, with conflict-directed backtracking.

See :mod:`planner.solve` for how it works; the expansion of each action kind is in
:mod:`planner.solve.expanders`, the failure explanation in :mod:`planner.solve.explain`.
"""

from __future__ import annotations

import time
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner import pallet as pallet_mod
from planner.actions import Action, ActionError, PlaceObject, Select, validate_skeleton
from planner.grasps import PerceptionError, parse_perception
from planner.solve.backend import MotionBackend, RealBackend
from planner.solve.expanders import STATE_COMPONENTS, expander_for
from planner.solve.explain import explain
from planner.solve.nodes import ActionLog, Alt, Branch, Node, Reached
from planner.solve.state import PlanResult, PlanState, StepPlan


@dataclass(frozen=True)
class SearchLimits:
    """Deterministic bounds of the search (the time budget is only a safety stop)."""

    branches_per_action: int = 16
    """Feasible branches one expansion of an action may offer before it gives up."""
    targets_per_action: int = 400
    """Alternatives (grasp candidates, slots × orientations…) evaluated per expansion."""
    ik_per_target: int = 8
    """IK solutions tried per target pose, nearest first."""
    total_branches: int = 2000
    """Branches over the whole search."""
    ik_chunk: int = 64
    """Alternatives solved per batched IK call."""
    planned_per_action: int = 6
    """Targets per expansion handed to the sampling-based planner (after direct lines)."""


class _Stop(Exception):
    def __init__(self, constraint: str):
        self.constraint = constraint


def _seed_of(*parts) -> int:
    return zlib.crc32(":".join(str(p) for p in parts).encode()) & 0x7FFFFFFF


class Planner:
    """Skeleton solver of one robot; owns its static collision world and caches.

    One per worker thread or process (not thread-safe). ``backend`` replaces
    the geometry layer (IK, collision, motion) — tests use scripted stand-ins;
    the default is :class:`RealBackend` over :mod:`planner.ik`,
    :mod:`planner.collision` and :mod:`planner.motion`. ``eager=True`` checks
    every alternative of an action (IK, collision at every IK solution) before
    planning any path, and plans ``planned`` motions without trying the direct
    line first — the plain way, for comparison in benchmarks; it finds the
    same plan as the default lazy search unless a ``planned`` motion needs the
    sampling-based planner.
    """

    def __init__(self, robot, *, seed: int = 0, backend=None, limits: SearchLimits | None = None,
                 eager: bool = False, contact_distance: float = 0.1):
        self.robot = robot
        self.seed = int(seed)
        self.limits = limits or SearchLimits()
        self.eager = bool(eager)
        self.contact_distance = float(contact_distance)
        self.backend: MotionBackend = backend if backend is not None else RealBackend(robot)

    # ------------------------------------------------------------------ entry point

    def solve(self, state: PlanState, actions: list[Action], *,
              time_budget_s: float = 5.0) -> PlanResult:
        """Choose every online-parameter of ``actions`` from ``state``.

        Returns a :class:`PlanResult`; on failure ``failure`` names the action
        and the constraint that stopped the search. Malformed actions raise
        :class:`planner.actions.ActionError`, a malformed perception result
        :class:`planner.grasps.PerceptionError`, a malformed pallet state
        :class:`planner.pallet.PalletError` — each naming the field.
        """
        t0 = time.perf_counter()
        validate_skeleton(actions)
        if not isinstance(state, PlanState):
            raise TypeError("state: expected a PlanState")
        if state.jps.shape != (self.robot.dof,):
            raise ValueError(f"state.jps: expected {self.robot.dof} joint values, "
                             f"got {state.jps.size}")
        self._parsed: dict[int, tuple[dict, Any]] = {}
        for srv_id, result in state.perception.items():
            self._parsed[id(result)] = (result, parse_perception(result, f"{srv_id}_perception"))
        for name, pstate in state.pallets.items():
            pallet_mod.check_state(pstate, f"{name}_state")

        self._stats = {"candidates": 0, "ik_calls": 0, "collision_checks": 0, "motions": 0,
                       "branches": 0, "backtracks": 0, "backjumps": 0}
        self._logs: dict[int, ActionLog] = {}
        self._ik_cache: dict[tuple, list[np.ndarray]] = {}
        b = self.backend
        b.begin()
        # one-time work (sphere fits of new object shapes) is not part of the budget
        b.prepare(state)
        world = b.world_for(state)
        prev_T = self.robot.fk_tcp(state.jps, state.active_tool)
        # a plan may start in contact (holding an object on its support, the tool on a
        # placed object): those pairs may separate during the first motion
        node = Node(state.copy(), world, prev_T, start_contact=b.start_contact(world, state.jps))
        self._deadline = time.perf_counter() + float(time_budget_s)
        try:
            steps, _ = self._dfs(actions, 0, node, 0)
            stop = None
        except _Stop as e:
            steps, stop = None, e.constraint
        dt = time.perf_counter() - t0
        stats = dict(self._stats)
        if steps is not None:
            return PlanResult(True, steps, None, dt, stats)
        return PlanResult(False, [], explain(list(self._logs.values()), stop, self._stats,
                                             self.backend), dt, stats)

    # ------------------------------------------------------------------ depth-first search

    def _log(self, action: Action, depth: int) -> ActionLog:
        key = id(action)
        lg = self._logs.get(key)
        if lg is None:
            lg = self._logs[key] = ActionLog(action, depth)
        return lg

    def _log_of(self, action: Action) -> ActionLog:
        return self._logs[id(action)]

    def check_time(self) -> None:
        """Stop the search when the time budget is spent."""
        if time.perf_counter() > self._deadline:
            raise _Stop("time_budget")

    def _dfs(self, actions: list[Action], i: int, node: Node, depth: int
             ) -> tuple[list[StepPlan] | None, int]:
        """Plan ``actions[i:]`` from ``node``: (steps, -) or (None, conflict depth).

        The conflict depth is the deepest earlier action whose choice the failure
        depends on (conflict-directed backjumping): an action deeper than that does
        not try its remaining alternatives, which could not change the outcome.
        """
        if i == len(actions):
            return [], -1
        a = actions[i]
        self.check_time()
        if isinstance(a, Select):
            conflict = -1
            for name, rest in a.options.items():
                sub, c = self._dfs(rest, 0, node, depth + 1)
                if sub is not None:
                    return [StepPlan(a.label, a.kind, option=name, state_after=node.state,
                                     target_q=node.state.jps)] + sub, -1
                conflict = max(conflict, min(c, depth - 1))
            lg = self._log(a, depth)
            lg.expansions += 1
            lg.dead += 1
            lg.constraint = lg.constraint or "no_option"
            return None, conflict
        lg = self._log(a, depth)
        lg.expansions += 1
        lg.evaluated = 0
        spec = expander_for(a)
        lg.deps = set(spec.depends)
        nxt = actions[i + 1] if i + 1 < len(actions) else None
        produced = 0
        sets = spec.sets
        try:
            for br in self._expand(a, node, nxt, lg):
                produced += 1
                self._stats["branches"] += 1
                if self._stats["branches"] > self.limits.total_branches:
                    raise _Stop("search_limit")
                br.node.prov = {**node.prov, **{c: depth for c in sets}, **(br.prov or {})}
                sub, c = self._dfs(actions, i + 1, br.node, depth + 1)
                if sub is not None:
                    return [br.step] + sub, -1
                if c < depth:
                    # the failure below does not depend on this action's choice
                    self._stats["backjumps"] += 1
                    return None, c
                self._stats["backtracks"] += 1
                if produced >= self.limits.branches_per_action:
                    lg.add("branch_limit")
                    lg.deps = set(STATE_COMPONENTS)
                    break
        except (ActionError, PerceptionError, pallet_mod.PalletError) as e:
            lg.constraint = "bad_input"
            lg.note = str(e)
            lg.dead += 1
            lg.deps = set(STATE_COMPONENTS)
        if produced == 0:
            lg.dead += 1
        if lg.counts.get("target_limit") or lg.counts.get("planned_limit"):
            lg.deps = set(STATE_COMPONENTS)
        return None, max((node.prov.get(c, -1) for c in lg.deps), default=-1)

    def _expand(self, a: Action, node: Node, nxt: Action | None, lg: ActionLog
                ) -> Iterator[Branch]:
        place_next = isinstance(nxt, PlaceObject) or (
            isinstance(nxt, Select)
            and all(r and isinstance(r[0], PlaceObject) for r in nxt.options.values()))
        return expander_for(a).fn(self, a, node, lg, place_next)

    # ------------------------------------------------------------------ shared by the expanders

    def _ik(self, Ts: list[Any], tool: int, seed: np.ndarray) -> list[list[np.ndarray]]:
        """Ranked IK solutions per pose; cached per (pose, tool, seed)."""
        out: list[list[np.ndarray] | None] = [None] * len(Ts)
        todo, keys = [], []
        sk = np.round(seed, 9).tobytes()
        for i, T in enumerate(Ts):
            k = (np.round(T, 9).tobytes(), tool, sk)
            hit = self._ik_cache.get(k)
            if hit is not None:
                out[i] = hit
            else:
                todo.append(i)
                keys.append(k)
        if todo:
            self._stats["ik_calls"] += len(todo)
            sols = self.backend.ik_batch([Ts[i] for i in todo], tool, seed,
                                         self.limits.ik_per_target)
            for i, k, s in zip(todo, keys, sols, strict=True):
                self._ik_cache[k] = s
                out[i] = s
        return [s if s is not None else [] for s in out]

    def resolve_cfg(self, cfg):
        """``cfg``, or the backend's default config when it is None."""
        return cfg if cfg is not None else self.backend.default_cfg()

    def reach(self, a: Action, node: Node, alts: Iterator[Alt], tool: int, cfg,
              place_end: bool, lg: ActionLog) -> Iterator[Reached]:
        """Targets of ``alts`` that pass reachability → target collision → path, in order.

        IK is solved in batches of ``limits.ik_chunk`` alternatives. With a
        ``planned`` config the direct joint line of every free target is tried
        first (one batched check each); the sampling-based planner runs only
        afterwards, for at most ``limits.planned_per_action`` targets. In eager
        mode every alternative is checked (IK and target collision) before the
        first path is planned, and the direct lines are not tried first.
        """
        b = self.backend
        cfg = self.resolve_cfg(cfg)
        kind = b.cfg_kind(cfg)
        linear = kind == "linear"
        direct_cfg = b.direct_cfg(cfg) if kind == "planned" and not self.eager else None
        checked = self._checked(node, alts, tool, linear, place_end, lg,
                                bool(cfg.collision))
        if self.eager:
            checked = iter(list(checked))
        later: list[tuple[Alt, int, np.ndarray, dict, int]] = []
        for alt, t, rank, q, end_ignore in checked:
            m = self._motion(a, node, alt, t, q, cfg if direct_cfg is None else direct_cfg,
                             linear, end_ignore, place_end)
            if m.ok:
                yield Reached(alt, np.asarray(m.end, dtype=float), rank, m, end_ignore)
            elif direct_cfg is not None and m.reason != "outside_window":
                later.append((alt, t, q, end_ignore, rank))
            else:
                self.path_failed(lg, m)
        for n, (alt, t, q, end_ignore, rank) in enumerate(later):
            if n >= self.limits.planned_per_action:
                lg.add("path", len(later) - n)
                lg.add("planned_limit")
                break
            self.check_time()
            m = self._motion(a, node, alt, t, q, cfg, False, end_ignore, place_end)
            if m.ok:
                yield Reached(alt, np.asarray(m.end, dtype=float), rank, m, end_ignore)
            else:
                self.path_failed(lg, m)

    def _checked(self, node: Node, alts: Iterator[Alt], tool: int, linear: bool,
                 place_end: bool, lg: ActionLog, collision: bool = True):
        """(alt, tool, IK rank, q, end_ignore) of every reachable, collision-free target
        (``collision=False``: of every reachable one)."""
        b = self.backend
        q0 = node.state.jps
        alts = iter(alts)
        chunk = min(8, self.limits.ik_chunk)  # grows: the first candidates usually suffice
        # targets the (conservative) sphere model rejects: confirmed on the meshes and tried
        # after every target it accepts, so the meshes are asked only when those run out
        deferred: list[tuple[Alt, int, int, np.ndarray, object]] = []
        while True:
            block: list[Alt] = []
            for alt in alts:
                block.append(alt)
                if len(block) >= chunk and not self.eager:
                    break
            chunk = min(2 * chunk, self.limits.ik_chunk)
            if not block:
                for alt, t, rank, q, world in deferred:
                    self.check_time()
                    if b.confirm_target(world, q):
                        yield alt, t, rank, q, {}
                return
            need = [x for x in block if x.q is None]
            if need and b.ik_depends_on_seed:
                lg.deps.add("jps")  # numeric IK: which solutions are found depends on the seed
            for t in sorted({tool if x.tool is None else x.tool for x in need}):
                self._ik([x.T for x in need if (tool if x.tool is None else x.tool) == t], t, q0)
            for alt in block:
                self.check_time()
                lg.evaluated += 1
                if lg.evaluated > self.limits.targets_per_action:
                    lg.add("target_limit")
                    return
                self._stats["candidates"] += 1
                lg.add("candidates")
                t = tool if alt.tool is None else alt.tool
                qs = [np.asarray(alt.q, dtype=float)] if alt.q is not None else \
                    self._ik([alt.T], t, q0)[0]
                if not qs:
                    lg.add("out_of_reach")
                    continue
                world = node.view(b, alt.remove, t)
                if linear:
                    qs = qs[:1]
                blocked = None
                any_free = False
                for rank, q in enumerate(qs):
                    if not collision:
                        any_free = True
                        yield alt, t, rank, q, {}
                        continue
                    self._stats["collision_checks"] += 1
                    free, end_ignore = b.target_check(world, q, place_end)
                    if not free:
                        if not place_end:
                            deferred.append((alt, t, rank, q, world))
                        blocked = blocked if blocked is not None else (world, q, ())
                        if not {"world", "held"} <= lg.deps:
                            lg.deps |= b.collision_kinds(world, q)
                        continue
                    any_free = True
                    yield alt, t, rank, q, end_ignore
                if not any_free:
                    lg.add("in_collision")
                    lg.blocked.append(blocked)

    def _motion(self, a, node: Node, alt: Alt, tool: int, q, cfg, linear: bool, end_ignore,
                place_end: bool):
        b = self.backend
        self._log_of(a).deps |= {"jps", "world", "held"}
        return b.motion(
            node.view(b, (), tool), node.state.jps, alt.T if linear else q, cfg, tool,
            seed=self.count_motion(a),
            linear=linear, start_world=node.start_contact, end_remove=alt.remove,
            end_world=node.view(b, alt.remove, tool) if alt.remove else None,
            end_ignore=end_ignore if place_end else None,
            contact_distance=self.contact_distance,
        )

    @staticmethod
    def path_failed(lg: ActionLog, m) -> None:
        """Count a motion that failed, and what blocked it."""
        lg.add("path")
        if m.blocking:
            lg.add(f"path:{m.blocking}")

    def count_motion(self, a: Action) -> int:
        """Count one motion planned (or path checked) for ``a``; returns its seed."""
        self._stats["motions"] += 1
        return _seed_of(self.seed, a.label, self._stats["motions"])

    def parsed_perception(self, result: dict):
        """The parsed form of a perception result of the plan state (None if not parsed)."""
        return self._parsed.get(id(result), (None, None))[1]

    def moved_node(self, node: Node, r: Reached, tool: int, state: PlanState | None = None,
                    world=None) -> Node:
        st = state if state is not None else node.state.copy()
        st.jps = r.q
        T = self.robot.fk_tcp(r.q, tool) if r.alt.T is None else r.alt.T
        return Node(st, world if world is not None else node.world, T)

    def step(self, a: Action, r: Reached, tool: int | None, node_after: Node, **kw) -> StepPlan:
        return StepPlan(
            label=a.label, kind=a.kind, trajectory=r.motion.trajectory,
            certificate=r.motion.certificate, ik_branch=r.rank, tool=tool,
            target_tcp=node_after.prev_T, state_after=node_after.state, target_q=r.q,
            motion=dict(r.motion.stats or {}), **kw,
        )
