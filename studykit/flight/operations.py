"""What a replay asks of a vehicle, over any link: modes, arming, take-off, setpoints, the gimbal.

:class:`LinkBase` is shared by the real connection (:class:`studykit.flight.link.Link`) and
the dry run (:class:`studykit.flight.dryrun.DryRunLink`): subclasses provide ``vehicle``,
``_custom_mode``, ``_armed``, ``_position``, ``_encoder``, ``send``, ``command`` and ``wait``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable

import numpy as np

from ..errors import CommandRejected, FlightError
from ._mav import mavlink
from .autopilot import Autopilot, VehicleInfo

__all__ = ["LinkBase", "Recorder"]


@dataclasses.dataclass(frozen=True)
class _Position:
    t_local: float
    t_vehicle: float
    ned: np.ndarray
    velocity: np.ndarray


Recorder = Callable[[str, float, float, dict], None]


class LinkBase:
    """What a replay needs from a link, on top of sending messages; shared by :class:`Link`
    and the dry run (:class:`studykit.flight.dryrun.DryRunLink`). Subclasses provide
    ``vehicle``, ``_custom_mode``, ``_armed``, ``_position``, ``_encoder``, ``send``,
    ``command`` and ``wait``."""

    connection: str
    vehicle: VehicleInfo | None
    _custom_mode: int | None
    _armed: bool
    _position: "_Position | None"

    @property
    def autopilot(self) -> Autopilot:
        return self._require_vehicle().autopilot

    def _require_vehicle(self) -> VehicleInfo:
        if self.vehicle is None:
            raise FlightError(f"no vehicle on {self.connection!r} yet")
        return self.vehicle

    @property
    def mode(self) -> str:
        if self._custom_mode is None:
            return "unknown"
        return self.autopilot.mode_name(self._custom_mode)

    @property
    def armed(self) -> bool:
        return self._armed

    def command_nowait(self, command: int, *params: float) -> None:
        """Send ``COMMAND_LONG`` without waiting (for streamed commands; NAKs are counted in
        :meth:`stream_rejections`)."""
        veh = self._require_vehicle()
        p = list(params) + [0.0] * (7 - len(params))
        self.send(self._encoder.command_long_encode(veh.system_id, veh.component_id, command, 0, *p))

    def set_mode(self, name: str, timeout: float = 3.0) -> None:
        """Switch to flight mode ``name`` (autopilot's naming, e.g. ``GUIDED``,
        ``AUTO.LOITER``) and wait until the heartbeat shows it."""
        self.send_mode_request(name, wait_ack=True)
        number = self.autopilot.mode_number(name)
        self.wait(lambda: self._custom_mode == number, timeout, f"the vehicle to report mode {name}")

    def send_mode_request(self, name: str, wait_ack: bool = False) -> None:
        args = self.autopilot.mode_request(name)
        if wait_ack:
            self.command(mavlink.MAV_CMD_DO_SET_MODE, *args, what=f"mode change to {name}")
        else:
            self.command_nowait(mavlink.MAV_CMD_DO_SET_MODE, *args)

    def is_mode(self, name: str) -> bool:
        return self._custom_mode == self.autopilot.mode_number(name)

    def arm(self, timeout: float = 60.0, retry_s: float = 1.0) -> None:
        """Arm, retrying refusals until ``timeout`` s (an autopilot refuses for its first
        ~40 s: "PreArm: Need Position Estimate"). The error names the last reason."""
        deadline = time.monotonic() + timeout
        last = ""
        tries = 0
        while True:
            tries += 1
            try:
                self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, what="arming")
                self.wait(lambda: self._armed, 2.0, "the heartbeat to show the vehicle armed")
                return
            except CommandRejected as exc:
                last = exc.status_text or exc.result_name
            if time.monotonic() + retry_s > deadline:
                raise FlightError(
                    f"the vehicle refused to arm {tries} times over {timeout:.0f} s; last reason: {last!r} "
                    "(wait for a position estimate / GPS lock, or fix the pre-arm check it names)"
                )
            time.sleep(retry_s)

    def disarm(self) -> None:
        self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, what="disarming")

    def takeoff(self, altitude_m: float, timeout: float = 60.0) -> None:
        """``MAV_CMD_NAV_TAKEOFF`` to ``altitude_m`` above home and wait until 95 % of it."""
        self.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, 0, 0, float(altitude_m), what="takeoff")
        self.wait(
            lambda: self._position is not None and -self._position.ned[2] >= 0.95 * altitude_m,
            timeout,
            f"the vehicle to climb to {altitude_m:.1f} m",
        )

    def send_setpoint(self, sp: dict, type_mask: int, vehicle_time_s: float) -> None:
        """``SET_POSITION_TARGET_LOCAL_NED`` in ``MAV_FRAME_LOCAL_NED`` from a setpoint row
        (see :meth:`SetpointStream.row`)."""
        veh = self._require_vehicle()
        self.send(self._encoder.set_position_target_local_ned_encode(
            int(vehicle_time_s * 1000) & 0xFFFFFFFF, veh.system_id, veh.component_id,
            mavlink.MAV_FRAME_LOCAL_NED, type_mask,
            sp["north"], sp["east"], sp["down"], sp["vn"], sp["ve"], sp["vd"],
            sp["an"], sp["ae"], sp["ad"], sp["yaw"], sp["yaw_rate"],
        ))  # fmt: skip

    def send_gimbal(self, pitch: float, yaw: float, protocol: str, yaw_frame: str = "vehicle") -> None:
        """Point the gimbal: ``pitch`` (up +, relative to the horizon) and ``yaw`` (right +)
        rad, the yaw relative to the vehicle's heading (``yaw_frame="vehicle"``) or to north
        (``"earth"``: the gimbal holds the heading whatever the vehicle's yaw does).

        ``protocol`` ``"v2"`` streams ``GIMBAL_MANAGER_SET_PITCHYAW`` (rates NaN, as
        ArduPilot wants; flags ``YAW_LOCK | YAW_IN_EARTH_FRAME`` for an earth-frame yaw, 0
        otherwise); ``"mount"`` sends ``MAV_CMD_DO_MOUNT_CONTROL``, whose yaw ArduPilot takes
        in the vehicle frame only."""
        veh = self._require_vehicle()
        if yaw_frame not in ("vehicle", "earth"):
            raise FlightError(f"gimbal yaw_frame must be 'vehicle' or 'earth', got {yaw_frame!r}")
        if protocol == "v2":
            flags = 0
            if yaw_frame == "earth":
                flags = mavlink.GIMBAL_MANAGER_FLAGS_YAW_LOCK | mavlink.GIMBAL_MANAGER_FLAGS_YAW_IN_EARTH_FRAME
            self.send(self._encoder.gimbal_manager_set_pitchyaw_encode(
                veh.system_id, veh.component_id, flags, 0, pitch, yaw, math.nan, math.nan
            ))  # fmt: skip
        elif protocol == "mount":
            if yaw_frame != "vehicle":
                raise FlightError("DO_MOUNT_CONTROL takes the gimbal yaw in the vehicle frame only; pass yaw_frame='vehicle'")
            self.command_nowait(
                mavlink.MAV_CMD_DO_MOUNT_CONTROL, math.degrees(pitch), 0.0, math.degrees(yaw), 0, 0, 0,
                mavlink.MAV_MOUNT_MODE_MAVLINK_TARGETING,
            )  # fmt: skip
        else:
            raise FlightError(f"gimbal protocol must be 'v2' or 'mount', got {protocol!r}")

    def detect_gimbal(self, pitch: float, yaw: float) -> str:
        """Point the gimbal once and find which protocol the vehicle speaks: ``"v2"`` when
        ``MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW`` is accepted, else ``"mount"`` when
        ``MAV_CMD_DO_MOUNT_CONTROL`` is. FlightError when neither is."""
        try:
            self.command(
                mavlink.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, math.degrees(pitch), math.degrees(yaw),
                math.nan, math.nan, 0, 0, 0, what="gimbal (protocol v2)", retries=2,
            )  # fmt: skip
            return "v2"
        except FlightError as v2_error:
            try:
                self.command(
                    mavlink.MAV_CMD_DO_MOUNT_CONTROL, math.degrees(pitch), 0.0, math.degrees(yaw), 0, 0, 0,
                    mavlink.MAV_MOUNT_MODE_MAVLINK_TARGETING, what="gimbal (DO_MOUNT_CONTROL)", retries=2,
                )  # fmt: skip
                return "mount"
            except FlightError as mount_error:
                raise FlightError(
                    f"the vehicle accepts no gimbal command: {v2_error}; {mount_error} "
                    "(pass gimbal=False to fly without pointing the gimbal)"
                ) from None
