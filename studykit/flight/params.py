"""The vehicle's own limits, read from the autopilot's parameters.

A plan planned for :class:`~studykit.model.VehicleLimits` defaults (12 m/s) is not what a
stock autopilot flies: ArduPilot's GUIDED shapes its targets with ``WPNAV_SPEED``,
``WPNAV_ACCEL`` and the lean limit ``ANGLE_MAX`` (issue 13: the SITL quad sat at 30° lean
and fell 3 m behind). :func:`read_envelope` reads the parameters over MAVLink and
:func:`envelope_from_params` turns them into a :class:`VehicleEnvelope`: the
``VehicleLimits`` to plan and check with, the bounds ``VehicleLimits`` has no field for
(horizontal and vertical acceleration, climb and descent speed) and, for every bound, the
parameter it came from — so a refusal can name it.

Units on the wire: ArduPilot keeps speeds in cm/s, accelerations in cm/s², ``ANGLE_MAX``
and ``ATC_SLEW_YAW`` in centidegrees (per second), mount ranges in degrees; PX4 keeps m/s,
m/s² and degrees. Inside the library everything is SI and radians.
"""

from __future__ import annotations

import dataclasses
import math
import queue
import struct
import time
from collections.abc import Iterable, Mapping

from ..errors import FlightError
from ..model import GRAVITY, VehicleLimits
from ._mav import mavlink

__all__ = [
    "ARDUPILOT_LIMIT_PARAMS",
    "PX4_LIMIT_PARAMS",
    "VehicleEnvelope",
    "envelope_from_params",
    "read_params",
    "set_param",
    "read_envelope",
    "limit_param_names",
]

#: ArduPilot Copter parameters the envelope uses.
ARDUPILOT_LIMIT_PARAMS = (
    "WPNAV_SPEED", "WPNAV_SPEED_UP", "WPNAV_SPEED_DN", "WPNAV_ACCEL", "WPNAV_ACCEL_Z", "ANGLE_MAX",
    "PSC_JERK_XY", "PSC_JERK_Z", "ATC_SLEW_YAW", "ATC_RATE_Y_MAX",
    "MNT1_TYPE", "MNT1_PITCH_MIN", "MNT1_PITCH_MAX", "MNT1_YAW_MIN", "MNT1_YAW_MAX",
)  # fmt: skip
#: PX4 parameters the envelope uses.
PX4_LIMIT_PARAMS = (
    "MPC_XY_VEL_MAX", "MPC_Z_VEL_MAX_UP", "MPC_Z_VEL_MAX_DN", "MPC_ACC_HOR", "MPC_ACC_UP_MAX",
    "MPC_ACC_DOWN_MAX", "MPC_TILTMAX_AIR", "MPC_JERK_AUTO", "MPC_YAWRAUTO_MAX",
)  # fmt: skip


def limit_param_names(autopilot: str) -> tuple[str, ...]:
    """The parameters :func:`envelope_from_params` reads for ``"ardupilot"`` or ``"px4"``."""
    if autopilot == "ardupilot":
        return ARDUPILOT_LIMIT_PARAMS
    if autopilot == "px4":
        return PX4_LIMIT_PARAMS
    raise FlightError(f"autopilot must be 'ardupilot' or 'px4', got {autopilot!r}")


@dataclasses.dataclass(frozen=True)
class VehicleEnvelope:
    """What the vehicle will fly. ``limits`` (VehicleLimits) bounds the plan as the planner
    sees it; the other bounds (m/s, m/s²) are those VehicleLimits has no field for.
    ``sources`` maps each bound's name (a VehicleLimits field or one of the extra fields)
    to the parameter and value it came from, e.g. ``"WPNAV_SPEED = 1000 cm/s"``;
    ``params`` the raw values read; ``gimbal_frame`` how the gimbal reports its angles
    (see :data:`studykit.flight.attitude.GIMBAL_FRAMES`)."""

    limits: VehicleLimits
    max_horizontal_acceleration: float
    max_vertical_acceleration: float
    max_climb_speed: float
    max_descent_speed: float
    sources: Mapping[str, str]
    params: Mapping[str, float]
    autopilot: str
    gimbal_frame: str = "vehicle_yaw"

    def source(self, name: str) -> str:
        """The parameter a bound came from, or ``VehicleLimits.<name>`` when none did."""
        return self.sources.get(name, f"VehicleLimits.{name}")


