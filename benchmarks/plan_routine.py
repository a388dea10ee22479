"""Bin-picking plan-routine benchmark (issue 4): full, time-parameterised plans, median time.

The routine, on cell ``ur5_bin`` (UR5 with a suction cup), for a perception result of
20 objects × 16 grasps each (synthetic, in the contract format, a new layout per scene):

    MoveToPick (joint line) → RelativeMove lift 25 cm (Cartesian line, world z)
    → MoveToObjectPose onto the tray, by object type (planned) → PlaceObject
    → RelativeMove retreat 10 cm (Cartesian line, tool z)

*Ours*: :class:`planner.solve.Planner` — lazy candidates, batched IK, sphere-model
collision checks, direct lines before sampling-based planning, bounded shortcutting.

*Plain*: the same search done the plain way — every candidate of an action checked
(IK and collision at every IK solution) before any path is planned, every check on the
meshes (pinocchio + coal), planned motions without the direct-line shortcut, and path
simplification run for 200 shortcut rounds with no time bound.

Prints the median planning time of each beside the ratio; ``--json`` prints one document.
Single thread; run it on an otherwise idle machine for stable figures.

``--robot NAME`` ports the routine to an arm no shipped cell uses (``ur5_gripper``: a UR5
with a two-finger gripper, ``xarm7``: a 7-joint xArm), given only as URDF + SRDF: the
cell ``ur5_bin`` with its robot replaced, home found by IK above the bin. The ported
routine runs beside the UR5 one in the same run, and their ratio is printed.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from planner.actions import MoveToObjectPose, MoveToPick, PlaceObject, RelativeMove  # noqa: E402
from planner.cell import RobotSpec, load_cell, robot_data_dir  # noqa: E402
from planner.geometry import Pose  # noqa: E402
from planner.grasps import synthetic_bin_perception  # noqa: E402
from planner.motion import TrajectoryConfig, check_limits, shortcut  # noqa: E402
from planner.motion import _densify as densify  # noqa: E402
from planner.robot import load_robot  # noqa: E402
from planner.solve import MotionOutcome, Planner, PlanState, RealBackend  # noqa: E402

TRAY_TOP = 0.10  # the tray of ur5_bin: a box centred at z = 0.05 with half height 0.05


def skeleton() -> list:
    """The plan-routine's actions."""
    lin = TrajectoryConfig(kind="linear")
    put = {
        t: {"position": [0.05, 0.55, TRAY_TOP + hz + 0.002], "orientation": [1.0, 0.0, 0.0, 0.0]}
        for t, hz in (("part_a", 0.015), ("part_b", 0.02))
    }
    return [
        MoveToPick("pick", "camera", TrajectoryConfig(kind="joint")),
        RelativeMove("lift", Pose(position=(0.0, 0.0, 0.25)), "world", lin),
        MoveToObjectPose("transfer", put, TrajectoryConfig(kind="planned")),
        PlaceObject("place"),
        RelativeMove("retreat", Pose(position=(0.0, 0.0, -0.10)), "tool", lin),
    ]


# --------------------------------------------------------------------------- the plain way


class MeshWorld:
    """A collision world answering every check on the meshes (coal), one configuration at a
    time; everything else is delegated to the wrapped :class:`CollisionWorld`."""

    def __init__(self, inner):
        self._w = inner

    def __getattr__(self, name):
        return getattr(self._w, name)

    def copy(self):
        return MeshWorld(self._w.copy())

    def config_free(self, q) -> bool:
        return not self._w.mesh_model().in_collision(np.asarray(q, dtype=float))

    def configs_free(self, Q) -> np.ndarray:
        return np.array([self.config_free(q) for q in np.atleast_2d(Q)], dtype=bool)

    def path_free(self, path, resolution: float = 0.02) -> bool:
        return all(self.config_free(q) for q in densify(np.asarray(path, float), resolution))

    def segment_free(self, q0, q1, resolution: float = 0.02) -> bool:
        return self.path_free(np.stack([q0, q1]), resolution)

    def collisions(self, q):
        return self._w.mesh_model().colliding_pairs(np.asarray(q, dtype=float))


