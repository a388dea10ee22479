"""The skeleton solver: fills in every online-parameter of a plan-routine at once.

A specialisation of sampling-based task and motion planning (PDDLStream's
constraint network) over a *given* skeleton: the user supplies the sequence of
actions (:mod:`planner.actions`), the planner chooses the discrete parameters —
object(s), grasp, grasp symmetry, tool, IK branch, slot of a pallet, object
symmetry, PlannerSelect option — and a time-parameterised trajectory with its
safety certificate for every movement.

Example::

    robot = load_robot(load_cell("ur5_bin"))
    planner = Planner(robot, seed=0)            # one per worker; keeps its caches
    state = PlanState(jps=robot.home, perception={"camera": capture_result})
    lin = TrajectoryConfig(kind="linear")
    res = planner.solve(state, [
        MoveToPick("pick", "camera", TrajectoryConfig(kind="joint")),
        RelativeMove("lift", Pose(position=(0, 0, 0.25)), "world", lin),
        MoveToObjectPose("put", {"position": [0.05, 0.55, 0.12], "orientation": [1, 0, 0, 0]}),
        PlaceObject("place"),
        RelativeMove("retreat", Pose(position=(0, 0, -0.1)), "tool", lin),
    ])
    if res.ok:
        for step in res.steps:      # online-parameters, in path order
            step.trajectory         # timing.Trajectory (to_wire()) or None
            step.state_after        # the variables after the step
    else:
        res.failure.message         # "MoveToPick 'pick': no reachable grasp among …"

Search
    Depth-first over the actions. Each action turns a search node (plan state,
    collision world, previous target TCP pose) into a *lazy* stream of branches,
    best first; the next action is expanded from a branch before the stream
    produces another one, so later targets are computed only for choices that
    survived. Within an action, cheap tests come first: batched IK for all
    alternatives (reachability), then the collision check at the target
    (including attached objects), then the path and its time parameterisation.
    IK results are cached per target pose and worlds per content, so the
    branches of an action share them. Backtracking is conflict-directed: each
    failure records which parts of the state it read (joints, previous target,
    held objects, world objects, tool, pallet) and the search jumps back to the
    deepest action that set one of them, skipping alternatives that could not
    change the outcome (e.g. a fixed target inside a static obstacle fails the
    plan at once instead of after every pick candidate).

Limits and determinism
    The same state, actions and seed give the same plan: the search is bounded
    by candidate limits (:class:`SearchLimits`), never by the clock. The time
    budget of :meth:`Planner.solve` is only a safety stop; hitting it is a
    failure with ``constraint == "time_budget"``. One exception is outside this
    module: a ``planned`` motion whose direct line is blocked runs the
    sampling-based planner of :mod:`planner.motion` within
    ``max_planning_s``, so such a motion may come out differently on a slower
    machine (the direct line, tried first, is exact).

Contacts
    A pick leaves the object touching its support, a place leaves the tool
    touching the placed object. The motion right after a pick or place ignores
    the touching pairs until they separate, over at most ``contact_distance``
    (10 cm) of TCP travel; the motion right before a place (the action followed
    by PlaceObject, and every PalletizationMove) lets the held object touch
    what it is put on in the same way at its end, and the approach of a pick
    may touch the object to be picked. Everywhere else the full world is
    checked. (The window is generous because the conservative sphere model of
    a held object reaches beyond the object itself: 4 cm below a 15 cm case.)

Certificates
    During search every path is checked with the sphere model of
    :mod:`planner.collision` (conservative: free there implies free on the
    meshes); :attr:`StepPlan.certificate` says which model and resolution. Only
    where the sphere model refuses a path that leaves or makes a contact do the
    exact shapes (coal) decide whether the contact separates in time.
"""

from __future__ import annotations

import copy
import math
import time
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner import pallet as pallet_mod
from planner.actions import (
    Action,
    ActionError,
    MoveJoint,
    MovePose,
    MoveToObjectPose,
    MoveToPick,
    MoveTrajectoryByVariable,
    PalletizationMove,
    PlaceObject,
    RelativeMove,
    Select,
    as_matrix,
    validate_skeleton,
)
from planner.geometry import Pose, inverse, pose_matrix, rot_z, translation
from planner.grasps import (
    PerceptionError,
    generate_candidates,
    half_extents,
    object_matrix,
    parse_perception,
)

# --------------------------------------------------------------------------- data model


def _T_list(T) -> list[list[float]]:
    return np.asarray(T, dtype=float).tolist()


@dataclass
class PlanState:
    """What a plan reads and changes; maps 1:1 to the interpreter's variables.

    ``picked`` entries are perception object dicts plus ``"tool"`` (index) and
    ``"T_tcp_obj"`` (4x4 as nested lists); ``placed`` entries are object dicts
    whose ``"pose"`` is their world pose; ``perception`` maps a service id to its
    perception result (contract format; picked objects are removed from it);
    ``pallets`` maps a pallet name to its palletisation state
    (:mod:`planner.pallet`).
    """

    jps: np.ndarray
    active_tool: int = 0
    picked: list[dict] = field(default_factory=list)
    placed: list[dict] = field(default_factory=list)
    perception: dict[str, dict] = field(default_factory=dict)
    pallets: dict[str, dict] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.jps = np.asarray(self.jps, dtype=float)

    def copy(self) -> PlanState:
        """A copy sharing nothing mutable with this state's lists and dicts at top level."""
        return PlanState(self.jps.copy(), self.active_tool, list(self.picked), list(self.placed),
                         dict(self.perception), dict(self.pallets))

    def to_json(self) -> dict:
        """JSON form: ``jps``, ``active_tool``, ``picked``, ``placed``, ``perception``,
        ``pallets``."""
        return {
            "jps": [float(v) for v in self.jps],
            "active_tool": int(self.active_tool),
            "picked": copy.deepcopy(self.picked),
            "placed": copy.deepcopy(self.placed),
            "perception": copy.deepcopy(self.perception),
            "pallets": copy.deepcopy(self.pallets),
        }

    @classmethod
    def from_json(cls, d: dict) -> PlanState:
        """Inverse of :meth:`to_json`; ValueError naming the field when ``d`` is malformed."""
        if not isinstance(d, dict) or "jps" not in d:
            raise ValueError("plan state: expected a dict with at least 'jps'")
        try:
            jps = np.asarray(d["jps"], dtype=float)
        except (TypeError, ValueError):
            raise ValueError("plan state.jps: expected a list of numbers") from None
        if jps.ndim != 1 or not np.all(np.isfinite(jps)):
            raise ValueError("plan state.jps: expected a list of finite numbers")
        for key in ("picked", "placed"):
            if not isinstance(d.get(key, []), list):
                raise ValueError(f"plan state.{key}: expected a list")
        for key in ("perception", "pallets"):
            if not isinstance(d.get(key, {}), dict):
                raise ValueError(f"plan state.{key}: expected a dict")
        return cls(
            jps=jps,
            active_tool=int(d.get("active_tool", 0)),
            picked=copy.deepcopy(d.get("picked", [])),
            placed=copy.deepcopy(d.get("placed", [])),
            perception=copy.deepcopy(d.get("perception", {})),
            pallets=copy.deepcopy(d.get("pallets", {})),
        )


