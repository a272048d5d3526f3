"""The simulated vehicle's mission protocol: upload, download, and ArduPilot's validation.

Upload: ``MISSION_COUNT``, then the vehicle asks for each item with ``MISSION_REQUEST``
(ArduPilot's old message; ``MISSION_REQUEST_INT`` as PX4 when configured) and acknowledges
the whole mission with ``MISSION_ACK``. Each item is checked as ArduPilot checks it: a
non-finite param 1–4 of a DO_/CONDITION_ command refuses the whole mission with
``MAV_MISSION_INVALID_PARAM<n>`` (issue 13: the gimbal items' NaN rates), a latitude or
longitude out of range with ``MAV_MISSION_INVALID_PARAM5_X`` / ``6_Y``, an unknown frame
with ``MAV_MISSION_UNSUPPORTED_FRAME``. It stores what ArduCopter stores: a NAV_WAYPOINT
keeps no acceptance radius (param 2) and no yaw (param 4), item 0 becomes home. Download:
``MISSION_REQUEST_LIST`` → ``MISSION_COUNT``, ``MISSION_REQUEST_INT`` → ``MISSION_ITEM_INT``.
"""

from __future__ import annotations

import math

from .._mav import mavlink

__all__ = ["MissionStore", "validate_item"]

_FRAMES = {
    mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, mavlink.MAV_FRAME_MISSION,
}  # fmt: skip
_NAV = {mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_NAV_LAND,
        mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, mavlink.MAV_CMD_NAV_LOITER_TIME}  # fmt: skip
_OTHER = {mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_CMD_CONDITION_YAW, mavlink.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
          mavlink.MAV_CMD_DO_MOUNT_CONTROL, mavlink.MAV_CMD_DO_SET_ROI_LOCATION, mavlink.MAV_CMD_CONDITION_DELAY}  # fmt: skip


def validate_item(item) -> int:
    """``MAV_MISSION_ACCEPTED`` or the error ArduPilot answers for ``item``."""
    if item.command not in _NAV | _OTHER:
        return mavlink.MAV_MISSION_UNSUPPORTED
    if item.frame not in _FRAMES:
        return mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    params = (item.param1, item.param2, item.param3, item.param4)
    for k, v in enumerate(params):
        # A NAV item's yaw may be NaN ("keep the heading"); every other param must be a number.
        if not math.isfinite(v) and not (item.command in _NAV and k == 3):
            return getattr(mavlink, f"MAV_MISSION_INVALID_PARAM{k + 1}")
    if item.command in _NAV and item.frame != mavlink.MAV_FRAME_MISSION:
        x, y = item.x, item.y
        if isinstance(x, float):  # MISSION_ITEM (float degrees)
            x, y = x * 1e7, y * 1e7
        if not -90e7 <= x <= 90e7:
            return mavlink.MAV_MISSION_INVALID_PARAM5_X
        if not -180e7 <= y <= 180e7:
            return mavlink.MAV_MISSION_INVALID_PARAM6_Y
        if not math.isfinite(item.z):
            return mavlink.MAV_MISSION_INVALID_PARAM7
    return mavlink.MAV_MISSION_ACCEPTED


class MissionStore:
    """Mission protocol state of one simulated vehicle. ``send(msg)`` sends a message;
    ``home()`` gives (lat °, lon °, alt m AMSL)."""

    def __init__(self, encoder, send, home, request_int: bool = False):
        self._mav = encoder
        self._send = send
        self._home = home
        self._request_int = request_int
        self._count = 0
        self._expected = 0
        self._pending: list = []
        self.items: list = []

    def _ack(self, result: int) -> None:
        self._send(self._mav.mission_ack_encode(255, 190, result, mavlink.MAV_MISSION_TYPE_MISSION))

    def _request(self) -> None:
        # ArduPilot asks with the old MISSION_REQUEST; a client must answer with MISSION_ITEM_INT.
        encode = self._mav.mission_request_int_encode if self._request_int else self._mav.mission_request_encode
        self._send(encode(255, 190, self._expected, mavlink.MAV_MISSION_TYPE_MISSION))

    def on_count(self, msg) -> None:
        if msg.mission_type != mavlink.MAV_MISSION_TYPE_MISSION:
            self._send(self._mav.mission_ack_encode(255, 190, mavlink.MAV_MISSION_UNSUPPORTED, msg.mission_type))
            return
        self._count = msg.count
        self._pending = []
        self._expected = 0
        if self._count == 0:
            self.items = []
            self._ack(mavlink.MAV_MISSION_ACCEPTED)
            return
        self._request()

    def on_item(self, msg) -> None:
        if self._count == 0:
            return
        if msg.seq != self._expected:
            self._request()
            return
        result = validate_item(msg)
        if result != mavlink.MAV_MISSION_ACCEPTED:
            self._count = 0
            self._ack(result)
            return
        self._pending.append(self._stored(msg))
        self._expected += 1
        if self._expected < self._count:
            self._request()
            return
        self.items = self._pending
        self._count = 0
        self._ack(mavlink.MAV_MISSION_ACCEPTED)

    def _stored(self, msg):
        """The item as ArduCopter keeps it (and sends it back)."""
        x, y = msg.x, msg.y
        if isinstance(x, float):
            x, y = int(round(x * 1e7)), int(round(y * 1e7))
        p = [float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4)]
        frame, z = msg.frame, float(msg.z)
        if msg.seq == 0:
            lat, lon, alt = self._home()
            x, y, z, frame = int(round(lat * 1e7)), int(round(lon * 1e7)), float(alt), mavlink.MAV_FRAME_GLOBAL_INT
        elif msg.command == mavlink.MAV_CMD_NAV_WAYPOINT:
            p[1] = 0.0  # acceptance radius: ArduCopter uses WPNAV_RADIUS
            p[3] = 0.0  # yaw: ArduCopter takes headings from CONDITION_YAW only
        return self._mav.mission_item_int_encode(255, 190, msg.seq, frame, msg.command, 0, msg.autocontinue, *p,
                                                 x, y, z, mavlink.MAV_MISSION_TYPE_MISSION)  # fmt: skip

    def on_request_list(self, msg) -> None:
        self._send(self._mav.mission_count_encode(255, 190, len(self.items), mavlink.MAV_MISSION_TYPE_MISSION))

    def on_request(self, msg) -> None:
        if 0 <= msg.seq < len(self.items):
            self._send(self.items[msg.seq])
        else:
            self._ack(mavlink.MAV_MISSION_INVALID_SEQUENCE)
