"""Collision world: answers, names, attachments, certificates, and the sphere model's
conservativeness against the mesh model (pinocchio + coal)."""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planner.cell import load_cell
from planner.collision import Certificate, CollisionWorld, _fk_batch
from planner.geometry import pose_matrix, translation
from planner.robot import load_robot

SHIPPED = ["ur5_bin", "ur5_dual_tool", "ur5_stations", "ur10_palletizing",
           "ur10_depalletizing", "panda_table"]


# ``ur5``, ``panda``, ``shipped_robot``: the session's robots (tests/conftest.py)


@pytest.fixture(scope="module")
def world(ur5):
    return CollisionWorld(ur5)


def box(obj_id, half, position, orientation=(1.0, 0.0, 0.0, 0.0)):
    return {"id": obj_id, "type": "part", "dimensions": [2 * h for h in half],
            "shape": {"type": "box", "half_extents": list(half)},
            "pose": {"position": list(position), "orientation": list(orientation)}}


def into_table(robot):
    q = robot.home.copy()
    q[1] = 0.3  # shoulder lift down: upper arm and forearm in the table
    return q


# --------------------------------------------------------------------------- basics


@pytest.mark.parametrize("cell", SHIPPED)
def test_home_is_free_in_every_shipped_cell(cell, shipped_robot):
    robot = shipped_robot(cell)
    w = CollisionWorld(robot)
    for tool in range(len(robot.cell.tools)):
        w.set_active_tool(tool)
        assert w.config_free(robot.home), (cell, tool, w.collisions(robot.home))
        assert not w.mesh_model().in_collision(robot.home)


def test_fk_kernel_matches_pinocchio(ur5, panda):
    rng = np.random.default_rng(0)
    for robot in (ur5, panda):
        w = CollisionWorld(robot)
        jf, ji = w._r.jf, w._r.ji
        Q = rng.uniform(robot.lower, robot.upper, (50, robot.dof))
        out = np.empty((len(Q), jf.shape[0], 12))
        _fk_batch(Q, jf, ji, out)
        data = robot.model.createData()
        for q, T in zip(Q, out, strict=True):
            pin.forwardKinematics(robot.model, data, q)
            for j in range(1, robot.model.njoints):
                ref = robot.T_world_base @ data.oMi[j].homogeneous
                assert np.allclose(T[j, :9].reshape(3, 3), ref[:3, :3], atol=1e-9)
                assert np.allclose(T[j, 9:], ref[:3, 3], atol=1e-9)


def test_arm_pushed_into_the_table_collides_and_is_named(world, ur5):
    q = into_table(ur5)
    assert not world.config_free(q)
    pairs = world.collisions(q)
    assert ("upper_arm_link", "table") in pairs or ("forearm_link", "table") in pairs
    assert world.clearance(q) < 0
    assert world.clearance(ur5.home) >= world.margin
    assert world.collisions(ur5.home) == []


def test_batched_and_single_checks_agree(world, ur5):
    rng = np.random.default_rng(4)
    Q = rng.uniform(ur5.lower, ur5.upper, (500, 6))
    Q[:50] = ur5.home + rng.normal(0, 0.2, (50, 6))
    free = world.configs_free(Q)
    assert free.dtype == bool and free.shape == (500,)
    assert list(free) == [world.config_free(q) for q in Q]
    assert free.any() and not free.all()
    clear = np.array([world.clearance(q) for q in Q])
    assert np.array_equal(free, clear >= world.margin)


def test_segment_and_path_checks(world, ur5):
    q_bad = into_table(ur5)
    q_ok = ur5.home.copy()
    q_ok[0] += 0.5
    assert world.segment_free(ur5.home, q_ok)
    assert not world.segment_free(ur5.home, q_bad)
    path = np.stack([ur5.home, into_table(ur5), ur5.home])
    assert not world.path_free(path)
    assert world.path_free(np.stack([ur5.home, q_ok, ur5.home]))
    with pytest.raises(ValueError, match="resolution"):
        world.segment_free(ur5.home, q_ok, resolution=0)
    with pytest.raises(ValueError, match="q: expected 6"):
        world.config_free([0.0, 1.0])