@dataclass
class StepPlan:
    """The online-parameters of one action of the chosen path.

    ``ik_branch`` is the rank of the chosen IK solution among the target's
    solutions ordered by joint distance from the start (0 = nearest).
    ``symmetry`` is the grasp symmetry k (MoveToPick) or the object symmetry k
    (MoveToObjectPose, PalletizationMove: 0/1 for the box turned by π).
    """

    label: str
    kind: str
    trajectory: Any = None
    """:class:`planner.timing.Trajectory` (time-parameterised) or None (no motion)."""
    certificate: Any = None
    """:class:`planner.collision.Certificate` of the trajectory, or None."""
    ik_branch: int | None = None
    objects: list[str] = field(default_factory=list)
    grasp: str | None = None
    tool: int | None = None
    symmetry: int | None = None
    slot: dict | None = None
    option: str | None = None
    target_tcp: np.ndarray | None = None
    state_after: PlanState | None = None
    target_q: np.ndarray | None = None
    """Joint configuration at the end of the step."""
    zones: list[str] = field(default_factory=list)
    """Suction zones holding the picked objects (MoveToPick with a zoned tool)."""
    outputs: list[int] = field(default_factory=list)
    """Digital outputs that hold the picked objects (MoveToPick)."""
    motion: dict = field(default_factory=dict)
    """How the trajectory was made: ``method`` (``direct``/``rrtconnect``…), path length
    before and after shortcutting (``length_before``/``length_after``, radians)…"""

    def to_json(self, state: bool = True) -> dict:
        """JSON form; the trajectory in the wire format, the state after as PlanState JSON
        (``state=False`` leaves it out: it repeats the perception results)."""
        cert = self.certificate
        if cert is not None and hasattr(cert, "__dataclass_fields__"):
            from dataclasses import asdict

            cert = asdict(cert)
            cert["min_clearance"] = (None if not math.isfinite(cert["min_clearance"])
                                     else cert["min_clearance"])
        return {
            "label": self.label,
            "kind": self.kind,
            "trajectory": self.trajectory.to_wire() if self.trajectory is not None else None,
            "certificate": cert,
            "ik_branch": self.ik_branch,
            "objects": list(self.objects),
            "grasp": self.grasp,
            "tool": self.tool,
            "symmetry": self.symmetry,
            "slot": self.slot,
            "option": self.option,
            "target_tcp": None if self.target_tcp is None else _T_list(self.target_tcp),
            "target_q": None if self.target_q is None else [float(v) for v in self.target_q],
            "zones": list(self.zones),
            "outputs": list(self.outputs),
            "motion": dict(self.motion),
            "state_after": (self.state_after.to_json()
                            if state and self.state_after is not None else None),
        }


@dataclass
class Failure:
    """Why planning failed: the action (label, kind), the constraint, and counts.

    ``constraint`` is one of ``reachability``, ``collision``, ``path``,
    ``joint_limits``, ``no_candidates``, ``no_slot``, ``no_option``,
    ``bad_input``, ``start_mismatch``, ``limits``, ``search_limit``,
    ``time_budget``. ``counts`` (summed over every time the search tried the
    action): ``candidates`` (targets evaluated), ``out_of_reach``,
    ``in_collision`` with ``collision:<name>`` per obstacle or object hit,
    ``path`` with ``path:<name>``, ``filtered:<filter>`` (MoveToPick filters),
    ``slots`` (PalletizationMove), ``branch_limit`` / ``target_limit`` /
    ``planned_limit`` when a search limit cut the action short.
    """

    label: str
    kind: str
    constraint: str
    counts: dict[str, int]
    message: str

    def to_json(self) -> dict:
        """JSON form."""
        return {"label": self.label, "kind": self.kind, "constraint": self.constraint,
                "counts": dict(self.counts), "message": self.message}


@dataclass
class PlanResult:
    """The outcome of :meth:`Planner.solve`.

    ``stats``: ``candidates`` (alternatives generated), ``ik_calls`` (poses
    solved), ``collision_checks`` (target configurations checked), ``motions``
    (paths planned), ``branches`` (partial plans the search went through),
    ``backtracks``.
    """

    ok: bool
    steps: list[StepPlan]
    failure: Failure | None
    planning_s: float
    stats: dict

    def to_json(self, states: bool = True) -> dict:
        """JSON form (``states=False``: without each step's ``state_after``)."""
        return {"ok": self.ok, "steps": [s.to_json(states) for s in self.steps],
                "failure": None if self.failure is None else self.failure.to_json(),
                "planning_s": self.planning_s, "stats": dict(self.stats)}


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


# --------------------------------------------------------------------------- search internals


class _Stop(Exception):
    def __init__(self, constraint: str):
        self.constraint = constraint


@dataclass
class _Node:
    state: PlanState
    world: Any
    prev_T: np.ndarray
    start_contact: Any = None  # world in which the touching pairs are ignored
    derived: dict = field(default_factory=dict)  # worlds without some objects, by ids
    prov: dict = field(default_factory=dict)  # state component -> depth of the action that set it

    def view(self, backend, ids: tuple[str, ...] = (), tool: int | None = None):
        """This node's world without objects ``ids``, with tool ``tool`` mounted (cached)."""
        w = self.world
        if tool is not None and backend.active_tool(w) != tool:
            key = ("tool", tool)
            if key not in self.derived:
                self.derived[key] = backend.with_tool(w, tool)
            w = self.derived[key]
        if not ids:
            return w
        key = (tool, ids)
        if key not in self.derived:
            self.derived[key] = backend.without(w, ids)
        return self.derived[key]


