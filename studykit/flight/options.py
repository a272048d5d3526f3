"""How a replay is flown (:class:`ReplayOptions`), what it reports per setpoint
(:class:`TickInfo`) and what it returns (:class:`ReplayResult`)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from ..errors import FlightError
from ..model import VehicleLimits
from ..shot import Trajectory
from .checks import Geofence
from .log import FlightLog
from .preflight import PreflightReport
from .setpoints import (
    MAX_RATE_HZ,
    TYPE_MASK_POS_VEL_ACC_YAW,
    TYPE_MASK_POS_VEL_ACC_YAW_YAWRATE,
)

__all__ = ["ReplayOptions", "ReplayResult", "TickInfo"]


@dataclasses.dataclass(frozen=True)
class ReplayOptions:
    """How to fly a replay. Times in seconds of the vehicle's clock unless said."""

    rate_hz: float = 20.0  # setpoint stream rate, at most 50 Hz
    home: Any = None  # world position (3,) of the vehicle's local NED origin; default under the start
    fence: Geofence = dataclasses.field(default_factory=Geofence)
    limits: VehicleLimits | None = None  # default: the plan's shot's limits
    # Send the yaw rate too (type_mask 0; False: 2048, yaw rate ignored). Measured on the simulated
    # vehicle (reports/bench/flight.csv): vehicle yaw RMS 6-18x lower, camera angle RMS ~25 % lower.
    yaw_rate_feedforward: bool = True
    gimbal: bool = True  # point the gimbal
    gimbal_yaw_frame: str = "earth"  # "earth": yaw-locked to north (v2); "vehicle": relative to the heading
    gimbal_tolerance_rad: float = math.radians(3.0)  # the gimbal must point this close before the plan
    read_limits: bool = True  # read the vehicle's limit parameters and check the plan against them
    retime: Any = None  # None: refuse a plan beyond the vehicle; "scale"; or replan(shot) -> Trajectory
    guard: bool = True  # set the autopilot's guard for a silent companion (and restore it)
    guard_timeout_s: float = 0.5  # GUID_TIMEOUT / COM_OF_LOSS_T
    gcs_failsafe_timeout_s: float = 3.0  # FS_GCS_TIMEOUT / COM_DL_LOSS_T (vehicle seconds)
    request_streams: bool = True  # ask for the telemetry needed (and restore the rates after)
    pilot_on_sticks: bool = False  # a pilot holds the sticks: end and abort in LOITER
    takeoff_altitude_m: float | None = None  # default: the plan's first altitude (at least 2 m)
    transit_speed_m_s: float = 3.0
    transit_yaw_rate_rad_s: float = math.radians(45.0)
    settle_tolerance_m: float = 0.25
    settle_speed_m_s: float = 0.3
    settle_timeout_s: float = 20.0
    hold_s: float = 2.0
    max_tracking_error_m: float = 3.0
    link_timeout_s: float = 1.5  # real seconds without a heartbeat that count as link loss
    link_recovery_s: float = 10.0  # real seconds to wait for a silent vehicle to confirm the hold
    stall_limit_s: float = 1.0  # vehicle seconds the companion may fall behind before it aborts
    arm_timeout_s: float = 60.0  # real seconds of arming retries
    estimate_timeout_s: float = 90.0  # real seconds to wait for a position estimate
    heartbeat_timeout_s: float = 10.0
    progress: bool = False  # tqdm bar over the plan's setpoints

    def __post_init__(self) -> None:
        if not (isinstance(self.rate_hz, (int, float)) and 0 < self.rate_hz <= MAX_RATE_HZ):
            raise FlightError(f"ReplayOptions.rate_hz must be in (0, {MAX_RATE_HZ}] Hz, got {self.rate_hz!r}")
        positive = ("transit_speed_m_s", "transit_yaw_rate_rad_s", "settle_tolerance_m", "settle_speed_m_s",
                    "settle_timeout_s", "max_tracking_error_m", "link_timeout_s", "arm_timeout_s",
                    "estimate_timeout_s", "heartbeat_timeout_s", "gimbal_tolerance_rad", "guard_timeout_s",
                    "gcs_failsafe_timeout_s", "link_recovery_s", "stall_limit_s")  # fmt: skip
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise FlightError(f"ReplayOptions.{name} must be a positive number, got {v!r}")
        if not (isinstance(self.hold_s, (int, float)) and self.hold_s >= 0):
            raise FlightError(f"ReplayOptions.hold_s must be >= 0 s, got {self.hold_s!r}")
        if not isinstance(self.fence, Geofence):
            raise FlightError(f"ReplayOptions.fence must be a Geofence, got {type(self.fence).__name__}")
        if self.gimbal_yaw_frame not in ("earth", "vehicle"):
            raise FlightError(f"ReplayOptions.gimbal_yaw_frame must be 'earth' or 'vehicle', got {self.gimbal_yaw_frame!r}")
        if self.retime not in (None, "scale") and not callable(self.retime):
            raise FlightError(f"ReplayOptions.retime must be None, 'scale' or a callable replan(shot), got {self.retime!r}")

    @property
    def type_mask(self) -> int:
        return TYPE_MASK_POS_VEL_ACC_YAW_YAWRATE if self.yaw_rate_feedforward else TYPE_MASK_POS_VEL_ACC_YAW


@dataclasses.dataclass(frozen=True)
class TickInfo:
    """Passed to ``on_tick`` before each setpoint: the phase (``pre-offboard``,
    ``transit``, ``settle``, ``plan``, ``hold``), the index in it, the plan time (NaN
    outside the plan) and the vehicle time the setpoint is for."""

    phase: str
    index: int
    plan_t: float
    vehicle_t: float


@dataclasses.dataclass(frozen=True, eq=False)
class ReplayResult:
    """``status`` is ``completed`` or ``aborted``; ``reason`` says why it aborted;
    ``hold_mode`` is the mode the replay left the vehicle in (or "" when it could not or
    should not command one); ``log`` the telemetry log."""

    status: str
    reason: str
    log: FlightLog
    gimbal_protocol: str
    hold_mode: str
    preflight: PreflightReport | None = None
    plan: Trajectory | None = None  # the plan flown (retimed when it was)

    @property
    def ok(self) -> bool:
        return self.status == "completed"

    @property
    def message(self) -> str:
        if self.ok:
            return f"replay completed; vehicle left in {self.hold_mode or 'its current mode'}"
        held = f"vehicle holding: {self.hold_mode}" if self.hold_mode else "no mode commanded"
        return f"replay aborted: {self.reason} ({held}; streaming stopped)"