class PlainBackend(RealBackend):
    """:class:`RealBackend` on :class:`MeshWorld` worlds with unbounded simplification."""

    def world_for(self, state):
        return MeshWorld(super().world_for(state))

    def motion(self, world, q0, goal, cfg, tool, **kw) -> MotionOutcome:
        m = super().motion(world, q0, goal, cfg, tool, **kw)
        if m.ok and self.cfg_kind(cfg) == "planned" and len(m.trajectory) > 2:
            from planner.timing import time_parameterize

            path, _ = shortcut(world, m.trajectory.q, self.resolution, rounds=200,
                               max_s=float("inf"))
            vmax, amax = self.robot.vmax * cfg.speed, self.robot.amax * cfg.acceleration
            traj = time_parameterize(path, vmax, amax, joint_names=self.robot.joint_names)
            m = MotionOutcome(True, traj, m.certificate, path[-1])
        return m


# --------------------------------------------------------------------------- run


class PackTimer:
    """Measures the time spent building collision worlds' packed arrays (a world is packed
    again after every change: an object picked, attached, placed, a contact ignored)."""

    def __init__(self):
        from planner.collision import CollisionWorld

        self.s = 0.0
        self.n = 0
        orig = CollisionWorld._packed
        timer = self

        def timed(world):
            if world._pack is not None:
                return world._pack
            t = time.perf_counter()
            try:
                return orig(world)
            finally:
                timer.s += time.perf_counter() - t
                timer.n += 1

        CollisionWorld._packed = timed

    def take(self) -> tuple[float, int]:
        out = (self.s, self.n)
        self.s, self.n = 0.0, 0
        return out


PACK = PackTimer()


def run(planner: Planner, robot, scenes: list[dict], repeats: int) -> dict:
    times, cpu, ok, stats, durations, problems = [], [], 0, [], [], []
    packs, pack_s = [], []
    for perception in scenes:
        for _ in range(repeats):
            state = PlanState(jps=robot.home.copy(), perception={"camera": perception})
            PACK.take()
            c0 = time.process_time()
            res = planner.solve(state, skeleton(), time_budget_s=30.0)
            cpu.append(time.process_time() - c0)
            ps, pn = PACK.take()
            pack_s.append(ps)
            packs.append(pn)
            times.append(res.planning_s)
            stats.append(res.stats)
            if not res.ok:
                problems.append(res.failure.message)
                continue
            ok += 1
            for s in res.steps:
                if s.trajectory is not None:
                    problems += check_limits(s.trajectory, robot.vmax, robot.amax, tol=1e-6)
            durations.append(sum(s.trajectory.duration for s in res.steps
                                 if s.trajectory is not None))
    med = {k: statistics.median(s[k] for s in stats) for k in stats[0]}
    return {"median_s": statistics.median(times), "median_cpu_s": statistics.median(cpu),
            "median_pack_s": statistics.median(pack_s), "median_packs": statistics.median(packs),
            "solved": ok, "runs": len(times),
            "median_stats": med, "median_motion_s": statistics.median(durations or [0.0]),
            "problems": problems[:5]}


PORTS = {
    "ur5_gripper": ("ur_description/urdf/ur5_gripper.urdf",
                    "ur_description/srdf/ur5_gripper.srdf", "tool0"),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", "xarm_description/srdf/xarm7.srdf",
              "link_eef"),
}
"""Arms the routine can be ported to: URDF, SRDF (example-robot-data) and flange frame."""