@dataclass
class _Branch:
    step: StepPlan
    node: _Node
    prov: dict | None = None  # provenance overrides (components no alternative changes)


@dataclass
class _Alt:
    """One target alternative of an action."""

    T: np.ndarray | None  # TCP target (None when q is given)
    q: np.ndarray | None = None
    remove: tuple[str, ...] = ()  # objects touched at the target (a pick): out of the target
    # check and of the end of the motion
    tool: int | None = None  # tool of this alternative (default: the action's)
    meta: dict = field(default_factory=dict)


@dataclass
class _Reached:
    alt: _Alt
    q: np.ndarray
    rank: int
    motion: Any
    end_ignore: dict


class _Log:
    """Failure counts of one action over the whole search."""

    def __init__(self, action: Action, depth: int):
        self.action = action
        self.depth = depth
        self.counts: dict[str, int] = {}
        self.expansions = 0
        self.dead = 0  # expansions that produced no branch
        self.evaluated = 0  # alternatives evaluated in the current expansion
        self.blocked: list = []  # (world, q, excluded ids) of targets in collision, named on
        # failure only
        self.deps: set[str] = set()  # state components the current expansion's failures read
        self.constraint: str | None = None
        self.note: str | None = None

    def add(self, key: str, n: int = 1) -> None:
        self.counts[key] = self.counts.get(key, 0) + n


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
        self.backend = backend if backend is not None else RealBackend(robot)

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
        self._logs: dict[int, _Log] = {}
        self._ik_cache: dict[tuple, list[np.ndarray]] = {}
        b = self.backend
        b.begin()
        # one-time work (sphere fits of new object shapes) is not part of the budget
        b.prepare(state)
        world = b.world_for(state)
        prev_T = self.robot.fk_tcp(state.jps, state.active_tool)
        # a plan may start in contact (holding an object on its support, the tool on a
        # placed object): those pairs may separate during the first motion
        node = _Node(state.copy(), world, prev_T, start_contact=b.start_contact(world, state.jps))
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
        return PlanResult(False, [], self._failure(stop), dt, stats)

    # ------------------------------------------------------------------ depth-first search

    def _log(self, action: Action, depth: int) -> _Log:
        key = id(action)
        lg = self._logs.get(key)
        if lg is None:
            lg = self._logs[key] = _Log(action, depth)
        return lg

    def _log_of(self, action: Action) -> _Log:
        return self._logs[id(action)]

    def _check_time(self) -> None:
        if time.perf_counter() > self._deadline:
            raise _Stop("time_budget")

    def _dfs(self, actions: list[Action], i: int, node: _Node, depth: int
             ) -> tuple[list[StepPlan] | None, int]:
        """Plan ``actions[i:]`` from ``node``: (steps, -) or (None, conflict depth).

        The conflict depth is the deepest earlier action whose choice the failure
        depends on (conflict-directed backjumping): an action deeper than that does
        not try its remaining alternatives, which could not change the outcome.
        """
        if i == len(actions):
            return [], -1
        a = actions[i]
        self._check_time()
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
        lg.deps = set(_DEPENDS[a.kind])
        nxt = actions[i + 1] if i + 1 < len(actions) else None
        produced = 0
        sets = _SETS[a.kind]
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
                    lg.deps = set(_ALL)
                    break
        except (ActionError, PerceptionError, pallet_mod.PalletError) as e:
            lg.constraint = "bad_input"
            lg.note = str(e)
            lg.dead += 1
            lg.deps = set(_ALL)
        if produced == 0:
            lg.dead += 1
        if lg.counts.get("target_limit") or lg.counts.get("planned_limit"):
            lg.deps = set(_ALL)
        return None, max((node.prov.get(c, -1) for c in lg.deps), default=-1)

    def _failure(self, stop: str | None) -> Failure:
        logs = sorted(self._logs.values(), key=lambda g: g.depth)
        if stop is not None:
            last = logs[-1] if logs else None
            label = last.action.label if last else ""
            kind = last.action.kind if last else ""
            what = ("time budget" if stop == "time_budget" else "search limit")
            return Failure(label, kind, stop, dict(self._stats),
                           f"planning stopped by the {what} while at {kind} {label!r}")
        bad = [g for g in logs if g.constraint == "bad_input"]
        if bad:
            g = bad[0]
            return Failure(g.action.label, g.action.kind, "bad_input", g.counts,
                           f"{g.action.kind} {g.action.label!r}: {g.note}")
        dead = [g for g in logs if g.dead]
        g = max(dead, key=lambda g: g.depth) if dead else (logs[-1] if logs else None)
        if g is None:
            return Failure("", "", "no_candidates", {}, "nothing to plan")
        upstream = [u for u in logs if u.depth < g.depth and u.action.moves]
        note = ""
        if upstream:
            u = upstream[-1]
            note = (f" (after {g.expansions} choice(s) of {u.action.kind} {u.action.label!r})"
                    if g.expansions > 1 else "")
        for world, q, exclude in g.blocked:
            for n in self.backend.blocking_names(world, q, exclude):
                g.add(f"collision:{n}")
        g.blocked = []
        constraint = g.constraint or _dominant(g.counts)
        return Failure(g.action.label, g.action.kind, constraint, dict(g.counts),
                       f"{g.action.kind} {g.action.label!r}: {_describe(g, constraint)}{note}")

    # ------------------------------------------------------------------ expansion per action

    def _expand(self, a: Action, node: _Node, nxt: Action | None, lg: _Log) -> Iterator[_Branch]:
        place_next = isinstance(nxt, PlaceObject) or (
            isinstance(nxt, Select)
            and all(r and isinstance(r[0], PlaceObject) for r in nxt.options.values()))
        if isinstance(a, MoveJoint):
            return self._move_joint(a, node, place_next, lg)
        if isinstance(a, MovePose):
            return self._move_pose(a, node, place_next, lg)
        if isinstance(a, RelativeMove):
            return self._relative(a, node, place_next, lg)
        if isinstance(a, MoveToObjectPose):
            return self._object_pose(a, node, place_next, lg)
        if isinstance(a, MoveToPick):
            return self._pick(a, node, lg)
        if isinstance(a, PlaceObject):
            return self._place(a, node, lg)
        if isinstance(a, PalletizationMove):
            return self._palletize(a, node, lg)
        if isinstance(a, MoveTrajectoryByVariable):
            return self._by_variable(a, node, lg)
        raise ActionError(f"{a.label}: no planner support for action kind {a.kind}")

    # -- shared: reach one of several targets ------------------------------------------------

    def _ik(self, Ts: list[np.ndarray], tool: int, seed: np.ndarray) -> list[list[np.ndarray]]:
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
        return out  # type: ignore[return-value]

    def _cfg(self, cfg):
        return cfg if cfg is not None else self.backend.default_cfg()

    def _reach(self, a: Action, node: _Node, alts: Iterator[_Alt], tool: int, cfg,
               place_end: bool, lg: _Log) -> Iterator[_Reached]:
        """Targets of ``alts`` that pass reachability → target collision → path, in order.

        IK is solved in batches of ``limits.ik_chunk`` alternatives. With a
        ``planned`` config the direct joint line of every free target is tried
        first (one batched check each); the sampling-based planner runs only
        afterwards, for at most ``limits.planned_per_action`` targets. In eager
        mode every alternative is checked (IK and target collision) before the
        first path is planned, and the direct lines are not tried first.
        """
        b = self.backend
        cfg = self._cfg(cfg)
        kind = b.cfg_kind(cfg)
        linear = kind == "linear"
        direct_cfg = b.direct_cfg(cfg) if kind == "planned" and not self.eager else None
        checked = self._checked(node, alts, tool, linear, place_end, lg,
                                bool(getattr(cfg, "collision", True)))
        if self.eager:
            checked = iter(list(checked))
        later: list[tuple[_Alt, int, np.ndarray, dict, int]] = []
        for alt, t, rank, q, end_ignore in checked:
            m = self._motion(a, node, alt, t, q, cfg if direct_cfg is None else direct_cfg,
                             linear, end_ignore, place_end)
            if m.ok:
                yield _Reached(alt, np.asarray(m.end, dtype=float), rank, m, end_ignore)
            elif direct_cfg is not None and m.reason != "outside_window":
                later.append((alt, t, q, end_ignore, rank))
            else:
                self._path_failed(lg, m)
        for n, (alt, t, q, end_ignore, rank) in enumerate(later):
            if n >= self.limits.planned_per_action:
                lg.add("path", len(later) - n)
                lg.add("planned_limit")
                break
            self._check_time()
            m = self._motion(a, node, alt, t, q, cfg, False, end_ignore, place_end)
            if m.ok:
                yield _Reached(alt, np.asarray(m.end, dtype=float), rank, m, end_ignore)
            else:
                self._path_failed(lg, m)

    def _checked(self, node: _Node, alts: Iterator[_Alt], tool: int, linear: bool,
                 place_end: bool, lg: _Log, collision: bool = True):
        """(alt, tool, IK rank, q, end_ignore) of every reachable, collision-free target
        (``collision=False``: of every reachable one)."""
        b = self.backend
        q0 = node.state.jps
        alts = iter(alts)
        chunk = min(8, self.limits.ik_chunk)  # grows: the first candidates usually suffice
        # targets the (conservative) sphere model rejects: confirmed on the meshes and tried
        # after every target it accepts, so the meshes are asked only when those run out
        deferred: list[tuple[_Alt, int, int, np.ndarray, object]] = []
        while True:
            block: list[_Alt] = []
            for alt in alts:
                block.append(alt)
                if len(block) >= chunk and not self.eager:
                    break
            chunk = min(2 * chunk, self.limits.ik_chunk)
            if not block:
                for alt, t, rank, q, world in deferred:
                    self._check_time()
                    if b.confirm_target(world, q):
                        yield alt, t, rank, q, {}
                return
            need = [x for x in block if x.q is None]
            if need and b.ik_depends_on_seed:
                lg.deps.add("jps")  # numeric IK: which solutions are found depends on the seed
            for t in sorted({tool if x.tool is None else x.tool for x in need}):
                self._ik([x.T for x in need if (tool if x.tool is None else x.tool) == t], t, q0)
            for alt in block:
                self._check_time()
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

    def _motion(self, a, node: _Node, alt: _Alt, tool: int, q, cfg, linear: bool, end_ignore,
                place_end: bool):
        b = self.backend
        self._log_of(a).deps |= {"jps", "world", "held"}
        self._stats["motions"] += 1
        return b.motion(
            node.view(b, (), tool), node.state.jps, alt.T if linear else q, cfg, tool,
            seed=_seed_of(self.seed, a.label, self._stats["motions"]),
            linear=linear, start_world=node.start_contact, end_remove=alt.remove,
            end_world=node.view(b, alt.remove, tool) if alt.remove else None,
            end_ignore=end_ignore if place_end else None,
            contact_distance=self.contact_distance,
        )

    @staticmethod
    def _path_failed(lg: _Log, m) -> None:
        lg.add("path")
        if m.blocking:
            lg.add(f"path:{m.blocking}")

    def _moved_node(self, node: _Node, r: _Reached, tool: int, state: PlanState | None = None,
                    world=None) -> _Node:
        st = state if state is not None else node.state.copy()
        st.jps = r.q
        T = self.robot.fk_tcp(r.q, tool) if r.alt.T is None else r.alt.T
        return _Node(st, world if world is not None else node.world, T)

    def _step(self, a: Action, r: _Reached, tool: int | None, node_after: _Node, **kw) -> StepPlan:
        return StepPlan(
            label=a.label, kind=a.kind, trajectory=r.motion.trajectory,
            certificate=r.motion.certificate, ik_branch=r.rank, tool=tool,
            target_tcp=node_after.prev_T, state_after=node_after.state, target_q=r.q,
            motion=dict(getattr(r.motion, "stats", None) or {}), **kw,
        )

    # -- movement actions --------------------------------------------------------------------

    def _move_joint(self, a: MoveJoint, node: _Node, place_end: bool, lg: _Log):
        q = np.asarray(a.target, dtype=float)
        if q.shape != (self.robot.dof,) or not np.all(np.isfinite(q)):
            raise ActionError(f"{a.label}.target: expected {self.robot.dof} finite joint values")
        if not self.robot.within_limits(q):
            lg.constraint = "joint_limits"
            lg.add("outside_limits")
            return
        tool = node.state.active_tool
        for r in self._reach(a, node, iter([_Alt(None, q)]), tool, a.cfg, place_end, lg):
            n2 = self._moved_node(node, r, tool)
            yield _Branch(self._step(a, r, tool, n2), n2)

    def _move_pose(self, a: MovePose, node: _Node, place_end: bool, lg: _Log):
        T = as_matrix(a.target, f"{a.label}.target")
        tool = node.state.active_tool if a.tool is None else int(a.tool)
        if not 0 <= tool < len(self.robot.tools):
            raise ActionError(f"{a.label}.tool: no tool {tool}")
        for r in self._reach(a, node, iter([_Alt(T)]), tool, a.cfg, place_end, lg):
            n2 = self._moved_node(node, r, tool)
            yield _Branch(self._step(a, r, tool, n2), n2)

    def _relative(self, a: RelativeMove, node: _Node, place_end: bool, lg: _Log):
        off = as_matrix(a.offset, f"{a.label}.offset")
        prev = node.prev_T
        if a.frame == "tool":
            T = prev @ off
        else:
            T = np.eye(4)
            T[:3, :3] = off[:3, :3] @ prev[:3, :3]
            T[:3, 3] = prev[:3, 3] + off[:3, 3]
        tool = node.state.active_tool
        for r in self._reach(a, node, iter([_Alt(T)]), tool, a.cfg, place_end, lg):
            n2 = self._moved_node(node, r, tool)
            yield _Branch(self._step(a, r, tool, n2), n2)

    def _object_pose(self, a: MoveToObjectPose, node: _Node, place_end: bool, lg: _Log):
        st = node.state
        if not st.picked:
            lg.constraint = "no_candidates"
            lg.add("nothing_picked")
            return
        ref = st.picked[0]
        target = a.target
        if isinstance(target, dict) and "position" not in target:
            if ref.get("type") not in target:
                raise ActionError(
                    f"{a.label}.target: no pose for object type {ref.get('type')!r} "
                    f"(types given: {', '.join(map(str, target))})"
                )
            target = target[ref["type"]]
        T_obj = as_matrix(target, f"{a.label}.target")
        T_tcp_obj = np.asarray(ref["T_tcp_obj"], dtype=float)
        T_obj_tcp = inverse(T_tcp_obj)
        n = _symmetry_order(ref)
        tool = st.active_tool
        alts = (
            _Alt(T_obj @ rot_z(2 * math.pi * k / n) @ T_obj_tcp, meta={"k": k}) for k in range(n)
        )
        for r in self._reach(a, node, alts, tool, a.cfg, place_end, lg):
            n2 = self._moved_node(node, r, tool)
            yield _Branch(self._step(a, r, tool, n2, symmetry=r.alt.meta["k"],
                                     objects=[o["id"] for o in st.picked]), n2)

    # -- picking ------------------------------------------------------------------------------

    def _pick(self, a: MoveToPick, node: _Node, lg: _Log):
        st = node.state
        if st.picked:
            lg.constraint = "no_candidates"
            lg.add("already_holding")
            return
        result = st.perception.get(a.srv_id)
        if result is None:
            raise ActionError(f"{a.label}.srv_id: no perception result for {a.srv_id!r} "
                              f"(have: {', '.join(st.perception) or 'none'})")
        cands, fc = generate_candidates(
            result, list(self.robot.tools), types=a.types, min_objects=a.min_objects,
            max_objects=a.max_objects, tool=a.tool, max_tilt=a.max_tilt,
            T_world_tcp_now=node.prev_T, where=f"{a.srv_id}_perception",
            parsed=self._parsed.get(id(result), (None, None))[1],
        )
        for k, v in fc.filtered.items():
            lg.add(f"filtered:{k}", v)
        if not cands:
            lg.constraint = "no_candidates"
            lg.add("objects", fc.total_objects)
            return
        approach = float(a.approach)
        if approach > 0:  # the motion of cfg ends at the pre-grasp pose, clear of the object
            back = translation(0.0, 0.0, -approach)
            alts = (_Alt(c.T_world_tcp @ back, tool=c.tool, meta={"c": c}) for c in cands)
        else:
            alts = (_Alt(c.T_world_tcp, remove=tuple(c.ids), tool=c.tool, meta={"c": c})
                    for c in cands)
        # when every candidate uses one tool, the choice does not decide the tool
        prov = {"tool": node.prov.get("world", -1)} if len({c.tool for c in cands}) == 1 else None
        for r in self._reach(a, node, alts, st.active_tool, a.cfg, False, lg):
            c = r.alt.meta["c"]
            if approach > 0:
                r = self._descend(a, node, r, c, approach, lg)
                if r is None:
                    continue
            br = self._picked_branch(a, node, r, c)
            br.prov = prov
            yield br

    def _descend(self, a: MoveToPick, node: _Node, r: _Reached, c, approach: float,
                 lg: _Log) -> _Reached | None:
        """The straight line from the pre-grasp configuration onto the grasp, appended."""
        b = self.backend
        ids = tuple(c.ids)
        self._stats["motions"] += 1
        m = b.motion(
            node.view(b, (), c.tool), r.q, c.T_world_tcp, b.linear_cfg(self._cfg(a.cfg)),
            c.tool, seed=_seed_of(self.seed, a.label, self._stats["motions"]), linear=True,
            end_remove=ids, end_world=node.view(b, ids, c.tool),
            contact_distance=max(self.contact_distance, approach),
        )
        if not m.ok:
            self._path_failed(lg, m)
            lg.add("approach_path")
            return None
        both = MotionOutcome(True, _concat(r.motion.trajectory, m.trajectory),
                             _merge_certificates(r.motion.certificate, m.certificate), m.end)
        return _Reached(r.alt, np.asarray(m.end, dtype=float), r.rank, both, {})

    def _picked_branch(self, a: MoveToPick, node: _Node, r: _Reached, c) -> _Branch:
        st = node.state.copy()
        ids = set(c.ids)
        res = dict(st.perception[a.srv_id])
        res["objects"] = [o for o in res["objects"] if o["id"] not in ids]
        st.perception[a.srv_id] = res
        picked = []
        for o, T in zip(c.objects, c.T_tcp_obj, strict=True):
            d = dict(o)
            d["tool"] = c.tool
            d["T_tcp_obj"] = _T_list(T)
            d["srv_id"] = a.srv_id
            d["outputs"] = list(c.outputs)
            picked.append(d)
        st.picked = picked
        st.active_tool = c.tool
        st.jps = r.q
        w_pick = node.view(self.backend, tuple(c.ids), c.tool)
        world, contact = self.backend.attach(w_pick, picked, c.tool, r.q)
        n2 = _Node(st, world, c.T_world_tcp, start_contact=contact)
        step = self._step(a, r, c.tool, n2, objects=list(c.ids), grasp=c.grasp,
                          symmetry=c.symmetry, zones=list(c.zones), outputs=list(c.outputs))
        return _Branch(step, n2)

    def _place(self, a: PlaceObject, node: _Node, lg: _Log):
        st = node.state.copy()
        if not st.picked:
            lg.constraint = "no_candidates"
            lg.add("nothing_picked")
            return
        lg.add("candidates")
        placed = []
        for o in st.picked:
            # the previous target is the TCP pose the robot reached (exact, unlike FK round-off)
            T = node.prev_T @ np.asarray(o["T_tcp_obj"], dtype=float)
            d = {k: v for k, v in o.items() if k not in ("T_tcp_obj", "tool", "outputs")}
            d["pose"] = Pose.from_matrix(T).model_dump(mode="json")
            placed.append(d)
        st.placed = st.placed + placed
        st.picked = []
        world, contact = self.backend.detach(node.world, placed, st.jps)
        n2 = _Node(st, world, node.prev_T, start_contact=contact)
        step = StepPlan(a.label, a.kind, objects=[o["id"] for o in placed], state_after=st,
                        target_q=st.jps, target_tcp=node.prev_T, tool=st.active_tool)
        yield _Branch(step, n2)

    # -- palletising --------------------------------------------------------------------------

    def _palletize(self, a: PalletizationMove, node: _Node, lg: _Log):
        st = node.state
        if not st.picked:
            lg.constraint = "no_candidates"
            lg.add("nothing_picked")
            return
        pstate = st.pallets.get(a.pallet)
        if pstate is None:
            cell_pallets = {p.name: p for p in self.robot.cell.pallets}
            if a.pallet not in cell_pallets:
                raise ActionError(f"{a.label}.pallet: no pallet {a.pallet!r} in the plan state "
                                  f"or the cell")
            pstate = pallet_mod.new_state(cell_pallets[a.pallet])
        pallet_mod.check_state(pstate, f"{a.pallet}_state")
        dims, T_tcp_c = _compound(st.picked)
        slots = pallet_mod.candidate_slots(pstate, dims)
        if not slots:
            lg.constraint = "no_slot"
            lg.add("slots", 0)
            return
        lg.add("slots", len(slots))
        T_c_tcp = inverse(T_tcp_c)
        tool = st.active_tool

        off = None if a.offset is None else as_matrix(a.offset, f"{a.label}.offset")

        def alts():
            for s in slots:
                T_box = pallet_mod.slot_world_pose(pstate, s)
                for k in (0, 1):
                    Tb = T_box @ rot_z(math.pi) if k else T_box
                    T = Tb @ T_c_tcp
                    if off is None:
                        yield _Alt(T, meta={"slot": s, "k": k, "T_slot": T})
                        continue
                    Tw = T.copy()  # offset in world axes, about the TCP point
                    Tw[:3, :3] = off[:3, :3] @ T[:3, :3]
                    Tw[:3, 3] = T[:3, 3] + off[:3, 3]
                    yield _Alt(Tw, meta={"slot": s, "k": k, "T_slot": T})

        T_wp_inv = inverse(pallet_mod.T_world_pallet(pstate))
        for r in self._reach(a, node, alts(), tool, a.cfg, off is None, lg):
            s = r.alt.meta["slot"]
            new_p = copy.deepcopy(pstate)
            for o in st.picked:
                T_po = T_wp_inv @ r.alt.meta["T_slot"] @ np.asarray(o["T_tcp_obj"], dtype=float)
                he = half_extents(o)
                ext = np.abs(T_po[:3, :3]) @ (2 * he)
                yaw = math.atan2(T_po[1, 0], T_po[0, 0])
                box = pallet_mod.Slot(tuple(T_po[:3, 3] - ext / 2), tuple(ext), yaw, s.support)
                new_p = pallet_mod.place_box(new_p, box, o["id"], o.get("type", ""))
            st2 = st.copy()
            st2.pallets[a.pallet] = new_p
            n2 = self._moved_node(node, r, tool, state=st2)
            step = self._step(a, r, tool, n2, slot=s.to_json(pstate), symmetry=r.alt.meta["k"],
                              objects=[o["id"] for o in st.picked])
            yield _Branch(step, n2)

    # -- given trajectory ---------------------------------------------------------------------

    def _by_variable(self, a: MoveTrajectoryByVariable, node: _Node, lg: _Log):
        from planner.timing import Trajectory, check_limits

        try:
            traj = Trajectory.from_wire(a.trajectory)
        except ValueError as e:
            raise ActionError(f"{a.label}.{e}") from None
        if traj.joint_names != list(self.robot.joint_names):
            raise ActionError(f"{a.label}.trajectory.joint_names: expected "
                              f"{self.robot.joint_names}, got {traj.joint_names}")
        lg.add("candidates")
        if np.max(np.abs(traj.q[0] - node.state.jps)) > 1e-3:
            lg.constraint = "start_mismatch"
            lg.add("start_mismatch")
            return
        if not all(self.robot.within_limits(q) for q in traj.q):
            lg.constraint = "joint_limits"
            lg.add("outside_limits")
            return
        bad = check_limits(traj, self.robot.vmax, self.robot.amax, tol=1e-6)
        if bad:
            lg.constraint = "limits"
            lg.add("limits")
            lg.note = bad[0]
            return
        self._stats["motions"] += 1
        ok, cert, blocking = self.backend.check_path(node.world, traj.q, node.start_contact,
                                                     self.contact_distance, node.state.active_tool)
        if not ok:
            lg.add("path")
            if blocking:
                lg.add(f"path:{blocking}")
            return
        q = traj.q[-1].copy()
        st = node.state.copy()
        st.jps = q
        tool = st.active_tool
        n2 = _Node(st, node.world, self.robot.fk_tcp(q, tool))
        yield _Branch(StepPlan(a.label, a.kind, trajectory=traj, certificate=cert, tool=tool,
                               target_tcp=n2.prev_T, state_after=st, target_q=q), n2)


