"""What differs between autopilots: mode numbers, the offboard / hold modes, the vehicle.

:class:`Autopilot` is a profile (ArduPilot Copter or PX4) — which mode follows
``SET_POSITION_TARGET_LOCAL_NED``, where a replay ends and where an abort goes, and how a
mode is requested. :func:`autopilot_profile` picks one from a heartbeat's ``autopilot``.
The parameters each autopilot keeps its limits and failsafes in are in
:mod:`studykit.flight.params` and :mod:`studykit.flight.guard`.

Ends and aborts hold position *and* altitude without a pilot (issue 13: LOITER follows the
throttle stick and, with the stick at rest, descends): ArduPilot ends in GUIDED holding a
position-only target (which GUIDED keeps indefinitely, unlike velocity targets) and aborts
with BRAKE, then GUIDED holding where BRAKE stopped; LOITER only when a pilot is known to be
on the sticks. PX4's AUTO.LOITER (Hold) holds without a pilot on both.
"""

from __future__ import annotations

import dataclasses

from ..errors import CommandRejected, FlightError
from ._mav import ARDUPILOT_COPTER_MODES, PX4_MODES, command_name, enum_name, mavlink, result_name

__all__ = [
    "Autopilot",
    "ARDUPILOT",
    "PX4",
    "autopilot_profile",
    "VehicleInfo",
    "MULTIROTOR_TYPES",
    "NOT_VEHICLES",
    "command_rejected",
]


@dataclasses.dataclass(frozen=True)
class Autopilot:
    """One autopilot's conventions (see the module docstring)."""

    name: str
    key: str  # "ardupilot" or "px4": the parameter and failsafe dialect
    modes: dict[str, int]
    offboard_mode: str  # the mode that follows SET_POSITION_TARGET_LOCAL_NED
    brake_mode: str  # first step of an abort: stop as fast as the vehicle can
    hold_mode: str  # where a vehicle holds position and altitude without a pilot
    pilot_hold_mode: str  # the hold when a pilot is known to be on the sticks
    hold_in_offboard: bool  # the hold is the offboard mode with a position-only target
    takeoff_first: bool  # must take off before following position setpoints
    stream_before_mode: bool  # PX4: setpoints must already stream when OFFBOARD is set

    def mode_name(self, custom_mode: int) -> str:
        for name, value in self.modes.items():
            if value == custom_mode:
                return name
        return f"custom_mode {custom_mode}"

    def mode_number(self, name: str) -> int:
        try:
            return self.modes[name]
        except KeyError:
            raise FlightError(f"{self.name} has no mode {name!r}; known modes: {sorted(self.modes)}") from None

    def mode_request(self, name: str) -> tuple[float, ...]:
        """``MAV_CMD_DO_SET_MODE`` params 1-3 for mode ``name``."""
        number = self.mode_number(name)
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.key == "px4":
            # PX4's custom_mode carries main mode in bits 16-23 and the AUTO sub mode in 24-31.
            return (base, (number >> 16) & 0xFF, (number >> 24) & 0xFF)
        return (base, number)


ARDUPILOT = Autopilot(
    name="ArduPilot Copter",
    key="ardupilot",
    modes=dict(ARDUPILOT_COPTER_MODES),
    offboard_mode="GUIDED",
    brake_mode="BRAKE",
    hold_mode="GUIDED",
    pilot_hold_mode="LOITER",
    hold_in_offboard=True,
    takeoff_first=True,
    stream_before_mode=False,
)

PX4 = Autopilot(
    name="PX4",
    key="px4",
    modes=dict(PX4_MODES),
    offboard_mode="OFFBOARD",
    brake_mode="AUTO.LOITER",
    hold_mode="AUTO.LOITER",
    pilot_hold_mode="AUTO.LOITER",
    hold_in_offboard=False,
    takeoff_first=True,
    stream_before_mode=True,
)


def autopilot_profile(autopilot: int | str) -> Autopilot:
    """The :class:`Autopilot` of a ``MAV_AUTOPILOT`` number or a name (``ardupilot``/``px4``)."""
    if autopilot in (mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, "ardupilot", "ArduPilot"):
        return ARDUPILOT
    if autopilot in (mavlink.MAV_AUTOPILOT_PX4, "px4", "PX4"):
        return PX4
    what = enum_name("MAV_AUTOPILOT", autopilot) if isinstance(autopilot, int) else repr(autopilot)
    raise FlightError(f"unsupported autopilot {what}: studykit.flight speaks ArduPilot Copter and PX4")


#: MAV_TYPE values of vehicles that hover and follow local position setpoints.
MULTIROTOR_TYPES = frozenset(
    {
        mavlink.MAV_TYPE_QUADROTOR,
        mavlink.MAV_TYPE_HEXAROTOR,
        mavlink.MAV_TYPE_OCTOROTOR,
        mavlink.MAV_TYPE_TRICOPTER,
        mavlink.MAV_TYPE_COAXIAL,
        mavlink.MAV_TYPE_HELICOPTER,
        mavlink.MAV_TYPE_DODECAROTOR,
    }
)

#: Heartbeats that are not a vehicle (another ground station, a camera, a gimbal, ...).
NOT_VEHICLES = frozenset(
    {
        mavlink.MAV_TYPE_GCS,
        mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
        mavlink.MAV_TYPE_GIMBAL,
        mavlink.MAV_TYPE_CAMERA,
        mavlink.MAV_TYPE_ADSB,
    }
)


@dataclasses.dataclass(frozen=True)
class VehicleInfo:
    system_id: int
    component_id: int
    autopilot: Autopilot
    mav_type: int

    @property
    def type_name(self) -> str:
        return enum_name("MAV_TYPE", self.mav_type)


def command_rejected(command: int, result: int, status_text: str = "", what: str = "") -> CommandRejected:
    """The :class:`~studykit.errors.CommandRejected` for a negative ``COMMAND_ACK``, its
    message naming the command, the result and the autopilot's explanation."""
    name = result_name(result)
    why = f" (vehicle says: {status_text!r})" if status_text else ""
    return CommandRejected(f"{what or command_name(command)} refused: {name}{why}", command=command, result=result,
                           result_name=name, status_text=status_text)  # fmt: skip
