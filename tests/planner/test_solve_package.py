"""The solver's seams: expanders registered by action class, the backend protocol, the
blocking pair as data from the collision world."""

from dataclasses import dataclass

import numpy as np
import pytest

from planner import actions as A
from planner.cell import load_cell
from planner.collision import Blocking, CollisionWorld
from planner.motion import TrajectoryConfig, plan_motion
from planner.robot import load_robot
from planner.solve import EXPANDERS, MotionBackend, Planner, PlanState, RealBackend, expander
from planner.solve.expanders import expander_for


@pytest.fixture(scope="module")
def robot():
    return load_robot(load_cell("ur5_bin"))


def test_every_action_class_but_select_has_one_expander():
    planned = {c for c in A.ACTION_TYPES.values() if c is not A.Select}
    assert set(EXPANDERS) == planned
    for cls, spec in EXPANDERS.items():
        assert spec.sets and spec.depends, cls.__name__


def test_a_subclass_uses_its_base_class_expander_and_duplicates_are_refused():
    @dataclass
    class SlowPick(A.MoveToPick):
        pass

    assert expander_for(SlowPick("p")) is EXPANDERS[A.MoveToPick]
    with pytest.raises(ValueError, match="registered twice"):
        expander(A.MoveToPick, sets=("jps",), depends=())(lambda *a: iter(()))
    with pytest.raises(ValueError, match="unknown state components"):
        expander(SlowPick, sets=("joints",), depends=())


def test_an_action_without_expander_is_an_action_error(robot):
    @dataclass
    class Wave(A.Action):
        pass

    with pytest.raises(A.ActionError, match="w: no planner support for action kind Wave"):
        Planner(robot).solve(PlanState(jps=robot.home.copy()), [Wave("w")])


def test_the_real_backend_is_a_motion_backend(robot):
    assert isinstance(RealBackend(robot), MotionBackend)


def test_the_collision_world_names_the_blocking_pair_as_data(robot):
    w = CollisionWorld(robot)
    q = robot.home.copy()
    q[1] += 1.2  # the shoulder pushes the arm into the table
    pairs = w.blocking(q)
    assert pairs and all(isinstance(b, Blocking) for b in pairs)
    b = pairs[0]
    assert w.is_robot_body(b.body) and not w.is_robot_body(b.other)
    assert w.obstacle_of(b) == b.other and b.text() == f"{b.body} ↔ {b.other}"
    frac, first = w.first_blocking(np.stack([robot.home, q]), 0.02)
    assert 0 < frac <= 1 and isinstance(first, Blocking)
    assert w.first_blocking(np.stack([robot.home, robot.home]), 0.02) == (1.0, None)


def test_a_refused_motion_carries_its_blocking_pair(robot):
    w = CollisionWorld(robot)
    q = robot.home.copy()
    q[1] += 1.2
    res = plan_motion(w, robot, robot.home, q, TrajectoryConfig(kind="joint"))
    assert not res.ok and isinstance(res.blocking, Blocking)
    assert res.blocking.text() in res.reason  # the message is made from the pair
    out = RealBackend(robot).motion(w, robot.home, q, TrajectoryConfig(kind="joint"), 0,
                                    seed=0, linear=False)
    assert not out.ok and out.pair == res.blocking and out.blocking == res.blocking.other
