"""A MAVLink link to one vehicle: heartbeat, autopilot dialect, commands with acknowledgement.

:class:`Link` wraps any pymavlink connection string (``udpin:0.0.0.0:14550``,
``udpout:host:port``, ``tcp:host:port``, a serial device ``/dev/ttyACM0`` or
``/dev/ttyUSB0,57600``). A background thread reads every message: it tracks the vehicle's
heartbeat (for link-loss detection), mode and arming state, its clock (``TIMESYNC``,
``SYSTEM_TIME`` and telemetry ``time_boot_ms``), the latest ``LOCAL_POSITION_NED``,
``ATTITUDE`` and gimbal attitude (``GIMBAL_DEVICE_ATTITUDE_STATUS`` quaternion or
``MOUNT_STATUS``), the autopilot's ``STATUSTEXT`` messages, and hands telemetry to a
recorder. It also sends this ground station's own 1 Hz heartbeat, as autopilots expect.

Commands go out as ``COMMAND_LONG`` and wait for their ``COMMAND_ACK``; a result other than
``MAV_RESULT_ACCEPTED`` raises :class:`CommandRejected`, whose message carries the result's
name and the autopilot's latest status text (e.g. ``PreArm: Need Position Estimate``).
"""

from __future__ import annotations

import collections
import math
import queue
import threading
import time
from collections.abc import Callable, Iterable

import numpy as np

from ..errors import CommandRejected, FlightError
from ._mav import GCS_COMPONENT_ID, GCS_SYSTEM_ID, command_name, enum_name, mavlink, mavutil, mission_result_name, result_name
from .attitude import camera_angles, quaternion_to_euler, wrap
from .autopilot import (
    ARDUPILOT,
    MULTIROTOR_TYPES,
    NOT_VEHICLES,
    PX4,
    Autopilot,
    VehicleInfo,
    autopilot_profile,
    command_rejected,
)
from .clock import VehicleClock
from .operations import LinkBase, Recorder, _Position

__all__ = [
    "Link",
    "LinkBase",
    "VehicleInfo",
    "CommandRejected",
    "Autopilot",
    "ARDUPILOT",
    "PX4",
    "autopilot_profile",
    "MULTIROTOR_TYPES",
    "gimbal_report_frame",
]


def gimbal_report_frame(flags: int) -> str:
    """The frame (see :mod:`studykit.flight.attitude`) a ``GIMBAL_DEVICE_ATTITUDE_STATUS``
    with ``flags`` claims for its quaternion: yaw in earth frame when the earth-frame flag
    is set (or yaw lock without the vehicle-frame flag, the protocol's older convention)."""
    earth = bool(flags & mavlink.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME) or (
        bool(flags & mavlink.GIMBAL_DEVICE_FLAGS_YAW_LOCK) and not flags & mavlink.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME
    )
    return "earth" if earth else "vehicle_yaw"