# --------------------------------------------------------------------------- helpers

_ALL = ("jps", "prev_T", "held", "world", "tool", "pallet")
_MOTION_SETS = ("jps", "prev_T")
_SETS: dict[str, tuple[str, ...]] = {
    "MoveJoint": _MOTION_SETS, "MovePose": _MOTION_SETS, "RelativeMove": _MOTION_SETS,
    "MoveToObjectPose": _MOTION_SETS, "MoveTrajectoryByVariable": _MOTION_SETS,
    "MoveToPick": ("jps", "prev_T", "held", "world", "tool"),
    "PlaceObject": ("held", "world"),
    "PalletizationMove": ("jps", "prev_T", "pallet"),
}
"""State components each action kind changes."""
_DEPENDS: dict[str, tuple[str, ...]] = {
    "MoveJoint": ("tool",), "MovePose": ("tool",), "RelativeMove": ("tool", "prev_T"),
    "MoveToObjectPose": ("tool", "held"), "MoveToPick": ("tool", "held", "world", "prev_T"),
    "PlaceObject": ("held", "prev_T"), "PalletizationMove": ("tool", "held", "pallet"),
    "MoveTrajectoryByVariable": ("jps", "world", "held", "tool"),
}
"""State components an action's set of targets depends on (before any check: what a
target check or a path adds is recorded while it runs)."""


