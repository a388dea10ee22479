"""Per-action expanders: how each action kind turns a search node into branches.

An expander is registered for a :mod:`planner.actions` class with :func:`expander`,
which also records the plan-state components the action *sets* and those its set
of targets *depends on* (conflict-directed backjumping reads both), and the noun
failures use for its targets ("no reachable grasp among …"). An expander is a
generator ``fn(planner, action, node, log, place_end)`` of :class:`Branch` es, best
first; ``place_end`` says whether a place follows (the held objects may then touch
what they are put on at the end of the motion).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, is_dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from planner import pallet as pallet_mod
from planner import pattern as pattern_mod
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
    as_matrix,
    unit_direction,
)
from planner.geometry import Pose, inverse, pose_matrix, rot_z, translation
from planner.grasps import generate_candidates, half_extents
from planner.solve.backend import MotionOutcome
from planner.solve.nodes import ActionLog, Alt, Branch, Node, Reached
from planner.solve.state import StepPlan, matrix_list

if TYPE_CHECKING:
    from planner.solve.search import Planner

ExpandFn = Callable[..., Iterator[Branch]]
"""``fn(planner, action, node, log, place_end)`` for the action class it is registered for."""


@dataclass(frozen=True)
class Expander:
    """How the search expands one action class."""

    fn: ExpandFn
    sets: tuple[str, ...]
    """State components the action changes."""
    depends: tuple[str, ...]
    """State components its set of targets depends on (before any check: what a target
    check or a path reads is recorded while it runs)."""
    target: str = "feasible target"
    """What a failure calls its targets: "no {target} among n candidates"."""


EXPANDERS: dict[type[Action], Expander] = {}
"""Every registered expander, by action class."""

STATE_COMPONENTS = ("jps", "prev_T", "held", "world", "tool", "pallet", "pattern")
"""The plan-state components a failure can depend on."""
_MOTION_SETS = ("jps", "prev_T")


def expander(cls: type[Action], *, sets: tuple[str, ...], depends: tuple[str, ...],
             target: str = "feasible target") -> Callable[[ExpandFn], ExpandFn]:
    """Register the decorated function as the expander of action class ``cls``."""
    unknown = (set(sets) | set(depends)) - set(STATE_COMPONENTS)
    if unknown:
        raise ValueError(f"expander({cls.__name__}): unknown state components {sorted(unknown)}")

    def register(fn: ExpandFn) -> ExpandFn:
        if cls in EXPANDERS:
            raise ValueError(f"expander({cls.__name__}): registered twice")
        EXPANDERS[cls] = Expander(fn, tuple(sets), tuple(depends), target)
        return fn

    return register


def expander_for(a: Action) -> Expander:
    """The expander of ``a``'s class (or of its nearest registered base class)."""
    for cls in type(a).__mro__:
        spec = EXPANDERS.get(cls)
        if spec is not None:
            return spec
    raise ActionError(f"{a.label}: no planner support for action kind {a.kind}")


# --------------------------------------------------------------------------- movement


@expander(MoveJoint, sets=_MOTION_SETS, depends=("tool",))
def _move_joint(p: Planner, a: MoveJoint, node: Node, lg: ActionLog, place_end: bool):
    q = np.asarray(a.target, dtype=float)
    if q.shape != (p.robot.dof,) or not np.all(np.isfinite(q)):
        raise ActionError(f"{a.label}.target: expected {p.robot.dof} finite joint values")
    if not p.robot.within_limits(q):
        lg.constraint = "joint_limits"
        lg.add("outside_limits")
        return
    tool = node.state.active_tool
    for r in p.reach(a, node, iter([Alt(None, q)]), tool, a.cfg, place_end, lg):
        n2 = p.moved_node(node, r, tool)
        yield Branch(p.step(a, r, tool, n2), n2)


