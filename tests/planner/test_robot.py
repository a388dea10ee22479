"""Robot loading: every shipped cell's robot builds, FK and TCPs are consistent."""

import os
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml

import planner.robot as robot_module
from planner.acm import ComputedPairsWarning
from planner.cell import CellError, load_cell, robot_data_dir, samples_dir
from planner.collision import CollisionWorld
from planner.geometry import Pose
from planner.motion import TrajectoryConfig, plan_motion
from planner.robot import check_cell, load_robot


# the shipped cells (at collection the suite's own empty workspace is not set yet: the
# workspace cells of whoever runs the tests are not the shipped ones)
@pytest.mark.parametrize("path", sorted((samples_dir() / "cells").glob("*.yaml")),
                         ids=lambda p: p.stem)
def test_robot_of_each_cell(path):
    r = load_robot(load_cell(path))
    assert r.dof == len(r.joint_names) == len(r.home)
    assert r.within_limits(r.home)
    assert np.all(r.vmax > 0) and np.all(r.amax > 0)
    for i in range(len(r.tools)):
        T = r.fk_tcp(r.home, i)
        np.testing.assert_allclose(T, r.fk_flange(r.home) @ r.T_flange_tcp(i), atol=1e-12)
        assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9)


def test_panda_fingers_are_locked(panda):
    r = panda
    assert r.dof == 7 and all("finger" not in n for n in r.joint_names)


def test_base_pose_moves_the_robot(tmp_path, ur5):
    cell = load_cell("ur5_bin")
    moved = cell.model_copy(update={"robot": cell.robot.model_copy(
        update={"base_pose": Pose(position=(1.0, 2.0, 0.5), orientation=(1, 0, 0, 0))})})
    a, b = ur5, load_robot(moved)
    d = b.fk_flange(b.home)[:3, 3] - a.fk_flange(a.home)[:3, 3]
    np.testing.assert_allclose(d, [1.0, 2.0, 0.5], atol=1e-9)


def test_wrong_home_length_is_named():
    cell = load_cell("ur5_bin")
    bad = cell.model_copy(update={"robot": cell.robot.model_copy(update={"home": [0.0] * 5})})
    with pytest.raises(CellError, match="robot.home"):
        load_robot(bad)


# --------------------------------------------------------------------------- your own robot

ROBOTS = robot_data_dir() / "example-robot-data" / "robots"
UR3 = {"urdf": str(ROBOTS / "ur_description/urdf/ur3_robot.urdf"), "flange_frame": "tool0",
       "home": [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]}
KINOVA = {"urdf": str(ROBOTS / "kinova_description/robots/kinova.urdf"),
          "flange_frame": "j2s6s200_end_effector", "home": [0.0, 2.9, 1.3, -2.07, 1.4, 0.0]}


def robot_cell(folder: Path, robot: dict, name: str = "cell", tools: list | None = None,
               obstacles: bool = True) -> Path:
    """A cell file in ``folder``: ur5_bin's with ``robot`` as its robot section (and, if
    given, ``tools``; without ``obstacles``, nothing but the robot and its tools)."""
    data = yaml.safe_load((samples_dir() / "cells" / "ur5_bin.yaml").read_text())
    data.update(name=name, robot=robot)
    if tools is not None:
        data["tools"] = tools
    if not obstacles:
        data.update(obstacles=[], bins=[], devices=[])
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def box_urdf(mesh_of: dict[str, str]) -> str:
    """A two-joint arm whose links' collision and visual geometry are the given mesh files."""
    links = "".join(
        f'<link name="{n}"><visual><geometry><mesh filename="{m}"/></geometry></visual>'
        f'<collision><geometry><mesh filename="{m}"/></geometry></collision></link>'
        for n, m in mesh_of.items())
    return (f'<robot name="boxes">{links}'
            '<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>'
            '<origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>'
            '<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>'
            '<joint name="j2" type="continuous"><parent link="l1"/><child link="l2"/>'
            '<origin xyz="0 0 0.3"/><axis xyz="0 1 0"/><limit effort="1" velocity="2"/></joint>'
            '<link name="tip"/><joint name="tip_joint" type="fixed"><parent link="l2"/>'
            '<child link="tip"/><origin xyz="0 0 0.3"/></joint></robot>')


