"""Frames, projection and rotations (docs/design.md §1)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from studykit import geometry

angles = st.floats(-math.pi, math.pi, allow_nan=False)
pitches = st.floats(-1.5, 1.5, allow_nan=False)
screen = st.floats(-1.0, 1.0, allow_nan=False)
fovs = st.floats(math.radians(20), math.radians(100))
aspects = st.floats(0.5, 2.5)


def test_heading_90_looks_east_and_pitch_up_looks_up():
    # docs/design.md §1: x north, z east, y up; yaw is a compass heading, pitch > 0 above horizon
    np.testing.assert_allclose(geometry.forward(0.0, 0.0), [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(geometry.forward(math.pi / 2, 0.0), [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(geometry.forward(0.0, math.pi / 2), [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(geometry.forward(0.0, -math.pi / 2), [0, -1, 0], atol=1e-15)
    # the camera's right axis at heading north is east
    np.testing.assert_allclose(geometry.right(0.0), [0, 0, 1], atol=1e-15)


def test_view_frame_coincides_with_world_at_zero_angles():
    np.testing.assert_allclose(geometry.view_rotation(0.0, 0.0), np.eye(3), atol=1e-15)


@given(angles, pitches)
def test_view_rotation_is_a_rotation(yaw, pitch):
    R = geometry.view_rotation(yaw, pitch)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)


@given(screen, screen, fovs, aspects)
def test_project_unproject_round_trip(u, v, fov, aspect):
    d = geometry.unproject(u, v, fov, aspect)
    pu, pv = geometry.project(d * 7.5, fov, aspect)
    assert pu == pytest.approx(u, abs=1e-9)
    assert pv == pytest.approx(v, abs=1e-9)


@given(angles, pitches, st.lists(st.floats(-50, 50), min_size=3, max_size=3))
def test_world_view_round_trip(yaw, pitch, p):
    cam = np.array([1.0, 2.0, -3.0])
    pv = geometry.world_to_view(np.array(p), cam, yaw, pitch)
    np.testing.assert_allclose(geometry.view_to_world(pv, cam, yaw, pitch), p, atol=1e-9)


@given(angles, st.floats(-1.4, 1.4))
def test_yaw_pitch_from_direction_inverts_forward(yaw, pitch):
    y, p = geometry.yaw_pitch_from_direction(geometry.forward(yaw, pitch))
    assert float(geometry.wrap_angle(y - yaw)) == pytest.approx(0.0, abs=1e-9)
    assert p == pytest.approx(pitch, abs=1e-9)


def test_projection_convention_right_and_up():
    fov, aspect = math.radians(60), 16 / 9
    # a point to the right (view +z) projects to u > 0, one above (view +y) to v > 0
    u, v = geometry.project(np.array([10.0, 0.0, 1.0]), fov, aspect)
    assert u > 0 and v == 0
    u, v = geometry.project(np.array([10.0, 1.0, 0.0]), fov, aspect)
    assert u == 0 and v > 0
    # the image border: u = 1 at z/x = tan(fov_x / 2)
    tx = math.tan(geometry.fov_x_from_fov_y(fov, aspect) / 2)
    u, _ = geometry.project(np.array([1.0, 0.0, tx]), fov, aspect)
    assert u == pytest.approx(1.0)


@given(st.integers(1, 400), st.integers(1, 300))
def test_pixel_screen_round_trip(w, h):
    cols, rows = np.meshgrid(np.arange(w)[:: max(1, w // 7)], np.arange(h)[:: max(1, h // 5)])
    u, v = geometry.pixel_to_screen(cols, rows, w, h)
    assert np.all(np.abs(u) < 1) and np.all(np.abs(v) < 1)
    c, r = geometry.screen_to_pixel(u, v, w, h)
    np.testing.assert_allclose(c, cols, atol=1e-9)
    np.testing.assert_allclose(r, rows, atol=1e-9)


@settings(max_examples=50)
@given(st.floats(-1.3, 1.3), st.floats(-1.3, 1.3), fovs, aspects)
def test_frustum_normals_match_screen_bounds(u, v, fov, aspect):
    n = geometry.frustum_normals(fov, aspect)
    d = geometry.unproject(u, v, fov, aspect)
    inside_planes = bool(np.all(n @ d >= -1e-12))
    inside_screen = abs(u) <= 1 + 1e-12 and abs(v) <= 1 + 1e-12
    assert inside_planes == inside_screen


def _rotate(q, x):
    w, v = q[0], q[1:]
    return x + 2 * w * np.cross(v, x) + 2 * np.cross(v, np.cross(v, x))


@given(angles, pitches)
def test_quaternion_maps_view_axes_to_camera_axes(yaw, pitch):
    q = geometry.quaternion_from_yaw_pitch(yaw, pitch)
    assert np.linalg.norm(q) == pytest.approx(1.0)
    np.testing.assert_allclose(_rotate(q, np.array([1.0, 0, 0])), geometry.forward(yaw, pitch), atol=1e-12)
    np.testing.assert_allclose(_rotate(q, np.array([0, 1.0, 0])), geometry.up(yaw, pitch), atol=1e-12)


def test_quaternion_angle_of_a_known_turn():
    # a 90° heading change is a 90° rotation; pitching by 30° more adds it
    q0 = geometry.quaternion_from_yaw_pitch(0.0, 0.0)
    q1 = geometry.quaternion_from_yaw_pitch(math.pi / 2, 0.0)
    q2 = geometry.quaternion_from_yaw_pitch(0.0, math.radians(30))
    assert math.degrees(geometry.quaternion_angle(q0, q1)) == pytest.approx(90.0)
    assert math.degrees(geometry.quaternion_angle(q0, q2)) == pytest.approx(30.0)
    assert geometry.quaternion_angle(q1, -q1) == pytest.approx(0.0, abs=1e-7)


def test_casadi_and_numpy_agree():
    ca = pytest.importorskip("casadi")
    y, p = 0.7, -0.3
    cam, pt = np.array([1.0, 5.0, 2.0]), np.array([20.0, -3.0, 9.0])
    sym = geometry.world_to_view(ca.DM(pt), ca.DM(cam), ca.DM(y), ca.DM(p))
    np.testing.assert_allclose(np.asarray(sym).ravel(), geometry.world_to_view(pt, cam, y, p), atol=1e-12)


def test_quaternion_angle_is_exact_near_zero_and_at_half_turns():
    # analytic: the same rotation is 0 exactly; yaw offsets of d rad are d rad apart; a
    # yaw of pi is a half turn (180°) whichever sign the quaternion has
    q = geometry.quaternion_from_yaw_pitch(0.3, 0.2)
    assert geometry.quaternion_angle(q, q) == 0.0
    assert geometry.quaternion_angle(q, -q) == 0.0
    for d in (1e-9, 1e-6, 0.2):
        q2 = geometry.quaternion_from_yaw_pitch(0.3 + d, 0.2)
        assert geometry.quaternion_angle(q, q2) == pytest.approx(d, rel=1e-6)
    half = geometry.quaternion_angle(geometry.quaternion_from_yaw_pitch(0.0, 0.0), geometry.quaternion_from_yaw_pitch(math.pi, 0.0))
    assert math.degrees(half) == pytest.approx(180.0)
