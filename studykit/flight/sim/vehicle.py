"""A simulated camera drone that speaks MAVLink 2 over UDP, behaving like ArduPilot Copter.

The flight module's tests, benchmark and notebook fly against it instead of hardware. It
reproduces what ArduPilot Copter (4.x SITL) does in the respects that matter to a replay,
including those a real autopilot showed (issue 13):

- a 1 Hz ``HEARTBEAT`` as ``MAV_AUTOPILOT_ARDUPILOTMEGA`` / ``MAV_TYPE_QUADROTOR`` with
  ArduCopter ``custom_mode`` numbers; modes change with ``MAV_CMD_DO_SET_MODE``/``SET_MODE``;
- other telemetry only when asked for (``SET_MESSAGE_INTERVAL``, ``GET_MESSAGE_INTERVAL``,
  ``REQUEST_DATA_STREAM``), as with default stream parameters;
- parameters (:data:`~studykit.flight.sim.config.ARDUPILOT_PARAMS`) over
  ``PARAM_REQUEST_READ`` / ``_LIST`` / ``PARAM_SET``, and it flies by them: GUIDED's speeds
  and accelerations (``WPNAV_*``), the lean limit (``ANGLE_MAX``), the yaw rate
  (``ATC_SLEW_YAW``), the velocity-target timeout (``GUID_TIMEOUT``; position-only targets
  are held indefinitely), the GCS failsafe (``FS_GCS_ENABLE``/``FS_GCS_TIMEOUT``: no ground
  station heartbeat for that long → BRAKE, RTL or LAND);
- LOITER, POSHOLD and ALT_HOLD follow the throttle stick: at rest (the bottom, unless
  ``pilot_on_sticks``) they descend at ``PILOT_SPEED_DN`` (0: ``PILOT_SPEED_UP``) to the
  ground, as SITL did; BRAKE and GUIDED hold altitude;
- arming refused ("PreArm: Need Position Estimate") until the estimate is ready, no
  ``LOCAL_POSITION_NED`` before; GUIDED take-off before following setpoints;
- the gimbal: ``GIMBAL_MANAGER_SET_PITCHYAW`` (yaw-lock flags for an earth-frame yaw),
  ``MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW``, ``MAV_CMD_DO_MOUNT_CONTROL`` (vehicle-frame yaw);
  a stabilised mount whose reports (``GIMBAL_DEVICE_ATTITUDE_STATUS`` quaternion,
  ``MOUNT_STATUS``) are body-frame angles for a servo mount (``MNT1_TYPE`` 1), as ArduPilot's;
- missions validated and stored as ArduPilot does (:mod:`.missions`);
- ``COMMAND_ACK`` for every command, ``SYSTEM_TIME``, ``TIMESYNC`` replies, a clock that may
  run ``speedup`` times faster than real time, and :meth:`SimVehicle.freeze` for an
  autopilot that stops talking for a while.

Physics and controllers are in :mod:`.physics`.
"""

from __future__ import annotations

import dataclasses
import math
import select
import socket
import threading
import time

import numpy as np

from ...errors import FlightError
from .._mav import mavlink, new_encoder
from ..attitude import body_angles, euler_to_quaternion
from .config import ARDUPILOT_PARAMS, SimConfig
from .missions import MissionStore
from .modes import _MODE_NAMES, _MODES, _NEEDS_POSITION, CopterModes
from .physics import Airframe, ControlLimits, _wrap

__all__ = ["SimVehicle", "parse_udp_address"]

_STREAM_GROUPS = {
    mavlink.MAV_DATA_STREAM_POSITION: ("LOCAL_POSITION_NED", "GLOBAL_POSITION_INT"),
    mavlink.MAV_DATA_STREAM_EXTRA1: ("ATTITUDE",),
    mavlink.MAV_DATA_STREAM_EXTRA3: ("SYSTEM_TIME", "GIMBAL_DEVICE_ATTITUDE_STATUS", "MOUNT_STATUS"),
}
_STREAM_GROUPS[mavlink.MAV_DATA_STREAM_ALL] = tuple(n for g in list(_STREAM_GROUPS.values()) for n in g)