def _concat(first, second):
    """One trajectory: ``first`` then ``second`` (both start and end at rest)."""
    from planner.timing import Trajectory

    if first is None or second is None:
        return first if second is None else second
    t0 = first.t[-1]
    return Trajectory(
        joint_names=list(first.joint_names),
        t=np.concatenate([first.t, second.t[1:] + t0]),
        q=np.concatenate([first.q, second.q[1:]]),
        qd=np.concatenate([first.qd, second.qd[1:]]),
        qdd=np.concatenate([first.qdd, second.qdd[1:]]),
    )


def _merge_certificates(a, b):
    """The certificate of two consecutive paths (the weaker of each figure)."""
    if a is None or b is None or not hasattr(a, "__dataclass_fields__"):
        return a if b is None else (b if a is None else a)
    import dataclasses

    return dataclasses.replace(
        a, ok=a.ok and b.ok, resolution=max(a.resolution, b.resolution),
        margin=min(a.margin, b.margin), min_clearance=min(a.min_clearance, b.min_clearance),
        checked_configs=a.checked_configs + b.checked_configs,
        first_collision=a.first_collision or b.first_collision,
    )


def _symmetry_order(obj: dict) -> int:
    sym = obj.get("symmetry") or {}
    if sym.get("axis", "z") != "z":
        return 1
    try:
        n = int(sym.get("order", 1))
    except (TypeError, ValueError):
        return 1
    return max(1, n)


