"""Robot loading: every shipped cell's robot builds, FK and TCPs are consistent."""

import numpy as np
import pytest

from planner.cell import CellError, list_cells, load_cell
from planner.geometry import Pose
from planner.robot import load_robot


@pytest.mark.parametrize("path", list_cells(), ids=lambda p: p.stem)
def test_robot_of_each_cell(path):
    r = load_robot(load_cell(path))
    assert r.dof == len(r.joint_names) == len(r.home)
    assert r.within_limits(r.home)
    assert np.all(r.vmax > 0) and np.all(r.amax > 0)
    for i in range(len(r.tools)):
        T = r.fk_tcp(r.home, i)
        np.testing.assert_allclose(T, r.fk_flange(r.home) @ r.T_flange_tcp(i), atol=1e-12)
        assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9)


def test_panda_fingers_are_locked():
    r = load_robot(load_cell("panda_table"))
    assert r.dof == 7 and all("finger" not in n for n in r.joint_names)


def test_base_pose_moves_the_robot(tmp_path):
    cell = load_cell("ur5_bin")
    moved = cell.model_copy(update={"robot": cell.robot.model_copy(
        update={"base_pose": Pose(position=(1.0, 2.0, 0.5), orientation=(1, 0, 0, 0))})})
    a, b = load_robot(cell), load_robot(moved)
    d = b.fk_flange(b.home)[:3, 3] - a.fk_flange(a.home)[:3, 3]
    np.testing.assert_allclose(d, [1.0, 2.0, 0.5], atol=1e-9)


def test_wrong_home_length_is_named():
    cell = load_cell("ur5_bin")
    bad = cell.model_copy(update={"robot": cell.robot.model_copy(update={"home": [0.0] * 5})})
    with pytest.raises(CellError, match="robot.home"):
        load_robot(bad)