@expander(MovePose, sets=_MOTION_SETS, depends=("tool",))
def _move_pose(p: Planner, a: MovePose, node: Node, lg: ActionLog, place_end: bool):
    T = as_matrix(a.target, f"{a.label}.target")
    tool = node.state.active_tool if a.tool is None else int(a.tool)
    if not 0 <= tool < len(p.robot.tools):
        raise ActionError(f"{a.label}.tool: no tool {tool}")
    for r in p.reach(a, node, iter([Alt(T)]), tool, a.cfg, place_end, lg):
        n2 = p.moved_node(node, r, tool)
        yield Branch(p.step(a, r, tool, n2), n2)


@expander(RelativeMove, sets=_MOTION_SETS, depends=("tool", "prev_T"))
def _relative(p: Planner, a: RelativeMove, node: Node, lg: ActionLog, place_end: bool):
    off = as_matrix(a.offset, f"{a.label}.offset")
    prev = node.prev_T
    if a.frame == "tool":
        T = prev @ off
        # an offset up its own z that goes down in the world (the tool points down): a lift
        # in the wrong frame, named if it fails (explain's hint)
        d = off[:3, 3]
        if d[2] > 0 and (prev[:3, :3] @ d)[2] < -0.5 * float(np.linalg.norm(d)):
            lg.add("tool_z_down")
    else:
        T = np.eye(4)
        T[:3, :3] = off[:3, :3] @ prev[:3, :3]
        T[:3, 3] = prev[:3, 3] + off[:3, 3]
    tool = node.state.active_tool
    for r in p.reach(a, node, iter([Alt(T)]), tool, a.cfg, place_end, lg):
        n2 = p.moved_node(node, r, tool)
        yield Branch(p.step(a, r, tool, n2), n2)


@expander(MoveToObjectPose, sets=(*_MOTION_SETS, "pattern"), depends=("tool", "held", "pattern"),
          target="reachable object pose")
def _object_pose(p: Planner, a: MoveToObjectPose, node: Node, lg: ActionLog,
                 place_end: bool):
    st = node.state
    if not st.picked:
        lg.constraint = "no_candidates"
        lg.add("nothing_picked")
        return
    if a.pattern is not None:
        yield from _pattern_slot(p, a, node, lg, place_end)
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
        Alt(T_obj @ rot_z(2 * math.pi * k / n) @ T_obj_tcp, meta={"k": k}) for k in range(n)
    )
    for r in p.reach(a, node, alts, tool, a.cfg, place_end, lg):
        n2 = p.moved_node(node, r, tool)
        yield Branch(p.step(a, r, tool, n2, symmetry=r.alt.meta["k"],
                            objects=[o["id"] for o in st.picked]), n2)


def _pattern_slot(p: Planner, a: MoveToObjectPose, node: Node, lg: ActionLog,
                  place_end: bool):
    """MoveToObjectPose onto a place pattern: the free slots in order, the first reachable."""
    st = node.state
    assert a.pattern is not None
    g = pattern_mod.grid(a.pattern, f"{a.label}.pattern")
    pstate = st.patterns.get(g.name)
    if pstate is None:
        pstate = pattern_mod.new_state(g)
    pattern_mod.check_state(pstate, g, f"{g.name}_state")
    free = pattern_mod.free_slots(pstate, g)
    lg.add("slots", len(free))
    if not free:
        lg.constraint = "no_slot"
        size = f"{g.rows} rows × {g.columns} columns" + (
            f" × {g.layers} layers" if g.layers > 1 else "")
        lg.note = (f"pattern {g.name!r} is full: all {g.slots} slots are taken ({size}; "
                   f"see `{g.name}_state`)")
        return
    ref = st.picked[0]
    # the part rests on the slot: its centre half its height above the slot's pose
    up = translation(0.0, 0.0, float(half_extents(ref)[2]))
    T_obj_tcp = inverse(np.asarray(ref["T_tcp_obj"], dtype=float))
    n = _symmetry_order(ref)
    tool = st.active_tool
    alts = (Alt(g.slot_pose(k) @ rot_z(2 * math.pi * j / n) @ up @ T_obj_tcp,
                meta={"k": j, "slot": k})
            for k in free for j in range(n))
    for r in p.reach(a, node, alts, tool, a.cfg, place_end, lg):
        k = r.alt.meta["slot"]
        st2 = st.copy()
        st2.patterns[g.name] = pattern_mod.take(pstate, g, k, [o["id"] for o in st.picked])
        n2 = p.moved_node(node, r, tool, state=st2)
        row, col, layer = g.where(k)
        yield Branch(p.step(a, r, tool, n2, symmetry=r.alt.meta["k"],
                            objects=[o["id"] for o in st.picked],
                            slot={"pattern": g.name, "slot": k, "row": row, "column": col,
                                  "layer": layer}), n2)