def _compound(picked: list[dict]) -> tuple[tuple[float, float, float], np.ndarray]:
    """Bounding box of the picked boxes in the first box's frame: extents and T_tcp_compound."""
    T_t0 = np.asarray(picked[0]["T_tcp_obj"], dtype=float)
    T_0t = inverse(T_t0)
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for o in picked:
        T_0o = T_0t @ np.asarray(o["T_tcp_obj"], dtype=float)
        ext = np.abs(T_0o[:3, :3]) @ half_extents(o)
        lo = np.minimum(lo, T_0o[:3, 3] - ext)
        hi = np.maximum(hi, T_0o[:3, 3] + ext)
    dims = tuple(float(v) for v in hi - lo)
    return dims, T_t0 @ pose_matrix((lo + hi) / 2)


_CONSTRAINT_KEYS = (("out_of_reach", "reachability"), ("in_collision", "collision"),
                    ("path", "path"), ("outside_limits", "joint_limits"))


def _dominant(counts: dict[str, int]) -> str:
    best, arg = 0, "no_candidates"
    for key, name in _CONSTRAINT_KEYS:
        if counts.get(key, 0) > best:
            best, arg = counts[key], name
    return arg


def _describe(g: _Log, constraint: str) -> str:
    c = g.counts
    n = c.get("candidates", 0)
    kind = g.action.kind
    if constraint == "no_candidates":
        filt = {k.split(":", 1)[1]: v for k, v in c.items() if k.startswith("filtered:")}
        extra = "; ".join(f"{v} removed by {k.replace('_', ' ')}" for k, v in sorted(filt.items()))
        if kind == "MoveToPick":
            return ("no grasp candidates" + (f" among {c['objects']} objects" if "objects" in c
                                             else "") + (f"; {extra}" if extra else ""))
        if "nothing_picked" in c:
            return "nothing is picked"
        if "already_holding" in c:
            return "the tool already holds objects"
        return "no candidates"
    if constraint == "no_slot":
        return "no free slot on the pallet fits the picked box(es)"
    if constraint == "joint_limits":
        return "target outside the joint limits"
    if constraint == "start_mismatch":
        return "the trajectory does not start at the current joints"
    if constraint == "limits":
        return f"the trajectory breaks the velocity/acceleration limits: {g.note}"
    if constraint == "no_option":
        return "no option can be planned"
    if kind == "MoveTrajectoryByVariable" and constraint == "path":
        names = [k.split(":", 1)[1] for k in c if k.startswith("path:")]
        return "the given trajectory is not collision free" + (
            f" (blocked by {', '.join(sorted(names))})" if names else "")
    what = {"MoveToPick": "reachable grasp", "PalletizationMove": "reachable slot",
            "MoveToObjectPose": "reachable object pose"}.get(kind, "feasible target")
    parts = []
    if c.get("in_collision"):
        names = sorted(((v, k.split(":", 1)[1]) for k, v in c.items()
                        if k.startswith("collision:")), key=lambda e: (-e[0], e[1]))
        shown = ", ".join(f"{nm} ({v})" if len(names) > 1 else nm for v, nm in names[:3])
        more = f" and {len(names) - 3} more" if len(names) > 3 else ""
        parts.append(f"{c['in_collision']} in collision with {shown}{more}")
    if c.get("out_of_reach"):
        parts.append(f"{c['out_of_reach']} out of reach")
    if c.get("path"):
        names = sorted(((v, k.split(":", 1)[1]) for k, v in c.items() if k.startswith("path:")),
                       key=lambda e: (-e[0], e[1]))
        parts.append(f"{c['path']} without a collision-free path"
                     + (" (blocked by " + ", ".join(nm for _, nm in names) + ")" if names else ""))
    if c.get("approach_path"):
        parts.append(f"of which {c['approach_path']} on the straight approach")
    if c.get("branch_limit") or c.get("target_limit"):
        parts.append("search limit reached")
    plural = "candidates" if n != 1 else "candidate"
    return f"no {what} among {n} {plural}" + ("; " + ", ".join(parts) if parts else "")