class Link(LinkBase):
    """A connection to one vehicle. Use as a context manager or call :meth:`close`.

    ``connect`` is a pymavlink connection string; ``heartbeat_timeout_s`` bounds the wait
    for the vehicle's first heartbeat. ``recorder(kind, t_local_s, t_vehicle_s, fields)`` is
    called (from the reader thread) for each telemetry message, ``t_local_s`` counted from
    the link's opening (:attr:`local_time`); see
    :class:`studykit.flight.log.FlightRecorder`.
    """

    def __init__(self, connect: str, heartbeat_timeout_s: float = 10.0, recorder: Recorder | None = None):
        self.connection = str(connect)
        self.recorder = recorder
        self.clock = VehicleClock()
        try:
            self._conn = mavutil.mavlink_connection(
                self.connection,
                source_system=GCS_SYSTEM_ID,
                source_component=GCS_COMPONENT_ID,
                dialect="ardupilotmega",
                autoreconnect=False,
            )
        except Exception as exc:  # pymavlink raises OSError, SerialException, ValueError...
            raise FlightError(
                f"cannot open MAVLink connection {self.connection!r}: {exc} "
                "(expected e.g. udpin:0.0.0.0:14550, udpout:HOST:PORT, tcp:HOST:PORT or a serial device)"
            ) from None
        self._send_lock = threading.Lock()
        self._encoder = self._conn.mav
        self._state = threading.Condition()
        self._subscribers: list[tuple[frozenset[str], queue.Queue]] = []
        self._texts: collections.deque[tuple[float, int, str]] = collections.deque(maxlen=50)
        self._others: dict[tuple[int, int], int] = {}
        self.vehicle: VehicleInfo | None = None
        self._last_heartbeat = -math.inf
        self._custom_mode: int | None = None
        self._armed = False
        self._system_status = 0
        self._position: _Position | None = None
        self._attitude: tuple[float, ...] | None = None
        self._gimbal: tuple | None = None  # t_local, (roll, pitch, yaw) as reported, frame
        self._gimbal_v2_seen = False
        #: How the gimbal reports its angles (see attitude.GIMBAL_FRAMES); None: from its flags.
        #: The replay sets "body" for ArduPilot servo mounts (MNT1_TYPE 1).
        self.gimbal_frame: str | None = None
        self._param_types: dict[str, int] = {}
        self._stream_naks: collections.Counter = collections.Counter()
        self._timesync_sent: dict[int, float] = {}
        self._t0 = time.monotonic()
        self._closing = threading.Event()
        self._reader = threading.Thread(target=self._read_loop, name="studykit-mavlink-reader", daemon=True)
        self._reader.start()
        try:
            self._wait_vehicle(heartbeat_timeout_s)
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ lifecycle
    def close(self) -> None:
        self._closing.set()
        if self._reader.is_alive() and threading.current_thread() is not self._reader:
            self._reader.join(timeout=2.0)
        try:
            self._conn.close()
        except Exception:  # closing a dead socket must not hide the real error
            pass

    def __enter__(self) -> "Link":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _wait_vehicle(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        with self._state:
            while self.vehicle is None:
                left = deadline - time.monotonic()
                if left <= 0:
                    heard = ", ".join(
                        f"system {s} component {c} ({enum_name('MAV_TYPE', t)})" for (s, c), t in self._others.items()
                    )
                    raise FlightError(
                        f"no vehicle heartbeat on {self.connection!r} within {timeout:.1f} s"
                        + (f"; heard only non-vehicles: {heard}" if heard else "; heard nothing")
                        + " (is the autopilot powered and sending to this address?)"
                    )
                self._state.wait(min(left, 0.1))

    # ------------------------------------------------------------------ reading
    def _read_loop(self) -> None:
        last_beat = -math.inf
        while not self._closing.is_set():
            now = time.monotonic()
            # 1 Hz of the vehicle's clock (re-evaluated as the clock's rate becomes known): a
            # simulated vehicle running faster than real time must not see the ground station
            # fall silent between beats (its GCS failsafe).
            if now >= last_beat + 1.0 / max(1.0, self.clock.rate if self.clock.ready else 1.0):
                last_beat = now
                self._send_gcs_heartbeat_and_timesync(now)
            try:
                msg = self._conn.recv_match(blocking=True, timeout=0.05)
            except Exception:  # a closed or broken socket: the heartbeat check reports it
                if self._closing.is_set():
                    return
                time.sleep(0.05)
                continue
            if msg is None:
                continue
            try:
                self._handle(msg, time.monotonic())
            except Exception as exc:  # one malformed message must not end the reader thread
                self._texts.append((time.monotonic(), 0, f"studykit: could not handle {msg.get_type()}: {exc}"))

    def _send_gcs_heartbeat_and_timesync(self, now: float) -> None:
        try:
            with self._send_lock:
                self._conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                if self.vehicle is not None:
                    ts = time.monotonic_ns()
                    self._timesync_sent[ts] = time.monotonic()
                    if len(self._timesync_sent) > 20:
                        self._timesync_sent.pop(next(iter(self._timesync_sent)))
                    self._conn.mav.timesync_send(0, ts)
        except OSError:
            pass  # udpin before the vehicle spoke has no address to send to yet

    def _handle(self, msg, now: float) -> None:
        mtype = msg.get_type()
        if mtype == "BAD_DATA":
            return
        src_sys, src_comp = msg.get_srcSystem(), msg.get_srcComponent()
        if mtype == "HEARTBEAT":
            self._on_heartbeat(msg, now, src_sys, src_comp)
            return
        veh = self.vehicle
        if veh is None or src_sys != veh.system_id:
            return
        rec = self.recorder
        if mtype == "TIMESYNC":
            self._on_timesync(msg, now)
        elif mtype == "SYSTEM_TIME":
            self.clock.observe(now, msg.time_boot_ms / 1000.0)
        elif mtype == "LOCAL_POSITION_NED":
            tv = msg.time_boot_ms / 1000.0
            self.clock.observe(now, tv)
            pos = _Position(now, tv, np.array([msg.x, msg.y, msg.z]), np.array([msg.vx, msg.vy, msg.vz]))
            with self._state:
                self._position = pos
                self._state.notify_all()
            if rec:
                rec("position", now - self._t0, tv, {"north_m": msg.x, "east_m": msg.y, "down_m": msg.z,
                                          "vn_m_s": msg.vx, "ve_m_s": msg.vy, "vd_m_s": msg.vz})  # fmt: skip
        elif mtype == "ATTITUDE":
            tv = msg.time_boot_ms / 1000.0
            self.clock.observe(now, tv)
            self._attitude = (now, tv, msg.roll, msg.pitch, msg.yaw, msg.yawspeed)
            if rec:
                rec("attitude", now - self._t0, tv, {"roll_rad": msg.roll, "pitch_rad": msg.pitch, "yaw_rad": msg.yaw,
                                          "yaw_rate_rad_s": msg.yawspeed})  # fmt: skip
        elif mtype == "GIMBAL_DEVICE_ATTITUDE_STATUS":
            self._gimbal_v2_seen = True
            if any(not math.isfinite(v) for v in msg.q):
                return  # a gimbal without an attitude estimate sends NaN
            roll, pitch, yaw = quaternion_to_euler(msg.q)
            frame = self.gimbal_frame or gimbal_report_frame(msg.flags)
            self._on_gimbal(now, msg.time_boot_ms / 1000.0, (roll, pitch, yaw), frame)
        elif mtype == "MOUNT_STATUS":
            if self._gimbal_v2_seen:
                return  # the quaternion is the better source; don't log the same gimbal twice
            # ArduPilot: pointing_a pitch, pointing_b roll, pointing_c yaw (yaw relative to the
            # vehicle), centidegrees.
            angles = tuple(math.radians(v / 100.0) for v in (msg.pointing_b, msg.pointing_a, msg.pointing_c))
            tv = self.clock.to_vehicle(now) if self.clock.ready else math.nan
            self._on_gimbal(now, tv, angles, self.gimbal_frame or "vehicle_yaw")
        elif mtype == "STATUSTEXT":
            text = msg.text if isinstance(msg.text, str) else msg.text.decode("utf-8", "replace")
            text = text.rstrip("\x00")
            self._texts.append((now, msg.severity, text))
            if rec:
                rec("event", now - self._t0, self._vehicle_time_or_nan(now), {"text": f"STATUSTEXT: {text}"})
        elif mtype == "COMMAND_ACK" and msg.result not in (mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_IN_PROGRESS):
            self._stream_naks[(msg.command, msg.result)] += 1
        for types, q in list(self._subscribers):
            if mtype in types:
                q.put((now, msg))

    def _on_gimbal(self, now: float, tv: float, rpy: tuple[float, float, float], frame: str) -> None:
        self._gimbal = (now, rpy, frame)
        if self.recorder and math.isfinite(tv):
            self.recorder("gimbal", now - self._t0, tv, {"gimbal_roll_rad": rpy[0], "gimbal_pitch_rad": rpy[1],
                                                      "gimbal_yaw_rad": rpy[2], "text": frame})  # fmt: skip

    def _vehicle_time_or_nan(self, now: float) -> float:
        return self.clock.to_vehicle(now) if self.clock.ready else float("nan")

    def _on_heartbeat(self, msg, now: float, src_sys: int, src_comp: int) -> None:
        is_vehicle = msg.type not in NOT_VEHICLES and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID
        with self._state:
            if self.vehicle is None:
                if not is_vehicle:
                    self._others[(src_sys, src_comp)] = msg.type
                    return
                try:
                    profile = autopilot_profile(msg.autopilot)
                except FlightError:
                    self._others[(src_sys, src_comp)] = msg.type
                    return
                self.vehicle = VehicleInfo(src_sys, src_comp, profile, msg.type)
            veh = self.vehicle
            if (src_sys, src_comp) != (veh.system_id, veh.component_id):
                return
            old_mode = self._custom_mode
            self._last_heartbeat = now
            self._custom_mode = msg.custom_mode
            self._armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            self._system_status = msg.system_status
            self._state.notify_all()
        if self.recorder and old_mode != msg.custom_mode:
            self.recorder("event", now - self._t0, self._vehicle_time_or_nan(now), {"text": f"mode {self.mode}"})

    def _on_timesync(self, msg, now: float) -> None:
        if msg.tc1 == 0:
            # The vehicle asks for our time (ArduPilot does): answer so it can align logs.
            self.send(self._encoder.timesync_encode(time.monotonic_ns(), msg.ts1))
            return
        sent = self._timesync_sent.pop(msg.ts1, None)
        if sent is not None and now - sent < 0.5:
            self.clock.observe((sent + now) / 2.0, msg.tc1 * 1e-9)

    # ------------------------------------------------------------------ state
    def heartbeat_age(self) -> float:
        """Seconds (our clock) since the vehicle's last heartbeat."""
        return time.monotonic() - self._last_heartbeat

    @property
    def local_time(self) -> float:
        """Seconds since this link opened (our monotonic clock): the log's ``t_local_s``."""
        return time.monotonic() - self._t0

    def to_log_time(self, monotonic_s: float) -> float:
        return monotonic_s - self._t0

    def position(self) -> _Position | None:
        """The latest ``LOCAL_POSITION_NED`` (times, NED position (3,) m, velocity (3,) m/s)."""
        return self._position

    def yaw(self) -> float | None:
        return None if self._attitude is None else float(self._attitude[4])

    def camera(self) -> tuple[float, float] | None:
        """The camera's achieved (yaw, pitch) rad in the earth frame, composed from the latest
        ATTITUDE and gimbal report (:func:`~studykit.flight.attitude.camera_angles`), or None."""
        if self._gimbal is None or self._attitude is None:
            return None
        _, rpy, frame = self._gimbal
        att = self._attitude
        yaw, pitch = camera_angles([att[2], att[3], att[4]], rpy, frame)
        return float(yaw[0]), float(pitch[0])

    def gimbal(self) -> tuple[float, float] | None:
        """The camera's achieved pitch (relative to the horizon) and yaw relative to the
        vehicle's heading, rad, or None."""
        cam = self.camera()
        if cam is None:
            return None
        return cam[1], float(wrap(cam[0] - self._attitude[4]))

    def status_text(self, since: float | None = None) -> str:
        """The autopilot's latest ``STATUSTEXT`` (received after monotonic ``since``), or ""."""
        for t, _, text in reversed(self._texts):
            if since is None or t >= since:
                return text
        return ""

    def status_texts(self) -> list[str]:
        return [text for _, _, text in self._texts]

    def stream_rejections(self) -> dict[str, int]:
        """Counts of negative acknowledgements of commands sent without waiting, by name."""
        return {f"{command_name(c)}: {result_name(r)}": n for (c, r), n in self._stream_naks.items()}

    def wait(self, predicate: Callable[[], bool], timeout: float, what: str) -> None:
        """Block until ``predicate()`` holds; FlightError naming ``what`` after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        with self._state:
            while not predicate():
                left = deadline - time.monotonic()
                if left <= 0:
                    raise FlightError(f"timed out after {timeout:.1f} s waiting for {what}")
                self._state.wait(min(left, 0.05))

    # ------------------------------------------------------------------ sending
    def _subscribe(self, types: Iterable[str]) -> queue.Queue:
        q: queue.Queue = queue.Queue()
        self._subscribers.append((frozenset(types), q))
        return q

    def _unsubscribe(self, q: queue.Queue) -> None:
        self._subscribers[:] = [s for s in self._subscribers if s[1] is not q]

    def send(self, msg) -> None:
        """Send a pymavlink message object (encoded with this link's system id)."""
        with self._send_lock:
            self._conn.mav.send(msg)

    def command(self, command: int, *params: float, timeout: float = 1.5, retries: int = 3, what: str = "") -> int:
        """Send ``COMMAND_LONG`` and wait for its ``COMMAND_ACK``; returns the result.

        Up to 7 params (missing ones are 0). Raises :class:`CommandRejected` on a negative
        result, :class:`FlightError` when no acknowledgement came after ``retries`` tries.
        """
        veh = self._require_vehicle()
        p = list(params) + [0.0] * (7 - len(params))
        acks = self._subscribe(["COMMAND_ACK"])
        try:
            for attempt in range(retries):
                sent = time.monotonic()
                self.send(self._encoder.command_long_encode(veh.system_id, veh.component_id, command, attempt, *p))
                deadline = sent + timeout
                while True:
                    left = deadline - time.monotonic()
                    if left <= 0:
                        break
                    try:
                        _, ack = acks.get(timeout=left)
                    except queue.Empty:
                        break
                    if ack.command != command:
                        continue
                    if ack.result == mavlink.MAV_RESULT_IN_PROGRESS:
                        deadline = time.monotonic() + timeout
                        continue
                    if ack.result == mavlink.MAV_RESULT_ACCEPTED:
                        return ack.result
                    time.sleep(0.05)  # ArduPilot sends the reason just before or after the NAK
                    raise command_rejected(command, ack.result, self.status_text(since=sent - 0.5), what)
        finally:
            self._unsubscribe(acks)
        raise FlightError(
            f"{what or command_name(command)}: no COMMAND_ACK from the vehicle after {retries} tries "
            f"of {timeout:.1f} s each on {self.connection!r}"
        )

    def request_message(self, message_id: int, timeout: float = 2.0):
        """``MAV_CMD_REQUEST_MESSAGE`` and wait for that message; returns it."""
        name = mavlink.mavlink_map[message_id].msgname
        q = self._subscribe([name])
        try:
            self.command(mavlink.MAV_CMD_REQUEST_MESSAGE, message_id, what=f"request of {name}")
            try:
                return q.get(timeout=timeout)[1]
            except queue.Empty:
                raise FlightError(f"the vehicle acknowledged but did not send {name} within {timeout:.1f} s") from None
        finally:
            self._unsubscribe(q)

    def home_geodetic(self) -> tuple[float, float, float]:
        """The vehicle's home (latitude °, longitude °, altitude m AMSL) from HOME_POSITION."""
        msg = self.request_message(mavlink.MAVLINK_MSG_ID_HOME_POSITION)
        return msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1000.0

    def upload_mission(self, items: list, timeout: float = 2.0, retries: int = 3) -> None:
        """Upload mission items (pymavlink ``MISSION_ITEM_INT`` messages, ``seq`` 0..n-1).

        Sends ``MISSION_COUNT`` and answers each ``MISSION_REQUEST_INT`` *or*
        ``MISSION_REQUEST`` (ArduPilot asks with the latter) with the ``MISSION_ITEM_INT`` of
        that seq, until ``MISSION_ACK``; an ack other than ``MAV_MISSION_ACCEPTED`` raises.
        """
        veh = self._require_vehicle()
        if not items:
            raise FlightError("upload_mission: no items to upload")
        for i, it in enumerate(items):
            if it.seq != i:
                raise FlightError(f"upload_mission: item {i} has seq {it.seq}; items must be numbered 0..n-1")
            it.target_system, it.target_component = veh.system_id, veh.component_id
        q = self._subscribe(["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"])
        try:
            count = self._encoder.mission_count_encode(
                veh.system_id, veh.component_id, len(items), mavlink.MAV_MISSION_TYPE_MISSION
            )
            self.send(count)
            silent = 0
            while True:
                try:
                    _, msg = q.get(timeout=timeout)
                except queue.Empty:
                    silent += 1
                    if silent >= retries:
                        raise FlightError(
                            f"mission upload: the vehicle stopped answering ({retries} × {timeout:.1f} s without a "
                            "MISSION_REQUEST or MISSION_ACK)"
                        ) from None
                    self.send(count)
                    continue
                silent = 0
                if getattr(msg, "mission_type", 0) != mavlink.MAV_MISSION_TYPE_MISSION:
                    continue
                if msg.get_type() == "MISSION_ACK":
                    if msg.type != mavlink.MAV_MISSION_ACCEPTED:
                        raise FlightError(f"mission upload refused: {mission_result_name(msg.type)}")
                    return
                if not 0 <= msg.seq < len(items):
                    raise FlightError(f"mission upload: vehicle asked for item {msg.seq} of {len(items)}")
                self.send(items[msg.seq])
        finally:
            self._unsubscribe(q)