def ported_cell(name: str):
    """``ur5_bin`` with its robot replaced by ``PORTS[name]``, home above the bin."""
    from planner.bench_motion import _flange_and_home
    from planner.ik import ik

    cell = load_cell("ur5_bin")
    urdf, srdf, flange = PORTS[name]
    robots = robot_data_dir() / "example-robot-data" / "robots"
    _, zeros = _flange_and_home(str(robots / urdf), flange)

    def with_home(home):
        spec = RobotSpec(urdf=str(robots / urdf), srdf=str(robots / srdf), flange_frame=flange,
                         package_dirs=[str(robot_data_dir())], home=list(home))
        return cell.model_copy(update={"robot": spec})

    robot = load_robot(with_home(zeros))
    above = np.eye(4)
    above[:3, :3] = np.diag([1.0, -1.0, -1.0])  # the tool pointing down
    above[:3, 3] = cell.bins[0].pose.position
    above[2, 3] += 0.45
    sols = ik(robot, above, 0, np.asarray(zeros))
    if not sols:
        raise SystemExit(f"{name}: no IK solution above the bin for a home configuration")
    return with_home(sols[0])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", type=int, default=10, help="scene layouts (seeds) for ours")
    ap.add_argument("--repeats", type=int, default=3, help="solves per scene for ours")
    ap.add_argument("--plain-scenes", type=int, default=3, help="scene layouts for the plain way")
    ap.add_argument("--json", action="store_true", help="print one JSON document")
    ap.add_argument("--robot", choices=sorted(PORTS),
                    help="also run the routine ported to this arm (no shipped cell uses it)")
    args = ap.parse_args(argv)
    if args.robot:
        return ported(args)

    cell = load_cell("ur5_bin")
    t0 = time.perf_counter()
    robot = load_robot(cell)
    ours = Planner(robot, seed=0)
    plain = Planner(robot, seed=0, backend=PlainBackend(robot), eager=True)
    setup_s = time.perf_counter() - t0
    scenes = [synthetic_bin_perception(cell, 20, 16, seed=s) for s in range(args.scenes)]
    run(ours, robot, scenes[:1], 1)  # warm-up: compiled kernels, sphere fits of object shapes
    a = run(ours, robot, scenes, args.repeats)
    b = run(plain, robot, scenes[: args.plain_scenes], 1)
    ratio = b["median_s"] / a["median_s"] if a["median_s"] > 0 else float("inf")
    cpu_ratio = b["median_cpu_s"] / a["median_cpu_s"] if a["median_cpu_s"] > 0 else float("inf")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    doc = {"routine": "bin picking, ur5_bin, 20 objects x 16 grasps: pick, lift, transfer, "
                      "place, retreat", "setup_s": setup_s, "ours": a, "plain": b,
           "ratio": ratio, "cpu_ratio": cpu_ratio, "target_median_s": 0.050,
           "load_average": load}
    if args.json:
        print(json.dumps(doc, indent=2))
        return 0
    print(doc["routine"])
    print(f"setup (robot, sphere model, worlds): {setup_s:.2f} s")
    for name, r in (("ours", a), ("plain", b)):
        st = r["median_stats"]
        print(f"  {name:5s}  median {r['median_s'] * 1e3:8.1f} ms "
              f"(CPU {r['median_cpu_s'] * 1e3:.1f} ms)"
              f"   solved {r['solved']}/{r['runs']}"
              f"   candidates {st['candidates']:.0f}, IK poses {st['ik_calls']:.0f}, "
              f"target checks {st['collision_checks']:.0f}, motions {st['motions']:.0f}"
              f"   robot motion {r['median_motion_s']:.2f} s")
        if r["median_packs"]:
            print(f"         of which packing sphere-model worlds: "
                  f"{r['median_pack_s'] * 1e3:.1f} ms ({r['median_packs']:.0f} worlds)")
        for p in r["problems"]:
            print(f"         problem: {p}")
    print(f"  ratio plain / ours: {ratio:.1f}x wall, {cpu_ratio:.1f}x CPU   "
          "(target: ours <= 50 ms median)")
    if load is not None and load > 1.5:
        print(f"  note: load average {load:.1f} — other processes share the CPU; wall times "
              "are inflated")
    return 0


def ported(args) -> int:
    """The routine on ``ur5_bin`` and on the same cell with another arm, in one run."""
    out = {}
    for name, cell in (("ur5", load_cell("ur5_bin")), (args.robot, ported_cell(args.robot))):
        robot = load_robot(cell)
        planner = Planner(robot, seed=0)
        scenes = [synthetic_bin_perception(cell, 20, 16, seed=s) for s in range(args.scenes)]
        run(planner, robot, scenes[:1], 1)  # warm-up
        out[name] = run(planner, robot, scenes, args.repeats)
    a, b = out["ur5"], out[args.robot]
    ratio = b["median_cpu_s"] / a["median_cpu_s"] if a["median_cpu_s"] > 0 else float("inf")
    if args.json:
        print(json.dumps({"ours": out, "cpu_ratio": ratio, "target_ratio": 2.0}, indent=2))
        return 0
    print(f"bin-picking plan-routine (20 objects x 16 grasps), ur5_bin and ported to "
          f"{args.robot} (URDF + SRDF)")
    for name, r in out.items():
        st = r["median_stats"]
        print(f"  {name:12s} median {r['median_s'] * 1e3:8.1f} ms (CPU "
              f"{r['median_cpu_s'] * 1e3:.1f} ms)   solved {r['solved']}/{r['runs']}   "
              f"IK poses {st['ik_calls']:.0f}, motions {st['motions']:.0f}")
        for p in r["problems"]:
            print(f"         problem: {p}")
    print(f"  ratio {args.robot} / ur5: {ratio:.2f}x CPU   (target: within 2x)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
