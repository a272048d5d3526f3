"""Metrics on hand-made trajectories whose answers are known analytically."""

import math

import numpy as np
import pytest

from studykit import Keyframe, Shot, Target, Trajectory, geometry, metrics, model
from studykit.errors import ShotError
from studykit.framing import reference
from studykit.planner import terms

FPS = 10.0


def _shot():
    t = Target(center=[60.0, 10.0, 0.0], radius=3.0, height=12.0)
    kfs = (
        Keyframe(position=[0.0, 20.0, -30.0], yaw=0.4, pitch=-0.15, target=t),
        Keyframe(position=[0.0, 20.0, 30.0], yaw=-0.4, pitch=-0.15, target=t),
    )
    return Shot(keyframes=kfs, shot_id="metrics")


def _hover_trajectory(shot, yaw_fn=None, offset=None, N=20):
    """Hover points along the path spline with stage times on video frames (t = k / FPS), so
    that the frames metrics sample are exactly the stages."""
    path = reference.path_spline(shot)
    L = reference.total_length(shot)
    theta = np.linspace(0.0, L, N + 1)
    pos = path(theta)
    tv = reference.target_spline(shot)(theta)
    vd = reference.direction_spline(shot, "thirds")(theta)
    yaw, pitch = terms.view_yaw_pitch_for_direction(tv[:, 0:3] - pos, vd)
    if offset is not None:  # moved, orientation kept
        pos = pos + offset
    if yaw_fn is not None:
        yaw = yaw_fn(yaw)
    states = np.stack([model.hover_state(p, quad_yaw=y, gimbal_pitch=ph) for p, y, ph in zip(pos, yaw, pitch)])
    t = np.arange(N + 1) / FPS
    return Trajectory(
        t=t, states=states, inputs=np.zeros((N, 6)), theta=theta,
        theta_rate=np.zeros(N + 1), progress_input=np.zeros(N), method="test", shot=shot,
    )


def test_framing_error_is_zero_when_framed_exactly():
    shot = _shot()
    fe = metrics.framing_error(_hover_trajectory(shot), fps=FPS)
    assert len(fe.t) == 21
    assert fe.max_deg < 1e-6
    assert np.nanmax(fe.screen_distance) < 1e-8


def test_framing_error_measures_a_known_yaw_offset():
    shot = _shot()
    fe = metrics.framing_error(_hover_trajectory(shot, yaw_fn=lambda y: y + math.radians(5)), fps=FPS)
    # a pure heading turn of 5° moves the target by about 5° (exactly 5° for a target on
    # the horizon; a little less away from it, since the turn is about the vertical)
    assert 4.0 < fe.median_deg <= 5.0 + 1e-9


def test_visibility_full_and_none():
    shot = _shot()
    assert metrics.visibility(_hover_trajectory(shot), fps=FPS).share == 1.0
    away = metrics.visibility(_hover_trajectory(shot, yaw_fn=lambda y: y + math.pi), fps=FPS)
    assert away.share == 0.0
    assert np.all(away.inside_fraction == 0.0)


def test_dense_sampling_covers_the_rims():
    pts = metrics.cylinder_surface_points([0, 5, 0], 2.0, 10.0, n_around=16, n_height=3)
    assert np.isclose(pts[:, 1].max(), 10.0) and np.isclose(pts[:, 1].min(), 0.0)
    assert np.isclose(np.hypot(pts[:, 0], pts[:, 2]).max(), 2.0)


def _chain_trajectory(seed=1, N=12, T=6.0, angular=True):
    rng = np.random.default_rng(seed)
    states = np.zeros((N + 1, 24))
    states[0] = model.hover_state([0, 10, 0])
    inputs = rng.normal(size=(N, 6))
    if not angular:
        inputs[:, 3:6] = 0.0
    for k in range(N):
        states[k + 1] = model.step(states[k], inputs[k], T / N)
    return Trajectory(t=np.linspace(0, T, N + 1), states=states, inputs=inputs, theta=np.linspace(0, 1, N + 1), theta_rate=np.ones(N + 1), progress_input=np.zeros(N))


def test_jerk_cost_is_the_integral_of_squared_jerk():
    tr = _chain_trajectory()
    jc = metrics.jerk_cost(tr)
    # reference: trapezoidal rule on a fine exact sampling of the same trajectory
    t = np.linspace(tr.t[0], tr.t[-1], 200_001)
    s = tr.sample(t)
    lin = np.trapezoid(np.sum(s.jerk**2, axis=1), t)
    ang = np.trapezoid(np.sum(s.angular_jerk**2, axis=1), t)
    assert jc["jerk_linear"] == pytest.approx(lin, rel=1e-8)
    assert jc["jerk_angular"] == pytest.approx(ang, rel=1e-8)