# --------------------------------------------------------------------------- geometry backend


@dataclass
class MotionOutcome:
    """A planned and time-parameterised motion, or why there is none."""

    ok: bool
    trajectory: Any = None
    certificate: Any = None
    end: Any = None
    blocking: str | None = None
    reason: str = ""
    stats: dict = field(default_factory=dict)
    """The motion planner's details (:attr:`planner.motion.MotionResult.stats`)."""


class RealBackend:
    """IK, collision and motion for the solver, from :mod:`planner.ik`,
    :mod:`planner.collision`, :mod:`planner.motion` and :mod:`planner.timing`.

    ``collision_model`` names the model used during search (``"spheres"``);
    ``certify_model`` the model of the certificates (``"spheres"`` by default,
    ``"mesh"`` for an independent check, much slower).
    """

    def __init__(self, robot, *, obstacles=None, margin: float = 0.005,
                 resolution: float = 0.02, certify_model: str = "spheres"):
        from planner.collision import CollisionWorld

        self.robot = robot
        self.margin = margin
        self.resolution = resolution
        self.certify_model = certify_model
        self._static = CollisionWorld(robot, obstacles=obstacles, margin=margin)

    # -- lifecycle
    def begin(self) -> None:
        """Called at the start of every solve (drops the per-solve caches)."""
        self._ignore_cache: dict[tuple, tuple] = {}

    def prepare(self, state: PlanState) -> None:
        """Fit the sphere models of object shapes not seen before (kept for later solves)."""
        objs = [o for res in state.perception.values() for o in res.get("objects", [])]
        objs += list(state.picked) + list(state.placed)
        seen: set[str] = getattr(self, "_fitted", set())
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
        self._fitted = seen

    def default_cfg(self):
        """The default trajectory config."""
        from planner.motion import TrajectoryConfig

        return TrajectoryConfig()

    @staticmethod
    def cfg_kind(cfg) -> str:
        """``"joint"``, ``"linear"`` or ``"planned"``."""
        return getattr(cfg, "kind", "joint")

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
        is_robot = _robot_test(world)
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
        cache = getattr(w, "_sphere_cache", None)
        if cache is not None and cache is not self._static._sphere_cache:
            self._static._sphere_cache = {**self._static._sphere_cache, **cache}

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
        is_robot = _robot_test(world)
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
        return sorted(set(_pair_names(world, q)) - set(exclude)) or ["unknown"]

    def linear_cfg(self, cfg):
        """The config of a straight line at the same speed (approach of a pick)."""
        return cfg.model_copy(update={"kind": "linear"})

    def direct_cfg(self, cfg):
        """The config of the direct joint line tried before planning (same speed)."""
        return cfg.model_copy(update={"kind": "joint"})

    def _with_ignore(self, world, ignore: dict):
        key = (id(world), tuple(sorted((k, tuple(sorted(v))) for k, v in ignore.items())))
        hit = self._ignore_cache.get(key) if hasattr(self, "_ignore_cache") else None
        if hit is not None and hit[0] is world:
            return hit[1]
        w = self._with_ignore_new(world, ignore)
        if hasattr(self, "_ignore_cache"):
            self._ignore_cache[key] = (world, w)
        return w

    def _with_ignore_new(self, world, ignore: dict):
        w = world.copy()
        for oid, names in ignore.items():
            a = w._attached[oid]
            w.detach(oid)
            w.attach(a.obj, a.tool, a.T_tcp_obj, ignore=set(names) | set(a.ignore))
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
            return MotionOutcome(False, reason=res.reason or "", blocking=_blocking_of(res.reason))
        path = np.asarray(res.path, dtype=float)
        if plan_world is not world and getattr(cfg, "collision", True):
            ok, blocking = self._outside_windows_free(
                world, path, tool, start_world is not None, bool(end_remove or end_ignore),
                max(contact_distance, 2 * self._held_reach(world)))
            if not ok:
                return MotionOutcome(False, reason="outside_window", blocking=blocking)
        return MotionOutcome(True, res.trajectory, res.certificate, path[-1],
                             stats=dict(res.stats))

    @staticmethod
    def _held_reach(world) -> float:
        """How far the sphere model of the held objects reaches past the objects, metres.

        A contact window must be longer than this: a large box's spheres stick out
        several centimetres, so it touches what it leaves (or meets) for that long — twice
        as long along a path that leaves or arrives at 30° from the surface.
        """
        from planner.collision import _object_shape, _sphere_key

        out = 0.0
        for a in getattr(world, "_attached", {}).values():
            base = world._sphere_cache.get(_sphere_key(_object_shape(a.obj, "attached")))
            if base is not None and len(base.radii):
                reach = np.abs(base.centres) + base.radii[:, None] - half_extents(a.obj)
                out = max(out, float(reach.max()) + world.margin)
        return out

    def _outside_windows_free(self, world, path, tool, start: bool, end: bool, d: float):
        """Whether ``path`` is free in ``world`` once out of its start/end contacts.

        The contact at the start may last until the first free configuration, the one
        at the end from the last free one, each over at most ``d`` of TCP travel. The
        sphere model answers first; only where it would refuse the path do the exact
        shapes (coal) decide, so that boxes can be packed side by side.
        """
        from planner.collision import _densify

        Q, _ = _densify(np.asarray(path, dtype=float), self.resolution)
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
        names = _pair_names(world, q)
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


def _robot_test(world):
    """A test for robot bodies (links, the mounted tool) among collision pair names."""
    other = set(world.obstacle_names) | set(world.attached_ids)
    return lambda name: name not in other


def _obstacle_of(a: str, b: str, is_robot, held: set[str]) -> str:
    """The obstacle side of a colliding pair (``self`` for the robot against itself)."""
    if not is_robot(b) and b not in held:
        return b
    if not is_robot(a) and a not in held:
        return a
    return "self" if not ({a, b} & held) else (a if a in held else b)


def _pair_names(world, q) -> list[str]:
    is_robot = _robot_test(world)
    held = set(world.attached_ids)
    return [_obstacle_of(a, b, is_robot, held) for a, b in world.collisions(q)]


def _blocking_of(reason: str | None) -> str | None:
    if not reason:
        return None
    if "↔" in reason:
        return reason.split("↔", 1)[1].split(" at ")[0].strip()
    return None
