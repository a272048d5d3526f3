import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from studykit.errors import FlightError
from studykit.flight import setpoints as sp
from studykit.flight._mav import mavlink
from studykit.flight.attitude import euler_to_quaternion, quaternion_to_euler
from studykit.flight.synthetic import line_trajectory

finite = st.floats(-1e4, 1e4, allow_nan=False)


def test_ned_signs_from_design_frame():
    # DESIGN.md §1: north = x, east = z, down = -y, about home.
    home = np.array([10.0, 2.0, -5.0])
    assert np.allclose(sp.world_to_ned(home + [1, 0, 0], home), [1, 0, 0])  # north
    assert np.allclose(sp.world_to_ned(home + [0, 0, 1], home), [0, 1, 0])  # east
    assert np.allclose(sp.world_to_ned(home + [0, 1, 0], home), [0, 0, -1])  # up is negative down
    assert np.allclose(sp.vector_world_to_ned([0.0, 2.0, 3.0]), [0.0, 3.0, -2.0])


@given(st.lists(st.tuples(finite, finite, finite), min_size=1, max_size=5), st.tuples(finite, finite, finite))
def test_ned_round_trip(points, home):
    p = np.array(points)
    assert np.allclose(sp.ned_to_world(sp.world_to_ned(p, home), home), p, atol=1e-9)
    assert np.allclose(sp.vector_ned_to_world(sp.vector_world_to_ned(p)), p)


def test_type_mask_values_from_the_mavlink_spec():
    # POSITION_TARGET_TYPEMASK (mavlink common.xml): bit n set = ignore that field.
    assert sp.TYPE_MASK_POS_VEL_ACC_YAW == 2048  # what ArduPilot Copter follows in GUIDED
    assert sp.TYPE_MASK_POS_VEL_ACC_YAW_YAWRATE == 0
    assert sp.TYPE_MASK_POSITION_YAW == 8 + 16 + 32 + 64 + 128 + 256 + 2048 == 2552
    assert (sp.IGNORE_X, sp.IGNORE_VX, sp.IGNORE_AX, sp.FORCE_SET, sp.IGNORE_YAW) == (1, 8, 64, 512, 1024)
    assert sp.IGNORE_YAW_RATE == mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
    assert sp.IGNORE_AZ == mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    assert sp.type_mask_fields(2048) == ("x", "y", "z", "vx", "vy", "vz", "afx", "afy", "afz", "yaw")
    assert sp.type_mask_fields(2552) == ("x", "y", "z", "yaw")
    with pytest.raises(FlightError, match="12-bit"):
        sp.type_mask_fields(5000)


def test_stream_matches_the_plan():
    tr = line_trajectory(start=(1.0, 5.0, 2.0), end=(11.0, 6.0, 7.0), duration_s=8.0, yaw_deg=(0.0, 270.0))
    home = np.array([1.0, 0.0, 2.0])
    s = sp.setpoint_stream(tr, home, rate_hz=20.0)
    assert len(s) == 8 * 20 + 1 and np.allclose(np.diff(s.t), 0.05)
    assert np.allclose(s.position[0], [0.0, 0.0, -5.0], atol=1e-6)
    assert np.allclose(s.position[-1], [10.0, 5.0, -6.0], atol=1e-3)
    # At rest at both ends: zero net acceleration (gravity is not sent).
    assert np.allclose(s.acceleration[0], 0.0, atol=1e-6) and np.allclose(s.velocity[-1], 0.0, atol=1e-3)
    # Mid-way the vehicle moves north-east and climbs: vn, ve > 0, vd < 0.
    mid = len(s) // 2
    assert s.velocity[mid, 0] > 0 and s.velocity[mid, 1] > 0 and s.velocity[mid, 2] < 0
    assert np.allclose(s.velocity[mid], sp.vector_world_to_ned(tr.sample(tr.t[0] + s.t[mid]).velocity[0]))
    # Heading 270° wraps to -90° (NED yaw is our heading).
    assert s.yaw[-1] == pytest.approx(-math.pi / 2, abs=1e-3)
    assert np.all((s.yaw >= -math.pi) & (s.yaw < math.pi))
    assert np.allclose(s.yaw_rate, tr.sample(tr.t[0] + s.t).quad_yaw_rate)


def test_default_home_is_under_the_start():
    tr = line_trajectory(start=(3.0, 5.0, -4.0))
    s = sp.setpoint_stream(tr)
    assert np.allclose(s.home, [3.0, 0.0, -4.0]) and np.allclose(s.position[0], [0, 0, -5.0], atol=1e-6)


def test_gimbal_is_relative_to_vehicle():
    tr = line_trajectory(yaw_deg=(0.0, 40.0), gimbal_yaw_deg=(0.0, 10.0), gimbal_pitch_deg=(-10.0, -30.0))
    s = sp.setpoint_stream(tr, rate_hz=10)
    assert math.degrees(s.gimbal_yaw[-1]) == pytest.approx(10.0, abs=0.01)
    assert math.degrees(s.yaw[-1]) == pytest.approx(40.0, abs=0.01)  # camera heading 50° = 40° + 10°
    assert math.degrees(s.gimbal_pitch[-1]) == pytest.approx(-30.0, abs=0.01)


@pytest.mark.parametrize("rate", [0, -1, 51, float("nan"), "fast"])
def test_rate_is_bounded(rate):
    with pytest.raises(FlightError, match="rate_hz"):
        sp.setpoint_stream(line_trajectory(), rate_hz=rate)


@settings(max_examples=50)
@given(st.floats(-1.5, 1.5), st.floats(-3.1, 3.1))
def test_gimbal_quaternion_round_trip(pitch, yaw):
    r, p, y = quaternion_to_euler(euler_to_quaternion(0.0, pitch, yaw))
    assert abs(r) < 1e-9 and p == pytest.approx(pitch, abs=1e-9) and y == pytest.approx(yaw, abs=1e-9)


def test_quaternion_convention():
    # Aerospace Z-Y-X: a 90° yaw about NED down turns north into east; q = (cos 45°, 0, 0, sin 45°).
    q = euler_to_quaternion(0.0, 0.0, math.pi / 2)
    assert np.allclose(q, [math.sqrt(0.5), 0, 0, math.sqrt(0.5)])
