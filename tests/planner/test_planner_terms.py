"""Framing and visibility terms, and the corrections 1, 3, 4 of docs/design.md §3.

Each correction test computes the paper's literal formula inline and shows that it fails
the property the corrected term satisfies."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from studykit import Keyframe, Shot, Target, geometry, metrics
from studykit.framing import composition, reference
from studykit.planner import terms

FOV, ASPECT = math.radians(50), 16 / 9
TY = math.tan(FOV / 2)
TX = ASPECT * TY


# -- correction 1: camera-to-target direction ---------------------------------------------

def _keyframe_looking(target_view):
    """A keyframe at 10 m altitude, heading north, level, whose target sits at view point
    ``target_view`` (x forward, y up, z right)."""
    pos = np.array([0.0, 30.0, 0.0])
    center = geometry.view_to_world(np.asarray(target_view, float), pos, 0.0, 0.0)
    t = Target(center=center, radius=1.0, height=2.0)
    return Shot(keyframes=(Keyframe(pos, 0.0, 0.0, target=t), Keyframe(pos + [5, 0, 0], 0.0, 0.0, target=t)))


def test_correction_1_target_direction_points_from_camera_to_target():
    # the target sits up and to the right (u, v > 0): the rule of thirds keeps it there
    shot = _keyframe_looking([40.0, 5.0, 9.0])
    d = reference.keyframe_directions(shot, "thirds")[0]
    np.testing.assert_allclose(geometry.project(d, FOV, ASPECT), (1 / 3, 1 / 3), atol=1e-12)

    # paper Eq. 1 literally: m = R (r_d - p_t), i.e. target to camera; snapping that by Eq. 2
    kf = shot.keyframes[0]
    m = geometry.world_to_view(kf.position, kf.target.center, kf.yaw, kf.pitch)
    m = m / np.linalg.norm(m)
    cand = composition.candidates("thirds")
    dirs = geometry.unproject(cand[:, 0], cand[:, 1], FOV, ASPECT)
    literal = cand[np.argmin(np.linalg.norm(dirs - m, axis=1))]
    assert not np.allclose(literal, (1 / 3, 1 / 3))  # it snaps to the opposite quadrant
    np.testing.assert_allclose(literal, (-1 / 3, -1 / 3))


# -- framing term -------------------------------------------------------------------------

@settings(max_examples=60)
@given(st.floats(-0.8, 0.8), st.floats(-0.8, 0.8), st.floats(-math.pi, math.pi), st.floats(5, 200), st.floats(-0.9, 0.3))
def test_framing_term_is_zero_exactly_at_the_desired_point(u, v, heading, dist, elev):
    cam = np.array([3.0, 40.0, -7.0])
    target = cam + dist * geometry.forward(heading, elev)
    desired = geometry.unproject(u, v, FOV, ASPECT)
    yaw, pitch = terms.view_yaw_pitch_for_direction(target - cam, desired)
    assume(abs(pitch) < 1.5)
    pv = terms.target_in_view(target, cam, yaw, pitch)
    assert terms.framing_cost(pv, desired) == pytest.approx(0.0, abs=1e-18)
    np.testing.assert_allclose(geometry.project(pv, FOV, ASPECT), (u, v), atol=1e-9)
    # any other orientation frames it elsewhere and costs more
    for dy, dp in ((0.01, 0.0), (0.0, -0.01), (-0.02, 0.02)):
        pv2 = terms.target_in_view(target, cam, yaw + dy, pitch + dp)
        assert terms.framing_cost(pv2, desired) > 1e-6


def test_framing_term_casadi_matches_numpy():
    ca = pytest.importorskip("casadi")
    pv, vd = np.array([20.0, 3.0, -4.0]), np.array([1.0, 0.2, 0.1])
    sym = float(terms.framing_cost(ca.DM(pv), ca.DM(vd)))
    assert sym == pytest.approx(float(terms.framing_cost(pv, vd)), rel=1e-12)


# -- correction 3: world-vertical axis and horizontal silhouette --------------------------

def test_correction_3_cylinder_top_is_vertical_in_the_world():
    cam, yaw, pitch = np.array([0.0, 60.0, 0.0]), 0.3, math.radians(-60)
    t = Target(center=[30.0, 10.0, 8.0], radius=3.0, height=20.0)
    pv = terms.target_in_view(t.center, cam, yaw, pitch)
    true_top = geometry.world_to_view(t.top, cam, yaw, pitch)
    # ours: + h/2 along the world vertical (sin φ, cos φ, 0) in view coordinates
    ours = pv + t.height / 2 * np.array([math.sin(pitch), math.cos(pitch), 0.0])
    np.testing.assert_allclose(ours, true_top, atol=1e-12)
    # paper Eq. 4: + h/2 along view y — 8.7 m off the cylinder's top at this pitch
    paper = pv + np.array([0.0, t.height / 2, 0.0])
    assert np.linalg.norm(paper - true_top) > 5.0


def _paper_points(pv, r, h):
    """The four cylinder points of the paper's Eqs. 4-7, literally."""
    x, y, z = pv
    top, bottom = pv + [0, h / 2, 0], pv - [0, h / 2, 0]
    ys = [y + s * math.sqrt(r**2 / (y**2 / x**2 + 1)) for s in (1, -1)]
    xs = [x + (y**2 - y * yy) / x for yy in ys]
    return np.array([top, bottom, [xs[0], ys[0], z], [xs[1], ys[1], z]])