def parse_udp_address(connect: str) -> tuple[str, str, int]:
    """``("udpout" | "udpin", host, port)`` from ``udpout:HOST:PORT`` / ``udpin:HOST:PORT``."""
    try:
        kind, host, port = connect.split(":")
        port_n = int(port)
    except ValueError:
        raise FlightError(f"simulator address must be udpout:HOST:PORT or udpin:HOST:PORT, got {connect!r}") from None
    if kind not in ("udpout", "udpin") or not 0 <= port_n < 65536:
        raise FlightError(f"simulator address must be udpout:HOST:PORT or udpin:HOST:PORT, got {connect!r}")
    return kind, host, port_n


class SimVehicle(CopterModes):
    """The simulated vehicle. ``connect`` is where it talks: ``udpout:HOST:PORT`` sends to a
    ground station listening there (like SITL to 14550), ``udpin:HOST:PORT`` listens (port 0
    picks a free one; see :attr:`address`). Keyword arguments override :class:`SimConfig`.

    ``start()`` runs it in a daemon thread; ``stop()`` ends it (the link goes silent, as a
    vehicle out of range does). Also a context manager.
    """

    def __init__(self, connect: str = "udpout:127.0.0.1:14550", config: SimConfig | None = None, **overrides):
        try:
            cfg = dataclasses.replace(config or SimConfig(), **overrides)
        except TypeError as exc:
            raise FlightError(f"SimVehicle: {exc}; known settings: {sorted(f.name for f in dataclasses.fields(SimConfig))}") from None
        if not cfg.speedup > 0:
            raise FlightError(f"SimVehicle: speedup must be > 0, got {cfg.speedup}")
        if cfg.gimbal not in ("v2", "mount", "none"):
            raise FlightError(f"SimVehicle: gimbal must be 'v2', 'mount' or 'none', got {cfg.gimbal!r}")
        self.config = cfg
        kind, host, port = parse_udp_address(connect)
        self._kind = kind
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setblocking(False)
        if kind == "udpout":
            self._sock.bind((host if host not in ("0.0.0.0", "") else "127.0.0.1", 0))
            self._peer: tuple[str, int] | None = (host, port)
        else:
            self._sock.bind((host, port))
            self._peer = None
        self.address = self._sock.getsockname()
        self._mav = new_encoder(cfg.system_id, cfg.component_id)
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._running = threading.Event()
        self.params = dict(ARDUPILOT_PARAMS)
        self.params.update({str(k): float(v) for k, v in cfg.params.items()})
        self._limits = ControlLimits.from_params(self.params)
        self._reset_state()

    # ------------------------------------------------------------------ public
    def start(self) -> "SimVehicle":
        if self._thread is not None:
            raise FlightError("SimVehicle.start: already started")
        self._running.set()
        self._t_real0 = time.monotonic()
        self._wall0 = time.time()
        self._thread = threading.Thread(target=self._run, name="studykit-sim-vehicle", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._running.clear()
        if self._thread is not None and threading.current_thread() is not self._thread:
            self._thread.join(timeout=2.0)
        self._sock.close()

    def __enter__(self) -> "SimVehicle":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def freeze(self, seconds: float) -> None:
        """The whole autopilot stops for ``seconds`` of simulated time (as a SITL process
        that is stopped and continued): no physics, nothing sent; what arrives meanwhile
        waits in the socket and is handled, stale, when it goes on."""
        self._freeze_s = float(seconds)

    def cut_link(self, seconds: float) -> None:
        """The radio link is lost both ways for ``seconds`` of simulated time; the vehicle
        flies on (its GCS failsafe may act)."""
        self._cut_until = self._t + float(seconds)

    def set_mode(self, name: str) -> None:
        """Switch mode as the pilot's RC switch would (no MAVLink command involved)."""
        if name not in _MODES:
            raise FlightError(f"SimVehicle.set_mode: unknown mode {name!r}; known: {sorted(_MODES)}")
        self._set_mode(_MODES[name])

    @property
    def sim_time(self) -> float:
        return self._t

    @property
    def mode(self) -> str:
        return _MODE_NAMES.get(self._mode, str(self._mode))

    @property
    def armed(self) -> bool:
        return self._armed

    @property
    def flying(self) -> bool:
        return self._flying

    @property
    def mission(self) -> list:
        """Mission items stored (pymavlink MISSION_ITEM_INT messages, as ArduPilot keeps them)."""
        return list(self._missions.items)

    @property
    def true_position_ned(self) -> np.ndarray:
        return self._air.p.copy()

    @property
    def stream_rates(self) -> dict[str, float]:
        """Messages streamed now (name -> Hz), HEARTBEAT aside."""
        return {k: v for k, v in self._rates.items() if v > 0}

    def history(self):
        """The simulated truth as a pandas DataFrame at ``history_hz``: ``t_vehicle_s``,
        true and estimated NED position, velocity, yaw, the camera's earth-frame pitch and
        yaw, the gimbal's pitch and yaw relative to the vehicle, wind, mode."""
        import pandas as pd

        with self._lock:
            rows = list(self._history)
        cols = [
            "t_vehicle_s", "north_m", "east_m", "down_m", "est_north_m", "est_east_m", "est_down_m",
            "vn_m_s", "ve_m_s", "vd_m_s", "yaw_rad", "camera_pitch_rad", "camera_yaw_rad", "gimbal_pitch_rad",
            "gimbal_yaw_rad", "wind_n_m_s", "wind_e_m_s", "wind_d_m_s", "mode",
        ]  # fmt: skip
        return pd.DataFrame(rows, columns=cols)

    def setpoint_receipts(self) -> np.ndarray:
        """(K, 2): simulated time and our ``time.monotonic()`` at which each
        ``SET_POSITION_TARGET_LOCAL_NED`` arrived (for jitter measurements)."""
        with self._lock:
            return np.array(self._receipts, dtype=float).reshape(-1, 2)

    # ------------------------------------------------------------------ state
    def _reset_state(self) -> None:
        cfg = self.config
        self._t = 0.0
        self._air = Airframe(cfg, np.random.default_rng(cfg.seed))
        self._mode = _MODES["STABILIZE"]
        self._armed = False
        self._armed_at = 0.0
        self._flying = False
        self._phase = "ground"  # ground, takeoff, air, land
        self._phase_t0 = 0.0
        self._ref: dict | None = None  # guided setpoint
        self._hold = np.zeros(3)
        self._hold_yaw = 0.0
        self._takeoff_alt = 0.0
        self._gimbal_target = (0.0, 0.0, False)  # pitch (earth), yaw, yaw in the earth frame
        self._next: dict[str, float] = {}
        self._history: list[tuple] = []
        self._receipts: list[tuple[float, float]] = []
        self._cut_until = -1.0
        self._freeze_s = 0.0
        self._gcs_seen = -math.inf
        self._gcs_failsafe = False
        defaults = {
            "LOCAL_POSITION_NED": cfg.position_hz, "ATTITUDE": cfg.attitude_hz, "SYSTEM_TIME": cfg.system_time_hz,
            "GLOBAL_POSITION_INT": cfg.global_position_hz,
            "GIMBAL_DEVICE_ATTITUDE_STATUS": cfg.gimbal_hz if cfg.gimbal == "v2" else 0.0,
            "MOUNT_STATUS": cfg.gimbal_hz if (cfg.mount_status or cfg.gimbal == "mount") else 0.0,
        }  # fmt: skip
        self._defaults = {k: (0.0 if cfg.streams_on_request else v) for k, v in defaults.items()}
        self._rates = dict(self._defaults)
        self._missions = MissionStore(self._mav, self._send, lambda: self.config.home_geodetic, cfg.mission_request_int)

    @property
    def _estimate_ready(self) -> bool:
        return self._t >= self.config.estimate_delay_s

    @property
    def _frozen(self) -> bool:
        return self._t < self._cut_until

    # ------------------------------------------------------------------ loop
    def _run(self) -> None:
        cfg = self.config
        dt = 1.0 / cfg.physics_hz
        try:
            while self._running.is_set():
                if self._freeze_s > 0:
                    stall = self._freeze_s / cfg.speedup
                    self._freeze_s = 0.0
                    time.sleep(stall)
                    self._t_real0 += stall  # simulated time stood still meanwhile
                target = (time.monotonic() - self._t_real0) * cfg.speedup
                self._receive()
                steps = 0
                while self._t + dt <= target and steps < 2000:
                    self._physics(dt)
                    self._t += dt
                    self._telemetry()
                    steps += 1
                    if steps % 4 == 0:
                        # Catching up after a stall: keep reading, or setpoints would pile up
                        # unseen while the old one is extrapolated far beyond its time.
                        self._receive()
                wait_real = max(0.0, (self._t + dt - (time.monotonic() - self._t_real0) * cfg.speedup) / cfg.speedup)
                try:
                    select.select([self._sock], [], [], min(wait_real, 0.002))
                except (OSError, ValueError):
                    return
        except OSError:
            return  # socket closed by stop()

    def _send(self, msg) -> None:
        if self._peer is None or self._frozen:
            return
        try:
            self._sock.sendto(msg.pack(self._mav), self._peer)
        except OSError:
            pass  # nobody listening yet, as with a real radio

    def _due(self, name: str, hz: float | None = None) -> bool:
        hz = self._rates.get(name, 0.0) if hz is None else hz
        if hz <= 0:
            return False
        nxt = self._next.get(name, 0.0)
        if self._t + 1e-9 >= nxt:
            self._next[name] = max(nxt + 1.0 / hz, self._t)
            return True
        return False

    def _boot_ms(self) -> int:
        return int(self._t * 1000) & 0xFFFFFFFF

    def _vehicle_rpy(self) -> tuple[float, float, float]:
        roll, pitch = self._air.tilt()
        return roll, pitch, self._air.yaw

    def _gimbal_report(self) -> tuple[float, float, float]:
        """(roll, pitch, yaw) the mount reports: body-frame for a servo mount (MNT1_TYPE 1),
        else roll/pitch to the horizon and yaw relative to the vehicle."""
        pitch_e, yaw_rel = (float(v) for v in self._air.gimbal)
        if int(self.params.get("MNT1_TYPE", 0)) == 1:
            rpy = self._vehicle_rpy()
            return tuple(float(v) for v in body_angles(rpy, (0.0, pitch_e, rpy[2] + yaw_rel))[0])
        return 0.0, pitch_e, yaw_rel

    def _telemetry(self) -> None:
        cfg, m, air = self.config, self._mav, self._air
        if self._due("HEARTBEAT", 1.0):
            base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
            if self.mode in _NEEDS_POSITION:
                base |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
            if self._armed:
                base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
            status = mavlink.MAV_STATE_ACTIVE if self._flying else mavlink.MAV_STATE_STANDBY
            self._send(m.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                          base, self._mode, status))  # fmt: skip
        if self._due("SYSTEM_TIME"):
            self._send(m.system_time_encode(int((self._wall0 + self._t) * 1e6), self._boot_ms()))
        est = air.estimate
        if self._estimate_ready and self._due("LOCAL_POSITION_NED"):
            self._send(m.local_position_ned_encode(self._boot_ms(), *est, *air.v))
        if self._due("ATTITUDE"):
            roll, pitch, yaw = self._vehicle_rpy()
            self._send(m.attitude_encode(self._boot_ms(), roll, pitch, yaw, 0.0, 0.0, air.yaw_rate))
        if cfg.gimbal == "v2" and self._due("GIMBAL_DEVICE_ATTITUDE_STATUS"):
            locked = self._gimbal_target[2]
            flags = mavlink.GIMBAL_DEVICE_FLAGS_ROLL_LOCK | mavlink.GIMBAL_DEVICE_FLAGS_PITCH_LOCK
            flags |= (mavlink.GIMBAL_DEVICE_FLAGS_YAW_LOCK | mavlink.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME if locked
                      else mavlink.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME)  # fmt: skip
            roll, pitch, yaw = self._gimbal_report()
            if locked and int(self.params.get("MNT1_TYPE", 0)) != 1:
                yaw = _wrap(yaw + air.yaw)  # a conforming gimbal reports the flagged frame
            self._send(m.gimbal_device_attitude_status_encode(
                0, 0, self._boot_ms(), flags, euler_to_quaternion(roll, pitch, yaw), 0.0,
                float(air.gimbal_rate[0]), float(air.gimbal_rate[1]), 0, math.nan, math.nan, 1))  # fmt: skip
        if cfg.gimbal != "none" and self._due("MOUNT_STATUS"):
            roll, pitch, yaw = (round(math.degrees(v) * 100) for v in self._gimbal_report())
            self._send(m.mount_status_encode(0, 0, int(pitch), int(roll), int(yaw), mavlink.MAV_MOUNT_MODE_MAVLINK_TARGETING))
        if self._estimate_ready and self._due("GLOBAL_POSITION_INT"):
            lat, lon, alt = self._geodetic(est)
            self._send(m.global_position_int_encode(
                self._boot_ms(), int(lat * 1e7), int(lon * 1e7), int(alt * 1000), int(-est[2] * 1000),
                int(air.v[0] * 100), int(air.v[1] * 100), int(air.v[2] * 100),
                int(math.degrees(air.yaw) % 360 * 100)))  # fmt: skip
        if self._due("_history", cfg.history_hz):
            cam_yaw = _wrap(air.yaw + air.gimbal[1])
            with self._lock:
                self._history.append((self._t, *air.p, *est, *air.v, air.yaw, float(air.gimbal[0]), cam_yaw,
                                      float(air.gimbal[0]), float(air.gimbal[1]), *air.wind, self.mode))  # fmt: skip

    def _geodetic(self, ned) -> tuple[float, float, float]:
        import pymap3d

        lat0, lon0, alt0 = self.config.home_geodetic
        return pymap3d.ned2geodetic(ned[0], ned[1], ned[2], lat0, lon0, alt0)

    # ------------------------------------------------------------------ physics
    def _physics(self, dt: float) -> None:
        cfg, air = self.config, self._air
        air.disturbances(dt)
        self._gimbal_physics(dt)
        if self._armed and not self._flying and self._t - self._armed_at > cfg.auto_disarm_s:
            self._armed = False
            self._status(mavlink.MAV_SEVERITY_INFO, "Disarming motors: auto disarm")
        if not self._flying:
            air.on_ground()
            return
        self._failsafes()
        air.step(dt, self._reference(dt), self._limits)
        self._phase_step()

    def _gimbal_physics(self, dt: float) -> None:
        pitch, yaw, earth = self._gimbal_target
        p = self.params
        rel = yaw - self._air.yaw if earth else yaw
        self._air.gimbal_step(dt, pitch, rel, (math.radians(p["MNT1_PITCH_MIN"]), math.radians(p["MNT1_PITCH_MAX"])),
                              (math.radians(p["MNT1_YAW_MIN"]), math.radians(p["MNT1_YAW_MAX"])))  # fmt: skip

    # ------------------------------------------------------------------ messages
    def _receive(self) -> None:
        while True:
            try:
                data, addr = self._sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError):
                return
            if self._frozen:
                continue  # the radio link is down: lost
            if self._kind == "udpin":
                self._peer = addr  # answer whoever spoke last, as ArduPilot's udpin does
            try:
                msgs = self._mav.parse_buffer(data) or []
            except mavlink.MAVError:
                continue
            for msg in msgs:
                self._on_message(msg)

    def _status(self, severity: int, text: str) -> None:
        self._send(self._mav.statustext_encode(severity, text.encode()[:50]))

    def _ack(self, command: int, result: int) -> None:
        self._send(self._mav.command_ack_encode(command, result, 0, 0, 255, 190))

    def _on_message(self, msg) -> None:
        mtype = msg.get_type()
        if mtype == "HEARTBEAT":
            if msg.type == mavlink.MAV_TYPE_GCS and msg.get_srcSystem() == int(self.params.get("MAV_GCS_SYSID", 255)):
                self._gcs_seen = self._t
                self._gcs_failsafe = False
            return
        tsys = getattr(msg, "target_system", self.config.system_id)
        if tsys not in (0, self.config.system_id):
            return
        handler = getattr(self, f"_on_{mtype.lower()}", None)
        if handler is not None:
            handler(msg)

    def _on_command_long(self, msg) -> None:
        cmd = msg.command
        forced = self.config.command_results.get(cmd)
        if forced is not None:
            self._ack(cmd, forced)
            return
        p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        result = self._command(cmd, p)
        if result is not None:  # None: answered already
            self._ack(cmd, result)

    def _command(self, cmd: int, p) -> int | None:
        A, F = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_FAILED
        if cmd == mavlink.MAV_CMD_DO_SET_MODE:
            return A if self._set_mode(int(p[1])) else F
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            return self._arm(p[0] > 0.5, force=abs(p[1] - 21196) < 0.5)
        if cmd == mavlink.MAV_CMD_NAV_TAKEOFF:
            return self._takeoff(p[6])
        if cmd == mavlink.MAV_CMD_NAV_LAND:
            return A if self._set_mode(_MODES["LAND"]) else F
        if cmd == mavlink.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW:
            if self.config.gimbal != "v2":
                return mavlink.MAV_RESULT_UNSUPPORTED
            self._point_gimbal(math.radians(p[0]), math.radians(p[1]), earth=int(p[4]) & 16 != 0)
            return A
        if cmd == mavlink.MAV_CMD_DO_MOUNT_CONTROL:
            if self.config.gimbal == "none":
                return mavlink.MAV_RESULT_UNSUPPORTED
            self._point_gimbal(math.radians(p[0]), math.radians(p[2]), earth=False)
            return A
        if cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
            if int(p[0]) == mavlink.MAVLINK_MSG_ID_HOME_POSITION:
                self._send_home()
                return A
            if int(p[0]) == mavlink.MAVLINK_MSG_ID_SYSTEM_TIME:
                self._next["SYSTEM_TIME"] = self._t
                self._send(self._mav.system_time_encode(int((self._wall0 + self._t) * 1e6), self._boot_ms()))
                return A
            return F
        if cmd in (mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAV_CMD_GET_MESSAGE_INTERVAL):
            entry = mavlink.mavlink_map.get(int(p[0]))
            if entry is None or entry.msgname not in self._defaults:
                return F
            name = entry.msgname
            if cmd == mavlink.MAV_CMD_GET_MESSAGE_INTERVAL:
                hz = self._rates.get(name, 0.0)
                self._ack(cmd, A)
                self._send(self._mav.message_interval_encode(int(p[0]), int(1e6 / hz) if hz > 0 else -1))
                return None
            us = p[1]
            self._rates[name] = 0.0 if us < 0 else (1e6 / us if us > 0 else self._defaults[name])
            return A
        return mavlink.MAV_RESULT_UNSUPPORTED

    def _point_gimbal(self, pitch: float, yaw: float, earth: bool) -> None:
        self._gimbal_target = (float(pitch), _wrap(float(yaw)), bool(earth))

    def _send_home(self) -> None:
        lat, lon, alt = self.config.home_geodetic
        self._send(self._mav.home_position_encode(int(lat * 1e7), int(lon * 1e7), int(alt * 1000), 0, 0, 0,
                                                  [1, 0, 0, 0], 0, 0, 0))  # fmt: skip

    def _on_set_mode(self, msg) -> None:
        self._set_mode(int(msg.custom_mode))

    def _on_set_position_target_local_ned(self, msg) -> None:
        with self._lock:
            self._receipts.append((self._t, time.monotonic()))
        if self.mode != "GUIDED" or self._phase != "air" or msg.coordinate_frame != mavlink.MAV_FRAME_LOCAL_NED:
            return  # ArduPilot ignores targets on the ground or outside GUIDED
        mask = msg.type_mask
        est = self._air.estimate
        prev = self._ref
        pos = est.copy() if mask & 0b111 else np.array([msg.x, msg.y, msg.z])
        vel = np.zeros(3) if mask & 0b111000 else np.array([msg.vx, msg.vy, msg.vz])
        acc = np.zeros(3) if mask & 0b111000000 else np.array([msg.afx, msg.afy, msg.afz])
        yaw = (prev["yaw"] if prev else self._air.yaw) if mask & 1024 else msg.yaw
        yaw_rate = 0.0 if mask & 2048 else msg.yaw_rate
        moving = not (mask & 0b111000 and mask & 0b111000000)
        self._ref = {"t": self._t, "p": pos, "v": vel, "a": acc, "yaw": yaw, "yaw_rate": yaw_rate, "moving": moving}

    def _on_gimbal_manager_set_pitchyaw(self, msg) -> None:
        if self.config.gimbal != "v2":
            return
        pitch = self._gimbal_target[0] if math.isnan(msg.pitch) else msg.pitch
        yaw = self._gimbal_target[1] if math.isnan(msg.yaw) else msg.yaw
        self._point_gimbal(pitch, yaw, earth=bool(msg.flags & (16 | 64)))

    def _on_timesync(self, msg) -> None:
        if msg.tc1 == 0:
            self._send(self._mav.timesync_encode(int(self._t * 1e9), msg.ts1))

    def _on_request_data_stream(self, msg) -> None:
        names = _STREAM_GROUPS.get(msg.req_stream_id, ())
        for name in names:
            if name in self._rates:
                self._rates[name] = float(msg.req_message_rate) if msg.start_stop else 0.0

    # parameters: ArduPilot answers a known name with PARAM_VALUE and ignores unknown ones
    def _param_value(self, name: str) -> None:
        names = list(self.params)
        self._send(self._mav.param_value_encode(name.encode(), float(self.params[name]), mavlink.MAV_PARAM_TYPE_REAL32,
                                                len(names), names.index(name)))  # fmt: skip

    def _on_param_request_read(self, msg) -> None:
        name = msg.param_id.rstrip("\x00") if isinstance(msg.param_id, str) else msg.param_id.decode().rstrip("\x00")
        if msg.param_index >= 0:
            names = list(self.params)
            name = names[msg.param_index] if msg.param_index < len(names) else ""
        if name in self.params:
            self._param_value(name)

    def _on_param_request_list(self, msg) -> None:
        for name in self.params:
            self._param_value(name)

    def _on_param_set(self, msg) -> None:
        name = msg.param_id.rstrip("\x00") if isinstance(msg.param_id, str) else msg.param_id.decode().rstrip("\x00")
        if name not in self.params or not math.isfinite(msg.param_value):
            return
        self.params[name] = float(msg.param_value)
        self._limits = ControlLimits.from_params(self.params)
        self._param_value(name)

    # missions (see missions.py)
    def _on_mission_count(self, msg) -> None:
        self._missions.on_count(msg)

    def _on_mission_item_int(self, msg) -> None:
        self._missions.on_item(msg)

    _on_mission_item = _on_mission_item_int  # the float variant carries the same fields

    def _on_mission_request_list(self, msg) -> None:
        self._missions.on_request_list(msg)

    def _on_mission_request_int(self, msg) -> None:
        self._missions.on_request(msg)

    _on_mission_request = _on_mission_request_int

