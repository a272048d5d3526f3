"""A dry run: every message a replay would send, written to a JSON-lines file, no vehicle.

:class:`DryRunLink` stands in for :class:`~studykit.flight.link.Link`: it encodes each
message exactly as the real link would (MAVLink 2, ``ardupilotmega``) and writes one JSON
object per line — ``t_s`` (the vehicle time it would be sent at), the message fields as
pymavlink names them (``mavpackettype`` is the message name; NaN becomes ``null``) and
``mavlink_hex``, the packed bytes. It behaves as a perfect vehicle (commands accepted,
setpoints reached at once) on a virtual clock, so a 60 s plan dry-runs in well under a
second. The file is written atomically when the link closes.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from .._atomic import new_file_mode
from ..errors import FlightError
from ._mav import GCS_COMPONENT_ID, GCS_SYSTEM_ID, mavlink, new_encoder
from .link import PX4, LinkBase, VehicleInfo, _Position, autopilot_profile

__all__ = ["DryRunLink", "VirtualClock", "read_dry_run"]


class VirtualClock:
    """A vehicle clock that jumps to whatever moment one sleeps until."""

    ready = True
    rate = 1.0

    def __init__(self) -> None:
        self._now = 0.0

    def now(self) -> float:
        return self._now

    def sleep_until(self, vehicle_s: float) -> None:
        self._now = max(self._now, float(vehicle_s))

    def advance(self, seconds: float) -> None:
        self._now += float(seconds)

    def to_vehicle(self, local_s: float) -> float:
        return self._now


def _jsonable(v):
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, (bytes, bytearray)):
        return v.decode("utf-8", "replace")
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    return v


class DryRunLink(LinkBase):
    """Writes messages to ``path`` instead of sending them (see the module docstring).

    ``autopilot``: ``"ardupilot"`` or ``"px4"`` (whose dialect of modes to speak);
    ``gimbal_protocol``: what :meth:`detect_gimbal` reports (``"v2"`` or ``"mount"``).
    """

    def __init__(self, path, autopilot: str = "ardupilot", gimbal_protocol: str = "v2", recorder=None):
        self.path = Path(path)
        self.connection = f"dry-run:{self.path}"
        if gimbal_protocol not in ("v2", "mount"):
            raise FlightError(f"gimbal_protocol must be 'v2' or 'mount', got {gimbal_protocol!r}")
        self.vehicle = VehicleInfo(1, 1, autopilot_profile(autopilot), mavlink.MAV_TYPE_QUADROTOR)
        self.recorder = recorder
        self.clock = VirtualClock()
        self._encoder = new_encoder(GCS_SYSTEM_ID, GCS_COMPONENT_ID)
        self._custom_mode = 0 if self.vehicle.autopilot is not PX4 else self.vehicle.autopilot.modes["POSCTL"]
        self._armed = False
        self._position = _Position(0.0, 0.0, np.zeros(3), np.zeros(3))
        self._yaw = 0.0
        self._gimbal = (0.0, 0.0)
        self._gimbal_protocol = gimbal_protocol
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, self._tmp = tempfile.mkstemp(dir=self.path.parent, prefix=f".{self.path.name}.", suffix=".tmp")
        self._fh = os.fdopen(fd, "w")
        self.count = 0

    # ------------------------------------------------------------------ lifecycle
    def close(self) -> None:
        if self._fh.closed:
            return
        self._fh.close()
        os.chmod(self._tmp, new_file_mode())
        os.replace(self._tmp, self.path)

    def discard(self) -> None:
        if not self._fh.closed:
            self._fh.close()
        Path(self._tmp).unlink(missing_ok=True)

    def __enter__(self) -> "DryRunLink":
        return self

    def __exit__(self, exc_type, *exc) -> None:
        if exc_type is None or issubclass(exc_type, KeyboardInterrupt):
            self.close()
        else:
            self.discard()

    # ------------------------------------------------------------------ the interface
    @property
    def local_time(self) -> float:
        return self.clock.now()

    def heartbeat_age(self) -> float:
        return 0.0

    def position(self) -> _Position:
        return self._position

    def yaw(self) -> float:
        return self._yaw

    def gimbal(self) -> tuple[float, float]:
        return self._gimbal

    def status_text(self, since: float | None = None) -> str:
        return ""

    def status_texts(self) -> list[str]:
        return []

    def stream_rejections(self) -> dict[str, int]:
        return {}

    def wait(self, predicate, timeout: float, what: str) -> None:
        if not predicate():
            raise FlightError(f"dry run: {what} would not happen with the messages sent")

    def command(self, command: int, *params: float, timeout: float = 1.5, retries: int = 3, what: str = "") -> int:
        self.command_nowait(command, *params)
        return mavlink.MAV_RESULT_ACCEPTED

    def detect_gimbal(self, pitch: float, yaw: float) -> str:
        if self._gimbal_protocol == "v2":
            self.command(mavlink.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, math.degrees(pitch), math.degrees(yaw),
                         math.nan, math.nan, 0, 0, 0)  # fmt: skip
        else:
            self.command(mavlink.MAV_CMD_DO_MOUNT_CONTROL, math.degrees(pitch), 0.0, math.degrees(yaw), 0, 0, 0,
                         mavlink.MAV_MOUNT_MODE_MAVLINK_TARGETING)  # fmt: skip
        return self._gimbal_protocol

    def send(self, msg) -> None:
        packed = msg.pack(self._encoder)
        record = {"t_s": round(self.clock.now(), 6)}
        record.update({k: _jsonable(v) for k, v in msg.to_dict().items()})
        record["mavlink_hex"] = packed.hex()
        self._fh.write(json.dumps(record, allow_nan=False) + "\n")
        self.count += 1
        self._apply(msg)

    def _apply(self, msg) -> None:
        # The perfect vehicle: whatever is asked happens at once.
        mtype = msg.get_type()
        t = self.clock.now()
        if mtype == "SET_POSITION_TARGET_LOCAL_NED":
            self._position = _Position(t, t, np.array([msg.x, msg.y, msg.z]), np.array([msg.vx, msg.vy, msg.vz]))
            if not msg.type_mask & 1024:
                self._yaw = msg.yaw
        elif mtype == "GIMBAL_MANAGER_SET_PITCHYAW":
            self._gimbal = (msg.pitch, msg.yaw)
        elif mtype == "COMMAND_LONG":
            c = msg.command
            if c == mavlink.MAV_CMD_DO_SET_MODE:
                if self.vehicle.autopilot is PX4:
                    self._custom_mode = (int(msg.param2) << 16) | (int(msg.param3) << 24)
                else:
                    self._custom_mode = int(msg.param2)
            elif c == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
                self._armed = msg.param1 > 0.5
            elif c == mavlink.MAV_CMD_NAV_TAKEOFF:
                ned = self._position.ned.copy()
                # PX4 takes NaN as "its default take-off altitude" (MIS_TAKEOFF_ALT, 2.5 m).
                ned[2] = -(msg.param7 if math.isfinite(msg.param7) else 2.5)
                self._position = _Position(t, t, ned, np.zeros(3))
            elif c == mavlink.MAV_CMD_DO_MOUNT_CONTROL:
                self._gimbal = (math.radians(msg.param1), math.radians(msg.param3))


def read_dry_run(path) -> list[dict]:
    """The messages of a dry-run file, one dict per line."""
    from ..errors import FormatError

    out = []
    with open(path) as fh:
        for i, line in enumerate(fh, 1):
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError as exc:
                raise FormatError(f"{path}: line {i}: not JSON ({exc})") from None
    return out
