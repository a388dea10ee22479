"""Search logic of the skeleton solver with scripted stand-ins for the robot and geometry.

The stand-in robot is a 3-axis Cartesian gantry: the joints are the TCP position
(orientation is ignored), IK is the identity inside a reach box, and the world is
a set of named boxes the TCP point must stay out of. That keeps every answer easy
to predict, so the tests check the search itself: ordering, backtracking, Select,
failures, limits and determinism.
"""

from dataclasses import dataclass, field

import numpy as np
import pytest

from planner.actions import (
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
)
from planner.collision import Blocking
from planner.geometry import Pose, rot_x
from planner.solve import MotionOutcome, Planner, PlanState, SearchLimits
from planner.timing import time_parameterize

# --------------------------------------------------------------------------- stand-ins


@dataclass
class FakeTool:
    name: str = "cup"
    outputs: list = field(default_factory=lambda: [1])
    max_payload: float = 5.0
    zones: list = field(default_factory=list)


@dataclass
class FakeCell:
    pallets: list = field(default_factory=list)


class Gantry:
    """Joints = TCP position; reach: the box [-1, 1]³."""

    dof = 3
    joint_names = ["x", "y", "z"]
    lower = np.full(3, -1.0)
    upper = np.full(3, 1.0)
    vmax = np.full(3, 1.0)
    amax = np.full(3, 2.0)
    kind = "generic"

    def __init__(self):
        self.tools = [FakeTool()]
        self.cell = FakeCell()

    def within_limits(self, q, tol=1e-9):
        q = np.asarray(q)
        return bool(np.all(q >= self.lower - tol) and np.all(q <= self.upper + tol))

    def fk_tcp(self, q, tool=0, data=None):
        T = np.eye(4)
        T[:3, 3] = q
        return T


class Cfg:
    def __init__(self, kind="joint", collision=True):
        self.kind = kind
        self.collision = collision


class World:
    def __init__(self, boxes, attached=()):
        self.boxes = dict(boxes)  # name -> (lo, hi)
        self.attached = list(attached)

    def blocking(self, q):
        return sorted(n for n, (lo, hi) in self.boxes.items()
                      if np.all(q > lo + 1e-9) and np.all(q < hi - 1e-9))


def _obj_box(o):
    p = np.asarray(o["pose"]["position"], float)
    h = np.asarray(o["shape"]["half_extents"], float)
    return (p - h, p + h)