def test_feasibility_reports_the_worst_limit():
    tr = _chain_trajectory(angular=False)
    lim = model.VehicleLimits(max_snap=0.5)
    out = metrics.feasibility(tr, lim)
    assert out["worst_quantity"] == "snap"
    assert out["worst_violation"] == pytest.approx(np.max(np.abs(tr.inputs[:, 0:3])) / 0.5 - 1)
    relaxed = model.VehicleLimits(max_snap=1e3, max_jerk=1e3, max_speed=1e3, max_vertical_speed=1e3, max_acceleration=1e3, max_angular_snap=1e3, max_angular_jerk=1e3, max_angular_acceleration=1e3, max_yaw_rate=1e3, max_gimbal_pitch_rate=1e3, max_gimbal_yaw_rate=1e3, gimbal_yaw_max=1e3, gimbal_pitch_min=-10, gimbal_pitch_max=10, min_altitude=-1e3)
    assert metrics.feasibility(tr, relaxed)["worst_violation"] < 0


def test_discrepancy_of_known_offsets():
    shot = _shot()
    a = _hover_trajectory(shot)
    # identical trajectories: exactly zero (quaternion_angle is exact at 0, no arccos rounding)
    assert metrics.discrepancy(a, a, n=21) == 0.0
    # stages coincide (same duration, n = N+1): 1 m everywhere -> 21 m
    b = _hover_trajectory(shot, offset=np.array([0.0, 1.0, 0.0]))
    assert metrics.discrepancy(a, b, n=21) == pytest.approx(21.0, rel=1e-6)
    # a 10° heading offset (camera orientation quaternion angle 10°) -> 21 · 10
    c = _hover_trajectory(shot, yaw_fn=lambda y: y + math.radians(10))
    assert metrics.discrepancy(a, c, n=21) == pytest.approx(210.0, rel=1e-6)
    with pytest.raises(ShotError, match="n must be"):
        metrics.discrepancy(a, c, n=1)


def test_summary_row_and_missing_shot():
    shot = _shot()
    row = metrics.summary(_hover_trajectory(shot), fps=FPS)
    assert row["visible_share"] == 1.0 and row["framing_max_deg"] < 1e-6
    assert {"jerk_linear", "worst_violation", "method"} <= set(row)
    with pytest.raises(ShotError, match="trajectory.shot is None"):
        metrics.framing_error(_chain_trajectory())


def test_intent_error_uses_intended_screen():
    base = _shot()
    desired = reference.keyframe_directions(base, "thirds")
    u, v = geometry.project(desired, base.fov_y, base.aspect)
    # intent = the thirds points the rule snaps to: intent error equals the (zero) framing error
    same = base.replace(keyframes=tuple(kf.replace(intended_screen=(uu, vv)) for kf, uu, vv in zip(base.keyframes, u, v)))
    assert metrics.intent_error(_hover_trajectory(same), fps=FPS).max_deg < 1e-6
    # intent = the image centre: the error is the angle between centre and thirds directions
    centre = base.replace(keyframes=tuple(kf.replace(intended_screen=(0.0, 0.0)) for kf in base.keyframes))
    ie = metrics.intent_error(_hover_trajectory(centre), fps=FPS)
    expected = math.degrees(geometry.angle_between(desired[0], np.array([1.0, 0.0, 0.0])))
    assert ie.angle_deg[0] == pytest.approx(expected, rel=1e-6)
    assert metrics.intent_error(_hover_trajectory(base), fps=FPS) is None


def test_feasibility_samples_between_stages():
    # one 8 s stage along x: thrust 4 m/s², jerk -1 m/s³ from rest. Analytic: v(t) = 4t - t²/2
    # is 0 at both stage ends and peaks at t = 4 s with 8 m/s — only sampling inside the stage
    # sees it.
    s0 = model.hover_state([0.0, 20.0, 0.0])
    s0[12] = 4.0
    s0[18] = -1.0
    s1 = model.step(s0, np.zeros(6), 8.0)
    assert abs(s1[6]) < 1e-12
    tr = Trajectory(t=[0.0, 8.0], states=np.stack([s0, s1]), inputs=np.zeros((1, 6)), theta=[0.0, 1.0], theta_rate=[0.0, 0.0], progress_input=[0.0])
    lim = model.VehicleLimits(max_speed=5.0)
    at_stages = metrics.feasibility(tr, lim, samples_per_stage=1)
    assert at_stages["max_speed"] == pytest.approx(0.0, abs=1e-12)
    dense = metrics.feasibility(tr, lim, samples_per_stage=4)
    assert dense["worst_quantity"] == "speed"
    assert dense["max_speed"] == pytest.approx(8.0, rel=1e-12)
    assert dense["worst_violation"] == pytest.approx(8.0 / 5.0 - 1.0, rel=1e-12)
    assert dense["worst_time_s"] == pytest.approx(4.0)
    with pytest.raises(ShotError, match="samples_per_stage must be an integer >= 1"):
        metrics.feasibility(tr, lim, samples_per_stage=0)
