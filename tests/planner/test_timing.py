"""Time parameterisation: limits (given values and finite differences), rest at the ends."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.timing import (
    DEFAULT_DT,
    Trajectory,
    check_limits,
    time_parameterize,
    time_parameterize_smooth,
)

VMAX = np.array([3.15, 3.15, 3.15, 3.2, 3.2, 3.2])
AMAX = np.array([8.0, 8.0, 8.0, 10.0, 10.0, 10.0])

paths = st.integers(1, 6).flatmap(
    lambda n: st.lists(
        st.lists(st.floats(-3.0, 3.0), min_size=6, max_size=6), min_size=n, max_size=n
    )
).map(np.array)


@settings(max_examples=80, deadline=None)
@given(path=paths, speed=st.floats(0.05, 1.0), acc=st.floats(0.05, 1.0))
def test_polyline_respects_limits_and_rests(path, speed, acc):
    v, a = VMAX * speed, AMAX * acc
    tr = time_parameterize(path, v, a)
    assert check_limits(tr, v, a) == []
    assert tr.t[0] == 0.0
    np.testing.assert_array_equal(tr.q[0], path[0])
    np.testing.assert_allclose(tr.q[-1], path[-1], rtol=0, atol=1e-12)  # repeats are merged
    assert np.all(tr.qd[0] == 0) and np.all(tr.qd[-1] == 0)
    assert np.all(np.diff(tr.t) <= DEFAULT_DT + 1e-12)


def test_passes_through_every_corner():
    path = np.array([[0.0] * 6, [1.0, 0, 0, 0, 0, 0], [1.0, 1.0, 0, 0, 0, 0]])
    tr = time_parameterize(path, VMAX, AMAX, dt=0.001)
    # the corner is reached (at rest): some sample is within one step of it
    d = np.abs(tr.q - path[1]).max(axis=1)
    assert d.min() < 1e-5
    # and the robot never leaves the two segments (x ≤ 1, y ≥ 0 and y > 0 only once x = 1)
    assert np.all(tr.q[:, 0] <= 1.0 + 1e-12)
    assert np.all(tr.q[tr.q[:, 1] > 1e-9, 0] >= 1.0 - 1e-9)


def test_single_segment_is_the_trapezoid():
    # joint 0 moves 2 rad, v = 1, a = 2: ramp 0.5 s (0.25 rad each), cruise 1.5 s → 2.5 s
    v = np.full(6, 1.0)
    a = np.full(6, 2.0)
    tr = time_parameterize(np.array([[0.0] * 6, [2.0, 0, 0, 0, 0, 0]]), v, a)
    assert tr.duration == pytest.approx(2.5, rel=1e-5)
    assert np.abs(tr.qd[:, 0]).max() == pytest.approx(1.0, rel=1e-5)


def test_single_point_and_repeats():
    tr = time_parameterize(np.zeros((3, 6)), VMAX, AMAX)
    assert len(tr) == 1 and tr.duration == 0.0


def test_check_limits_catches_violations():
    t = np.array([0.0, 0.01, 0.02])
    q = np.zeros((3, 6))
    q[1, 0] = 0.1  # 10 rad/s by finite differences, given velocities all zero
    tr = Trajectory([f"j{i}" for i in range(6)], t, q, np.zeros((3, 6)), np.zeros((3, 6)))
    problems = check_limits(tr, VMAX, AMAX)
    assert any("finite-difference velocity" in p and "j0" in p for p in problems)
    qd = np.zeros((3, 6))
    qd[1, 2] = 5.0
    tr2 = Trajectory(tr.joint_names, t, np.zeros((3, 6)), qd, np.zeros((3, 6)))
    problems = check_limits(tr2, VMAX, AMAX)
    assert any(p.startswith("velocity") for p in problems)
    assert any("finite-difference acceleration" in p for p in problems)


def test_smooth_path_without_stops():
    s = np.linspace(0.0, 1.0, 300)[:, None]
    samples = np.sin(s * np.array([1.0, 2.0, 3.0, 1.0, 2.0, 3.0]))
    tr = time_parameterize_smooth(samples, VMAX * 0.5, AMAX * 0.5)
    assert check_limits(tr, VMAX * 0.5, AMAX * 0.5) == []
    np.testing.assert_array_equal(tr.q[-1], samples[-1])
    # one profile: the speed stays up in the middle (no stop at the samples)
    mid = np.linalg.norm(tr.qd[len(tr) // 3: 2 * len(tr) // 3], axis=1)
    assert mid.min() > 0.1


def test_wire_round_trip_and_errors():
    tr = time_parameterize(np.array([[0.0] * 6, [0.5] * 6]), VMAX, AMAX)
    w = tr.to_wire()
    assert w["points"][0]["t"] == 0.0 and len(w["points"][0]["positions"]) == 6
    back = Trajectory.from_wire(w)
    np.testing.assert_allclose(back.q, tr.q)
    np.testing.assert_allclose(back.qdd, tr.qdd)
    bad = dict(w, points=[dict(p) for p in w["points"]])
    bad["points"][3] = dict(bad["points"][3], positions=[0.0] * 5)
    with pytest.raises(ValueError, match=r"points\[3\]\.positions"):
        Trajectory.from_wire(bad)
    late = dict(w, points=[dict(w["points"][0], t=0.5)] + w["points"][1:])
    with pytest.raises(ValueError, match=r"points\[0\]\.t"):
        Trajectory.from_wire(late)
    with pytest.raises(ValueError, match="joint_names"):
        Trajectory.from_wire({"points": []})


def test_bad_limits_are_refused():
    with pytest.raises(ValueError, match="vmax"):
        time_parameterize(np.zeros((2, 6)), np.zeros(6), AMAX)
    assert math.isfinite(time_parameterize(np.zeros((2, 6)), VMAX, AMAX).duration)
