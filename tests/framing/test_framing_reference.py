"""Reference splines over progress θ, in NumPy and inside CasADi."""

import math

import numpy as np
import pytest

from studykit import Keyframe, Shot, Target, geometry
from studykit.errors import PlanningError, ShotError
from studykit.framing import reference


def test_path_spline_interpolates_keyframes_at_chord_knots(two_target_shot):
    shot = two_target_shot
    knots = reference.chord_knots(shot.positions)
    # chord length: the distances between consecutive keyframes, summed
    assert knots[-1] == pytest.approx(sum(np.linalg.norm(np.diff(shot.positions, axis=0), axis=1)))
    np.testing.assert_allclose(reference.path_spline(shot)(knots), shot.positions, atol=1e-9)


def test_target_spline_holds_between_keyframes_on_one_target(two_target_shot):
    shot = two_target_shot
    ft = reference.target_spline(shot)
    knots = reference.chord_knots(shot.positions)
    a = shot.keyframes[0].target
    # keyframes 0 and 1 share target A: the shape-preserving spline stays exactly on it
    th = np.linspace(knots[0], knots[1], 50)
    np.testing.assert_allclose(ft(th), np.tile(a.vector, (50, 1)), atol=1e-9)
    # between A and B no overshoot: every channel stays between the two targets' values
    b = shot.keyframes[2].target
    vals = ft(np.linspace(knots[1], knots[2], 200))
    lo, hi = np.minimum(a.vector, b.vector), np.maximum(a.vector, b.vector)
    assert np.all(vals >= lo - 1e-9) and np.all(vals <= hi + 1e-9)


def test_padded_casadi_evaluation_matches_numpy_with_exact_derivative(two_target_shot):
    ca = pytest.importorskip("casadi")
    pp = reference.path_spline(two_target_shot).stack(reference.target_spline(two_target_shot))
    cap = reference.capacity_for(len(two_target_shot.keyframes))
    starts, coeffs = pp.padded(cap)
    x = ca.SX.sym("x")
    f = reference.PiecewiseCubic.casadi_eval(x, starts, coeffs.ravel(), pp.n_channels)
    df = reference.PiecewiseCubic.casadi_eval(x, starts, coeffs.ravel(), pp.n_channels, nu=1)
    F = ca.Function("F", [x], [f, df, ca.jacobian(f, x)])
    for th in np.linspace(0.0, pp.breaks[-1], 37):
        val, der, jac = (np.asarray(v).ravel() for v in F(th))
        np.testing.assert_allclose(val, pp(th)[0], atol=1e-9)
        np.testing.assert_allclose(der, pp(th, 1)[0], atol=1e-9)
        np.testing.assert_allclose(jac, der, atol=1e-12)  # AD through the segment selection


def test_capacity_grows_in_powers_of_two():
    assert reference.capacity_for(2) == 2
    assert reference.capacity_for(3) == 4
    assert reference.capacity_for(8) == 8
    assert reference.capacity_for(9) == 16
    assert reference.capacity_for(40) == 64


def test_angle_spline_unwraps_yaw():
    t = Target(center=[0, 5, 0], radius=1, height=2)
    kfs = (
        Keyframe([0, 10, 0], math.radians(170), 0.0, target=t),
        Keyframe([10, 10, 0], math.radians(-170), 0.0, target=t),
    )
    ang = reference.angle_spline(Shot(keyframes=kfs))
    yaw = ang(np.linspace(0, 10, 11))[:, 0]
    # the short way round through 180°, not back through 0°
    assert np.all(np.abs(np.degrees(yaw) - 180) <= 10 + 1e-9)


class _GroundAndBox:
    """Ground plane y = 0 and an axis-aligned box [20, 30] × [0, 10] × [-5, 5]."""

    def __call__(self, origins, dirs):
        out = np.full_like(origins, np.nan)
        for i, (o, d) in enumerate(zip(origins, dirs)):
            ts = []
            if d[1] < 0:
                ts.append(-o[1] / d[1])
            lo, hi = np.array([20, 0, -5.0]), np.array([30, 10, 5.0])
            with np.errstate(divide="ignore", invalid="ignore"):
                t1, t2 = (lo - o) / d, (hi - o) / d
            tmin, tmax = np.nanmax(np.minimum(t1, t2)), np.nanmin(np.maximum(t1, t2))
            if tmax >= max(tmin, 0):
                ts.append(tmin)
            if ts:
                out[i] = o + min(ts) * d
        return out


def test_lookat_points_from_an_analytic_scene():
    t = Target(center=[25, 5, 0], radius=5, height=10)
    kfs = (
        Keyframe([0, 5, 0], 0.0, 0.0, target=t),  # straight at the box's face x = 20
        Keyframe([0, 20, 10], 0.0, math.radians(-45), target=t),  # down to the ground at x = 20
        Keyframe([10, 50, 30], math.radians(90), math.radians(10), target=t),  # sky: no hit
    )
    shot = Shot(keyframes=kfs)
    pts = reference.lookat_points(shot, _GroundAndBox(), default_distance=50.0)
    np.testing.assert_allclose(pts[0], [20, 5, 0], atol=1e-9)
    np.testing.assert_allclose(pts[1], [20, 0, 10], atol=1e-9)
    np.testing.assert_allclose(pts[2], kfs[2].position + 50.0 * geometry.forward(kfs[2].yaw, kfs[2].pitch))
    # without a scene every point lies at the default distance
    far = reference.lookat_points(shot, None, default_distance=12.0)
    np.testing.assert_allclose(np.linalg.norm(far - shot.positions, axis=1), 12.0)


def test_ray_cast_errors_are_planning_errors(two_target_shot):
    with pytest.raises(PlanningError, match=r"ray_cast must return points of shape \(3, 3\)"):
        reference.lookat_points(two_target_shot, lambda o, d: o[:2], 50.0)

    def broken(o, d):
        raise ValueError("no scene loaded")

    with pytest.raises(PlanningError, match="ray_cast failed.*no scene loaded"):
        reference.lookat_points(two_target_shot, broken, 50.0)


def test_targets_required_for_framing_names_the_keyframes():
    kfs = (Keyframe([0, 10, 0], 0.0, 0.0), Keyframe([10, 10, 0], 0.0, 0.0))
    with pytest.raises(ShotError, match=r"keyframe\(s\) \[0, 1\] field target is empty"):
        reference.target_spline(Shot(keyframes=kfs))


def test_keyframe_looking_away_from_its_target_is_rejected():
    t = Target(center=[-50, 5, 0], radius=1, height=2)
    kfs = (Keyframe([0, 10, 0], 0.0, 0.0, target=t), Keyframe([10, 10, 0], math.pi, 0.0, target=t))
    with pytest.raises(ShotError, match="keyframe 0 field yaw/pitch: the target is behind the camera"):
        reference.keyframe_directions(Shot(keyframes=kfs))
