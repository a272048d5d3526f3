"""The many-frame metric helpers (studykit.metrics._frames) give exactly the one-frame results:
the metrics must not change when they are computed for all frames at once."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from studykit.geometry import cylinder_surface_points
from studykit.metrics import _inside
from studykit.metrics._frames import cylinder_points_many, inside_many

finite = dict(allow_nan=False, allow_infinity=False)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 12),
       sampling=st.sampled_from([(64, 9, 3), (24, 5, 2), (7, 2, 1)]))
def test_cylinder_points_many_equals_one_at_a_time(seed, n, sampling):
    rng = np.random.default_rng(seed)
    c = rng.normal(size=(n, 3)) * 300
    r = rng.uniform(0.1, 60, n)
    h = rng.uniform(0.5, 200, n)
    n_around, n_height, n_rings = sampling
    many = cylinder_points_many(c, r, h, n_around=n_around, n_height=n_height, n_rings=n_rings)
    one = np.stack([cylinder_surface_points(c[i], r[i], h[i], n_around=n_around, n_height=n_height, n_rings=n_rings)
                    for i in range(n)])
    assert many.shape == one.shape
    assert np.array_equal(many, one)  # bit for bit: same operations in the same order


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 12), fov_y=st.floats(0.3, 1.8), aspect=st.floats(0.5, 2.5))
def test_inside_many_equals_one_at_a_time(seed, n, fov_y, aspect):
    rng = np.random.default_rng(seed)
    # cameras around the targets, turned roughly towards them, so both answers occur
    c = rng.normal(size=(n, 3)) * 50
    pts = cylinder_points_many(c, rng.uniform(1, 20, n), rng.uniform(2, 60, n))
    cam = c + rng.normal(size=(n, 3)) * 80
    d = c - cam
    yaw = np.arctan2(d[:, 2], d[:, 0]) + rng.normal(size=n) * 0.4
    pitch = np.clip(np.arctan2(d[:, 1], np.hypot(d[:, 0], d[:, 2])) + rng.normal(size=n) * 0.3, -1.5, 1.5)
    many = inside_many(pts, cam, yaw, pitch, fov_y, aspect)
    one = np.stack([_inside(pts[i], cam[i], yaw[i], pitch[i], fov_y, aspect) for i in range(n)])
    assert np.array_equal(many, one)
