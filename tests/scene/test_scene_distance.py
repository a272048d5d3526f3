"""Exact distances, the distance grid and line-of-sight samples against an analytic box scene
(the conftest's 10 m cube x 10..20, y 0..10, z -5..5 on a ground square at y = 0)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from studykit.errors import SceneError
from studykit.scene import distance as sd

LO, HI = np.array([10.0, 0.0, -5.0]), np.array([20.0, 10.0, 5.0])


def analytic(points) -> np.ndarray:
    """Signed distance to the union of the cube and the half-space below y = 0 (the ground
    square is 200 m wide, far beyond the points used)."""
    p = np.atleast_2d(points)
    q = np.abs(p - (LO + HI) / 2) - (HI - LO) / 2
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    inside = np.minimum(np.max(q, axis=1), 0.0)
    box = outside + inside
    return np.minimum(box, p[:, 1])


def test_exact_distances_match_the_analytic_box(box_scene):
    pts = np.array([[0.0, 30.0, 0.0], [15.0, 14.0, 0.0], [25.0, 5.0, 9.0], [5.0, 6.0, -20.0], [15.0, 5.0, 0.0], [12.0, 5.0, 0.0]])
    want = analytic(pts)
    # analytic values: sqrt(10² + 20²), 4 above the roof, hypot(5, 4) off an edge, ground 6, -5 / -2 inside
    np.testing.assert_allclose(sd.signed_distance(box_scene, pts), want, atol=1e-4)
    np.testing.assert_allclose(sd.distance(box_scene, pts), np.abs(want), atol=1e-4)
    assert sd.inside(box_scene, pts).tolist() == [False, False, False, False, True, True]


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-30, 40), min_size=3, max_size=3))
def test_signed_distance_of_random_points(box_scene, xyz):
    p = np.array(xyz)
    assert sd.signed_distance(box_scene, p)[0] == pytest.approx(analytic(p)[0], abs=1e-3)


def test_nearest_names_the_object(box_scene):
    near = sd.nearest(box_scene, [[15.0, 14.0, 0.0], [-40.0, 3.0, 0.0]])
    assert near.object_names(box_scene) == ["cube", "ground"]
    np.testing.assert_allclose(near.point[0], [15.0, 10.0, 0.0], atol=1e-4)
    assert near.distance[1] == pytest.approx(3.0, abs=1e-4)


def test_grid_interpolates_the_exact_field(box_scene, tmp_path):
    sd.clear_grid_cache()
    grid = sd.distance_grid(box_scene, [0.0, 0.0, -15.0], [30.0, 20.0, 15.0], 1.0, cache_dir=tmp_path)
    assert grid.shape == (33, 23, 33)
    assert np.all(grid.contains([[0.0, 0.5, -15.0], [30.0, 20.0, 15.0]]))
    rng = np.random.default_rng(3)
    pts = rng.uniform([1.0, 1.0, -14.0], [29.0, 19.0, 14.0], (400, 3))
    exact = analytic(pts)
    err = np.abs(grid(pts) - exact)
    near_clearance = (exact > 2.0) & (exact < 8.0)
    # cubic interpolation of a distance field at 1 m spacing: errors concentrate at the box's
    # edges (kinks of the field), a few cm elsewhere
    assert np.median(err[near_clearance]) < 0.05 and err[near_clearance].max() < 0.3
    # the same grid again comes from memory; a fresh process would read the file
    assert sd.distance_grid(box_scene, [0.0, 0.0, -15.0], [30.0, 20.0, 15.0], 1.0, cache_dir=tmp_path) is grid
    files = list(tmp_path.glob("esdf-*.npz"))
    assert len(files) == 1
    sd.clear_grid_cache()
    again = sd.distance_grid(box_scene, [0.0, 0.0, -15.0], [30.0, 20.0, 15.0], 1.0, cache_dir=tmp_path)
    assert again is not grid and again.digest == grid.digest


def test_casadi_function_is_the_same_spline_with_exact_derivatives(box_scene):
    import casadi as ca

    grid = sd.distance_grid(box_scene, [0.0, 0.0, -15.0], [30.0, 20.0, 15.0], 1.0)
    f = grid.casadi()
    x = ca.SX.sym("x", 3)
    e = f(x)
    jac = ca.Function("j", [x], [e, ca.jacobian(e, x)])
    p = np.array([5.3, 7.1, 2.2])
    value, g = jac(p)
    assert float(value) == pytest.approx(float(grid(p)[0]), abs=1e-9)
    h = 1e-5
    fd = [(float(grid(p + h * np.eye(3)[i])[0]) - float(grid(p - h * np.eye(3)[i])[0])) / (2 * h) for i in range(3)]
    np.testing.assert_allclose(np.asarray(g).ravel(), fd, atol=1e-6)


def test_sight_points_stop_short_of_the_target(box_scene):
    cam = np.array([0.0, 5.0, 0.0])
    centre = np.array([40.0, 5.0, 0.0])
    pts = sd.sight_points(cam, centre, 2.0, n=5, stop_m=1.0)
    assert pts.shape == (5, 3)
    assert np.all(np.linalg.norm(pts[:, [0, 2]] - centre[[0, 2]], axis=1) >= 3.0 - 1e-9)
    # through the cube: the line of sight is inside geometry; from 30 m up it is clear
    assert sd.sight_clearance(box_scene, cam, centre, 2.0)[()] < 0
    assert sd.sight_clearance(box_scene, [0.0, 40.0, 0.0], [40.0, 40.0, 0.0], 2.0)[()] > 20.0


def test_bad_arguments_name_the_problem(box_scene):
    with pytest.raises(SceneError, match=r"points must be \(K, 3\)"):
        sd.distance(box_scene, [[1.0, 2.0]])
    with pytest.raises(ValueError, match="resolution_m"):
        sd.distance_grid(box_scene, [0, 0, 0], [1, 1, 1], 0.0)
    with pytest.raises(SceneError, match="lo < hi"):
        sd.distance_grid(box_scene, [0, 0, 0], [0, 1, 1], 1.0)
    with pytest.raises(SceneError, match="must be a studykit.scene.Scene"):
        sd.distance("scene", [[0.0, 0.0, 0.0]])