def test_segment_checks_the_inside_of_a_segment(ur5):
    # a thin wall between two free configurations of the base joint
    T = ur5.fk_tcp(ur5.home, 0)
    wall_pos = T[:3, 3].copy()
    w = CollisionWorld(ur5)
    w.add_object(box("post", (0.01, 0.01, 0.01), wall_pos))
    q0, q1 = ur5.home.copy(), ur5.home.copy()
    q0[0] -= 0.6
    q1[0] += 0.6
    assert w.config_free(q0) and w.config_free(q1)
    assert not w.config_free(ur5.home)
    assert not w.segment_free(q0, q1, resolution=0.02)


# --------------------------------------------------------------------------- objects


def test_perceived_objects_collide_and_copies_are_independent(world, ur5):
    tcp = ur5.fk_tcp(ur5.home, 0)[:3, 3]
    w = world.copy()
    w.set_objects([box("part_a_1", (0.03, 0.03, 0.03), tcp)])
    assert not w.config_free(ur5.home)
    assert ("suction", "part_a_1") in w.collisions(ur5.home)
    assert world.config_free(ur5.home)  # the original is untouched
    w.remove_object("part_a_1")
    assert w.config_free(ur5.home)
    with pytest.raises(KeyError, match="part_a_1"):
        w.remove_object("part_a_1")


def test_bad_objects_are_named(ur5):
    w = CollisionWorld(ur5)
    with pytest.raises(ValueError, match=r"objects\[1\] \(b\): shape"):
        w.set_objects([box("a", (0.1, 0.1, 0.1), (1, 1, 1)),
                       {"id": "b", "shape": {"type": "cone"}, "pose": {"position": [0, 0, 0]}}])
    with pytest.raises(ValueError, match=r"objects\[0\] \(c\): pose"):
        w.set_objects([{"id": "c", "shape": {"type": "box", "half_extents": [1, 1, 1]},
                        "pose": {"position": [0, 0], "orientation": [1, 0, 0, 0]}}])


def attached_world(robot):
    """A world and a box to hold 5 cm out along the TCP z axis (touching the cup)."""
    T_tcp_obj = translation(0, 0, 0.05)
    T_obj = robot.fk_tcp(robot.home, 0) @ T_tcp_obj
    table = [o for o in robot.cell.all_obstacles() if o.name == "table"]
    w = CollisionWorld(robot, obstacles=table)
    return w, box("part_b_2", (0.05, 0.04, 0.05), T_obj[:3, 3]), T_tcp_obj


def test_attached_object_is_not_checked_against_its_tool(ur5):
    w, obj, T_tcp_obj = attached_world(ur5)
    w.attach(obj, 0, T_tcp_obj)  # touches the suction cup: still free
    assert w.attached_ids == ["part_b_2"]
    assert w.config_free(ur5.home)
    assert w.collisions(ur5.home) == []
    assert not w.mesh_model().in_collision(ur5.home)


def wall_beyond(T_obj, gap=0.0):
    """A wall just beyond the held box's far face (box half height 0.05 along its z)."""
    from planner.geometry import matrix_to_quat

    T = T_obj @ translation(0, 0, 0.06 + gap)
    return box("wall", (0.15, 0.15, 0.01), T[:3, 3], matrix_to_quat(T[:3, :3]))


def test_attached_object_collides_with_a_wall_it_is_moved_into(ur5):
    w, obj, T_tcp_obj = attached_world(ur5)
    q = ur5.home.copy()
    T_obj = ur5.fk_tcp(q, 0) @ T_tcp_obj
    w.add_object(wall_beyond(T_obj, gap=0.03))
    assert w.config_free(q)  # nothing held: the tool is 13 cm from the wall
    w.attach(obj, 0, T_tcp_obj)
    assert w.config_free(q)  # held box 3 cm from the wall
    w2 = w.copy()
    w2.remove_object("wall")
    w2.add_object(wall_beyond(T_obj))  # moved into it: touching
    assert not w2.config_free(q)
    assert ("part_b_2", "wall") in w2.collisions(q)
    assert all("suction" not in pair for pair in w2.collisions(q))
    # ignored while touching (a short lift): free again
    w3 = w2.copy()
    w3.detach("part_b_2")
    w3.attach(obj, 0, T_tcp_obj, ignore={"wall"})
    assert w3.config_free(q)


