"""sRGB output, adaptive anti-aliasing, checkerboard shadow rays, and frames that do not depend
on the number of worker processes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from studykit.errors import RenderError
from studykit.render import Camera, Look, iter_frames, linear_trajectory, render_camera
from studykit.render import _kernels as K
from studykit.render._camera import ADAPTIVE_CONTRAST
from studykit.render._shade import trace

W, H = 160, 90
FOV = math.radians(50)


def _srgb(c):
    # IEC 61966-2-1 encoding, written out here (not the library's helper)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)


def test_srgb_tables_round_trip_every_code():
    codes = np.arange(256)
    lin = K.SRGB_DECODE_U8[codes].astype(np.float64)
    # decoding then encoding gives every 8-bit code back
    np.testing.assert_array_equal(K.SRGB_ENCODE[np.round(lin * 65535).astype(int)], codes)
    # the reference value of the standard: linear 0.5 is sRGB 0.7354, code 188 (187.5 rounded)
    assert K.SRGB_ENCODE[int(0.5 * 65535 + 0.5)] == 188


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=1, max_size=50))
def test_encode_kernel_is_the_srgb_curve(values):
    lin = np.repeat(np.asarray(values, np.float32)[:, None], 3, axis=1)
    out = np.empty(lin.shape, np.uint8)
    K.encode(lin, out)
    expect = _srgb(lin.astype(np.float64)) * 255.0
    # a 65,536-entry table: within half a code plus its own step of the exact curve
    assert np.all(np.abs(out.astype(float) - expect) <= 0.5 + 0.06)


def _cube_view(scene, antialias):
    cam = Camera([-20.0, 12.0, -14.0], math.radians(35.0), math.radians(-12.0), FOV, (W, H))
    return render_camera(scene, cam, antialias=antialias, look=Look(haze_m=0.0))


def test_adaptive_antialiasing_approaches_heavy_supersampling_on_edges(cube_scene):
    one, ids = _cube_view(cube_scene, 1)
    adaptive, ids_a = _cube_view(cube_scene, "adaptive")
    ref, _ = _cube_view(cube_scene, 4)  # 16 rays per pixel: the reference
    np.testing.assert_array_equal(ids, ids_a)  # ids stay those of the pixel centres
    edge = np.zeros(ids.shape, bool)
    edge[:, 1:] |= ids[:, 1:] != ids[:, :-1]
    edge[1:, :] |= ids[1:, :] != ids[:-1, :]
    assert edge.sum() > 100
    err_one = np.abs(one.astype(float) - ref)[edge].mean()
    err_adaptive = np.abs(adaptive.astype(float) - ref)[edge].mean()
    assert err_adaptive < 0.6 * err_one
    # away from edges the adaptive frame is the plain one
    inside = ~edge
    inside[1:-1, 1:-1] &= ~(edge[:-2, 1:-1] | edge[2:, 1:-1] | edge[1:-1, :-2] | edge[1:-1, 2:])
    assert (adaptive[inside] == one[inside]).all(axis=-1).mean() > 0.9


def test_adaptive_casts_far_fewer_rays_than_two_by_two(small_city):
    cam = Camera([-250.0, 90.0, -250.0], math.radians(45), math.radians(-20), FOV, (W, H))
    rays = cam.ray_buffer(1)
    tr = trace(small_city, rays, Look(), True, FOV / H, True, linear=True, width=W)
    pixels = np.empty(W * H, np.int64)
    m = K.find_edges(H, W, tr.ids, tr.prim, tr.t, tr.normals, tr.lit, tr.linear, ADAPTIVE_CONTRAST, pixels)
    extra = m * 4  # rays of the rotated grid on each edge pixel
    assert 0 < extra < 3 * W * H  # 2 x 2 supersampling casts 3 extra rays on every pixel
    assert np.all(np.diff(pixels[:m]) > 0)


def test_subsamples_inherit_shadows_only_where_a_ray_would_agree(small_city):
    from studykit.render import ADAPTIVE_OFFSETS

    look = Look(sun_heading_deg=150.0, sun_elevation_deg=30.0)
    cam = Camera([-250.0, 90.0, -250.0], math.radians(45), math.radians(-25), FOV, (320, 180))
    tr = trace(small_city, cam.ray_buffer(1), look, True, FOV / 180, True, linear=True, width=320)
    pixels = np.empty(320 * 180, np.int64)
    m = K.find_edges(180, 320, tr.ids, tr.prim, tr.t, tr.normals, tr.lit, tr.linear, 0.0, pixels)
    pixels = pixels[:m]
    sub = np.empty((m * 4, 6), np.float32)
    f, up, right = cam.axes()
    ty = math.tan(FOV / 2)
    K.subsample_rays(pixels, 320, 180, ADAPTIVE_OFFSETS, cam.position, f, up, right, cam.aspect * ty, ty, sub)
    every = trace(small_city, sub, look, True, FOV / 180, True, linear=True, scratch="_every")
    inherit = trace(small_city, sub, look, True, FOV / 180, True, linear=True, scratch="_inh",
                    centres=(tr, pixels, 4, 320))
    assert 0.05 < 1 - every.lit[every.ids >= 0].mean() < 0.95
    # 0.2 % of the edge sub-samples measured here; each is one of 5 samples of its pixel
    assert (every.lit != inherit.lit).mean() < 5e-3


def test_antialias_argument_is_checked(cube_scene):
    cam = Camera([0.0, 15.0, 0.0], 0.0, 0.0, FOV, (W, H))
    for bad in (0, 5, 1.5, "smooth", None):
        with pytest.raises(RenderError, match="antialias"):
            render_camera(cube_scene, cam, antialias=bad)


def test_checkerboard_shadows_match_a_shadow_ray_per_pixel(small_city):
    look = Look(sun_heading_deg=150.0, sun_elevation_deg=30.0)
    worst = 0.0
    for yaw_deg in (20.0, 45.0, 70.0):
        cam = Camera([-250.0, 90.0, -250.0], math.radians(yaw_deg), math.radians(-25), FOV, (320, 180))
        rays = cam.ray_buffer(1)
        full = trace(small_city, rays, look, True, FOV / 180, True, scratch="_full")
        chk = trace(small_city, rays, look, True, FOV / 180, True, scratch="_chk", width=320)
        assert 0.05 < 1 - full.lit[full.ids >= 0].mean() < 0.95  # there are shadows to get wrong
        worst = max(worst, float((full.lit != chk.lit).mean()))
    assert worst < 1e-3


def test_frames_do_not_depend_on_the_number_of_shading_threads(small_city):
    import numba

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba is limited to one thread here (NUMBA_NUM_THREADS=1)")
    cam = Camera([-250.0, 90.0, -250.0], math.radians(45), math.radians(-20), FOV, (W, H))
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        a, _ = render_camera(small_city, cam, antialias="adaptive")
        numba.set_num_threads(2)
        b, _ = render_camera(small_city, cam, antialias="adaptive")
    finally:
        numba.set_num_threads(before)
    np.testing.assert_array_equal(a, b)


@pytest.mark.slow
def test_frames_are_bit_identical_with_one_and_two_workers(cube_scene):
    from studykit.render import close_workers

    traj = linear_trajectory([-40.0, 25.0, -20.0], [0.0, 0.0, 20.0], 0.7, math.radians(20), math.radians(-20),
                             yaw_rate=-0.4)
    try:
        one = list(iter_frames(cube_scene, traj, 10, (64, 36), workers=1, antialias="adaptive"))
        two = list(iter_frames(cube_scene, traj, 10, (64, 36), workers=2, antialias="adaptive"))
    finally:
        close_workers()
    assert len(one) == len(two) == 8
    assert any(not np.array_equal(one[0], f) for f in one[1:])  # the camera moves: frames differ
    for a, b in zip(one, two):
        np.testing.assert_array_equal(a, b)


@pytest.mark.slow
def test_frame_workers_leave_an_interrupt_to_their_parent(cube_scene):
    # a notebook kernel's interrupt reaches the whole process group: idle frame workers
    # printed a KeyboardInterrupt traceback each at the end of the demo's flight notebook
    import os
    import signal

    from studykit.render import _parallel, close_workers

    traj = linear_trajectory([-40.0, 25.0, -20.0], [0.0, 0.0, 20.0], 0.7, math.radians(20), math.radians(-20))
    try:
        first = list(iter_frames(cube_scene, traj, 10, (64, 36), workers=2))
        pool = _parallel._POOL[0]
        pids = sorted(pool.executor._processes)
        assert len(pids) == 2
        for pid in pids:
            os.kill(pid, signal.SIGINT)
        again = list(iter_frames(cube_scene, traj, 10, (64, 36), workers=2))
        assert _parallel._POOL[0] is pool and sorted(pool.executor._processes) == pids  # the same workers, alive
    finally:
        close_workers()
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a, b)


def test_workers_argument_is_checked(cube_scene):
    traj = linear_trajectory([-40.0, 25.0, -20.0], [0.0, 0.0, 20.0], 0.2, 0.0, -0.2)
    with pytest.raises(RenderError, match="workers"):
        next(iter_frames(cube_scene, traj, 10, (32, 18), workers=0))


def test_frames_sample_the_trajectory_at_exact_frame_times(cube_scene):
    """Smooth motion: frame i is the pose at i / fps, evenly spaced (no dropped or doubled
    frames), so a constant turn rate gives the same heading step on every frame."""
    fps = 30.0
    traj = linear_trajectory([-40.0, 25.0, -20.0], [0.0, 0.0, 6.0], 1.0, math.radians(20), math.radians(-20),
                             yaw_rate=-0.3)
    s = traj.resample(fps)
    assert len(s.t) == 31
    np.testing.assert_allclose(np.diff(s.t), 1 / fps, rtol=1e-9)
    np.testing.assert_allclose(np.diff(s.camera_yaw), -0.3 / fps, rtol=1e-6)


def _two_objects(colour_a, colour_b):
    """Buffers of a 4 x 4 image: object 0 on the left half, object 1 on the right, one
    triangle each, facing the camera, lit, at one depth; linear colours as given."""
    h = w = 4
    obj = np.array([0, 0, 1, 1] * h, np.int32)
    prim = obj.copy()
    t = np.full(h * w, 10.0, np.float32)
    normals = np.tile(np.array([0.0, 0.0, -1.0], np.float32), (h * w, 1))
    vis = np.ones(h * w, np.uint8)
    lin = np.repeat(np.where(obj == 0, colour_a, colour_b).astype(np.float32)[:, None], 3, axis=1)
    return h, w, obj, prim, t, normals, vis, lin


def test_edges_between_nearly_equal_colours_are_not_supersampled():
    pixels = np.empty(16, np.int64)
    # 0.30 vs 0.31 linear: 0.009 apart on the gamma-2 scale, under ADAPTIVE_CONTRAST
    h, w, *bufs = _two_objects(0.30, 0.31)
    assert K.find_edges(h, w, *bufs, 0.0, pixels) == 8  # the two columns beside the boundary
    assert K.find_edges(h, w, *bufs, ADAPTIVE_CONTRAST, pixels) == 0
    h, w, *bufs = _two_objects(0.30, 0.60)
    assert K.find_edges(h, w, *bufs, ADAPTIVE_CONTRAST, pixels) == 8
    assert list(pixels[:8]) == [1, 2, 5, 6, 9, 10, 13, 14]


@settings(max_examples=60, deadline=None)
@given(st.floats(0.0, 1.0), st.integers(1, 400))
def test_integer_power_by_squaring_is_the_power(x, n):
    got = K._ipow(np.float32(x), n)
    # float32 products: a relative error of about n * 2**-24 at most
    assert abs(float(got) - float(np.float32(x)) ** n) <= 1e-6 * n * max(float(np.float32(x)) ** n, 1e-30) + 1e-30


def test_frames_do_not_depend_on_the_number_of_cast_threads(small_city):
    from studykit.render import _shade as S

    cam = Camera([-250.0, 90.0, -250.0], math.radians(45), math.radians(-20), FOV, (W, H))
    try:
        S.set_cast_threads(1)
        a, ids_a = render_camera(small_city, cam, antialias="adaptive")
        S.set_cast_threads(0)
        b, ids_b = render_camera(small_city, cam, antialias="adaptive")
    finally:
        S.set_cast_threads(0)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(ids_a, ids_b)