class Backend:
    """Scripted geometry: the TCP point must stay out of the boxes (sampled straight lines)."""

    ik_depends_on_seed = False

    def __init__(self, static=None):
        self.static = dict(static or {})
        self.calls = {"ik": 0, "motion": 0}

    def begin(self):
        pass

    def prepare(self, state):
        pass

    def default_cfg(self):
        return Cfg()

    def cfg_kind(self, cfg):
        return cfg.kind

    def direct_cfg(self, cfg):
        return Cfg("joint")

    def linear_cfg(self, cfg):
        return Cfg("linear")

    def world_for(self, state):
        boxes = dict(self.static)
        for res in state.perception.values():
            for o in res["objects"]:
                boxes[o["id"]] = _obj_box(o)
        for o in state.placed:
            boxes[o["id"]] = _obj_box(o)
        return World(boxes, [o["id"] for o in state.picked])

    def active_tool(self, world):
        return 0

    def start_contact(self, world, q):
        return None

    def with_tool(self, world, tool):
        return world

    def without(self, world, ids):
        return World({k: v for k, v in world.boxes.items() if k not in ids}, world.attached)

    def attach(self, world, picked, tool, q):
        return World(world.boxes, [o["id"] for o in picked]), None

    def detach(self, world, placed, q):
        boxes = dict(world.boxes)
        for o in placed:
            boxes[o["id"]] = _obj_box(o)
        return World(boxes), None

    def ik_batch(self, Ts, tool, seed, max_solutions):
        self.calls["ik"] += len(Ts)
        out = []
        for T in Ts:
            p = np.asarray(T)[:3, 3]
            out.append([p.copy()] if np.all(np.abs(p) <= 1.0) else [])
        return out

    def target_check(self, world, q, place_end, exclude=()):
        return not set(world.blocking(q)) - set(exclude), {}

    def confirm_target(self, world, q, exclude=()):
        return False  # the scripted model is exact: nothing to confirm

    def collision_kinds(self, world, q):
        return {"world"} if any(n not in self.static for n in world.blocking(q)) else set()

    def blocking_names(self, world, q, exclude=()):
        return sorted(set(world.blocking(q)) - set(exclude)) or ["unknown"]

    def blocking_pairs(self, world, q, exclude=()):
        return [Blocking("robot", n) for n in self.blocking_names(world, q, exclude)
                if n != "unknown"]

    def motion(self, world, q0, goal, cfg, tool, *, seed, linear, start_world=None,
               end_remove=(), end_ignore=None, contact_distance=0.05, end_world=None):
        self.calls["motion"] += 1
        q1 = np.asarray(goal)[:3, 3] if linear else np.asarray(goal, float)
        w = self.without(world, end_remove) if end_remove else world
        for s in np.linspace(0, 1, 51) if cfg.collision else []:
            names = w.blocking(q0 + s * (q1 - q0))
            if names:
                return MotionOutcome(False, reason="blocked", blocking=names[0])
        traj = time_parameterize(np.stack([q0, q1]), Gantry.vmax, Gantry.amax)
        return MotionOutcome(True, traj, {"model": "scripted"}, q1)

    def check_path(self, world, Q, start_contact, contact_distance, tool):
        for q in Q:
            if world.blocking(q):
                return False, None, world.blocking(q)[0]
        return True, {"model": "scripted"}, None


DOWN = Pose.from_matrix(rot_x(np.pi)).model_dump(mode="json")["orientation"]


def obj(oid, pos, typ="part", grasps=1, half=(0.02, 0.02, 0.02), order=1):
    return {
        "id": oid, "type": typ, "dimensions": [2 * h for h in half],
        "shape": {"type": "box", "half_extents": list(half)},
        "pose": {"position": list(pos), "orientation": [1, 0, 0, 0]},
        "symmetry": {"axis": "z", "order": order}, "mass": 0.1,
        "grasps": [{"id": f"g{i}", "tool": "cup", "symmetry": 1,
                    "pose": {"position": [0.0, 0.0, half[2]], "orientation": DOWN}}
                   for i in range(grasps)],
        "meta": {},
    }


def state_with(objects, jps=(0.0, 0.0, 0.5)):
    return PlanState(jps=np.array(jps), perception={
        "camera": {"frame": "world", "timestamp": 0.0, "objects": objects}})


def planner(static=None, **kw):
    return Planner(Gantry(), backend=Backend(static), **kw)


LIFT = RelativeMove("lift", Pose(position=(0, 0, 0.2)), "world", Cfg("linear"))


# --------------------------------------------------------------------------- tests


