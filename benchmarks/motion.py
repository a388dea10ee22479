"""Motion planning and time parameterisation speed, beside the plain way.

Planned motions on ``benchmarks/problems/ur5_random.json`` (100 UR5 problems among 10
obstacles):

* ours — :func:`planner.motion.plan_motion` (kind ``planned``): the direct line in one
  batched check, else OMPL RRTConnect with batched segment checks on the sphere model
  (and on the meshes where the spheres touch, when an endpoint needs it or the spheres
  find nothing within half the budget), then bounded shortcutting; each path re-checked
  on the meshes before it counts. Worlds are built and packed before timing;
* plain — OMPL RRTConnect with a Python validity callback on the meshes (pinocchio +
  coal, no broadphase), OMPL's own discrete motion checks at the same resolution, and
  unbounded ``simplifySolution``.

Time parameterisation of the solved paths: ours (rest-to-rest trapezoids on the
checked polyline) beside ruckig (rest-to-rest per segment, phase-synchronised, so on
the same polyline) and TOPP-RA (spline through the waypoints, 100 grid points —
faster motions, but it leaves the checked polyline).

CPU time of this process (``time.process_time``: the machine is shared); medians.

    .venv/bin/python benchmarks/motion.py [--plain N] [--quick]
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from planner.bench_motion import (  # noqa: E402
    _obstacles,
    load_problems,
    mesh_recheck,
    prepare_world,
    problem_robot,
)
from planner.collision import CollisionWorld  # noqa: E402
from planner.motion import RESOLUTION, TrajectoryConfig, path_length, plan_motion  # noqa: E402
from planner.timing import DEFAULT_DT, check_limits, time_parameterize  # noqa: E402

PROBLEMS = ROOT / "benchmarks" / "problems" / "ur5_random.json"


def ours(robot, problems, worlds):
    cfg = TrajectoryConfig(kind="planned", max_planning_s=1.0)
    plan_motion(worlds[0].copy(), robot, np.array(problems[0].start),
                np.array(problems[0].goal), cfg)  # warm-up (JIT, imports)
    timed = []
    for i, (p, w) in enumerate(zip(problems, worlds, strict=True)):
        t = time.process_time()
        res = plan_motion(w, robot, np.array(p.start), np.array(p.goal), cfg, seed=i)
        timed.append((res, time.process_time() - t))
    rows = []  # re-checked after all plans: a re-check between plans slows the next one
    for (res, cpu), p, w in zip(timed, problems, worlds, strict=True):
        ok = res.ok and mesh_recheck(w, res.path, 0.005)[0]
        rows.append({"ok": ok, "cpu": cpu, "wall": res.planning_s, "res": res,
                     "method": res.stats.get("method"), "model": res.stats.get("model", "spheres"),
                     "endpoints": not (w.config_free(np.array(p.start))
                                       and w.config_free(np.array(p.goal)))})
    return rows


def plain(robot, problems, worlds, budget: float = 1.0):
    from ompl import base as ob
    from ompl import geometric as og

    rows = []
    dof = robot.dof
    for p, w in zip(problems, worlds, strict=True):
        mesh = w.mesh_model()
        space = ob.RealVectorStateSpace(dof)
        b = ob.RealVectorBounds(dof)
        for i in range(dof):
            b.setLow(i, float(robot.lower[i]))
            b.setHigh(i, float(robot.upper[i]))
        space.setBounds(b)
        ss = og.SimpleSetup(space)

        def valid(s, mesh=mesh):
            return not mesh.in_collision(np.array(s[0:dof]))

        ss.setStateValidityChecker(valid)
        si = ss.getSpaceInformation()
        si.setStateValidityCheckingResolution(RESOLUTION / space.getMaximumExtent())
        st, gl = space.allocState(), space.allocState()
        for i in range(dof):
            st[i], gl[i] = float(p.start[i]), float(p.goal[i])
        ss.setStartAndGoalStates(st, gl)
        ss.setPlanner(og.RRTConnect(si))
        ss.setup()
        t = time.process_time()
        solved = bool(ss.solve(budget)) and ss.haveExactSolutionPath()
        t_plan = time.process_time() - t
        t_simp = 0.0
        length = None
        if solved:
            t = time.process_time()
            ss.simplifySolution()
            t_simp = time.process_time() - t
            path = ss.getSolutionPath()
            Q = np.array([path.getState(k)[0:dof] for k in range(path.getStateCount())])
            length = path_length(Q)
        rows.append({"ok": solved, "plan": t_plan, "simplify": t_simp, "length": length})
    return rows


def timing(robot, paths):
    import ruckig
    import toppra
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    vmax, amax = robot.vmax, robot.amax

    def ours_tp(P):
        return time_parameterize(P, vmax, amax)

    def ruckig_tp(P):
        # rest to rest on each segment, phase-synchronised (straight in joint space)
        otg = ruckig.Ruckig(robot.dof)
        inp, traj = ruckig.InputParameter(robot.dof), ruckig.Trajectory(robot.dof)
        inp.max_velocity, inp.max_acceleration = vmax.tolist(), amax.tolist()
        inp.max_jerk = [1e4] * robot.dof
        inp.synchronization = ruckig.Synchronization.Phase
        total, samples = 0.0, 0
        for a, b in zip(P[:-1], P[1:], strict=True):
            inp.current_position, inp.target_position = a.tolist(), b.tolist()
            inp.current_velocity = inp.current_acceleration = [0.0] * robot.dof
            inp.target_velocity = inp.target_acceleration = [0.0] * robot.dof
            otg.calculate(inp, traj)
            d = traj.duration
            for t in np.arange(0.0, d, DEFAULT_DT):
                traj.at_time(float(t))
                samples += 1
            total += d
        return total

    def toppra_tp(P):
        s = np.linspace(0, 1, len(P))
        path = toppra.SplineInterpolator(s, P)
        pc_v = constraint.JointVelocityConstraint(np.stack([-vmax, vmax], axis=1))
        pc_a = constraint.JointAccelerationConstraint(np.stack([-amax, amax], axis=1))
        inst = algo.TOPPRA([pc_v, pc_a], path, gridpoints=np.linspace(0, 1, 101),
                           parametrizer="ParametrizeConstAccel")
        jnt = inst.compute_trajectory()
        if jnt is None:
            return math.nan
        ts = np.arange(0.0, jnt.duration, DEFAULT_DT)
        jnt(ts), jnt(ts, 1), jnt(ts, 2)
        return jnt.duration

    out = {}
    for name, fn in (("ours", ours_tp), ("ruckig", ruckig_tp), ("toppra", toppra_tp)):
        cpu, dur = [], []
        for P in paths:
            t = time.process_time()
            r = fn(P)
            cpu.append(time.process_time() - t)
            dur.append(r.duration if hasattr(r, "duration") else r)
        out[name] = (statistics.median(cpu), statistics.median(d for d in dur if d == d))
    ok = all(not check_limits(ours_tp(P), vmax, amax) for P in paths)
    return out, ok


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plain", type=int, default=30, help="problems for the plain way")
    ap.add_argument("--quick", action="store_true", help="first 30 problems only")
    args = ap.parse_args(argv)
    pf = load_problems(PROBLEMS)
    robot = problem_robot(pf, PROBLEMS)
    problems = pf.problems[:30] if args.quick else pf.problems
    worlds = [CollisionWorld(robot, obstacles=_obstacles(p)) for p in problems]
    for w in worlds:  # built before timing, as the plain way's mesh models are
        prepare_world(w)

    rows = ours(robot, problems, worlds)
    n = len(rows)
    solved = [r for r in rows if r["ok"]]
    feasible = [r for r in rows if not r["endpoints"]]
    med_cpu = statistics.median(r["cpu"] for r in rows)
    rrt = [r for r in rows if r["method"] == "rrtconnect"]
    print(f"Planned motion, UR5 among 10 obstacles, {n} problems ({PROBLEMS.name})")
    print(f"  ours:  solved {len(solved)}/{n} = {100 * len(solved) / n:.0f}% within 1 s "
          f"(mesh re-checked); {n - len(feasible)} have start/goal in collision on the sphere "
          f"model; {sum(r['model'] == 'spheres+mesh' for r in solved)} solved with the meshes "
          f"where the spheres touch")
    print(f"         median {med_cpu * 1e3:.2f} ms CPU per problem "
          f"(wall {statistics.median(r['wall'] for r in rows) * 1e3:.2f} ms); "
          f"direct line {sum(r['method'] == 'direct' for r in rows)}, RRTConnect {len(rrt)}")
    if rrt:
        st = [r["res"].stats for r in rrt if r["res"].ok]
        print(f"         RRTConnect problems: median {statistics.median(r['cpu'] for r in rrt) * 1e3:.2f}"
              f" ms CPU; OMPL {statistics.median(s['ompl_s'] for s in st) * 1e3:.2f} ms, "
              f"shortcut {statistics.median(s['shortcut_s'] for s in st) * 1e3:.2f} ms; "
              f"length {statistics.median(s['length_before'] for s in st):.2f} → "
              f"{statistics.median(s['length_after'] for s in st):.2f} rad")
    k = min(args.plain, n)
    if k > 0:
        base = plain(robot, problems[:k], worlds[:k])
        p_ok = [r for r in base if r["ok"]]
        o_med = statistics.median(r["cpu"] for r in rows[:k])
        p_med = statistics.median(r["plan"] + r["simplify"] for r in base)
        print(f"  plain (first {k} problems): RRTConnect + mesh callback + unbounded simplify: "
              f"solved {len(p_ok)}/{k}")
        if p_ok:
            print(f"         median plan {statistics.median(r['plan'] for r in p_ok) * 1e3:.1f} "
                  f"ms + simplify {statistics.median(r['simplify'] for r in p_ok) * 1e3:.1f} ms; "
                  f"length {statistics.median(r['length'] for r in p_ok):.2f} rad")
        print(f"  same {k} problems: ours {o_med * 1e3:.2f} ms vs plain {p_med * 1e3:.1f} ms "
              f"median → ratio {p_med / o_med:.1f}×   (target ≤ 2 ms median, ≥ 99 % within 1 s)")
    else:
        print("  plain: not run (--plain 0), so no ratio")

    paths = [r["res"].path for r in solved]
    t, ok = timing(robot, paths)
    print(f"Time parameterisation of the {len(paths)} solved paths "
          f"(samples every {DEFAULT_DT * 1e3:.0f} ms)")
    for name in ("ours", "ruckig", "toppra"):
        cpu, dur = t[name]
        print(f"  {name:<7} {cpu * 1e6:9.0f} µs per path   median duration {dur:5.2f} s   "
              f"ratio {cpu / t['ours'][0]:6.1f}× our time")
    print(f"  ours within the limits incl. finite differences on every path: {ok}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