# --------------------------------------------------------------------------- picking


@expander(MoveToPick, sets=("jps", "prev_T", "held", "world", "tool"),
          depends=("tool", "held", "world", "prev_T"), target="reachable grasp")
def _pick(p: Planner, a: MoveToPick, node: Node, lg: ActionLog, place_end: bool):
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
        result, list(p.robot.tools), types=a.types, min_objects=a.min_objects,
        max_objects=a.max_objects, tool=a.tool, max_tilt=a.max_tilt,
        T_world_tcp_now=node.prev_T, where=f"{a.srv_id}_perception",
        parsed=p.parsed_perception(result),
    )
    for k, v in fc.filtered.items():
        lg.add(f"filtered:{k}", v)
    if not cands:
        lg.constraint = "no_candidates"
        lg.add("objects", fc.total_objects)
        return
    approach = float(a.approach)
    if approach > 0:  # the motion of cfg ends at the pre-grasp pose, clear of the object
        d = unit_direction(a.approach_direction, f"{a.label}.approach_direction")
        back = translation(*(-approach * d))
        alts = (Alt(c.T_world_tcp @ back, tool=c.tool, meta={"c": c}) for c in cands)
    else:
        alts = (Alt(c.T_world_tcp, remove=tuple(c.ids), tool=c.tool, meta={"c": c})
                for c in cands)
    # when every candidate uses one tool, the choice does not decide the tool
    prov = {"tool": node.prov.get("world", -1)} if len({c.tool for c in cands}) == 1 else None
    for reached in p.reach(a, node, alts, st.active_tool, a.cfg, False, lg):
        c = reached.alt.meta["c"]
        r: Reached | None = reached
        if approach > 0:
            r = _descend(p, a, node, reached, c, approach, lg)
        if r is None:
            continue
        br: Branch | None = _picked_branch(p, a, node, r, c)
        if a.retreat > 0 and br is not None:
            br = _retreat(p, a, br, c, lg)
        if br is None:
            continue
        br.prov = prov
        yield br


def _descend(p: Planner, a: MoveToPick, node: Node, r: Reached, c, approach: float,
             lg: ActionLog) -> Reached | None:
    """The straight line from the pre-grasp configuration onto the grasp, appended."""
    b = p.backend
    ids = tuple(c.ids)
    m = b.motion(
        node.view(b, (), c.tool), r.q, c.T_world_tcp, b.linear_cfg(p.resolve_cfg(a.cfg)),
        c.tool, seed=p.count_motion(a), linear=True,
        end_remove=ids, end_world=node.view(b, ids, c.tool),
        contact_distance=max(p.contact_distance, approach),
    )
    if not m.ok:
        p.path_failed(lg, m)
        lg.add("approach_path")
        return None
    both = MotionOutcome(True, _concat(r.motion.trajectory, m.trajectory),
                         _merge_certificates(r.motion.certificate, m.certificate), m.end)
    return Reached(r.alt, np.asarray(m.end, dtype=float), r.rank, both, {})


