"""The simplified (sphere) collision model contains the geometry it stands for."""

import numpy as np
import pytest

from planner.cell import BoxShape, CylinderShape
from planner.spheres import (
    fit_shape,
    fit_surfaces,
    geometry_surface,
    link_name,
    shape_surface,
    transform_points,
)


@pytest.fixture(scope="module", params=["ur5_bin", "panda_table"])
def robot(request, shipped_robot):
    return shipped_robot(request.param)


def surface_points(V, F, n, rng):
    """Uniform random points on triangles (not only vertices)."""
    tri = V[F[rng.integers(0, len(F), n)]]
    a, b = rng.random((2, n, 1))
    flip = (a + b) > 1
    a, b = np.where(flip, 1 - a, a), np.where(flip, 1 - b, b)
    return tri[:, 0] + a * (tri[:, 1] - tri[:, 0]) + b * (tri[:, 2] - tri[:, 0])


def outside(points, body):
    """How far each point lies outside the union of the body's spheres (≤ 0: inside)."""
    d = np.linalg.norm(points[:, None, :] - body.centres[None], axis=2) - body.radii[None]
    return d.min(axis=1)


def test_every_link_surface_point_is_inside_its_spheres(robot):
    rng = np.random.default_rng(1)
    bodies = {b.name: b for b in robot.collision_spheres.links}
    for g in robot.collision_model.geometryObjects:
        V, F = geometry_surface(g)
        V = transform_points(g.placement.homogeneous, V)
        body = bodies[link_name(robot, g)]
        assert body.joint == g.parentJoint
        pts = np.concatenate([V, surface_points(V, F, 4000, rng)])
        assert outside(pts, body).max() <= 1e-9, g.name


def test_tool_geometry_is_inside_tool_spheres(robot):
    rng = np.random.default_rng(2)
    tool = robot.cell.tools[0]
    body = robot.collision_spheres.tools[0]
    T_joint_flange = robot.model.frames[robot._flange_id].placement.homogeneous
    for piece in tool.geometry:
        V, F = shape_surface(piece.shape, sections=96)  # finer than the fit's polygon
        V = transform_points(T_joint_flange @ piece.pose.matrix(), V)
        assert outside(surface_points(V, F, 4000, rng), body).max() <= 1e-9


def test_sphere_count_is_modest(robot):
    total = robot.collision_spheres.count + robot.collision_spheres.tools[0].count
    assert 10 <= total <= 70


def test_cylinder_fit_covers_the_true_cylinder_not_only_its_polygon():
    rng = np.random.default_rng(3)
    shape = CylinderShape(radius=0.05, length=0.2)
    body = fit_shape("c", 0, shape, np.eye(4))
    phi = rng.uniform(0, 2 * np.pi, 3000)
    z = rng.uniform(-0.1, 0.1, 3000)
    rim = np.stack([0.05 * np.cos(phi), 0.05 * np.sin(phi), z], axis=1)
    assert outside(rim, body).max() <= 1e-9


def test_fits_are_cached_and_reloaded(tmp_path, monkeypatch):
    monkeypatch.setenv("KILOBOT_CACHE", str(tmp_path))
    V, F = shape_surface(BoxShape(half_extents=(0.1, 0.05, 0.02)))
    a = fit_surfaces("box", 3, [(V, F)])
    assert list((tmp_path / "spheres").glob("*.npz"))
    b = fit_surfaces("box", 3, [(V, F)])
    assert np.array_equal(a.centres, b.centres) and np.array_equal(a.radii, b.radii)
    assert b.name == "box" and b.joint == 3
