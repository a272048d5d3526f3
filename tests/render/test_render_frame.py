"""Frames: pixel object ids against analytic intersection, shadows, sky, facades, options."""

from __future__ import annotations

import math

import numpy as np
import pytest

from studykit.errors import RenderError
from studykit.render import Camera, Look, render_frame, render_ids

from .conftest import CUBE, make_cube_scene

W, H = 160, 90
FOV = math.radians(50)


def _pixel_directions(yaw, pitch, fov_y, w, h):
    """Pixel-centre ray directions written out from docs/design.md §1 (not via geometry)."""
    tx, ty = (w / h) * math.tan(fov_y / 2), math.tan(fov_y / 2)
    cols, rows = np.meshgrid(np.arange(w), np.arange(h))
    u = 2 * (cols + 0.5) / w - 1
    v = 1 - 2 * (rows + 0.5) / h
    f = np.array([math.cos(pitch) * math.cos(yaw), math.sin(pitch), math.cos(pitch) * math.sin(yaw)])
    r = np.array([-math.sin(yaw), 0.0, math.cos(yaw)])
    up = np.array([-math.sin(pitch) * math.cos(yaw), math.cos(pitch), -math.sin(pitch) * math.sin(yaw)])
    d = f + (v * ty)[..., None] * up + (u * tx)[..., None] * r
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def _slab(o, d, lo, hi):
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t1 = (lo - o) / d
        t2 = (hi - o) / d
    tmin = np.nanmax(np.minimum(t1, t2), axis=-1)
    tmax = np.nanmin(np.maximum(t1, t2), axis=-1)
    return np.where(tmax >= np.maximum(tmin, 0), np.maximum(tmin, 0), np.inf)


def _expected_ids(o, d, grow):
    x0, x1, y0, y1, z0, z1 = CUBE
    t_box = _slab(o, d, np.array([x0 - grow, y0, z0 - grow]), np.array([x1 + grow, y1 + grow, z1 + grow]))
    with np.errstate(divide="ignore"):
        t_plane = np.where(d[..., 1] < 0, -o[1] / d[..., 1], np.inf)
    p = o + np.where(np.isfinite(t_plane), t_plane, 0)[..., None] * d
    t_plane = np.where((np.abs(p[..., 0]) <= 100) & (np.abs(p[..., 2]) <= 100), t_plane, np.inf)
    return np.where(t_box < t_plane, 1, np.where(np.isfinite(t_plane), 0, -1))


@pytest.mark.parametrize(
    "position, yaw_deg, pitch_deg",
    [((-30.0, 15.0, 0.0), 0.0, -15.0), ((-20.0, 40.0, 30.0), -40.0, -35.0), ((15.0, 60.0, -40.0), 90.0, -50.0)],
)
def test_pixel_object_ids_match_analytic_intersection(cube_scene, position, yaw_deg, pitch_deg):
    yaw, pitch = math.radians(yaw_deg), math.radians(pitch_deg)
    img, ids = render_frame(cube_scene, position, yaw, pitch, FOV, (W, H), return_ids=True)
    assert img.shape == (H, W, 3) and img.dtype == np.uint8
    assert ids.shape == (H, W)
    d = _pixel_directions(yaw, pitch, FOV, W, H)
    o = np.asarray(position)
    # pixels whose expected id changes when the cube grows or shrinks by 2 cm sit on an edge
    a, b = _expected_ids(o, d, 0.02), _expected_ids(o, d, -0.02)
    sure = a == b
    assert sure.mean() > 0.95
    assert (ids == 1).sum() > 50  # the cube is in view
    np.testing.assert_array_equal(ids[sure], a[sure])
    np.testing.assert_array_equal(render_ids(cube_scene, position, yaw, pitch, FOV, (W, H)), ids)


def _luma(img):
    return img.astype(float) @ [0.299, 0.587, 0.114]


def test_cube_casts_a_shadow_where_the_sun_says():
    scene = make_cube_scene()
    # sun due south at 45°: the 10 m cube's shadow covers the ground 20 < x < 30, |z| < 5
    look = Look(sun_heading_deg=180.0, sun_elevation_deg=45.0, haze_m=0.0)
    pos, yaw, pitch = (15.0, 80.0, 0.0), 0.0, math.radians(-89.0)
    d = _pixel_directions(yaw, pitch, FOV, W, H)
    t = -pos[1] / d[..., 1]
    p = np.asarray(pos) + t[..., None] * d
    shadow = (p[..., 0] > 21) & (p[..., 0] < 29) & (np.abs(p[..., 2]) < 4)
    lit = (p[..., 0] > 21) & (p[..., 0] < 29) & (np.abs(p[..., 2]) > 7) & (np.abs(p[..., 2]) < 20)
    img, ids = render_frame(scene, pos, yaw, pitch, FOV, (W, H), look=look, return_ids=True)
    assert np.all(ids[shadow] == 0) and np.all(ids[lit] == 0)
    assert shadow.sum() > 20 and lit.sum() > 20
    y = _luma(img)
    assert y[shadow].mean() < 0.7 * y[lit].mean()
    flat = _luma(render_frame(scene, pos, yaw, pitch, FOV, (W, H), look=look, shadows=False))
    assert flat[shadow].mean() == pytest.approx(flat[lit].mean(), rel=0.02)