def _retreat(p: Planner, a: MoveToPick, br: Branch, c, lg: ActionLog) -> Branch | None:
    """The straight line out of the grasp, the objects held, appended to the pick's step."""
    b = p.backend
    n = br.node
    dist = float(a.retreat)
    v = dist * unit_direction(a.retreat_direction, f"{a.label}.retreat_direction")
    T0 = c.T_world_tcp
    if a.retreat_frame == "grasp":
        T1 = T0 @ translation(*v)
    else:
        T1 = T0.copy()
        T1[:3, 3] = T0[:3, 3] + v
    m = b.motion(
        n.world, n.state.jps, T1, b.linear_cfg(p.resolve_cfg(a.cfg)), c.tool,
        seed=p.count_motion(a), linear=True, start_world=n.start_contact,
        contact_distance=max(p.contact_distance, dist),
    )
    if not m.ok:
        p.path_failed(lg, m)
        lg.add("retreat_path")
        return None
    st = n.state.copy()
    st.jps = np.asarray(m.end, dtype=float)
    n2 = Node(st, n.world, T1, start_contact=n.start_contact)
    first = br.step.trajectory
    step = replace(
        br.step, trajectory=_concat(first, m.trajectory),
        certificate=_merge_certificates(br.step.certificate, m.certificate),
        target_tcp=T1, target_q=st.jps, state_after=st,
        grasp_point=len(first.t) - 1 if first is not None else 0,
    )
    return Branch(step, n2)


def _picked_branch(p: Planner, a: MoveToPick, node: Node, r: Reached, c) -> Branch:
    st = node.state.copy()
    ids = set(c.ids)
    res = dict(st.perception[a.srv_id])
    res["objects"] = [o for o in res["objects"] if o["id"] not in ids]
    st.perception[a.srv_id] = res
    picked = []
    for o, T in zip(c.objects, c.T_tcp_obj, strict=True):
        d = dict(o)
        d["tool"] = c.tool
        d["T_tcp_obj"] = matrix_list(T)
        d["srv_id"] = a.srv_id
        d["outputs"] = list(c.outputs)
        picked.append(d)
    st.picked = picked
    st.active_tool = c.tool
    st.jps = r.q
    w_pick = node.view(p.backend, tuple(c.ids), c.tool)
    world, contact = p.backend.attach(w_pick, picked, c.tool, r.q)
    n2 = Node(st, world, c.T_world_tcp, start_contact=contact)
    step = p.step(a, r, c.tool, n2, objects=list(c.ids), grasp=c.grasp,
                  symmetry=c.symmetry, zones=list(c.zones), outputs=list(c.outputs))
    return Branch(step, n2)


@expander(PlaceObject, sets=("held", "world"), depends=("held", "prev_T"))
def _place(p: Planner, a: PlaceObject, node: Node, lg: ActionLog, place_end: bool):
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
    world, contact = p.backend.detach(node.world, placed, st.jps)
    n2 = Node(st, world, node.prev_T, start_contact=contact)
    step = StepPlan(a.label, a.kind, objects=[o["id"] for o in placed], state_after=st,
                    target_q=st.jps, target_tcp=node.prev_T, tool=st.active_tool)
    yield Branch(step, n2)


# --------------------------------------------------------------------------- palletising


@expander(PalletizationMove, sets=("jps", "prev_T", "pallet"),
          depends=("tool", "held", "pallet"), target="reachable slot")