def _positive(params, name, scale, default):
    v = params.get(name)
    if v is None or not math.isfinite(v) or v <= 0:
        return default, None
    return v * scale, name


def envelope_from_params(params: Mapping[str, float], autopilot: str, base: VehicleLimits | None = None,
                         speed_margin: float = 0.9) -> VehicleEnvelope:  # fmt: skip
    """A :class:`VehicleEnvelope` from parameter values (as read; missing ones keep
    ``base``'s value, by default ``VehicleLimits()``).

    ``speed_margin`` (0, 1] scales the speed and acceleration bounds: a vehicle following a
    plan needs headroom above the plan for its own corrections (0.9 keeps 10 %).
    """
    if not 0 < speed_margin <= 1:
        raise FlightError(f"envelope_from_params: speed_margin must be in (0, 1], got {speed_margin!r}")
    base = base or VehicleLimits()
    p = {str(k): float(v) for k, v in params.items()}
    src: dict[str, str] = {}
    fields: dict[str, float] = {}
    m = speed_margin

    def take(field, value, name, unit_value):
        fields[field] = value
        if name is not None:
            src[field] = f"{name} = {p[name]:g}{unit_value}"

    if autopilot == "ardupilot":
        cm = 0.01 * m
        speed, n = _positive(p, "WPNAV_SPEED", cm, base.max_speed)
        take("max_speed", speed, n, " cm/s")
        up, n_up = _positive(p, "WPNAV_SPEED_UP", cm, base.max_vertical_speed)
        take("max_climb_speed", up, n_up, " cm/s")
        dn, n_dn = _positive(p, "WPNAV_SPEED_DN", cm, base.max_vertical_speed)
        take("max_descent_speed", dn, n_dn, " cm/s")
        acc, n_acc = _positive(p, "WPNAV_ACCEL", cm, base.max_acceleration)
        lean, n_lean = _positive(p, "ANGLE_MAX", math.radians(0.01), math.radians(30.0))
        tilt_acc = GRAVITY * math.tan(min(lean, math.radians(80.0))) * m
        if tilt_acc < acc:
            acc, n_acc = tilt_acc, n_lean
        take("max_horizontal_acceleration", acc, n_acc, " cm/s²" if n_acc == "WPNAV_ACCEL" else " cdeg")
        acc_z, n_z = _positive(p, "WPNAV_ACCEL_Z", cm, base.max_acceleration)
        take("max_vertical_acceleration", acc_z, n_z, " cm/s²")
        rate_y = p.get("ATC_RATE_Y_MAX", 0.0)
        if math.isfinite(rate_y) and rate_y > 0:
            take("max_yaw_rate", math.radians(rate_y) * m, "ATC_RATE_Y_MAX", " °/s")
        else:
            yaw, n = _positive(p, "ATC_SLEW_YAW", math.radians(0.01) * m, base.max_yaw_rate)
            take("max_yaw_rate", yaw, n, " cdeg/s")
        if p.get("MNT1_TYPE", 0.0) > 0:
            lo, hi = p.get("MNT1_PITCH_MIN"), p.get("MNT1_PITCH_MAX")
            if lo is not None and hi is not None and lo < hi:
                take("gimbal_pitch_min", math.radians(lo), "MNT1_PITCH_MIN", "°")
                take("gimbal_pitch_max", math.radians(hi), "MNT1_PITCH_MAX", "°")
            ylo, yhi = p.get("MNT1_YAW_MIN"), p.get("MNT1_YAW_MAX")
            if ylo is not None and yhi is not None and ylo <= yhi:
                yaw_max = max(0.0, min(-ylo, yhi))
                take("gimbal_yaw_max", math.radians(yaw_max), "MNT1_YAW_MAX" if yhi <= -ylo else "MNT1_YAW_MIN", "°")
        # ArduPilot's servo mount (MNT1_TYPE 1) reports body-frame angles (see attitude.py).
        frame = "body" if int(p.get("MNT1_TYPE", 0.0)) == 1 else "vehicle_yaw"
    elif autopilot == "px4":
        speed, n = _positive(p, "MPC_XY_VEL_MAX", m, base.max_speed)
        take("max_speed", speed, n, " m/s")
        up, n_up = _positive(p, "MPC_Z_VEL_MAX_UP", m, base.max_vertical_speed)
        take("max_climb_speed", up, n_up, " m/s")
        dn, n_dn = _positive(p, "MPC_Z_VEL_MAX_DN", m, base.max_vertical_speed)
        take("max_descent_speed", dn, n_dn, " m/s")
        acc, n_acc = _positive(p, "MPC_ACC_HOR", m, base.max_acceleration)
        lean, n_lean = _positive(p, "MPC_TILTMAX_AIR", math.radians(1.0), math.radians(45.0))
        tilt_acc = GRAVITY * math.tan(min(lean, math.radians(80.0))) * m
        if tilt_acc < acc:
            acc, n_acc = tilt_acc, n_lean
        take("max_horizontal_acceleration", acc, n_acc, " m/s²" if n_acc == "MPC_ACC_HOR" else "°")
        acc_up, n_au = _positive(p, "MPC_ACC_UP_MAX", m, base.max_acceleration)
        acc_dn, n_ad = _positive(p, "MPC_ACC_DOWN_MAX", m, base.max_acceleration)
        if acc_dn < acc_up:
            acc_up, n_au = acc_dn, n_ad
        take("max_vertical_acceleration", acc_up, n_au, " m/s²")
        yaw, n = _positive(p, "MPC_YAWRAUTO_MAX", math.radians(1.0) * m, base.max_yaw_rate)
        take("max_yaw_rate", yaw, n, " °/s")
        frame = "vehicle_yaw"
    else:
        raise FlightError(f"envelope_from_params: autopilot must be 'ardupilot' or 'px4', got {autopilot!r}")

    vertical = min(fields["max_climb_speed"], fields["max_descent_speed"])
    v_src = src.get("max_climb_speed") if fields["max_climb_speed"] <= fields["max_descent_speed"] else src.get("max_descent_speed")
    if v_src:
        src["max_vertical_speed"] = v_src
    # The planner bounds the norm of the net acceleration: the horizontal bound (the lean
    # limit or WPNAV_ACCEL); the vertical one is checked on its own (check_limits).
    net = fields["max_horizontal_acceleration"]
    src["max_acceleration"] = src.get("max_horizontal_acceleration", "VehicleLimits.max_acceleration")
    replace = {k: fields[k] for k in ("max_speed", "max_yaw_rate", "gimbal_pitch_min", "gimbal_pitch_max",
                                      "gimbal_yaw_max") if k in fields}  # fmt: skip
    limits = dataclasses.replace(base, max_vertical_speed=vertical, max_acceleration=net, **replace)
    return VehicleEnvelope(
        limits=limits,
        max_horizontal_acceleration=fields["max_horizontal_acceleration"],
        max_vertical_acceleration=fields["max_vertical_acceleration"],
        max_climb_speed=fields["max_climb_speed"],
        max_descent_speed=fields["max_descent_speed"],
        sources=src,
        params=p,
        autopilot=autopilot,
        gimbal_frame=frame,
    )