def test_correction_3_left_right_silhouette_is_horizontal():
    cam, yaw, pitch = np.zeros(3) + [0, 20, 0], 0.0, 0.0
    r, h = 2.0, 2.0
    # centre inside the image, right edge beyond the right border
    pv = np.array([20.0, 0.0, 20.0 * TX - 0.5 * r])
    center = geometry.view_to_world(pv, cam, yaw, pitch)
    assert not metrics.cylinder_fully_visible(center, r, h, cam, yaw, pitch, FOV, ASPECT)
    # the paper's "left/right" points (Eqs. 6-7) are offset vertically: all inside the image
    u, v = geometry.project(_paper_points(pv, r, h), FOV, ASPECT)
    assert np.all(np.abs(u) <= 1) and np.all(np.abs(v) <= 1)
    # ours sees the cylinder cross the right plane
    normals = terms.safe_frame_normals(FOV, ASPECT, 0.0)
    d = terms.cylinder_plane_distances(pv, r, h, pitch, normals)
    assert d[0] < 0 and d[4] < 0  # right plane, both rims
    assert terms.visibility_cost(pv, r, h, pitch, normals) > 0


# -- correction 4: smooth penalty, in front only, margin ---------------------------------

def _paper_fvis(p):
    """Eq. 10 on the planes of Eq. 9 (cross products of the frustum corner rays)."""
    q_tl, q_tr = np.array([1, TY, -TX]), np.array([1, TY, TX])
    q_bl, q_br = np.array([1, -TY, -TX]), np.array([1, -TY, TX])
    n_t, n_b = np.cross(q_tl, q_tr), np.cross(q_bl, q_br)
    n_l, n_r = np.cross(q_tl, q_bl), np.cross(q_tr, q_br)

    def f(d1, d2):
        return 0.0 if abs(d1 + d2) < abs(d1) + abs(d2) else min(d1**2, d2**2)

    return f(n_t @ p, n_b @ p) + f(n_l @ p, n_r @ p)


def test_correction_4_points_behind_the_camera_are_penalised():
    inside = np.array([10.0, 0.5, -0.5])
    assert _paper_fvis(inside) == 0.0  # the literal formula is right for this one
    behind = np.array([-10.0, 0.0, 0.0])
    # literally, a point straight behind the camera sits "between" each pair of planes: 0
    assert _paper_fvis(behind) == 0.0
    normals = terms.safe_frame_normals(FOV, ASPECT, 0.0)
    assert np.all(normals @ inside > 0)
    assert np.min(normals @ behind) < 0  # ours: outside the frustum, penalised


def test_correction_4_margin_keeps_the_target_inside_the_border():
    pv = np.array([30.0, 0.0, 30.0 * TX * 0.97 - 1.0])  # right edge at u = 0.97
    r, h = 1.0, 2.0
    assert terms.visibility_cost(pv, r, h, 0.0, terms.safe_frame_normals(FOV, ASPECT, 0.0)) == 0.0
    assert terms.visibility_cost(pv, r, h, 0.0, terms.safe_frame_normals(FOV, ASPECT, 0.05)) > 0.0


def test_visibility_term_zero_inside_and_growing_as_it_leaves():
    normals = terms.safe_frame_normals(FOV, ASPECT, 0.0)
    r, h, x = 2.0, 6.0, 40.0
    costs = []
    for z in np.linspace(0.0, x * TX + 3 * r, 40):
        costs.append(float(terms.visibility_cost(np.array([x, 0.0, z]), r, h, 0.0, normals)))
    costs = np.array(costs)
    assert costs[0] == 0.0
    first = np.argmax(costs > 0)
    assert first > 0 and np.all(costs[:first] == 0.0)
    assert np.all(np.diff(costs[first:]) > 0)  # strictly growing once the edge crosses
    # only active in front of the camera
    assert terms.visibility_cost(np.array([-5.0, 0.0, 0.0]), r, h, 0.0, normals) == 0.0


