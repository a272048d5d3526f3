"""Settings of the simulated vehicle and the ArduPilot Copter parameters it answers with.

:data:`ARDUPILOT_PARAMS` are ArduCopter 4.x defaults (cm/s, cm/s², centidegrees as
ArduPilot keeps them) for the parameters the flight layer reads and sets, plus the mount of
the autotest gimbal parameter file (``MNT1_TYPE`` 1: a servo mount, which reports
body-frame angles). The simulated vehicle flies by them: GUIDED's speed and acceleration
targets, the lean limit, LOITER's climb rate for the throttle stick, the GUIDED timeout
and the GCS failsafe — change one with ``SimConfig(params={...})`` or ``PARAM_SET``.
"""

from __future__ import annotations

import dataclasses
import math

__all__ = ["SimConfig", "ARDUPILOT_PARAMS"]

ARDUPILOT_PARAMS: dict[str, float] = {
    "WPNAV_SPEED": 1000.0,  # cm/s, GUIDED/AUTO horizontal speed
    "WPNAV_SPEED_UP": 250.0,  # cm/s
    "WPNAV_SPEED_DN": 150.0,  # cm/s
    "WPNAV_ACCEL": 250.0,  # cm/s², horizontal target acceleration
    "WPNAV_ACCEL_Z": 100.0,  # cm/s²
    "WPNAV_RADIUS": 200.0,  # cm
    "ANGLE_MAX": 3000.0,  # cdeg, lean limit
    "PSC_JERK_XY": 5.0,  # m/s³
    "PSC_JERK_Z": 5.0,  # m/s³
    "ATC_SLEW_YAW": 6000.0,  # cdeg/s
    "ATC_RATE_Y_MAX": 0.0,  # deg/s, 0: no limit beyond ATC_SLEW_YAW
    "PILOT_SPEED_UP": 250.0,  # cm/s, LOITER climb at full throttle
    "PILOT_SPEED_DN": 0.0,  # cm/s, 0: PILOT_SPEED_UP
    "THR_DZ": 100.0,  # PWM deadband about mid stick
    "GUID_TIMEOUT": 3.0,  # s, velocity/acceleration targets time out
    "FS_GCS_ENABLE": 0.0,  # 0 off, 1 RTL, 5 LAND, 7 BRAKE or LAND
    "FS_GCS_TIMEOUT": 5.0,  # s
    "MAV_GCS_SYSID": 255.0,
    "RTL_ALT": 1500.0,  # cm
    "LAND_SPEED": 50.0,  # cm/s
    "MNT1_TYPE": 1.0,  # servo
    "MNT1_PITCH_MIN": -90.0,  # deg
    "MNT1_PITCH_MAX": 30.0,  # deg
    "MNT1_YAW_MIN": -180.0,  # deg
    "MNT1_YAW_MAX": 180.0,  # deg
}


@dataclasses.dataclass
class SimConfig:
    """Settings of the simulated vehicle (seconds are simulated time unless said; angles rad).

    ``params`` override :data:`ARDUPILOT_PARAMS`. ``streams_on_request``: telemetry other
    than HEARTBEAT and STATUSTEXT only once asked for (SET_MESSAGE_INTERVAL /
    REQUEST_DATA_STREAM), as ArduPilot with default stream rates; False streams at the
    ``*_hz`` rates from boot. ``pilot_on_sticks``: a pilot holds the throttle at mid stick
    (LOITER holds altitude); otherwise the stick rests at the bottom and LOITER descends.
    ``freeze()`` / ``thaw()`` on the vehicle model an autopilot that stops for a while.
    """

    speedup: float = 1.0  # simulated seconds per real second
    estimate_delay_s: float = 3.0  # until the position estimate is ready (real ArduPilot: ~40 s)
    physics_hz: float = 100.0
    position_hz: float = 30.0  # default rates when streams_on_request is False
    attitude_hz: float = 30.0
    gimbal_hz: float = 20.0
    system_time_hz: float = 2.0
    global_position_hz: float = 5.0
    streams_on_request: bool = True
    gimbal: str = "v2"  # "v2", "mount" (DO_MOUNT_CONTROL only) or "none"
    mount_status: bool = False  # also send MOUNT_STATUS by default (ArduPilot may not)
    gimbal_bandwidth_rad_s: float = 30.0
    wind_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_std_m_s: float = 0.0
    gust_tau_s: float = 2.0
    gps_noise_m: float = 0.0
    gps_noise_tau_s: float = 5.0
    drag_per_s: float = 0.25
    response_lag_s: float = 0.05
    max_speed_m_s: float = 15.0  # the airframe's own top speed
    position_leash_m: float = 4.0  # largest position error the controller acts on
    takeoff_speed_m_s: float = 2.5
    max_gimbal_rate_rad_s: float = math.pi
    pilot_on_sticks: bool = False
    auto_disarm_s: float = 10.0  # disarm if armed on the ground this long
    home_geodetic: tuple[float, float, float] = (47.397742, 8.545594, 488.0)
    system_id: int = 1
    component_id: int = 1
    mission_request_int: bool = False  # ask with MISSION_REQUEST_INT (PX4) instead of MISSION_REQUEST
    command_results: dict[int, int] = dataclasses.field(default_factory=dict)  # force acks (tests)
    params: dict[str, float] = dataclasses.field(default_factory=dict)
    seed: int | None = 0
    history_hz: float = 50.0