def _param_id(msg) -> str:
    pid = msg.param_id
    if isinstance(pid, bytes):
        pid = pid.decode("ascii", "replace")
    return pid.rstrip("\x00")


def _decode_value(msg, bytewise: bool) -> float:
    # PX4 packs integer parameters bytewise into the float; ArduPilot casts them.
    if bytewise and msg.param_type in (mavlink.MAV_PARAM_TYPE_INT32, mavlink.MAV_PARAM_TYPE_UINT32,
                                       mavlink.MAV_PARAM_TYPE_INT16, mavlink.MAV_PARAM_TYPE_INT8,
                                       mavlink.MAV_PARAM_TYPE_UINT8, mavlink.MAV_PARAM_TYPE_UINT16):  # fmt: skip
        return float(struct.unpack("<i", struct.pack("<f", msg.param_value))[0])
    return float(msg.param_value)


def _encode_value(value: float, param_type: int, bytewise: bool) -> float:
    if bytewise and param_type == mavlink.MAV_PARAM_TYPE_INT32:
        return struct.unpack("<f", struct.pack("<i", int(round(value))))[0]
    return float(value)


def read_params(link, names: Iterable[str], timeout: float = 1.0, retries: int = 3) -> dict[str, float]:
    """Values of parameters ``names`` (``PARAM_REQUEST_READ``, answered by ``PARAM_VALUE``);
    names the vehicle does not have are left out. ``link`` is an open
    :class:`~studykit.flight.link.Link`."""
    veh = link._require_vehicle()
    bytewise = veh.autopilot.key == "px4"
    wanted = [str(n) for n in names]
    for n in wanted:
        if not 0 < len(n) <= 16:
            raise FlightError(f"read_params: parameter names have 1 to 16 characters, got {n!r}")
    got: dict[str, float] = {}
    types: dict[str, int] = {}
    q = link._subscribe(["PARAM_VALUE"])
    try:
        for _ in range(retries):
            missing = [n for n in wanted if n not in got]
            if not missing:
                break
            for n in missing:
                link.send(link._encoder.param_request_read_encode(veh.system_id, veh.component_id, n.encode(), -1))
            deadline = time.monotonic() + timeout
            while any(n not in got for n in wanted):
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                try:
                    _, msg = q.get(timeout=left)
                except queue.Empty:
                    break
                pid = _param_id(msg)
                if pid in wanted:
                    got[pid] = _decode_value(msg, bytewise)
                    types[pid] = msg.param_type
    finally:
        link._unsubscribe(q)
    link._param_types.update(types)
    return got