def test_sky_is_a_blue_gradient(cube_scene):
    # looking south, away from the cube
    img, ids = render_frame(cube_scene, (-30, 5, 0), math.pi, math.radians(20), FOV, (W, H), return_ids=True)
    top = img[0].astype(float).mean(axis=0)
    assert np.all(ids[0] == -1)
    assert top[2] > top[0]  # blue over red at the zenith side
    # brighter (whiter) towards the horizon than at the top row
    row_horizon = int(H / 2 + math.tan(math.radians(20)) / math.tan(FOV / 2) * H / 2) - 2
    assert np.all(ids[row_horizon - 1] == -1)
    assert img[row_horizon - 1].astype(float).mean() > img[0].astype(float).mean()


def test_facade_material_draws_windows():
    pos, yaw, pitch = (-5.0, 5.0, 0.0), 0.0, 0.0  # 15 m in front of the cube's south face
    plain = render_frame(make_cube_scene("plain"), pos, yaw, pitch, FOV, (W, H), shadows=False)
    facade, ids = render_frame(make_cube_scene("facade"), pos, yaw, pitch, FOV, (W, H), shadows=False, return_ids=True)
    face = ids == 1
    assert face.sum() > 1000
    assert _luma(plain)[face].std() < 3.0
    assert _luma(facade)[face].std() > 15.0  # dark window rows on the light wall


def test_antialias_keeps_size_and_averages(cube_scene):
    a1 = render_frame(cube_scene, (-30, 15, 0), 0.0, -0.25, FOV, (W, H))
    a2 = render_frame(cube_scene, (-30, 15, 0), 0.0, -0.25, FOV, (W, H), antialias=2)
    assert a2.shape == a1.shape
    assert np.abs(a1.astype(float) - a2.astype(float)).mean() < 6.0
    with pytest.raises(RenderError, match="antialias"):
        render_frame(cube_scene, (0, 15, 0), 0.0, 0.0, FOV, (W, H), antialias=0)


def test_camera_validation():
    with pytest.raises(RenderError, match="fov_y"):
        Camera([0, 0, 0], 0.0, 0.0, fov_y=4.0)
    with pytest.raises(RenderError, match="position"):
        Camera([0, 0], 0.0, 0.0)
    with pytest.raises(RenderError, match="resolution"):
        Camera([0, 0, 0], 0.0, 0.0, resolution=(0, 10))


def test_city_frame_looks_like_a_city(small_city):
    """Not a depth map: many distinct colours, sky on top, buildings and ground below."""
    img, ids = render_frame(small_city, (-250, 90, -250), math.radians(45), math.radians(-20), FOV, (W, H),
                            return_ids=True)
    assert (ids[0] == -1).mean() > 0.8  # the tower may reach into the top row
    seen = {small_city.object(i).kind for i in np.unique(ids[ids >= 0])}
    assert {"building", "road", "ground"} <= seen
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 500


def test_reused_frame_buffers_do_not_leak_between_frames(small_city):
    # The renderer keeps per-thread ray buffers from frame to frame (camera rays keyed by
    # position, shadow rays keyed by the sun). Frames rendered in any order, with moving
    # cameras and a moving sun, must equal a render from freshly allocated rays
    # (trace on Camera.rays_and_directions, which allocates every call).
    from studykit.render import Camera, Look, render_camera
    from studykit.render._shade import trace

    cams = [Camera([x, 120.0, -260.0], math.radians(yaw), math.radians(-20), math.radians(50), (96, 54))
            for x, yaw in ((-40.0, 10.0), (30.0, -15.0))]
    looks = [Look(), Look(sun_heading_deg=120.0, sun_elevation_deg=25.0)]
    for cam, look in [(c, lk) for c in cams for lk in looks] + [(cams[0], looks[0])]:
        rays, dirs = cam.rays_and_directions(1)
        tr = trace(small_city, rays, look, True, cam.fov_y / cam.height, True, width=cam.width)
        fresh, fresh_ids = tr.rgb, tr.ids
        img, ids = render_camera(small_city, cam, look=look)
        np.testing.assert_array_equal(img.reshape(-1, 3), fresh)
        np.testing.assert_array_equal(ids.reshape(-1), fresh_ids)
    # the moving sun really moved the shadows (the comparison above is not vacuous)
    a, _ = render_camera(small_city, cams[0], look=looks[0])
    b, _ = render_camera(small_city, cams[0], look=looks[1])
    assert np.abs(a.astype(int) - b.astype(int)).mean() > 1.0