def write_box_robot(folder: Path, mesh_of: dict[str, str]) -> Path:
    """``box_urdf`` in ``folder/robot/urdf/arm.urdf``, with the box meshes it names that
    lie under ``folder`` written (``package://`` ones under ``folder/robot``)."""
    for m in mesh_of.values():
        rel = m.removeprefix("package://")
        target = (folder / rel) if m.startswith("package://") else (folder / "robot/urdf" / m)
        target.parent.mkdir(parents=True, exist_ok=True)
        trimesh.creation.box(extents=[0.06, 0.06, 0.2]).export(target)
    urdf = folder / "robot/urdf/arm.urdf"
    urdf.parent.mkdir(parents=True, exist_ok=True)
    urdf.write_text(box_urdf(mesh_of))
    return urdf


def test_relative_and_package_mesh_paths_resolve_from_the_urdf(tmp_path):
    meshes = {"base": "../meshes/base.stl", "l1": "package://robot/meshes/l1.stl",
              "l2": "l2.stl"}
    urdf = write_box_robot(tmp_path, meshes)
    # the cell lives elsewhere: mesh paths are the URDF's, not the cell's
    (tmp_path / "cells").mkdir()
    cell = robot_cell(tmp_path / "cells", {"urdf": str(urdf), "flange_frame": "tip",
                                           "home": [0.0, 0.0]})
    with pytest.warns(ComputedPairsWarning):
        r = load_robot(load_cell(cell))
    assert r.dof == 2 and r.joint_names == ["j1", "j2"]
    assert len(r.collision_model.geometryObjects) == 3
    np.testing.assert_allclose([r.lower[1], r.upper[1]], [-2 * np.pi, 2 * np.pi])
    assert r.vmax[1] == 2.0


def test_missing_mesh_names_the_field_the_file_and_every_folder(tmp_path):
    urdf = write_box_robot(tmp_path, {"base": "base.stl", "l1": "l1.stl", "l2": "l2.stl"})
    urdf.write_text(box_urdf({"base": "base.stl", "l1": "package://nopkg/l1.stl",
                              "l2": "gone/l2.stl"}))
    cell = robot_cell(tmp_path, {"urdf": str(urdf), "flange_frame": "tip", "home": [0.0, 0.0],
                                 "package_dirs": ["pkgs"]})
    with pytest.raises(CellError) as e:
        load_robot(load_cell(cell))
    lines = str(e.value).splitlines()
    assert len(lines) == 2 and all(": robot.urdf: mesh " in s for s in lines)
    pkg = next(s for s in lines if "package://nopkg/l1.stl" in s)
    here = urdf.parent.resolve()
    for folder in (tmp_path / "pkgs", here, here.parent, tmp_path):
        assert str(folder.resolve()) in pkg
    rel = next(s for s in lines if "'gone/l2.stl'" in s)
    assert "link 'l2'" in rel and str(here / "gone") in rel


def test_wrong_srdf_path_names_the_field(tmp_path):
    cell = robot_cell(tmp_path, {**UR3, "srdf": "missing.srdf"})
    with pytest.raises(CellError, match=r"robot\.srdf: file not found: .*missing\.srdf"):
        load_robot(load_cell(cell))


def test_missing_urdf_names_the_field(tmp_path):
    cell = robot_cell(tmp_path, {**UR3, "urdf": "nowhere.urdf"})
    with pytest.raises(CellError, match=r"robot\.urdf: file not found: .*nowhere\.urdf"):
        load_robot(load_cell(cell))


def test_home_outside_limits_names_the_joint():
    cell = load_cell("ur5_bin")
    home = [0.0, -1.57, 3.5, -1.57, -1.57, 0.0]
    bad = cell.model_copy(update={"robot": cell.robot.model_copy(update={"home": home})})
    with pytest.raises(CellError, match=r"robot\.home\.2: 3\.5 is outside elbow_joint's "
                                        r"limits \[-3\.14, 3\.14\]"):
        load_robot(bad)


