"""Self-collision pairs computed from the meshes when a cell gives no SRDF (MoveIt's method)."""

import numpy as np
import pinocchio as pin
import pytest

from planner.acm import (
    ComputedPairsWarning,
    DisabledPair,
    adjacent_links,
    cache_folder,
    compute_collision_matrix,
    matrix_key,
    srdf_text,
)
from planner.cell import load_cell
from planner.collision import CollisionWorld
from planner.robot import load_robot
from tests.planner.test_robot import KINOVA, UR3, robot_cell

BARE_TOOL = [{"name": "flange", "kind": "suction", "size": [0.01, 0.01]}]


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A fresh cache folder: the first load computes, later ones read."""
    monkeypatch.setenv("KILOBOT_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


@pytest.fixture(scope="module")
def ur3(tmp_path_factory):
    """A cell of a UR3 from its URDF alone (no SRDF), a flange without geometry, nothing else."""
    return load_cell(robot_cell(tmp_path_factory.mktemp("ur3"), UR3, tools=BARE_TOOL,
                                obstacles=False))


def link_pairs(robot) -> set[frozenset[str]]:
    """The checked self-collision pairs of a robot, by link name."""
    col, frames = robot.collision_model, robot.model.frames
    return {frozenset((frames[col.geometryObjects[p.first].parentFrame].name,
                       frames[col.geometryObjects[p.second].parentFrame].name))
            for p in col.collisionPairs}


def test_ur3_without_srdf_gets_computed_pairs_cached_and_a_warning(ur3, cache):
    with pytest.warns(ComputedPairsWarning, match=r"robot\.srdf: not given.*computed"):
        a = load_robot(ur3)
    m = a.self_collision
    assert m is not None and not m.cached and m.samples == 10_000
    assert list(cache_folder().glob("*.json"))
    assert cache_folder().parent == cache
    reasons = {frozenset((p.link1, p.link2)): p.reason for p in m.disabled}
    for pair in (("base_link", "shoulder_link"), ("shoulder_link", "upper_arm_link"),
                 ("upper_arm_link", "forearm_link"), ("forearm_link", "wrist_1_link"),
                 ("wrist_1_link", "wrist_2_link"), ("wrist_2_link", "wrist_3_link"),
                 ("wrist_3_link", "ee_link")):
        assert reasons[frozenset(pair)] == "Adjacent"
    # links that really collide stay checked: the wrist can reach the base and shoulder
    assert {frozenset(("base_link", "wrist_3_link")),
            frozenset(("shoulder_link", "forearm_link"))} <= link_pairs(a)
    assert link_pairs(a) == {frozenset(p) for p in m.checked}

    with pytest.warns(ComputedPairsWarning, match="cached"):
        b = load_robot(ur3)
    assert b.self_collision.cached
    assert b.self_collision.disabled == m.disabled and b.self_collision.checked == m.checked
    assert link_pairs(b) == link_pairs(a)


@pytest.mark.parametrize("spec", [UR3, KINOVA], ids=["ur3", "kinova"])
def test_no_mesh_self_collision_is_accepted_as_free(spec, tmp_path):
    """The sphere world never calls free a pose whose meshes collide, over every pair but
    the Adjacent and Default/Always ones (the Never pairs included)."""
    with pytest.warns(ComputedPairsWarning):
        robot = load_robot(load_cell(robot_cell(tmp_path, spec, tools=BARE_TOOL,
                                                obstacles=False)))
    skip = {frozenset((p.link1, p.link2)) for p in robot.self_collision.disabled
            if p.reason != "Never"}
    gm = robot.collision_model.copy()
    gm.removeAllCollisionPairs()
    G = gm.geometryObjects
    name = [robot.model.frames[g.parentFrame].name for g in G]
    for i in range(len(G)):
        for j in range(i + 1, len(G)):
            if G[i].parentJoint != G[j].parentJoint and frozenset((name[i], name[j])) not in skip:
                gm.addCollisionPair(pin.CollisionPair(i, j))
    gd, pd = gm.createData(), robot.model.createData()
    Q = np.random.default_rng(2024).uniform(robot.lower, robot.upper, (2000, robot.dof))
    free = CollisionWorld(robot, obstacles=[]).configs_free(Q)
    hit = np.array([pin.computeCollisions(robot.model, pd, gm, gd, q, True) for q in Q])
    assert hit.sum() > 50  # the samples do reach self collisions
    assert free.sum() > 200  # and free poses
    assert not np.any(free & hit)


def test_adjacency_passes_through_links_without_geometry():
    links = ["a", "b", "c", "d", "e"]
    joints = [("a", "b"), ("b", "c"), ("b", "d"), ("d", "e")]
    adj = adjacent_links(links, joints, with_geometry={"a", "c", "d", "e"})
    assert adj == {frozenset(p) for p in (("a", "c"), ("a", "d"), ("c", "d"), ("d", "e"))}


def test_default_never_and_checked_pairs_on_a_toy_arm():
    """Boxes: l2 starts inside the base and the tip (Default); the base never reaches l3
    or the tip (Never); l1, l2 and l3 are joined through a link without geometry
    (Adjacent); l1 and the tip sometimes collide (checked)."""
    def box(name, size, z):
        return (f'<link name="{name}"><collision><origin xyz="0 0 {z}"/><geometry>'
                f'<box size="{size}"/></geometry></collision></link>')

    def joint(name, kind, parent, child, z, axis="0 1 0"):
        lim = '<limit lower="-3" upper="3" effort="1" velocity="1"/>' if kind != "fixed" else ""
        return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/>'
                f'<child link="{child}"/><origin xyz="0 0 {z}"/><axis xyz="{axis}"/>{lim}'
                '</joint>')

    urdf = ("<robot name='toy'>" + box("base", "0.4 0.4 0.1", 0.05)
            + box("l1", "0.04 0.04 0.3", 0.15) + "<link name='mount'/>"
            + box("l2", "0.04 0.04 0.7", -0.2) + box("l3", "0.04 0.04 0.04", 0.0)
            + box("tip", "0.02 0.02 0.02", 0.0)
            + joint("j1", "revolute", "base", "l1", 0.1, "0 0 1")
            + joint("m", "fixed", "l1", "mount", 0.3)
            + joint("j2", "revolute", "mount", "l2", 0.0)
            + joint("j3", "revolute", "mount", "l3", 0.0, "1 0 0")
            + joint("j4", "revolute", "l3", "tip", 0.05, "1 0 0")
            + "</robot>")
    model = pin.buildModelFromXML(urdf)
    geom = pin.buildGeomFromUrdfString(model, urdf, pin.GeometryType.COLLISION)
    m = compute_collision_matrix(urdf, model, geom, samples=2000)
    reasons = {frozenset((p.link1, p.link2)): p.reason for p in m.disabled}
    assert reasons[frozenset(("base", "l1"))] == "Adjacent"
    assert reasons[frozenset(("l1", "l2"))] == "Adjacent"  # through `mount`
    assert reasons[frozenset(("l2", "l3"))] == "Adjacent"  # siblings on `mount`
    assert reasons[frozenset(("base", "l2"))] == "Default"
    assert reasons[frozenset(("l2", "tip"))] == "Default"
    assert reasons[frozenset(("base", "l3"))] == reasons[frozenset(("base", "tip"))] == "Never"
    assert {frozenset(p) for p in m.checked} == {frozenset(("l1", "tip"))}
    every = {frozenset(p) for p in m.checked} | set(reasons)
    assert len(every) == len(m.checked) + len(m.disabled) == 5 * 4 // 2


def test_srdf_text_is_read_by_pinocchio():
    urdf = ("<robot name='two'><link name='a'><collision><geometry><box size='1 1 1'/>"
            "</geometry></collision></link><link name='b'><collision><geometry>"
            "<box size='1 1 1'/></geometry></collision></link><joint name='j' type='revolute'>"
            "<parent link='a'/><child link='b'/><axis xyz='0 0 1'/>"
            "<limit lower='-1' upper='1' effort='1' velocity='1'/></joint></robot>")
    model = pin.buildModelFromXML(urdf)
    geom = pin.buildGeomFromUrdfString(model, urdf, pin.GeometryType.COLLISION)
    geom.addAllCollisionPairs()
    assert len(geom.collisionPairs) == 1
    pin.removeCollisionPairsFromXML(model, geom, srdf_text("two", [DisabledPair("a", "b",
                                                                               "Adjacent")]))
    assert len(geom.collisionPairs) == 0


def test_the_cache_key_follows_the_mesh_files(tmp_path):
    mesh = tmp_path / "m.stl"
    mesh.write_bytes(b"solid a")
    k1 = matrix_key("<robot/>", [mesh])
    assert matrix_key("<robot/>", [mesh]) == k1
    mesh.write_bytes(b"solid b")
    assert matrix_key("<robot/>", [mesh]) != k1
    assert matrix_key("<robot name='x'/>", [mesh]) != matrix_key("<robot/>", [mesh])