def test_attached_object_is_checked_against_arm_links(ur5):
    w, obj, _ = attached_world(ur5)
    # held far out along the TCP x axis so that it sits inside the forearm at home
    fore = ur5.link_transforms(ur5.home)["forearm_link"]
    T_tcp = ur5.fk_tcp(ur5.home, 0)
    T_tcp_obj = np.linalg.inv(T_tcp) @ fore @ translation(0, 0, 0.2)
    w.attach(obj, 0, T_tcp_obj)
    assert not w.config_free(ur5.home)
    assert ("forearm_link", "part_b_2") in w.collisions(ur5.home)


def test_detach_puts_the_object_back_in_the_world(ur5):
    w, obj, T_tcp_obj = attached_world(ur5)
    w.attach(obj, 0, T_tcp_obj)
    q_place = ur5.home.copy()
    q_place[0] += 0.8
    out = w.detach("part_b_2", q=q_place)
    assert w.attached_ids == [] and w.object_ids == ["part_b_2"]
    expect = ur5.fk_tcp(q_place, 0) @ T_tcp_obj
    assert np.allclose(out["pose"]["position"], expect[:3, 3])
    assert not w.config_free(q_place)  # the tool is now in the released object
    assert w.config_free(ur5.home)
    w.remove_object("part_b_2")
    w.attach(obj, 0, T_tcp_obj)
    w.detach("part_b_2", T_world_obj=pose_matrix((2.0, 2.0, 0.5)))
    assert w.object_ids == ["part_b_2"] and w.config_free(q_place)
    with pytest.raises(KeyError, match="part_b_2"):
        w.detach("part_b_2")


# --------------------------------------------------------------------------- certificates


def test_certificate_of_a_free_and_a_colliding_path(world, ur5):
    q1 = ur5.home.copy()
    q1[0] += 0.1
    cert = world.certify(np.stack([ur5.home, q1]), resolution=0.01)
    assert isinstance(cert, Certificate)
    assert cert.ok and cert.model == "mesh" and cert.first_collision is None
    assert cert.resolution == 0.01 and cert.margin == world.margin
    assert cert.checked_configs == 11
    assert cert.min_clearance > world.margin
    assert cert.min_clearance >= world.clearance(ur5.home) - 1e-9  # spheres are a lower bound

    bad = world.certify(np.stack([ur5.home, into_table(ur5)]), resolution=0.05)
    assert not bad.ok and bad.min_clearance < 0
    a, sep, rest = bad.first_collision.partition(" ↔ ")
    b, _, where = rest.partition(" at ")
    assert sep and a == "suction" and b == "bin_wall_yp"  # the tool meets the bin first
    assert 0 < float(where) < 1

    s = world.certify(np.stack([ur5.home, q1]), resolution=0.01, model="spheres")
    assert s.ok and s.model == "spheres" and s.min_clearance <= cert.min_clearance + 1e-9


# --------------------------------------------------------------------------- conservativeness