def test_pick_lift_place_retreat_fills_every_step():
    st = state_with([obj("a", (0.3, 0.0, 0.02)), obj("b", (0.1, 0.0, 0.05))])
    acts = [MoveToPick("pick", "camera", Cfg()), LIFT,
            MoveToObjectPose("put", {"position": [0.0, 0.5, 0.02], "orientation": [1, 0, 0, 0]}),
            PlaceObject("place"),
            RelativeMove("retreat", Pose(position=(0, 0, -0.1)), "tool", Cfg("linear"))]
    res = planner().solve(st, acts)
    assert res.ok, res.failure
    assert [s.label for s in res.steps] == ["pick", "lift", "put", "place", "retreat"]
    pick, lift, put, place, retreat = res.steps
    assert pick.objects == ["b"]  # top-most first
    assert pick.grasp == "g0" and pick.tool == 0 and pick.outputs == [1]
    np.testing.assert_allclose(pick.target_q, [0.1, 0.0, 0.07])
    # lift: relative to the previous target, in world axes
    np.testing.assert_allclose(lift.target_q, [0.1, 0.0, 0.27])
    # the object, not the TCP, goes to the pose: the TCP ends half an object above it
    np.testing.assert_allclose(put.target_q, [0.0, 0.5, 0.04])
    # retreat: -0.1 along the TCP z, which points down: the TCP goes up
    np.testing.assert_allclose(retreat.target_q, [0.0, 0.5, 0.14])
    assert place.trajectory is None and place.objects == ["b"]
    after = place.state_after
    assert after.picked == [] and [o["id"] for o in after.placed] == ["b"]
    assert after.placed[0]["pose"]["position"] == pytest.approx([0.0, 0.5, 0.02])
    assert [o["id"] for o in after.perception["camera"]["objects"]] == ["a"]
    for s in (pick, lift, put, retreat):
        assert s.trajectory.t[0] == 0.0 and np.allclose(s.trajectory.q[-1], s.target_q)
    assert res.steps[0].state_after.picked[0]["T_tcp_obj"]


def test_pick_with_a_straight_approach():
    st = state_with([obj("a", (0.3, 0.0, 0.02))])
    res = planner().solve(st, [MoveToPick("pick", "camera", Cfg(), approach=0.1), LIFT])
    assert res.ok, res.failure
    tr = res.steps[0].trajectory
    # one trajectory: to 10 cm above the grasp (TCP z points down), then straight down
    assert np.any(np.all(np.isclose(tr.q, [0.3, 0.0, 0.14]), axis=1))
    np.testing.assert_allclose(tr.q[-1], [0.3, 0.0, 0.04])
    assert np.all(np.diff(tr.t) > 0)
    # a lid between the pre-grasp pose and the object blocks every approach line
    lid = {"lid": (np.array([0.2, -0.1, 0.07]), np.array([0.4, 0.1, 0.09]))}
    res = planner(lid).solve(st, [MoveToPick("pick", "camera", Cfg(), approach=0.1)])
    f = res.failure
    assert f.label == "pick" and f.counts["approach_path"] == 1 and f.counts["path:lid"] == 1
    assert "straight approach" in f.message
    with pytest.raises(ActionError, match="approach"):
        planner().solve(st, [MoveToPick("pick", "camera", Cfg(), approach=-1.0)])


def test_backtracks_to_the_next_pick_when_the_lift_is_blocked():
    # "b" is on top (preferred) but a beam hangs right above it
    beam = {"beam": (np.array([0.05, -0.1, 0.12]), np.array([0.15, 0.1, 0.2]))}
    st = state_with([obj("a", (0.3, 0.0, 0.02)), obj("b", (0.1, 0.0, 0.05))], jps=(0.1, 0, 0.1))
    res = planner(beam).solve(st, [MoveToPick("pick", "camera", Cfg()), LIFT])
    assert res.ok
    assert res.steps[0].objects == ["a"]
    assert res.stats["backtracks"] >= 1


def test_failure_names_the_pick_and_counts_out_of_reach():
    st = state_with([obj("far1", (3.0, 0.0, 0.0), grasps=3), obj("far2", (0.0, 4.0, 0.0),
                                                                  grasps=3)])
    res = planner().solve(st, [MoveToPick("grab", "camera", Cfg()), LIFT])
    assert not res.ok
    f = res.failure
    assert (f.label, f.kind, f.constraint) == ("grab", "MoveToPick", "reachability")
    assert f.counts["candidates"] == 6 and f.counts["out_of_reach"] == 6
    assert f.message == "MoveToPick 'grab': no reachable grasp among 6 candidates; 6 out of reach"