def test_every_problem_is_reported_at_once(tmp_path):
    tools = [{"name": "t", "kind": "suction", "size": [0.04, 0.04],
              "geometry": [{"shape": {"type": "mesh", "path": "meshes/cup.stl"}}]}]
    cell = robot_cell(tmp_path, {**UR3, "srdf": "missing.srdf", "home": [0.0] * 5,
                                 "velocity_limits": [1.0] * 7}, tools=tools)
    with pytest.raises(CellError) as e:
        load_robot(load_cell(cell))
    text = str(e.value)
    assert "robot.srdf: file not found" in text
    assert "robot.home: expected 6 values" in text
    assert "robot.velocity_limits: expected 6 values" in text
    assert f"tools.0.geometry.0.shape.path: mesh file not found: meshes/cup.stl " \
           f"(searched: {tmp_path.resolve()})" in text
    assert all(line.startswith(str(cell)) for line in text.splitlines())


def test_wrong_flange_lists_the_links(tmp_path):
    cell = robot_cell(tmp_path, {**UR3, "flange_frame": "tool9"})
    with pytest.raises(CellError, match=r"robot\.flange_frame: no frame 'tool9' .*wrist_3_link"):
        load_robot(load_cell(cell))


def test_kinova_continuous_joints_load_and_move(tmp_path):
    tools = [{"name": "flange", "kind": "suction", "size": [0.01, 0.01]}]
    cell = load_cell(robot_cell(tmp_path, KINOVA, tools=tools, obstacles=False))
    with pytest.warns(ComputedPairsWarning):
        r = load_robot(cell)
    assert r.model.nq == r.model.nv == r.dof == 6
    i = r.joint_names.index("j2s6s200_joint_1")
    np.testing.assert_allclose([r.lower[i], r.upper[i]], [-2 * np.pi, 2 * np.pi])
    np.testing.assert_allclose(r.vmax[i], 0.628318530718)  # the URDF's, kept
    world = CollisionWorld(r)
    assert world.config_free(r.home)
    target = r.home + np.array([1.0, 0.3, -0.3, 0.5, 0.4, 1.0])
    res = plan_motion(world, r, r.home, target, TrajectoryConfig(kind="joint"))
    assert res.ok, res.reason
    np.testing.assert_allclose(res.path[-1], target, atol=1e-9)


def test_check_cell_is_cached_per_file_stamp(tmp_path, monkeypatch):
    cell_path = robot_cell(tmp_path, {**UR3, "home": [0.0] * 5})
    cell = load_cell(cell_path)
    calls = []
    real = robot_module.load_robot
    monkeypatch.setattr(robot_module, "load_robot", lambda c: calls.append(1) or real(c))
    first = check_cell(cell)
    assert first == check_cell(cell) and len(calls) == 1
    assert any("robot.home: expected 6 values" in p for p in first)
    os.utime(cell_path, ns=(1, 1))  # the file changed: checked again
    assert check_cell(cell) == first and len(calls) == 2
    assert check_cell(load_cell("ur5_bin")) == []


def test_a_flange_link_named_like_a_joint_loads(tmp_path):
    """so100 calls a link and a joint both `gripper`; the link is the flange and the joint
    (the jaw, locked) is renamed, not refused."""
    urdf = robot_data_dir() / "example-robot-data" / "robots" / "so_arm_description" / "urdf" / \
        "so100.urdf"
    robot = {"urdf": str(urdf), "flange_frame": "gripper", "home": [0.0] * 5}
    tools = [{"name": "flange", "kind": "suction", "size": [0.01, 0.01]}]
    cell = load_cell(robot_cell(tmp_path, robot, tools=tools, obstacles=False))
    with pytest.warns(ComputedPairsWarning):
        r = load_robot(cell)
    assert r.dof == 5 and r.flange_frame == "gripper"
    assert "gripper" not in r.joint_names
    T = r.fk_flange(r.home)
    assert np.isfinite(T).all()