def set_param(link, name: str, value: float, timeout: float = 1.0, retries: int = 3) -> float:
    """Set parameter ``name`` to ``value`` (``PARAM_SET``) and wait for the vehicle's
    ``PARAM_VALUE`` echo; returns the value it now has. FlightError when it did not answer
    or kept another value (e.g. out of the parameter's range)."""
    veh = link._require_vehicle()
    bytewise = veh.autopilot.key == "px4"
    ptype = link._param_types.get(name, mavlink.MAV_PARAM_TYPE_REAL32)
    wire = _encode_value(value, ptype, bytewise)
    q = link._subscribe(["PARAM_VALUE"])
    last = None
    try:
        for _ in range(retries):
            link.send(link._encoder.param_set_encode(veh.system_id, veh.component_id, name.encode(), wire, ptype))
            deadline = time.monotonic() + timeout
            while True:
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                try:
                    _, msg = q.get(timeout=left)
                except queue.Empty:
                    break
                if _param_id(msg) == name:
                    last = _decode_value(msg, bytewise)
                    if math.isclose(last, value, rel_tol=1e-5, abs_tol=1e-6):
                        return last
            if last is not None:
                break
    finally:
        link._unsubscribe(q)
    if last is None:
        raise FlightError(f"set_param: the vehicle did not confirm {name} = {value:g} ({retries} tries)")
    raise FlightError(f"set_param: the vehicle kept {name} = {last:g} instead of {value:g} (out of its range?)")


def read_envelope(link, base: VehicleLimits | None = None, speed_margin: float = 0.9) -> VehicleEnvelope:
    """Read the limit parameters of the vehicle on ``link`` into a :class:`VehicleEnvelope`.
    FlightError when it answers none of them (a vehicle that has no parameters cannot say
    what it will fly)."""
    key = link.autopilot.key
    names = limit_param_names(key)
    params = read_params(link, names)
    if not params:
        raise FlightError(
            f"the vehicle on {link.connection!r} answered none of its limit parameters ({', '.join(names[:4])}, ...); "
            "pass ReplayOptions(limits=...) and read_limits=False to fly with limits you know"
        )
    return envelope_from_params(params, key, base=base, speed_margin=speed_margin)