def test_failure_counts_collisions_by_obstacle():
    wall = {"wall": (np.array([0.2, -1, -1]), np.array([0.25, 1, 1]))}
    lid = {"lid": (np.array([-1, -1, 0.3]), np.array([1, 1, 0.35]))}
    st = state_with([obj("a", (0.3, 0.0, 0.02), grasps=2), obj("b", (3.0, 0.0, 0.02))],
                    jps=(0.0, 0.0, 0.1))
    # a's grasp is reachable and free but every path from the start crosses the wall
    res = planner(wall).solve(st, [MoveToPick("pick", "camera", Cfg())])
    f = res.failure
    assert f.constraint == "path" and f.counts["path"] == 2 and f.counts["path:wall"] == 2
    assert "1 out of reach" in f.message and "blocked by wall" in f.message
    # grasps inside an obstacle: counted as in collision, named
    inside = {"slab": (np.array([0.2, -0.1, 0.0]), np.array([0.4, 0.1, 0.1]))}
    res = planner({**inside, **lid}).solve(st, [MoveToPick("pick", "camera", Cfg())])
    f = res.failure
    assert f.constraint == "collision" and f.counts["in_collision"] == 2
    assert f.counts["collision:slab"] == 2
    assert "2 in collision with slab" in f.message


def test_failure_deeper_in_the_skeleton_is_reported_there():
    ceiling = {"ceiling": (np.array([-1, -1, 0.15]), np.array([1, 1, 0.2]))}
    st = state_with([obj("a", (0.3, 0.0, 0.02)), obj("b", (0.1, 0.0, 0.05))], jps=(0, 0, 0.1))
    res = planner(ceiling).solve(st, [MoveToPick("pick", "camera", Cfg()), LIFT])
    f = res.failure
    assert (f.label, f.kind, f.constraint) == ("lift", "RelativeMove", "path")
    assert f.counts["path:ceiling"] == 2
    assert "after 2 choice(s) of MoveToPick 'pick'" in f.message


def test_select_takes_the_feasible_option():
    box = {"box": (np.array([0.4, -0.1, -0.1]), np.array([0.6, 0.1, 0.1]))}
    st = state_with([])
    into_box = MovePose("to_box", Pose(position=(0.5, 0.0, 0.0)))
    beside = MovePose("beside", Pose(position=(0.5, 0.5, 0.0)))
    acts = [MoveJoint("start", [0.0, 0.0, 0.3]),
            Select("choose", {"blocked": [into_box], "free": [beside]})]
    res = planner(box).solve(st, acts)
    assert res.ok
    assert [s.label for s in res.steps] == ["start", "choose", "beside"]
    assert res.steps[1].option == "free" and res.steps[1].trajectory is None
    # with both options blocked the failure names the deepest action that failed
    res = planner(box).solve(st, [MoveJoint("start", [0.0, 0.0, 0.3]),
                                  Select("choose", {"a": [into_box], "b": [
                                      MovePose("also", Pose(position=(0.45, 0.0, 0.0)))]})])
    assert not res.ok and res.failure.label in ("to_box", "also")
    assert res.failure.constraint == "collision"


def test_select_must_be_last_and_labels_unique_per_path():
    with pytest.raises(ActionError, match="last"):
        planner().solve(state_with([]), [Select("s", {"a": []}), PlaceObject("p")])
    with pytest.raises(ActionError, match="twice"):
        planner().solve(state_with([]), [MoveJoint("m", [0, 0, 0]), MoveJoint("m", [0, 0, 0])])
    # the same node after a select may appear in both options
    tail = MoveJoint("tail", [0.0, 0.0, 0.2])
    res = planner().solve(state_with([]), [Select("s", {"a": [tail], "b": [tail]})])
    assert res.ok


def test_placed_object_blocks_later_motions():
    st = state_with([obj("a", (0.3, 0.0, 0.02))])
    put = MoveToObjectPose("put", {"position": [0.0, 0.5, 0.02], "orientation": [1, 0, 0, 0]})
    through = MoveJoint("through", [0.0, 0.5, 0.02])  # into where the object now is
    acts = [MoveToPick("pick", "camera", Cfg()), put, PlaceObject("place"), through]
    res = planner().solve(st, acts)
    assert not res.ok
    f = res.failure
    assert f.label == "through" and f.counts.get("collision:a") == 1
    # without the place, the object stays held and the target is free
    res = planner().solve(st, [MoveToPick("pick", "camera", Cfg()), put,
                               MoveJoint("away", [0.0, 0.5, 0.3])])
    assert res.ok


