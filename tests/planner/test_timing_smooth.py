"""Smooth (Cartesian-line) time parameterisation: what a robot controller checks of the points."""

import numpy as np
import pytest

from planner.timing import SMOOTH_DEVIATION, check_limits, time_parameterize_smooth

VMAX = np.array([3.0, 3.0])
AMAX = np.array([8.0, 8.0])


def controller_acceleration(tr) -> np.ndarray:
    """The acceleration a controller computes from the positions alone: the change of the
    mean velocity between points over the mean interval."""
    dt = np.diff(tr.t)
    v = np.diff(tr.q, axis=0) / dt[:, None]
    return np.diff(v, axis=0) / (0.5 * (dt[1:] + dt[:-1]))[:, None]


def near_singular(c: float, n: int = 76) -> np.ndarray:
    """Samples of a line whose first joint turns fast where the line passes closest (c) to an
    axis, like an elbow near its stretched pose: unevenly spaced samples."""
    u = np.linspace(-0.15, 0.15, n)
    return np.stack([3 * np.sqrt(u * u + c * c), u], axis=1)


@pytest.mark.parametrize("c", [0.005, 0.01, 0.03, 0.1])
def test_the_points_positions_keep_the_acceleration_limits(c):
    tr = time_parameterize_smooth(near_singular(c), VMAX, AMAX)
    assert check_limits(tr, VMAX, AMAX) == []
    assert np.all(np.abs(controller_acceleration(tr)) <= AMAX * (1 + 1e-6))
    np.testing.assert_array_equal(tr.q[[0, -1]], near_singular(c)[[0, -1]])


def test_the_points_stay_on_the_sampled_polyline():
    S = near_singular(0.01)
    tr = time_parameterize_smooth(S, VMAX, AMAX)
    # distance of every point from the polyline through the samples, per joint
    s = np.interp(tr.q[:, 1], S[:, 1], np.arange(len(S)))  # joint 1 is monotone along s
    on_line = np.stack([np.interp(s, np.arange(len(S)), S[:, j]) for j in range(2)], axis=1)
    assert np.abs(tr.q - on_line).max() <= SMOOTH_DEVIATION


def test_check_limits_sees_a_kink_in_the_positions():
    tr = time_parameterize_smooth(near_singular(0.1), VMAX, AMAX)
    q = tr.q.copy()
    q[len(q) // 2:, 0] += 0.01 * np.arange(len(q) - len(q) // 2) * 0.5  # a bend, velocities as given
    tr.q = q
    assert any("position finite-difference acceleration" in p
               for p in check_limits(tr, VMAX, AMAX))