def conservative_world(robot, attached: bool):
    w = CollisionWorld(robot)
    tcp = robot.fk_tcp(robot.home, 0)
    w.set_objects([box("part_a_1", (0.04, 0.03, 0.02), tcp[:3, 3] + [0.1, 0.1, -0.1]),
                   {"id": "roll_1", "shape": {"type": "cylinder", "radius": 0.05, "length": 0.2},
                    "pose": {"position": list(tcp[:3, 3] + [-0.2, 0.1, 0.0]),
                             "orientation": [1, 0, 0, 0]}}])
    if attached:
        w.attach(box("held", (0.04, 0.04, 0.03), (0, 0, 0)), 0, translation(0, 0, 0.03))
    return w


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_spheres_never_free_where_meshes_collide_sampled(name, ur5, panda):
    robot = {"ur5": ur5, "panda": panda}[name]
    rng = np.random.default_rng(7)
    for attached in (False, True):
        w = conservative_world(robot, attached)
        mesh = w.mesh_model()
        Q = rng.uniform(robot.lower, robot.upper, (1500, robot.dof))
        free = w.configs_free(Q)
        hit = np.array([mesh.in_collision(q) for q in Q])
        assert not np.any(free & hit), Q[free & hit][:3]
        assert free.any() and hit.any()  # both answers occur: the check can fail


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.data())
def test_spheres_never_free_where_meshes_collide(ur5, panda, data):
    robot = data.draw(st.sampled_from([ur5, panda]))
    w = _hyp_worlds(robot)
    q = np.array([data.draw(st.floats(lo, hi)) for lo, hi in zip(robot.lower, robot.upper,
                                                                   strict=True)])
    if w.mesh_model().in_collision(q):
        assert not w.config_free(q), (q, w.mesh_model().colliding_pairs(q))


_WORLDS: dict = {}


def _hyp_worlds(robot):
    if id(robot) not in _WORLDS:
        _WORLDS[id(robot)] = conservative_world(robot, attached=True)
    return _WORLDS[id(robot)]


def test_pruned_mesh_clearance_equals_the_full_coal_minimum(ur5):
    w = conservative_world(ur5, attached=True)
    mesh = w.mesh_model()
    rng = np.random.default_rng(11)
    for q in [ur5.home, *rng.uniform(ur5.lower, ur5.upper, (8, 6))]:
        full, _ = mesh.min_distance_pair(q)
        assert mesh.min_distance(q) == pytest.approx(full, abs=1e-6)  # EPA tolerance


def test_self_collisions_found_by_meshes_are_found_by_spheres(ur5):
    w = CollisionWorld(ur5, obstacles=[])
    mesh = w.mesh_model()
    rng = np.random.default_rng(5)
    Q = rng.uniform(ur5.lower, ur5.upper, (3000, 6))
    hits = [q for q in Q if mesh.in_collision(q)]
    assert len(hits) > 10  # random configurations do fold the arm onto itself
    links = {b.name for b in ur5.collision_spheres.links} | {"suction"}
    for q in hits[:50]:
        pairs = w.collisions(q)
        assert pairs and all(a in links and b in links for a, b in pairs)


def test_mesh_obstacles_are_checked_by_their_bounding_box(ur5, tmp_path):
    import trimesh

    from planner.cell import MeshShape, Obstacle
    from planner.geometry import Pose

    path = tmp_path / "post.stl"
    trimesh.creation.cylinder(radius=0.03, height=0.4, sections=16).export(path)
    tcp = ur5.fk_tcp(ur5.home, 0)[:3, 3]
    post = Obstacle(name="post", shape=MeshShape(path=str(path)),
                    pose=Pose(position=tuple(tcp + [0.0, 0.0, -0.1])))
    w = CollisionWorld(ur5, obstacles=[post])
    assert not w.config_free(ur5.home)
    assert ("suction", "post") in w.collisions(ur5.home)
    assert ("suction", "post") in w.mesh_model().colliding_pairs(ur5.home)
    q = ur5.home.copy()
    q[0] += 1.0
    assert w.config_free(q) and not w.mesh_model().in_collision(q)


def test_certificate_clearance_is_the_exact_mesh_minimum(ur5):
    w = CollisionWorld(ur5)
    q1 = ur5.home.copy()
    q1[0] += 0.4
    q1[1] += 0.3
    path = np.stack([ur5.home, q1])
    cert = w.certify(path, resolution=0.05)
    mesh = w.mesh_model()
    full = min(mesh.min_distance_pair(ur5.home + t * (q1 - ur5.home))[0]
               for t in np.linspace(0, 1, cert.checked_configs))
    assert cert.min_clearance == pytest.approx(full, abs=1e-9)


