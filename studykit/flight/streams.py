"""Ask the vehicle for the telemetry a replay needs, and give it back its own rates after.

An autopilot with its default parameters may send no ``LOCAL_POSITION_NED`` at all to a new
ground station (issue 13: the replay waited 90 s and gave up). :func:`request_streams` asks
for each message at the rate wanted with ``MAV_CMD_SET_MESSAGE_INTERVAL``, after reading its
current interval with ``MAV_CMD_GET_MESSAGE_INTERVAL`` so that :func:`restore_streams` can set
it back; an autopilot that refuses the command gets the old ``REQUEST_DATA_STREAM`` for the
stream group the message belongs to instead.
"""

from __future__ import annotations

import dataclasses
import queue

from ..errors import FlightError
from ._mav import mavlink

__all__ = ["REPLAY_RATES_HZ", "GIMBAL_RATES_HZ", "StreamRequest", "request_streams", "restore_streams", "get_interval_us"]

#: What the replay and its monitor read, Hz: position for tracking and the tracking check,
#: attitude for the camera, SYSTEM_TIME for the vehicle's clock.
REPLAY_RATES_HZ = {"LOCAL_POSITION_NED": 30.0, "ATTITUDE": 30.0, "SYSTEM_TIME": 2.0}
#: The gimbal report of each protocol, Hz.
GIMBAL_RATES_HZ = {"v2": {"GIMBAL_DEVICE_ATTITUDE_STATUS": 20.0}, "mount": {"MOUNT_STATUS": 20.0}}

# REQUEST_DATA_STREAM groups (ArduPilot's SRx_ groups) of the messages above.
_DATA_STREAMS = {
    "LOCAL_POSITION_NED": mavlink.MAV_DATA_STREAM_POSITION,
    "ATTITUDE": mavlink.MAV_DATA_STREAM_EXTRA1,
    "SYSTEM_TIME": mavlink.MAV_DATA_STREAM_EXTRA3,
    "GIMBAL_DEVICE_ATTITUDE_STATUS": mavlink.MAV_DATA_STREAM_EXTRA3,
    "MOUNT_STATUS": mavlink.MAV_DATA_STREAM_EXTRA3,
}


@dataclasses.dataclass
class StreamRequest:
    """What :func:`request_streams` did: ``previous`` interval (µs, as MESSAGE_INTERVAL
    reports: -1 off, 0 default/unknown) and ``method`` (``"interval"`` or
    ``"data_stream"``) per message name, and the data stream groups started."""

    rates_hz: dict[str, float] = dataclasses.field(default_factory=dict)
    previous_us: dict[str, int] = dataclasses.field(default_factory=dict)
    method: dict[str, str] = dataclasses.field(default_factory=dict)
    data_streams: dict[int, float] = dataclasses.field(default_factory=dict)

    def summary(self) -> dict:
        return {name: {"hz": self.rates_hz[name], "method": self.method[name],
                       "previous_us": self.previous_us.get(name)} for name in self.rates_hz}  # fmt: skip


def _message_id(name: str) -> int:
    try:
        return getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
    except AttributeError:
        raise FlightError(f"unknown MAVLink message {name!r}") from None


def get_interval_us(link, name: str, timeout: float = 1.0) -> int | None:
    """The vehicle's current interval of message ``name`` (µs; -1 off, 0 default), or None
    when it does not answer ``MAV_CMD_GET_MESSAGE_INTERVAL``."""
    mid = _message_id(name)
    q = link._subscribe(["MESSAGE_INTERVAL"])
    try:
        try:
            link.command(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, mid, timeout=timeout, retries=1,
                         what=f"interval of {name}")  # fmt: skip
        except FlightError:
            return None
        try:
            while True:
                _, msg = q.get(timeout=timeout)
                if msg.message_id == mid:
                    return int(msg.interval_us)
        except queue.Empty:
            return None
    finally:
        link._unsubscribe(q)


def request_streams(link, rates_hz: dict[str, float], request: StreamRequest | None = None) -> StreamRequest:
    """Ask for each message of ``rates_hz`` (name -> Hz) at that rate; returns (or extends)
    the :class:`StreamRequest` to restore from."""
    req = request or StreamRequest()
    for name, hz in rates_hz.items():
        if not hz > 0:
            raise FlightError(f"request_streams: rate of {name} must be > 0 Hz, got {hz!r}")
        mid = _message_id(name)
        if name not in req.previous_us:
            prev = get_interval_us(link, name)
            if prev is not None:
                req.previous_us[name] = prev
        try:
            link.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mid, 1e6 / hz, what=f"stream of {name}")
            req.method[name] = "interval"
        except FlightError:
            group = _DATA_STREAMS.get(name)
            if group is None:
                raise
            rate = max(hz, req.data_streams.get(group, 0.0))
            veh = link._require_vehicle()
            link.send(link._encoder.request_data_stream_encode(veh.system_id, veh.component_id, group, int(round(rate)), 1))
            req.data_streams[group] = rate
            req.method[name] = "data_stream"
        req.rates_hz[name] = float(hz)
    return req


def restore_streams(link, req: StreamRequest) -> list[str]:
    """Set every message :func:`request_streams` changed back to its previous interval
    (the autopilot's default when it was unknown). Returns what could not be restored."""
    failed = []
    veh = link._require_vehicle()
    for name, method in req.method.items():
        if method != "interval":
            continue
        prev = req.previous_us.get(name, 0)
        # MESSAGE_INTERVAL's -1 means off, and SET_MESSAGE_INTERVAL takes -1 to switch off and
        # 0 for "the default rate"; a positive interval is set as it was.
        try:
            link.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, _message_id(name), float(prev if prev else 0),
                         retries=2, what=f"restoring the stream of {name}")  # fmt: skip
        except FlightError as exc:
            failed.append(f"{name}: {exc}")
    for group in req.data_streams:
        link.send(link._encoder.request_data_stream_encode(veh.system_id, veh.component_id, group, 0, 0))
    return failed