def test_object_symmetry_gives_alternative_targets():
    o = obj("a", (0.3, 0.0, 0.02), order=2)
    o["grasps"][0]["pose"]["position"] = [0.05, 0.0, 0.02]  # grasp off-centre along x
    # symmetry 0 puts the TCP at x = +0.05 over the target, symmetry 1 at -0.05: block 0
    post = {"post": (np.array([0.02, 0.45, 0.0]), np.array([0.08, 0.55, 0.1]))}
    acts = [MoveToPick("pick", "camera", Cfg()),
            MoveToObjectPose("put", {"part": {"position": [0.0, 0.5, 0.02],
                                              "orientation": [1, 0, 0, 0]}})]
    free = planner().solve(state_with([o]), acts)
    blocked = planner(post).solve(state_with([o]), acts)
    assert free.ok and blocked.ok
    assert free.steps[1].symmetry != blocked.steps[1].symmetry
    assert abs(free.steps[1].target_q[0] - blocked.steps[1].target_q[0]) == pytest.approx(0.1)


def test_object_pose_by_type_needs_the_type():
    st = state_with([obj("a", (0.3, 0.0, 0.02), typ="gear")])
    acts = [MoveToPick("pick", "camera", Cfg()),
            MoveToObjectPose("put", {"bolt": {"position": [0, 0.5, 0.1],
                                              "orientation": [1, 0, 0, 0]}})]
    res = planner().solve(st, acts)
    assert not res.ok and res.failure.constraint == "bad_input"
    assert res.failure.label == "put" and "'gear'" in res.failure.message


def test_malformed_inputs_raise_naming_the_field():
    from planner.grasps import PerceptionError
    from planner.pallet import PalletError

    st = state_with([obj("a", (0.3, 0.0, 0.02))])
    del st.perception["camera"]["objects"][0]["shape"]
    with pytest.raises(PerceptionError, match=r"camera_perception\.objects\[0\]"):
        planner().solve(st, [MoveToPick("pick", "camera", Cfg())])
    st = state_with([])
    st.pallets["pal"] = {"size": [1.0], "max_height": 1.0, "boxes": []}
    with pytest.raises(PalletError, match=r"pal_state\.size"):
        planner().solve(st, [MoveJoint("m", [0, 0, 0])])


def test_missing_perception_is_bad_input_naming_the_action():
    res = planner().solve(state_with([]), [MoveToPick("pick", "cam2", Cfg())])
    assert res.failure.constraint == "bad_input" and "cam2" in res.failure.message


def test_palletization_move_chooses_a_slot_and_updates_the_state():
    pal = {"pallet": "pal", "pose": {"position": [0.0, -0.5, 0.0], "orientation": [1, 0, 0, 0]},
           "size": [0.4, 0.4], "max_height": 0.5, "pattern": "extreme_points", "boxes": []}
    half = (0.1, 0.05, 0.05)
    st = state_with([obj("c1", (0.3, 0.3, 0.05), typ="case", half=half)])
    st.pallets["pal"] = pal
    res = planner().solve(st, [MoveToPick("pick", "camera", Cfg()),
                               PalletizationMove("stack", "pal"), PlaceObject("drop")])
    assert res.ok, res.failure
    s = res.steps[1]
    assert s.slot["corner"] == pytest.approx([-0.2, -0.2, 0.0])
    boxes = s.state_after.pallets["pal"]["boxes"]
    assert [b["id"] for b in boxes] == ["c1"]
    assert boxes[0]["center"] == pytest.approx([-0.1, -0.15, 0.05])
    # the held box's centre is at the slot in the world
    placed = res.steps[2].state_after.placed[0]
    assert placed["pose"]["position"] == pytest.approx([-0.1, -0.65, 0.05])
    assert pal["boxes"] == []  # the input state is not modified