def test_moved_base_fk_and_conservativeness():
    from planner.geometry import Pose, matrix_to_quat, rot_z

    cell = load_cell("ur5_bin")
    base = Pose(position=(0.1, -0.2, 0.0), orientation=matrix_to_quat(rot_z(0.5)[:3, :3]))
    cell = cell.model_copy(update={"robot": cell.robot.model_copy(update={"base_pose": base})})
    robot = load_robot(cell)
    w = CollisionWorld(robot)
    rng = np.random.default_rng(8)
    Q = rng.uniform(robot.lower, robot.upper, (600, 6))
    names, S = w.sphere_transforms(Q[0])
    T = robot.link_transforms(Q[0])
    fore = S[[i for i, n in enumerate(names) if n == "forearm_link"]]
    local = (fore[:, :3] - T["forearm_link"][:3, 3]) @ T["forearm_link"][:3, :3]
    body = next(b for b in robot.collision_spheres.links if b.name == "forearm_link")
    assert np.allclose(np.sort(local, axis=0), np.sort(body.centres, axis=0), atol=1e-9)
    free = w.configs_free(Q)
    mesh = w.mesh_model()
    hit = np.array([mesh.in_collision(q) for q in Q])
    assert free.any() and hit.any() and not np.any(free & hit)


def test_non_finite_configurations_are_never_free(world, ur5):
    q = ur5.home.copy()
    q[3] = np.nan
    assert not world.config_free(q)
    Q = np.stack([ur5.home, q, ur5.home + np.inf])
    assert list(world.configs_free(Q)) == [True, False, False]
    assert not world.segment_free(ur5.home, q)


def test_sphere_certificate_agrees_with_single_checks(world, ur5):
    path = np.stack([ur5.home, into_table(ur5)])
    cert = world.certify(path, resolution=0.02, model="spheres")
    Q = np.stack([ur5.home + t * (into_table(ur5) - ur5.home)
                  for t in np.linspace(0, 1, cert.checked_configs)])
    assert cert.min_clearance == pytest.approx(min(world.clearance(q) for q in Q), abs=1e-12)
    first = next(i for i, q in enumerate(Q) if not world.config_free(q))
    a, b = world.collisions(Q[first])[0]
    assert cert.first_collision == f"{a} ↔ {b} at {first / (len(Q) - 1):.2f}"


def test_relative_mesh_paths_resolve_from_the_cell_file(tmp_path):
    import trimesh
    import yaml

    from planner.cell import samples_dir

    trimesh.creation.box(extents=[0.1, 0.1, 0.4]).export(tmp_path / "pillar.stl")
    data = yaml.safe_load((samples_dir() / "cells" / "ur5_bin.yaml").read_text())
    data["obstacles"].append({"name": "pillar", "shape": {"type": "mesh", "path": "pillar.stl"},
                              "pose": {"position": [-0.5, -0.5, 0.2]}})
    (tmp_path / "cell.yaml").write_text(yaml.safe_dump(data))
    robot = load_robot(load_cell(tmp_path / "cell.yaml"))
    w = CollisionWorld(robot)
    assert "pillar" in w.obstacle_names and w.config_free(robot.home)
    data["obstacles"][-1]["shape"]["path"] = "missing.stl"
    (tmp_path / "cell.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match="obstacle 'pillar': mesh file not found: missing.stl"):
        CollisionWorld(load_robot(load_cell(tmp_path / "cell.yaml")))


@pytest.mark.parametrize("cell,tool", [("ur10_palletizing", 0), ("ur5_dual_tool", 1)])
def test_spheres_never_free_where_meshes_collide_other_cells(cell, tool, shipped_robot):
    robot = shipped_robot(cell)
    w = CollisionWorld(robot)
    w.set_active_tool(tool)
    mesh = w.mesh_model()
    Q = np.random.default_rng(9).uniform(robot.lower, robot.upper, (800, robot.dof))
    free = w.configs_free(Q)
    hit = np.array([mesh.in_collision(q) for q in Q])
    assert free.any() and hit.any() and not np.any(free & hit)
