"""The vehicle's own limits, its guard and streams, time scaling and the achieved camera."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from studykit.errors import FlightError
from studykit.flight import Link, envelope_from_params, read_envelope, set_param
from studykit.flight.attitude import body_angles, camera_angles
from studykit.flight.checks import check_limits, limit_peaks
from studykit.flight.guard import configure_guard, restore_guard
from studykit.flight.retime import scale_needed, time_scale
from studykit.flight.streams import REPLAY_RATES_HZ, request_streams, restore_streams
from studykit.flight.synthetic import line_trajectory
from studykit.model import GRAVITY


def test_ardupilot_parameters_become_limits_in_si_units():
    # ArduCopter keeps cm/s, cm/s² and centidegrees; a margin of 1 keeps the raw values.
    env = envelope_from_params({"WPNAV_SPEED": 1200, "WPNAV_SPEED_UP": 300, "WPNAV_SPEED_DN": 200,
                                "WPNAV_ACCEL": 400, "WPNAV_ACCEL_Z": 150, "ANGLE_MAX": 2000,
                                "ATC_SLEW_YAW": 9000, "MNT1_TYPE": 1, "MNT1_PITCH_MIN": -80,
                                "MNT1_PITCH_MAX": 10, "MNT1_YAW_MIN": -45, "MNT1_YAW_MAX": 60},
                               "ardupilot", speed_margin=1.0)  # fmt: skip
    lim = env.limits
    assert lim.max_speed == pytest.approx(12.0) and lim.max_vertical_speed == pytest.approx(2.0)
    # The lean limit (20°: g tan 20° = 3.57 m/s²) is below WPNAV_ACCEL (4 m/s²) and wins.
    assert env.max_horizontal_acceleration == pytest.approx(GRAVITY * math.tan(math.radians(20)))
    assert env.sources["max_horizontal_acceleration"] == "ANGLE_MAX = 2000 cdeg"
    assert env.max_vertical_acceleration == pytest.approx(1.5)
    assert lim.max_yaw_rate == pytest.approx(math.radians(90))
    assert (math.degrees(lim.gimbal_pitch_min), math.degrees(lim.gimbal_pitch_max)) == pytest.approx((-80, 10))
    assert math.degrees(lim.gimbal_yaw_max) == pytest.approx(45)
    assert env.gimbal_frame == "body"  # a servo mount
    assert env.sources["max_speed"] == "WPNAV_SPEED = 1200 cm/s"


def test_px4_parameters_become_limits():
    env = envelope_from_params({"MPC_XY_VEL_MAX": 8, "MPC_Z_VEL_MAX_UP": 3, "MPC_Z_VEL_MAX_DN": 1, "MPC_ACC_HOR": 3,
                                "MPC_TILTMAX_AIR": 45, "MPC_ACC_UP_MAX": 4, "MPC_ACC_DOWN_MAX": 2,
                                "MPC_YAWRAUTO_MAX": 45}, "px4", speed_margin=1.0)  # fmt: skip
    assert env.limits.max_speed == 8 and env.limits.max_vertical_speed == 1 and env.max_climb_speed == 3
    assert env.max_horizontal_acceleration == 3 and env.max_vertical_acceleration == 2
    assert env.limits.max_yaw_rate == pytest.approx(math.radians(45))
    with pytest.raises(FlightError, match="autopilot must be"):
        envelope_from_params({}, "inav")


def test_limits_are_read_over_mavlink(make_sim):
    sim, connect = make_sim(params={"WPNAV_SPEED": 800.0})
    with Link(connect) as link:
        env = read_envelope(link)
        assert env.limits.max_speed == pytest.approx(0.9 * 8.0)  # 10 % headroom by default
        assert env.params["ANGLE_MAX"] == 3000.0
        assert set_param(link, "WPNAV_SPEED", 1100.0) == 1100.0
        assert read_envelope(link).limits.max_speed == pytest.approx(0.9 * 11.0)
        with pytest.raises(FlightError, match="did not confirm NO_SUCH_PARAM"):
            set_param(link, "NO_SUCH_PARAM", 1.0, timeout=0.2, retries=1)


def test_refusal_names_parameter_value_and_time():
    plan = line_trajectory(start=(0.0, 10.0, 0.0), end=(80.0, 10.0, 0.0), duration_s=12.0)
    env = envelope_from_params({"WPNAV_SPEED": 1000, "WPNAV_ACCEL": 250, "ANGLE_MAX": 3000}, "ardupilot")
    peak = next(p for p in limit_peaks(plan, envelope=env) if p.quantity == "speed")
    with pytest.raises(FlightError) as info:
        check_limits(plan, envelope=env)
    msg = str(info.value)
    assert f"speed is {peak.value:.2f} m/s at t = {peak.time_s:.2f} s" in msg and "WPNAV_SPEED = 1000 cm/s" in msg
    # The peak is where a symmetric rest-to-rest line is fastest: its middle.
    assert peak.time_s == pytest.approx(6.0, abs=0.1)


@settings(max_examples=15, deadline=None)
@given(k=st.floats(1.0, 4.0))
def test_time_scaling_keeps_the_path_and_divides_the_rates(k):
    plan = line_trajectory(start=(0.0, 5.0, 0.0), end=(6.0, 7.0, 2.0), duration_s=4.0, yaw_deg=(0.0, 40.0),
                           gimbal_pitch_deg=(-10.0, -30.0))  # fmt: skip
    slow = time_scale(plan, k)
    assert slow.end_time == pytest.approx(k * plan.end_time)
    tau = np.linspace(0.0, plan.end_time, 17)
    a, b = plan.sample(plan.t[0] + tau), slow.sample(slow.t[0] + k * tau)
    np.testing.assert_allclose(b.position, a.position, atol=1e-9)
    np.testing.assert_allclose(b.gimbal_pitch, a.gimbal_pitch, atol=1e-12)
    np.testing.assert_allclose(b.velocity, a.velocity / k, atol=1e-9)
    np.testing.assert_allclose(b.acceleration, a.acceleration / k**2, atol=1e-9)
    np.testing.assert_allclose(b.quad_yaw_rate, a.quad_yaw_rate / k, atol=1e-9)


def test_scale_needed_brings_every_rate_within_bounds():
    plan = line_trajectory(start=(0.0, 10.0, 0.0), end=(80.0, 10.0, 0.0), duration_s=12.0)
    env = envelope_from_params({"WPNAV_SPEED": 500, "WPNAV_ACCEL": 100, "ANGLE_MAX": 3000}, "ardupilot")
    k = scale_needed(plan, envelope=env)
    assert k > 1
    check_limits(time_scale(plan, k * 1.001), envelope=env)
    with pytest.raises(FlightError):
        check_limits(time_scale(plan, k * 0.95), envelope=env)


def test_servo_mount_body_frame_report_composes_to_the_camera():
    # A stabilised camera pitched -20° on a vehicle pitched 10° nose down and rolled 5°: the servo
    # mount reports its angles in the body frame; composed with ATTITUDE they give the camera back.
    vehicle = np.array([[math.radians(5), math.radians(-10), math.radians(30)]])
    camera = np.array([[0.0, math.radians(-20), math.radians(45)]])
    body = body_angles(vehicle, camera)
    assert abs(math.degrees(body[0, 1]) - (-20)) > 5  # read as earth-frame it would be wrong by degrees
    yaw, pitch = camera_angles(vehicle, body, "body")
    assert math.degrees(yaw[0]) == pytest.approx(45, abs=1e-9) and math.degrees(pitch[0]) == pytest.approx(-20, abs=1e-9)
    # Earth-frame pitch with a yaw relative to the vehicle (the protocol's default frame).
    yaw, pitch = camera_angles(vehicle, [[0.0, math.radians(-20), math.radians(15)]], "vehicle_yaw")
    assert math.degrees(yaw[0]) == pytest.approx(45) and math.degrees(pitch[0]) == pytest.approx(-20)


def test_streams_only_on_request_and_restored(make_sim):
    sim, connect = make_sim()
    with Link(connect) as link:
        assert sim.stream_rates == {}  # ArduPilot with default stream rates: nothing but heartbeats
        req = request_streams(link, REPLAY_RATES_HZ)
        link.wait(lambda: link.position() is not None, 2.0, "LOCAL_POSITION_NED")
        assert sim.stream_rates == pytest.approx(REPLAY_RATES_HZ)
        assert req.previous_us == {name: -1 for name in REPLAY_RATES_HZ}  # they were off
        assert restore_streams(link, req) == []
        assert sim.stream_rates == {}


def test_guard_is_set_and_restored(make_sim):
    sim, connect = make_sim()
    with Link(connect) as link:
        report = configure_guard(link, timeout_s=0.5, gcs_timeout_s=2.0)
        assert report.ok and report.previous["GUID_TIMEOUT"] == 3.0 and report.previous["FS_GCS_ENABLE"] == 0
        assert sim.params["GUID_TIMEOUT"] == 0.5 and sim.params["FS_GCS_ENABLE"] == 7
        assert restore_guard(link, report) == []
        assert sim.params["GUID_TIMEOUT"] == 3.0 and sim.params["FS_GCS_ENABLE"] == 0


_angle = st.floats(-0.6, 0.6)


@settings(max_examples=40, deadline=None)
@given(roll=_angle, pitch=_angle, yaw=st.floats(-3.1, 3.1), cam_pitch=st.floats(-1.4, 0.4), cam_yaw=st.floats(-3.1, 3.1))
def test_body_frame_report_round_trips_to_the_camera(roll, pitch, yaw, cam_pitch, cam_yaw):
    vehicle = [[roll, pitch, yaw]]
    body = body_angles(vehicle, [[0.0, cam_pitch, cam_yaw]])
    got_yaw, got_pitch = camera_angles(vehicle, body, "body")
    assert got_pitch[0] == pytest.approx(cam_pitch, abs=1e-9)
    assert math.remainder(got_yaw[0] - cam_yaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