def _palletize(p: Planner, a: PalletizationMove, node: Node, lg: ActionLog,
               place_end: bool):
    st = node.state
    if not st.picked:
        lg.constraint = "no_candidates"
        lg.add("nothing_picked")
        return
    pstate = st.pallets.get(a.pallet)
    if pstate is None:
        cell_pallets = {pl.name: pl for pl in p.robot.cell.pallets}
        if a.pallet not in cell_pallets:
            raise ActionError(f"{a.label}.pallet: no pallet {a.pallet!r} in the plan state "
                              f"or the cell")
        pstate = pallet_mod.new_state(cell_pallets[a.pallet])
    pallet_mod.check_state(pstate, f"{a.pallet}_state")
    if a.pattern is not None:
        pstate = pallet_mod.with_service_pattern(pstate, a.pattern, f"{a.label}.pattern")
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
                    yield Alt(T, meta={"slot": s, "k": k, "T_slot": T})
                    continue
                Tw = T.copy()  # offset in world axes, about the TCP point
                Tw[:3, :3] = off[:3, :3] @ T[:3, :3]
                Tw[:3, 3] = T[:3, 3] + off[:3, 3]
                yield Alt(Tw, meta={"slot": s, "k": k, "T_slot": T})

    T_wp_inv = inverse(pallet_mod.T_world_pallet(pstate))
    for r in p.reach(a, node, alts(), tool, a.cfg, off is None, lg):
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
        n2 = p.moved_node(node, r, tool, state=st2)
        step = p.step(a, r, tool, n2, slot=s.to_json(pstate), symmetry=r.alt.meta["k"],
                      objects=[o["id"] for o in st.picked])
        yield Branch(step, n2)


# --------------------------------------------------------------------------- given trajectory


@expander(MoveTrajectoryByVariable, sets=_MOTION_SETS,
          depends=("jps", "world", "held", "tool"))
def _by_variable(p: Planner, a: MoveTrajectoryByVariable, node: Node, lg: ActionLog,
                 place_end: bool):
    from planner.timing import Trajectory, check_limits

    try:
        traj = Trajectory.from_wire(a.trajectory)
    except ValueError as e:
        raise ActionError(f"{a.label}.{e}") from None
    if traj.joint_names != list(p.robot.joint_names):
        raise ActionError(f"{a.label}.trajectory.joint_names: expected "
                          f"{p.robot.joint_names}, got {traj.joint_names}")
    lg.add("candidates")
    if np.max(np.abs(traj.q[0] - node.state.jps)) > 1e-3:
        lg.constraint = "start_mismatch"
        lg.add("start_mismatch")
        return
    if not all(p.robot.within_limits(q) for q in traj.q):
        lg.constraint = "joint_limits"
        lg.add("outside_limits")
        return
    bad = check_limits(traj, p.robot.vmax, p.robot.amax, tol=1e-6)
    if bad:
        lg.constraint = "limits"
        lg.add("limits")
        lg.note = bad[0]
        return
    p.count_motion(a)
    ok, cert, blocking = p.backend.check_path(node.world, traj.q, node.start_contact,
                                              p.contact_distance, node.state.active_tool)
    if not ok:
        lg.add("path")
        if blocking:
            lg.add(f"path:{blocking}")
        return
    q = traj.q[-1].copy()
    st = node.state.copy()
    st.jps = q
    tool = st.active_tool
    n2 = Node(st, node.world, p.robot.fk_tcp(q, tool))
    yield Branch(StepPlan(a.label, a.kind, trajectory=traj, certificate=cert, tool=tool,
                           target_tcp=n2.prev_T, state_after=st, target_q=q), n2)


# --------------------------------------------------------------------------- helpers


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
    if a is None or b is None or not is_dataclass(a):
        return a if b is None else (b if a is None else a)
    c: Any = a
    d: Any = b
    return replace(
        c, ok=c.ok and d.ok, resolution=max(c.resolution, d.resolution),
        margin=min(c.margin, d.margin), min_clearance=min(c.min_clearance, d.min_clearance),
        checked_configs=c.checked_configs + d.checked_configs,
        first_collision=c.first_collision or d.first_collision,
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
    d = hi - lo
    dims = (float(d[0]), float(d[1]), float(d[2]))
    return dims, T_t0 @ pose_matrix((lo + hi) / 2)