@settings(max_examples=150, deadline=None)
@given(
    st.floats(-math.pi, math.pi), st.floats(-1.2, 0.4), st.floats(-0.9, 0.9), st.floats(-0.9, 0.9),
    st.floats(8.0, 120.0), st.floats(0.5, 12.0), st.floats(1.0, 40.0), st.floats(-0.4, 0.4), st.floats(-0.4, 0.4),
)
def test_visibility_term_matches_dense_sampling(yaw, pitch, u, v, dist, r, h, dyaw, dpitch):
    cam = np.array([0.0, 50.0, 0.0])
    d = geometry.view_to_world(dist * geometry.unproject(u, v, FOV, ASPECT), np.zeros(3), yaw, pitch)
    center = cam + d
    y, p = yaw + dyaw, pitch + dpitch
    pv = terms.target_in_view(center, cam, y, p)
    assume(pv[0] > 0)
    normals = terms.safe_frame_normals(FOV, ASPECT, 0.0)
    dmin = float(np.min(terms.cylinder_plane_distances(pv, r, h, p, normals)))
    # skip the borderline: the dense samples (128 around) and the smoothing of ‖n_h‖ are
    # accurate to about 1e-3·r
    assume(abs(dmin) > 0.01 * r + 1e-6 * dist)
    dense = metrics.cylinder_fully_visible(center, r, h, cam, y, p, FOV, ASPECT, n_around=128, n_height=17)
    cost = float(terms.visibility_cost(pv, r, h, p, normals))
    assert (cost == 0.0) == dense


def test_visibility_term_casadi_matches_numpy():
    ca = pytest.importorskip("casadi")
    normals = terms.safe_frame_normals(FOV, ASPECT, 0.05)
    pv = np.array([12.0, 3.0, 6.5])
    num = float(terms.visibility_cost(pv, 2.0, 9.0, -0.4, normals))
    sym = float(terms.visibility_cost(ca.DM(pv), ca.DM(2.0), ca.DM(9.0), ca.DM(-0.4), ca.DM(normals)))
    assert num > 0
    assert sym == pytest.approx(num, rel=1e-12)


_coord = st.floats(-30.0, 30.0, allow_nan=False)


def _casadi_value_and_gradient(fn, pv, *args):
    """``fn`` on a CasADi symbol for ``p_view``: its value and gradient at ``pv`` (3,)."""
    ca = pytest.importorskip("casadi")
    x = ca.SX.sym("p", 3)
    expr = fn(x, *args)
    f = ca.Function("f", [x], [expr, ca.gradient(expr, x)])
    value, grad = f(pv)
    return float(value), np.asarray(grad).ravel()


def _numeric_gradient(fn, pv, *args, h=1e-6):
    return np.array([(fn(pv + h * e, *args) - fn(pv - h * e, *args)) / (2 * h) for e in np.eye(3)])


@settings(max_examples=60, deadline=None)
@given(st.floats(1.0, 60.0), _coord, _coord, st.floats(0.5, 2.0), st.floats(-0.6, 0.6), st.floats(-0.6, 0.6))
def test_framing_term_casadi_value_and_gradient_match_numpy(x, y, z, vx, vy, vz):
    # the solver's expression (2 − 2 cos) and the metrics' (difference of unit vectors) are the
    # same function: values to rounding, gradients to finite-difference accuracy
    pv, vd = np.array([x, y, z]), np.array([vx, vy, vz])
    value, grad = _casadi_value_and_gradient(lambda p: terms.framing_cost(p, vd), pv)
    assert value == pytest.approx(float(terms.framing_cost(pv, vd)), rel=1e-9, abs=1e-14)
    num = _numeric_gradient(lambda p: float(terms.framing_cost(p, vd)), pv)
    np.testing.assert_allclose(grad, num, rtol=1e-5, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(st.floats(1.0, 60.0), _coord, _coord, st.floats(0.2, 6.0), st.floats(0.5, 40.0), st.floats(-1.2, 0.5))
def test_visibility_term_casadi_value_and_gradient_match_numpy(x, y, z, r, h, pitch):
    normals = terms.safe_frame_normals(FOV, ASPECT, 0.05)
    pv = np.array([x, y, z])
    ca = pytest.importorskip("casadi")
    value, grad = _casadi_value_and_gradient(lambda p: terms.visibility_cost(p, ca.DM(r), ca.DM(h), ca.DM(pitch), ca.DM(normals)), pv)
    num_value = float(terms.visibility_cost(pv, r, h, pitch, normals))
    assert value == pytest.approx(num_value, rel=1e-9, abs=1e-14)
    num = _numeric_gradient(lambda p: float(terms.visibility_cost(p, r, h, pitch, normals)), pv)
    # the penalty is C1 (a squared hinge), so central differences are exact to O(h) at a kink
    np.testing.assert_allclose(grad, num, rtol=1e-4, atol=1e-6 * max(1.0, np.abs(num).max()))


def test_view_orientation_for_a_direction_is_exact():
    target_dir = geometry.forward(1.1, -0.4)
    want = geometry.unproject(-1 / 3, 1 / 3, FOV, ASPECT)
    yaw, pitch = terms.view_yaw_pitch_for_direction(target_dir, want)
    got = geometry.world_to_view(target_dir, np.zeros(3), yaw, pitch)
    np.testing.assert_allclose(got / np.linalg.norm(got), want, atol=1e-12)
