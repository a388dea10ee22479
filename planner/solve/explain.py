"""Failure explanation: which action and constraint stopped the search, and why, in words.

The message is made from the counts (data) each action's :class:`ActionLog` gathered.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from planner.actions import MoveToPick, MoveTrajectoryByVariable, RelativeMove
from planner.solve.expanders import expander_for
from planner.solve.nodes import ActionLog
from planner.solve.state import Failure

if TYPE_CHECKING:
    from planner.solve.backend import MotionBackend


def explain(logs: list[ActionLog], stop: str | None, stats: dict, backend: MotionBackend
            ) -> Failure:
    """The :class:`Failure` of a search that found no plan.

    ``stop`` is the constraint that stopped the search early (``time_budget``,
    ``search_limit``) or None; otherwise the deepest action that could not be
    expanded is blamed, with the counts its log gathered. The names of what blocked
    targets in collision are asked of ``backend`` only now.
    """
    logs = sorted(logs, key=lambda g: g.depth)
    if stop is not None:
        last = logs[-1] if logs else None
        label = last.action.label if last else ""
        kind = last.action.kind if last else ""
        what = ("time budget" if stop == "time_budget" else "search limit")
        return Failure(label, kind, stop, dict(stats),
                       f"planning stopped by the {what} while at {kind} {label!r}")
    bad = [g for g in logs if g.constraint == "bad_input"]
    if bad:
        g = bad[0]
        return Failure(g.action.label, g.action.kind, "bad_input", g.counts,
                       f"{g.action.kind} {g.action.label!r}: {g.note}")
    dead = [d for d in logs if d.dead]
    blamed = max(dead, key=lambda d: d.depth) if dead else (logs[-1] if logs else None)
    if blamed is None:
        return Failure("", "", "no_candidates", {}, "nothing to plan")
    g = blamed
    upstream = [u for u in logs if u.depth < g.depth and u.action.moves]
    note = ""
    if upstream:
        u = upstream[-1]
        note = (f" (after {g.expansions} choice(s) of {u.action.kind} {u.action.label!r})"
                if g.expansions > 1 else "")
    collision = None
    for world, q, exclude in g.blocked:
        for n in backend.blocking_names(world, q, exclude):
            g.add(f"collision:{n}")
        if collision is None:
            pairs = backend.blocking_pairs(world, q, exclude)
            collision = {"joints": [float(x) for x in q],
                         "pairs": [{"body": b.body, "other": b.other} for b in pairs[:6]]}
    g.blocked = []
    constraint = g.constraint or _dominant(g.counts)
    return Failure(g.action.label, g.action.kind, constraint, dict(g.counts),
                   f"{g.action.kind} {g.action.label!r}: {_describe(g, constraint)}{note}"
                   f"{_hint(g, constraint)}",
                   collision if constraint == "collision" else None)



_CONSTRAINT_KEYS = (("out_of_reach", "reachability"), ("in_collision", "collision"),
                    ("path", "path"), ("outside_limits", "joint_limits"))


def _dominant(counts: dict[str, int]) -> str:
    best, arg = 0, "no_candidates"
    for key, name in _CONSTRAINT_KEYS:
        if counts.get(key, 0) > best:
            best, arg = counts[key], name
    return arg


def _describe(g: ActionLog, constraint: str) -> str:
    c = g.counts
    n = c.get("candidates", 0)
    if constraint == "no_candidates":
        filt = {k.split(":", 1)[1]: v for k, v in c.items() if k.startswith("filtered:")}
        extra = "; ".join(f"{v} removed by {k.replace('_', ' ')}" for k, v in sorted(filt.items()))
        if isinstance(g.action, MoveToPick):
            return ("no grasp candidates" + (f" among {c['objects']} objects" if "objects" in c
                                             else "") + (f"; {extra}" if extra else ""))
        if "nothing_picked" in c:
            return "nothing is picked"
        if "already_holding" in c:
            return "the tool already holds objects"
        return "no candidates"
    if constraint == "no_slot":
        return g.note or "no free slot on the pallet fits the picked box(es)"
    if constraint == "joint_limits":
        return "target outside the joint limits"
    if constraint == "start_mismatch":
        return "the trajectory does not start at the current joints"
    if constraint == "limits":
        return f"the trajectory breaks the velocity/acceleration limits: {g.note}"
    if constraint == "no_option":
        return "no option can be planned"
    if isinstance(g.action, MoveTrajectoryByVariable) and constraint == "path":
        blockers = [k.split(":", 1)[1] for k in c if k.startswith("path:")]
        return "the given trajectory is not collision free" + (
            f" (blocked by {', '.join(sorted(blockers))})" if blockers else "")
    what = expander_for(g.action).target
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
        blocked = ("blocked by " + ", ".join(nm for _, nm in names)) if names else ""
        # ``path`` counts motions (one per IK solution of a target): the candidates left
        # after reach and collision are the ones that had no path.
        left = n - c.get("in_collision", 0) - c.get("out_of_reach", 0)
        tried = c["path"]
        if 0 < left < tried:
            parts.append(f"{left} without a collision-free path ({tried} motions tried"
                         + (f"; {blocked}" if blocked else "") + ")")
        else:
            parts.append(f"{tried} without a collision-free path"
                         + (f" ({blocked})" if blocked else ""))
    if c.get("approach_path"):
        parts.append(f"of which {c['approach_path']} on the straight approach")
    if c.get("branch_limit") or c.get("target_limit"):
        parts.append("search limit reached")
    plural = "candidates" if n != 1 else "candidate"
    return f"no {what} among {n} {plural}" + ("; " + ", ".join(parts) if parts else "")


def _hint(g: ActionLog, constraint: str) -> str:
    """Advice for a failure whose usual cause the counts show, or ""."""
    if (isinstance(g.action, RelativeMove) and g.counts.get("tool_z_down")
            and constraint in ("collision", "path")):
        return (". The offset is along the tool's axes (`frame`: tool), and the tool's z "
                "points down here, so it moves the tool down: to lift, use the world frame "
                "(`frame`: world)")
    return ""