@dataclass
class FakeZone:
    name: str
    offset: tuple
    size: tuple
    output: int


def test_multi_pick_then_palletize_places_both_boxes():
    g = Gantry()
    g.tools = [FakeTool(name="zoned", outputs=[1, 2], zones=[
        FakeZone("left", (-0.1, 0.0), (0.2, 0.2), 1),
        FakeZone("right", (0.1, 0.0), (0.2, 0.2), 2)])]
    half = (0.1, 0.1, 0.05)
    boxes = [obj("b0", (0.2, 0.3, 0.05), typ="case", half=half),
             obj("b1", (0.4, 0.3, 0.05), typ="case", half=half)]
    for b in boxes:
        b["grasps"][0]["tool"] = "zoned"
    st = state_with(boxes)
    st.pallets["pal"] = {"pallet": "pal", "size": [0.6, 0.4], "max_height": 0.5, "boxes": [],
                         "pose": {"position": [0.0, -0.5, 0.0], "orientation": [1, 0, 0, 0]},
                         "pattern": "extreme_points"}
    res = Planner(g, backend=Backend()).solve(st, [
        MoveToPick("pick", "camera", Cfg(), min_objects=2, max_objects=2),
        PalletizationMove("stack", "pal"), PlaceObject("drop")])
    assert res.ok, res.failure
    pick, stack, drop = res.steps
    assert sorted(pick.objects) == ["b0", "b1"] and pick.outputs == [1, 2]
    # the pair is packed as one 0.4 x 0.2 footprint into the pallet's first corner
    assert stack.slot["corner"] == pytest.approx([-0.3, -0.2, 0.0])
    assert sorted(stack.slot["dimensions"][:2]) == pytest.approx([0.2, 0.4])
    pstate = stack.state_after.pallets["pal"]
    assert sorted(b["id"] for b in pstate["boxes"]) == ["b0", "b1"]
    from planner.pallet import violations

    assert violations(pstate) == []
    # each box was released where the pallet state says it is
    for placed in drop.state_after.placed:
        box = next(b for b in pstate["boxes"] if b["id"] == placed["id"])
        world = np.add(box["center"], [0.0, -0.5, 0.0])
        assert placed["pose"]["position"] == pytest.approx(list(world))


def test_trajectory_by_variable_is_checked():
    traj = time_parameterize(np.array([[0, 0, 0.5], [0.2, 0, 0.5]]), Gantry.vmax, Gantry.amax)
    wire = traj.to_wire()
    wire["joint_names"] = Gantry.joint_names
    res = planner().solve(state_with([]), [MoveTrajectoryByVariable("ext", wire)])
    assert res.ok and np.allclose(res.steps[0].target_q, [0.2, 0, 0.5])
    res = planner().solve(state_with([], jps=(0.1, 0, 0.5)),
                          [MoveTrajectoryByVariable("ext", wire)])
    assert res.failure.constraint == "start_mismatch" and res.failure.label == "ext"
    bad = dict(wire, points=wire["points"][1:])
    res = planner().solve(state_with([]), [MoveTrajectoryByVariable("ext", bad)])
    assert res.failure.constraint == "bad_input" and "points[0].t" in res.failure.message


def test_collision_off_skips_the_checks():
    box = {"box": (np.array([0.4, -0.1, -0.1]), np.array([0.6, 0.1, 0.1]))}
    into = [MoveJoint("into", [0.5, 0.0, 0.0])]
    assert not planner(box).solve(state_with([]), into).ok
    into[0].cfg = Cfg(collision=False)
    assert planner(box).solve(state_with([]), into).ok


def test_move_joint_outside_limits():
    res = planner().solve(state_with([]), [MoveJoint("far", [2.0, 0.0, 0.0])])
    assert res.failure.constraint == "joint_limits" and res.failure.label == "far"


