"""Shot, Keyframe, Target validation and round trips; Trajectory sampling."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from studykit import Keyframe, Shot, Target, Trajectory, model
from studykit.errors import ShotError


def _kf(p, yaw=0.0, pitch=-0.2, target=None):
    return Keyframe(position=p, yaw=yaw, pitch=pitch, target=target)


def test_top_level_names():
    import studykit

    for name in ("Shot", "Keyframe", "Target", "Trajectory", "plan"):
        assert getattr(studykit, name) is not None


def test_fewer_than_two_keyframes():
    with pytest.raises(ShotError, match="at least two keyframes"):
        Shot(keyframes=(_kf([0, 10, 0]),))


def test_nan_and_inf_values():
    with pytest.raises(ShotError, match="position must be finite"):
        _kf([0, float("nan"), 0])
    with pytest.raises(ShotError, match="yaw must be finite"):
        Keyframe(position=[0, 1, 0], yaw=float("inf"), pitch=0.0)
    d = Shot(keyframes=(_kf([0, 10, 0]), _kf([5, 10, 0]))).to_dict()
    d["keyframes"][1]["position_m"][0] = float("nan")
    with pytest.raises(ShotError, match="keyframe 1: position must be finite"):
        Shot.from_dict(d)


def test_duplicate_consecutive_positions_name_the_keyframe():
    with pytest.raises(ShotError, match="keyframe 2 field position .* duplicates keyframe 1"):
        Shot(keyframes=(_kf([0, 10, 0]), _kf([5, 10, 0]), _kf([5, 10, 0])))


def test_pitch_outside_gimbal_range_names_keyframe_and_field():
    with pytest.raises(ShotError, match="keyframe 1 field pitch = 45.0°"):
        Shot(keyframes=(_kf([0, 10, 0]), _kf([5, 10, 0], pitch=math.radians(45))))


def test_target_with_non_positive_radius():
    with pytest.raises(ShotError, match="radius must be > 0"):
        Target(center=[0, 5, 0], radius=0.0, height=10)
    t = Target(center=[0, 5, 0], radius=2.0, height=10)
    d = Shot(keyframes=(_kf([0, 10, 20], target=t), _kf([5, 10, 20], target=t))).to_dict()
    d["keyframes"][0]["target"]["radius_m"] = -1
    with pytest.raises(ShotError, match="keyframe 0: Target.radius must be > 0"):
        Shot.from_dict(d)


coords = st.floats(-500, 500, allow_nan=False)


@settings(max_examples=30)
@given(st.lists(st.tuples(coords, st.floats(1, 200), coords, st.floats(-3, 3), st.floats(-1.5, 0.5)), min_size=2, max_size=6, unique_by=lambda r: (round(r[0], 1), round(r[2], 1))))
def test_shot_dict_round_trip(rows):
    t = Target(center=[1.0, 2.0, 3.0], radius=4.0, height=5.0, name="tower")
    kfs = tuple(Keyframe(position=[x, y, z], yaw=yaw, pitch=p, target=t, intended_screen=(0.3, -0.3)) for x, y, z, yaw, p in rows)
    try:
        shot = Shot(keyframes=kfs, shot_id="rt")
    except ShotError:
        return  # consecutive duplicates drawn by chance are rejected (tested above)
    again = Shot.from_dict(shot.to_dict())
    assert again == shot
    for a, b in zip(again.keyframes, shot.keyframes):
        assert a.yaw == pytest.approx(b.yaw, abs=1e-12)
        # equality of the parts agrees with equality of the whole after the round trip
        assert a == b and a.target == b.target


def test_equality_is_one_rule_for_shots_keyframes_and_targets():
    """Shot, Keyframe and Target all compare their dicts with numbers to 1e-12 relative: a
    degrees/radians round trip (last bits) is equal, a real change (1e-6 rad, 1 mm) is not."""
    t = Target(center=[1.0, 2.0, 3.0], radius=4.0, height=5.0)
    kf = Keyframe(position=[0.0, 10.0, 0.0], yaw=0.3, pitch=-0.2, target=t)
    assert Keyframe.from_dict(kf.to_dict()) == kf
    assert kf.replace(yaw=math.radians(math.degrees(0.3))) == kf
    assert kf.replace(yaw=0.3 + 1e-6) != kf
    assert kf.replace(position=[0.0, 10.001, 0.0]) != kf
    assert Target(center=[1.0, 2.0, 3.0 + 1e-3], radius=4.0, height=5.0) != t
    with pytest.raises(TypeError):
        hash(t)  # a tolerant equality has no consistent hash


def _traj(N=10, T=5.0):
    rng = np.random.default_rng(0)
    states = np.zeros((N + 1, 24))
    states[0] = model.hover_state([0, 10, 0])
    inputs = rng.normal(size=(N, 6))
    dt = T / N
    for k in range(N):
        states[k + 1] = model.step(states[k], inputs[k], dt)
    theta = np.linspace(0, 10, N + 1)
    return Trajectory(t=np.linspace(0, T, N + 1), states=states, inputs=inputs, theta=theta, theta_rate=np.full(N + 1, 2.0), progress_input=np.zeros(N))


def test_sample_is_exact_at_stages_and_resample_counts_frames():
    tr = _traj()
    s = tr.sample(tr.t)
    np.testing.assert_allclose(s.states, tr.states, atol=1e-9)
    frames = tr.resample(30.0)
    assert len(frames) == int(math.floor(tr.end_time * 30)) + 1
    with pytest.raises(ShotError, match="within"):
        tr.sample([tr.end_time + 1.0])
    with pytest.raises(ShotError, match="fps"):
        tr.resample(0)


def test_trajectory_shape_validation():
    tr = _traj()
    with pytest.raises(ShotError, match="inputs must have shape"):
        Trajectory(t=tr.t, states=tr.states, inputs=tr.inputs[:-1], theta=tr.theta, theta_rate=tr.theta_rate, progress_input=tr.progress_input)
    with pytest.raises(ShotError, match="strictly increasing"):
        Trajectory(t=tr.t[::-1], states=tr.states, inputs=tr.inputs, theta=tr.theta, theta_rate=tr.theta_rate, progress_input=tr.progress_input)
