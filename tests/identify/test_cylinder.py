import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from studykit.errors import IdentifyError
from studykit.identify import cylinder_iou, farthest_pair_xz, fit_cylinder
from studykit.shot import Target


def ring(center, radius, y0, y1, n=72):
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    pts = []
    for y in (y0, y1):
        pts.append(np.stack([center[0] + radius * np.cos(a), np.full(n, y), center[1] + radius * np.sin(a)], 1))
    return np.concatenate(pts)


def test_points_on_a_cylinder_give_it_back_radius_not_diameter():
    # Analytic: points on the surface of a cylinder radius 4, y in [2, 12], axis at x=10, z=-3.
    # 72 points per ring include antipodal pairs, so the largest spread is exactly 8 = 2r.
    pts = ring((10.0, -3.0), 4.0, 2.0, 12.0)
    t = fit_cylinder(pts)
    assert t.radius == pytest.approx(4.0, abs=1e-9)
    assert t.height == pytest.approx(10.0)
    np.testing.assert_allclose(t.center, [10.0, 7.0, -3.0], atol=1e-9)


def test_rectangle_footprint_radius_is_half_the_diagonal():
    # Corners of a 6 x 8 m box: the farthest pair is a diagonal of length 10 -> radius 5,
    # centre at the box centre (Appendix F with docs/design.md correction 5).
    x, z = np.meshgrid([0.0, 6.0], [0.0, 8.0])
    pts = np.concatenate([np.stack([x.ravel(), np.full(4, y), z.ravel()], 1) for y in (1.0, 4.0)])
    pts = np.concatenate([pts, np.random.default_rng(0).uniform([0, 1, 0], [6, 4, 8], (200, 3))])
    t = fit_cylinder(pts)
    assert t.radius == pytest.approx(5.0)
    assert t.height == pytest.approx(3.0)
    np.testing.assert_allclose(t.center, [3.0, 2.5, 4.0])


def test_farthest_pair_matches_brute_force():
    rng = np.random.default_rng(1)
    pts = rng.normal(size=(300, 3))
    i, j, d = farthest_pair_xz(pts)
    xz = pts[:, [0, 2]]
    brute = np.max(np.linalg.norm(xz[:, None] - xz[None], axis=-1))
    assert d == pytest.approx(brute)
    assert np.linalg.norm(xz[i] - xz[j]) == pytest.approx(brute)


def test_degenerate_clusters():
    # one point: floored size; collinear points: spread along the line
    t = fit_cylinder([[1.0, 2.0, 3.0]], min_size=0.5)
    assert (t.radius, t.height) == (0.5, 0.5)
    np.testing.assert_allclose(t.center, [1, 2, 3])
    line = np.stack([np.linspace(0, 10, 11), np.zeros(11), np.zeros(11)], 1)
    t = fit_cylinder(line)
    assert t.radius == pytest.approx(5.0)
    np.testing.assert_allclose(t.center[[0, 2]], [5.0, 0.0])


def test_enclosing_circle_of_equilateral_triangle():
    # Analytic: the circumradius of an equilateral triangle with side s is s / sqrt(3);
    # Appendix F gives s / 2 (and misses the third corner), "enclosing" gives s / sqrt(3).
    s = 6.0
    tri = np.array([[0, 0, 0], [s, 0, 0], [s / 2, 1.0, s * math.sqrt(3) / 2]])
    assert fit_cylinder(tri).radius == pytest.approx(s / 2)
    enc = fit_cylinder(tri, method="enclosing")
    assert enc.radius == pytest.approx(s / math.sqrt(3))
    np.testing.assert_allclose(enc.center[[0, 2]], [s / 2, s * math.sqrt(3) / 6], atol=1e-9)


def test_fit_rejects_bad_points():
    with pytest.raises(IdentifyError, match="shape"):
        fit_cylinder(np.zeros((0, 3)))
    with pytest.raises(IdentifyError, match="NaN"):
        fit_cylinder([[0, 0, 0], [np.nan, 0, 0]])
    with pytest.raises(IdentifyError, match="method"):
        fit_cylinder([[0, 0, 0]], method="ransac")


def cyl(x, y, z, r, h):
    return Target(center=[x, y, z], radius=r, height=h)


def test_iou_analytic_cases():
    a = cyl(0, 5, 0, 2, 10)
    assert cylinder_iou(a, a) == pytest.approx(1.0)
    # concentric, same height: (r1 / r2)^2
    assert cylinder_iou(cyl(0, 5, 0, 1, 10), a) == pytest.approx(0.25)
    # same footprint, half the height overlapping: inter = V/2, union = 3V/2 -> 1/3
    assert cylinder_iou(a, cyl(0, 10, 0, 2, 10)) == pytest.approx(1 / 3)
    # disjoint horizontally and vertically
    assert cylinder_iou(a, cyl(4.0001, 5, 0, 2, 10)) == 0.0
    assert cylinder_iou(a, cyl(0, 20, 0, 2, 10)) == 0.0
    # unit discs at distance 1: lens area 2π/3 − √3/2 (circle–circle intersection formula)
    lens = 2 * math.pi / 3 - math.sqrt(3) / 2
    u = cyl(0, 0.5, 0, 1, 1)
    v = cyl(1, 0.5, 0, 1, 1)
    assert cylinder_iou(u, v) == pytest.approx(lens / (2 * math.pi - lens))


def _monte_carlo_iou(a, b, n, rng):
    lo = np.minimum(a.center - [a.radius, a.height / 2, a.radius], b.center - [b.radius, b.height / 2, b.radius])
    hi = np.maximum(a.center + [a.radius, a.height / 2, a.radius], b.center + [b.radius, b.height / 2, b.radius])
    p = rng.uniform(lo, hi, (n, 3))

    def inside(t):
        return (np.hypot(p[:, 0] - t.center[0], p[:, 2] - t.center[2]) <= t.radius) & (
            np.abs(p[:, 1] - t.center[1]) <= t.height / 2
        )

    ia, ib = inside(a), inside(b)
    return np.sum(ia & ib) / max(np.sum(ia | ib), 1)


dims = st.floats(0.5, 5.0)
offs = st.floats(-4.0, 4.0)


@settings(max_examples=25, deadline=None)
@given(offs, offs, offs, dims, dims, dims, dims)
def test_iou_matches_monte_carlo(dx, dy, dz, r1, r2, h1, h2):
    a = cyl(0, 0, 0, r1, h1)
    b = cyl(dx, dy, dz, r2, h2)
    iou = cylinder_iou(a, b)
    assert 0.0 <= iou <= 1.0
    assert iou == pytest.approx(cylinder_iou(b, a))
    mc = _monte_carlo_iou(a, b, 60000, np.random.default_rng(0))
    assert iou == pytest.approx(mc, abs=0.02)