def test_same_inputs_same_plan_and_eager_agrees():
    objs = [obj(f"o{i}", (0.1 * i - 0.3, 0.1 * (i % 3), 0.02 + 0.01 * (i % 2)), grasps=3)
            for i in range(8)]
    beam = {"beam": (np.array([-0.35, -0.05, 0.1]), np.array([0.0, 0.25, 0.2]))}
    acts = [MoveToPick("pick", "camera", Cfg()), LIFT]
    a = planner(beam, seed=3).solve(state_with(objs), acts)
    b = planner(beam, seed=3).solve(state_with(objs), acts)
    c = planner(beam, seed=3, eager=True).solve(state_with(objs), acts)
    assert a.ok
    for x in (b, c):
        assert [s.objects for s in x.steps] == [s.objects for s in a.steps]
        for s, t in zip(x.steps, a.steps, strict=True):
            np.testing.assert_array_equal(s.trajectory.q, t.trajectory.q)
    assert a.to_json()["steps"] == b.to_json()["steps"]


def test_lazy_search_checks_fewer_targets_than_eager():
    objs = [obj(f"o{i}", (0.05 * i, 0.0, 0.02), grasps=4) for i in range(10)]
    lazy, eager = Backend(), Backend()
    acts = [MoveToPick("pick", "camera", Cfg()), LIFT]
    a = Planner(Gantry(), backend=lazy, limits=SearchLimits(ik_chunk=8)).solve(state_with(objs),
                                                                              acts)
    b = Planner(Gantry(), backend=eager, eager=True).solve(state_with(objs), acts)
    assert a.stats["collision_checks"] < 40 <= b.stats["collision_checks"]
    assert lazy.calls["ik"] < 40 < eager.calls["ik"]


def test_backjumps_over_choices_that_cannot_fix_the_failure():
    # the last target is inside a static post: no pick and no lift can change that
    post = {"post": (np.array([0.4, 0.4, 0.0]), np.array([0.6, 0.6, 0.2]))}
    objs = [obj(f"o{i}", (0.05 * i, 0.0, 0.02), grasps=4) for i in range(10)]
    acts = [MoveToPick("pick", "camera", Cfg()), LIFT,
            MoveJoint("into_post", [0.5, 0.5, 0.1])]
    res = planner(post).solve(state_with(objs), acts)
    assert not res.ok and res.failure.label == "into_post"
    assert res.failure.constraint == "collision" and res.failure.counts["collision:post"] == 1
    assert res.stats["branches"] == 2 and res.stats["backjumps"] >= 1
    # a target blocked by a perceived object depends on the picks (a pick changes the
    # world): the search goes back to try them
    blocker = obj("blocker", (0.5, 0.5, 0.1), grasps=0, half=(0.1, 0.1, 0.1))
    res = planner().solve(state_with(objs + [blocker]), acts)
    assert not res.ok and res.failure.counts["collision:blocker"] > 1
    assert res.stats["branches"] > 2


def test_branch_limit_bounds_backtracking():
    ceiling = {"ceiling": (np.array([-1, -1, 0.15]), np.array([1, 1, 0.3]))}
    objs = [obj(f"o{i}", (0.05 * i, 0.0, 0.02), grasps=4) for i in range(10)]
    p = Planner(Gantry(), backend=Backend(ceiling), limits=SearchLimits(branches_per_action=3))
    res = p.solve(state_with(objs, jps=(0, 0, 0.1)), [MoveToPick("pick", "camera", Cfg()), LIFT])
    assert not res.ok and res.stats["branches"] == 3
    assert res.failure.label == "lift"


def test_plan_state_json_round_trip():
    st = state_with([obj("a", (0.3, 0.0, 0.02))])
    res = planner().solve(st, [MoveToPick("pick", "camera", Cfg())])
    after = res.steps[0].state_after
    again = PlanState.from_json(after.to_json())
    assert again.to_json() == after.to_json()
    light = res.to_json(states=False)
    assert light["steps"][0]["state_after"] is None and light["steps"][0]["objects"] == ["a"]
    with pytest.raises(ValueError, match="jps"):
        PlanState.from_json({"jps": "x"})
