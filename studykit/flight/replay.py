"""Replay a planned trajectory on a vehicle, safely.

The sequence (ArduPilot Copter; PX4 differs where noted):

1. Pre-flight, before anything is sent: the plan inside the geofence cylinder and altitude
   band about home (:func:`~studykit.flight.checks.check_geofence`) and, when the vehicle's
   limits are not to be read, within ``limits`` (:func:`~studykit.flight.checks.check_limits`).
2. On the link: a vehicle that hovers (a multirotor heartbeat); the telemetry it needs asked
   for (:mod:`~studykit.flight.streams`); a position estimate and the vehicle's clock; its
   limits read from its parameters (:mod:`~studykit.flight.params`) and the plan refused with
   the parameter, the planned value and the time — or fitted to them with ``retime``
   (:mod:`~studykit.flight.preflight`); the autopilot's guard for a silent companion set
   (:mod:`~studykit.flight.guard`); the gimbal protocol (v2, else ``DO_MOUNT_CONTROL``) and
   the frame its reports are in; GUIDED, arming with retries, take-off (PX4: take off,
   stream, then OFFBOARD).
3. In the air: a smooth rest-to-rest transit to the plan's first state, settling there and
   checking that the gimbal points where commanded (composing the vehicle's ATTITUDE with the
   gimbal's report), the plan's setpoints at a fixed rate scheduled on the *vehicle's* clock
   (position, velocity, acceleration, yaw; the gimbal's pitch and — yaw-locked — its earth
   frame yaw), then the final state held for ``hold_s`` and a hold that needs no pilot
   (:mod:`~studykit.flight.holds`: GUIDED holding a position-only target).
4. Abort — Ctrl-C, no heartbeat for ``link_timeout_s`` (the vehicle or the link silent), the
   companion itself stalled, tracking error above ``max_tracking_error_m``, a failing
   command — stops streaming: BRAKE, then GUIDED holding where it stopped (PX4: AUTO.LOITER).
   A silent vehicle is sent the BRAKE request blind and, when it speaks again within
   ``link_recovery_s``, the hold is commanded and confirmed. If the pilot or a failsafe took
   the vehicle out of GUIDED, the replay leaves the mode alone.
5. After: the guard parameters and stream rates are set back to what they were.

:func:`replay` returns a :class:`ReplayResult` with the status, the reason, the pre-flight
report and the telemetry log; problems found before take-off raise
:class:`~studykit.errors.FlightError`.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FlightError
from ..shot import Trajectory
from .attitude import wrap as _wrap
from .checks import check_geofence, check_limits, check_scene_clearance
from .dryrun import DryRunLink
from .guard import configure_guard, restore_guard
from .holds import abort_hold, end_hold
from .link import MULTIROTOR_TYPES, PX4, Link, LinkBase
from .log import FlightLog, FlightRecorder
from .options import ReplayOptions, ReplayResult, TickInfo
from .params import read_envelope, read_params
from .preflight import PreflightReport, fit_plan
from .setpoints import (
    SetpointStream,
    default_home,
    end_setpoint,
    setpoint_stream,
)
from .streams import GIMBAL_RATES_HZ, REPLAY_RATES_HZ, request_streams, restore_streams
from .transit import still as _still
from .transit import transit_rows

__all__ = ["ReplayOptions", "ReplayResult", "TickInfo", "dry_run", "replay", "transit_rows"]


class _Abort(Exception):
    def __init__(self, reason: str, command_hold: bool = True, silent: bool = False):
        super().__init__(reason)
        self.reason = reason
        self.command_hold = command_hold
        self.silent = silent  # the vehicle is not answering: commands go out blind


class _Replay:
    def __init__(self, traj: Trajectory, link: LinkBase, opts: ReplayOptions, on_tick, recorder: FlightRecorder):
        self.link, self.opts, self.on_tick = link, opts, on_tick
        self.rec = recorder
        self.home = default_home(traj) if opts.home is None else np.asarray(opts.home, float).reshape(3)
        self._set_plan(traj)
        self.period = 1.0 / opts.rate_hz
        self.protocol = "none"
        self.hold_mode = ""
        self.report = PreflightReport()
        self.guard = None
        self.streams = None
        self.meta: dict[str, Any] = {
            "format": "studykit-flight-log", "version": 2, "home_world_m": self.home.tolist(),
            "rate_hz": opts.rate_hz, "type_mask": opts.type_mask, "connection": link.connection,
            "method": traj.method, "shot_id": traj.shot.shot_id if traj.shot is not None else None,
            "plan_start_vehicle_s": None, "skipped_setpoints": 0, "gimbal_yaw_frame": opts.gimbal_yaw_frame,
        }  # fmt: skip
        self._sent_t: list[float] = []
        self._sent_p: list[np.ndarray] = []
        self._offboard = False
        self._tv = 0.0
        self._last_check = time.monotonic()

    def _set_plan(self, traj: Trajectory) -> None:
        self.traj = traj
        self.stream: SetpointStream = setpoint_stream(traj, self.home, self.opts.rate_hz)
        self.end_row = _still(end_setpoint(traj, self.home).row(0))

    # ------------------------------------------------------------------ helpers
    def event(self, text: str) -> None:
        tv = self.link.clock.now() if self.link.clock.ready else math.nan
        self.rec("event", self.link.local_time, tv, {"text": text})

    @property
    def _talks_params(self) -> bool:
        # A dry run has nobody to read parameters from.
        return isinstance(self.link, Link)

    def preflight(self) -> float:
        opts = self.opts
        if opts.retime is None and not (opts.read_limits and self._talks_params):
            check_limits(self.traj, opts.limits)
        check_geofence(self.traj, self.home, opts.fence)
        check_scene_clearance(self.traj)
        first_alt = -float(self.stream.position[0, 2])
        alt = opts.takeoff_altitude_m if opts.takeoff_altitude_m is not None else max(first_alt, 2.0)
        if not opts.fence.min_altitude_m <= alt <= opts.fence.max_altitude_m:
            raise FlightError(
                f"geofence: take-off altitude {alt:.1f} m is outside the altitude band "
                f"[{opts.fence.min_altitude_m:.1f}, {opts.fence.max_altitude_m:.1f}] m"
            )
        return alt

    def _fit_to_vehicle(self) -> None:
        link, opts = self.link, self.opts
        envelope = None
        if opts.read_limits and self._talks_params:
            envelope = read_envelope(link, base=opts.limits or (self.traj.shot.limits if self.traj.shot else None))
            if link.autopilot.key == "ardupilot":
                link.gimbal_frame = envelope.gimbal_frame
        if envelope is not None:
            fitted = fit_plan(self.traj, envelope, opts.retime, self.report)
        elif opts.retime is not None:
            from .retime import retime

            lim = opts.limits or (self.traj.shot.limits if self.traj.shot is not None else None)
            fitted = retime(self.traj, limits=lim, replan=opts.retime if callable(opts.retime) else None)
            if fitted is not self.traj:
                self.report.retimed = f"{fitted.stats.get('retimed')} ({self.traj.end_time:.1f} s -> {fitted.end_time:.1f} s)"
        else:
            fitted = self.traj
        if fitted is not self.traj:
            check_geofence(fitted, self.home, opts.fence)  # a re-plan may take another path
            self._set_plan(fitted)
            self.event(f"plan fitted to the vehicle: {self.report.retimed}")

    # ------------------------------------------------------------------ ground
    def ground(self, takeoff_alt: float) -> None:
        link, opts = self.link, self.opts
        veh = link.vehicle
        self.meta["autopilot"] = veh.autopilot.name
        self.meta["vehicle_type"] = veh.type_name
        if veh.mav_type not in MULTIROTOR_TYPES:
            raise FlightError(
                f"the vehicle on {link.connection!r} is a {veh.type_name}, not a multirotor; "
                "replays need a vehicle that hovers and follows local position setpoints"
            )
        self.event("phase preflight")
        if opts.request_streams and self._talks_params:
            self.streams = request_streams(link, REPLAY_RATES_HZ)
            self.report.streams = self.streams
        link.wait(lambda: link.position() is not None, opts.estimate_timeout_s,
                  "a position estimate (LOCAL_POSITION_NED) from the vehicle")  # fmt: skip
        link.wait(lambda: link.clock.ready, 5.0, "the vehicle's clock (SYSTEM_TIME / TIMESYNC)")
        self.meta["clock_rate"] = link.clock.rate
        pos = link.position()
        outside = math.hypot(pos.ned[0], pos.ned[1]) > opts.fence.radius_m or -pos.ned[2] > opts.fence.max_altitude_m
        if outside:
            raise FlightError(
                f"geofence: the vehicle is outside the fence now (NED {np.round(pos.ned, 1).tolist()} m); "
                "fly it back inside before a replay"
            )
        self._fit_to_vehicle()
        if opts.guard and self._talks_params:
            # The timeouts count in the vehicle's seconds; they also cover a minimum of this
            # process's own (0.6 s of setpoints, 1 s of heartbeats), so that a simulator running
            # faster than real time does not fail safe on our scheduling jitter.
            rate = max(link.clock.rate, 1.0)
            tenths = lambda s: math.ceil(s * 10.0 - 1e-9) / 10.0  # noqa: E731  (parameters to 0.1 s)
            self.guard = configure_guard(link, tenths(max(opts.guard_timeout_s, 0.6 * rate)),
                                         tenths(max(opts.gcs_failsafe_timeout_s, 1.0 * rate)))  # fmt: skip
            self.report.guard = self.guard
            self.event("guard: " + "; ".join(self.guard.lines()))
        first = self.stream.row(0)
        if opts.gimbal:
            self.protocol = link.detect_gimbal(first["gimbal_pitch"], first["gimbal_yaw"])
            if self._talks_params and link.gimbal_frame is None and veh.autopilot.key == "ardupilot":
                # How the mount reports (a servo mount: body frame), also when limits are not read.
                mount = read_params(link, ["MNT1_TYPE"]).get("MNT1_TYPE")
                link.gimbal_frame = "body" if mount is not None and int(mount) == 1 else None
            if opts.request_streams and self._talks_params:
                self.streams = request_streams(link, GIMBAL_RATES_HZ[self.protocol], self.streams)
        self.meta["gimbal_protocol"] = self.protocol
        self.report.gimbal_protocol = self.protocol
        self.report.gimbal_frame = getattr(link, "gimbal_frame", None) or ""
        self.meta["gimbal_frame"] = self.report.gimbal_frame
        ap = veh.autopilot
        airborne = link.armed and -pos.ned[2] > 1.0
        if ap is PX4:
            if not airborne:
                link.arm(timeout=opts.arm_timeout_s)
                self.event("armed")
                link.command(22, 0, 0, 0, math.nan, math.nan, math.nan, math.nan, what="takeoff")
                link.wait(lambda: link.position() is not None and -link.position().ned[2] >= 1.5, 60.0,
                          "the vehicle to climb to 1.5 m")  # fmt: skip
            return
        link.set_mode(ap.offboard_mode)
        self.event(f"mode {ap.offboard_mode} set")
        if not airborne:
            link.arm(timeout=opts.arm_timeout_s)
            self.event("armed")
            link.takeoff(takeoff_alt)
            self.event(f"took off to {takeoff_alt:.1f} m")
        self._offboard = True

    # ------------------------------------------------------------------ air
    def _check(self) -> None:
        link, opts = self.link, self.opts
        now = time.monotonic()
        gap, self._last_check = now - self._last_check, now
        age = link.heartbeat_age()
        if age > opts.link_timeout_s:
            if gap > 0.5 * opts.link_timeout_s and self._offboard:
                # We were the ones frozen (no check for that long): the heartbeats wait unread.
                self._stalled(gap * link.clock.rate)
            raise _Abort(f"link lost: no heartbeat for {age:.1f} s (limit {opts.link_timeout_s:.1f} s)", silent=True)
        ap = link.autopilot
        if self._offboard and not link.is_mode(ap.offboard_mode):
            raise _Abort(
                f"the vehicle left {ap.offboard_mode} (now {link.mode}): the pilot or a failsafe took over; "
                "not commanding it",
                command_hold=False,
            )
        pos = link.position()
        # Telemetry may be stamped a little after the newest setpoint (clock estimate, queueing):
        # compare it with what was commanded then, holding the newest setpoint.
        if pos is not None and len(self._sent_t) > 2 and pos.t_vehicle >= self._sent_t[0] + self.period:
            ts = np.asarray(self._sent_t[-400:])
            ps = np.asarray(self._sent_p[-400:])
            if ts[0] <= pos.t_vehicle <= ts[-1] + 5 * self.period:
                expected = np.array([np.interp(pos.t_vehicle, ts, ps[:, k]) for k in range(3)])
                err = float(np.linalg.norm(pos.ned - expected))
                if err > opts.max_tracking_error_m:
                    raise _Abort(
                        f"tracking error {err:.2f} m above the limit {opts.max_tracking_error_m:.2f} m "
                        f"at vehicle time {pos.t_vehicle:.2f} s"
                    )

    def _tick(self, phase: str, index: int, row: dict, tv: float, plan_t: float = math.nan) -> None:
        link = self.link
        if self.on_tick is not None:
            self.on_tick(TickInfo(phase, index, plan_t, tv))
        self._check()
        link.send_setpoint(row, self.opts.type_mask, tv)
        t_local = link.local_time
        self._sent_t.append(tv)
        self._sent_p.append(np.array([row["north"], row["east"], row["down"]]))
        self.rec("setpoint", t_local, tv, {
            "plan_t_s": plan_t, "north_m": row["north"], "east_m": row["east"], "down_m": row["down"],
            "vn_m_s": row["vn"], "ve_m_s": row["ve"], "vd_m_s": row["vd"],
            "an_m_s2": row["an"], "ae_m_s2": row["ae"], "ad_m_s2": row["ad"],
            "yaw_rad": row["yaw"], "yaw_rate_rad_s": row["yaw_rate"],
        })  # fmt: skip
        if self.protocol != "none":
            if self.protocol == "v2" and self.opts.gimbal_yaw_frame == "earth":
                # Yaw-locked to north: the gimbal takes out the vehicle's own yaw error.
                link.send_gimbal(row["gimbal_pitch"], _wrap(row["yaw"] + row["gimbal_yaw"]), "v2", yaw_frame="earth")
            else:
                link.send_gimbal(row["gimbal_pitch"], row["gimbal_yaw"], self.protocol)
            self.rec("gimbal_setpoint", t_local, tv, {
                "plan_t_s": plan_t, "gimbal_pitch_rad": row["gimbal_pitch"], "gimbal_yaw_rad": row["gimbal_yaw"],
            })  # fmt: skip

    def _wait_deadline(self) -> float:
        clock = self.link.clock
        clock.sleep_until(self._tv)
        tv = self._tv
        self._tv += self.period
        return tv

    def _stream_rows(self, phase: str, rows: list[dict]) -> None:
        for k, row in enumerate(rows):
            self._tick(phase, k, row, self._wait_deadline())

    def _hold_until(self, phase: str, row: dict, seconds: float, done: Callable[[], bool] | None = None) -> bool:
        n = max(1, int(math.ceil(seconds / self.period)))
        for k in range(n):
            self._tick(phase, k, row, self._wait_deadline())
            if done is not None and done():
                return True
        return done is None

    def _gimbal_error(self, row: dict) -> float | None:
        """Angle (rad) between the camera's commanded and achieved forward axes, or None."""
        cam = self.link.camera() if hasattr(self.link, "camera") else None
        if cam is None:
            return None
        from .. import geometry

        want = geometry.forward(np.array([row["yaw"] + row["gimbal_yaw"]]), np.array([row["gimbal_pitch"]]))
        got = geometry.forward(np.array([cam[0]]), np.array([cam[1]]))
        return float(geometry.angle_between(want, got)[0])

    def _check_gimbal(self, row: dict) -> None:
        if self.protocol == "none" or not isinstance(self.link, Link):
            return
        tol = self.opts.gimbal_tolerance_rad
        err = self._gimbal_error(row)
        if err is None or err > tol:
            self._hold_until("settle", row, 2.0, lambda: (e := self._gimbal_error(row)) is not None and e <= tol)
            err = self._gimbal_error(row)
        if err is None:
            self.report.gimbal_check = "the vehicle reports no gimbal attitude: the camera's pointing is not verified"
            self.event(self.report.gimbal_check)
            return
        if err > tol:
            raise _Abort(
                f"the gimbal does not point where commanded: {math.degrees(err):.1f}° between the commanded and the "
                f"reported camera axis (tolerance {math.degrees(tol):.1f}°; reports read in the "
                f"{self.link.gimbal_frame or 'flagged'} frame)"
            )
        self.report.gimbal_check = f"verified: camera within {math.degrees(err):.2f}° of the command"
        self.event(f"gimbal {self.report.gimbal_check}")

    def air(self) -> None:
        link, opts = self.link, self.opts
        ap = link.autopilot
        self._tv = link.clock.now() + 2 * self.period
        pos = link.position()
        yaw = link.yaw() or 0.0
        gimbal = link.gimbal() or (0.0, 0.0)
        if ap.stream_before_mode:
            here = {"t": math.nan, "north": pos.ned[0], "east": pos.ned[1], "down": min(pos.ned[2], -1.5),
                    "vn": 0.0, "ve": 0.0, "vd": 0.0, "an": 0.0, "ae": 0.0, "ad": 0.0, "yaw": yaw, "yaw_rate": 0.0,
                    "gimbal_pitch": gimbal[0], "gimbal_yaw": gimbal[1]}  # fmt: skip
            # PX4 accepts OFFBOARD only while setpoints already stream (> 2 Hz).
            self._hold_until("pre-offboard", here, 1.0)
            link.send_mode_request(ap.offboard_mode)
            if not self._hold_until("pre-offboard", here, 3.0, lambda: link.is_mode(ap.offboard_mode)):
                raise _Abort(f"the vehicle did not switch to {ap.offboard_mode} (still {link.mode})")
            self._offboard = True
            self.event(f"mode {ap.offboard_mode} set")
            pos = link.position()
        first = self.stream.row(0)
        fence = opts.fence
        if math.hypot(pos.ned[0], pos.ned[1]) > fence.radius_m or -pos.ned[2] > fence.max_altitude_m:
            raise _Abort(f"the vehicle is outside the geofence (NED {np.round(pos.ned, 1).tolist()} m)")
        self.event("phase transit")
        rows = transit_rows(pos.ned, yaw, gimbal, first, opts.rate_hz, opts.transit_speed_m_s,
                            opts.transit_yaw_rate_rad_s)  # fmt: skip
        self._stream_rows("transit", rows)
        goal = np.array([first["north"], first["east"], first["down"]])

        def settled() -> bool:
            p = link.position()
            return (
                p is not None
                and np.linalg.norm(p.ned - goal) < opts.settle_tolerance_m
                and np.linalg.norm(p.velocity) < opts.settle_speed_m_s
            )

        self.event("phase settle")
        if not self._hold_until("settle", _still(first), opts.settle_timeout_s, settled):
            p = link.position()
            raise _Abort(
                f"did not reach the plan's start within {opts.settle_timeout_s:.0f} s "
                f"(still {np.linalg.norm(p.ned - goal):.2f} m away)"
            )
        self._check_gimbal(_still(first))
        self.event("phase plan")
        self._stream_plan()
        self.event("phase hold")
        self._hold_until("hold", self.end_row, opts.hold_s)

    def _stream_plan(self) -> None:
        stream, rate, link = self.stream, self.opts.rate_hz, self.link
        tv0 = self._tv
        self.meta["plan_start_vehicle_s"] = tv0
        self.meta["plan_end_time_s"] = self.traj.end_time
        n = len(stream)
        bar = None
        if self.opts.progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=n, desc="replay", unit="setpoint")
        k = 0
        try:
            while k < n:
                deadline = tv0 + k / rate
                link.clock.sleep_until(deadline)
                late = link.clock.now() - deadline
                # A stall counts in the vehicle's seconds (what it flew unattended) and in at
                # least 1 s of ours, so that a simulator running faster than real time does not
                # take a scheduler hiccup of a loaded machine for a frozen companion.
                if late > self.opts.stall_limit_s and late / max(link.clock.rate, 1e-9) > 1.0:
                    self._stalled(late)
                behind = int(late * rate)
                if behind >= 1:
                    # Late (the computer stalled): skip stale setpoints so that the feed-forward
                    # keeps matching the time they are for.
                    self.meta["skipped_setpoints"] += behind
                    k += behind
                    if k >= n:
                        break
                    deadline = tv0 + k / rate
                self._tick("plan", k, stream.row(k), deadline, float(stream.t[k]))
                if bar is not None:
                    bar.update(1)
                k += 1
        finally:
            if bar is not None:
                bar.close()
        self._tv = tv0 + n / rate

    def _stalled(self, late_s: float) -> None:
        """This process fell ``late_s`` vehicle seconds behind the schedule (it froze): the
        vehicle has been without setpoints meanwhile. Let the reader catch up with what the
        vehicle said, then abort — without commanding if its failsafe took over."""
        link, ap = self.link, self.link.autopilot
        try:
            link.wait(lambda: link.heartbeat_age() < self.opts.link_timeout_s, 2.0, "a heartbeat after the stall")
        except FlightError:
            raise _Abort(f"the companion stalled for {late_s:.1f} s (vehicle time) and the vehicle is silent", silent=True) from None
        # The first heartbeats read are the ones queued while we were frozen: the newest mode
        # is known once a fresh one (1 Hz of the vehicle's clock) came in after them.
        time.sleep(1.5 / max(link.clock.rate, 1e-9) + 0.05)
        took_over = self._offboard and not link.is_mode(ap.offboard_mode)
        raise _Abort(
            f"the companion stalled for {late_s:.1f} s (vehicle time) behind the plan's schedule"
            + (f"; the vehicle's failsafe took over ({link.mode})" if took_over else ""),
            command_hold=not took_over,
        )

    def abort(self, reason: str, command_hold: bool, silent: bool = False) -> None:
        link, opts = self.link, self.opts
        self.event(f"abort: {reason}")
        if not command_hold:
            self.hold_mode = f"{link.mode} (the vehicle's own)"
            return
        ap = link.autopilot
        if silent or link.heartbeat_age() > opts.link_timeout_s:
            # The downlink is gone; the uplink may not be. Ask anyway, without waiting, then
            # wait for the vehicle to speak again and make sure the hold took.
            for _ in range(3):
                link.send_mode_request(ap.brake_mode)
            self.event(f"mode {ap.brake_mode} requested without acknowledgement (vehicle silent)")
            try:
                link.wait(lambda: link.heartbeat_age() < 0.5 * opts.link_timeout_s, opts.link_recovery_s,
                          "the vehicle to speak again")  # fmt: skip
            except FlightError:
                self.hold_mode = f"{ap.brake_mode} requested blind, unconfirmed (vehicle silent for {opts.link_recovery_s:.0f} s more)"
                self.event(self.hold_mode)
                return
            time.sleep(0.05)
            self.event(f"the vehicle speaks again (mode {link.mode})")
            if not (link.is_mode(ap.offboard_mode) or link.is_mode(ap.brake_mode)):
                self.hold_mode = f"{link.mode} (the vehicle's own failsafe)"
                return
        try:
            self.hold_mode = abort_hold(link, opts.pilot_on_sticks, self.event)
        except FlightError as exc:
            self.event(f"hold failed: {exc}")
            for fallback in (ap.brake_mode, ap.hold_mode):
                try:
                    link.set_mode(fallback, timeout=2.0)
                    self.hold_mode = fallback
                    return
                except FlightError:
                    continue

    def finish(self) -> None:
        link = self.link
        self._check()  # a link lost during the hold is still an abort
        self.hold_mode = end_hold(link, self.end_row, self.opts.pilot_on_sticks, self.event)

    def restore(self) -> list[str]:
        """Guard parameters and stream rates back as they were (not over a silent link)."""
        link = self.link
        problems = []
        if self.guard is None and self.streams is None:
            return problems
        if link.heartbeat_age() > self.opts.link_timeout_s:
            return ["the vehicle is silent: guard parameters and stream rates left as set"]
        if self.guard is not None:
            problems += restore_guard(link, self.guard)
        if self.streams is not None:
            problems += restore_streams(link, self.streams)
        return problems


def _run(traj: Trajectory, link: LinkBase, opts: ReplayOptions, on_tick, recorder: FlightRecorder) -> ReplayResult:
    r = _Replay(traj, link, opts, on_tick, recorder)
    takeoff_alt = r.preflight()
    status, reason = "completed", ""
    try:
        r.ground(takeoff_alt)
    except BaseException:
        if link.armed and link.position() is not None and -link.position().ned[2] < 0.5:
            try:
                link.disarm()  # armed on the ground and going nowhere: don't leave the motors live
            except FlightError:
                pass
        r.restore()
        raise
    try:
        r.air()
        r.finish()
    except _Abort as exc:
        status, reason = "aborted", exc.reason
        r.abort(exc.reason, exc.command_hold, exc.silent)
    except KeyboardInterrupt:
        status, reason = "aborted", "interrupted (Ctrl-C)"
        r.abort(reason, True)
    except FlightError as exc:
        status, reason = "aborted", str(exc)
        r.abort(reason, True)
    except BaseException as exc:
        r.abort(f"internal error {type(exc).__name__}: {exc}", True)
        raise
    restore_problems = r.restore()
    rejections = link.stream_rejections()
    r.meta.update(status=status, reason=reason, hold_mode=r.hold_mode, stream_rejections=rejections,
                  status_texts=link.status_texts()[-20:], preflight=r.report.summary(),
                  restore_problems=restore_problems)  # fmt: skip
    log = FlightLog(recorder.frame(), dict(r.meta))
    return ReplayResult(status, reason, log, r.protocol, r.hold_mode, r.report, r.traj)


def _options(options: ReplayOptions | None, overrides: dict) -> ReplayOptions:
    base = options or ReplayOptions()
    try:
        return dataclasses.replace(base, **overrides)
    except TypeError as exc:
        known = sorted(f.name for f in dataclasses.fields(ReplayOptions))
        raise FlightError(f"replay: {exc}; known options: {known}") from None


def replay(traj: Trajectory, connect, log_path=None, options: ReplayOptions | None = None,
           on_tick: Callable[[TickInfo], None] | None = None, **overrides) -> ReplayResult:  # fmt: skip
    """Fly ``traj`` on the vehicle at ``connect`` (a pymavlink connection string or an open
    :class:`~studykit.flight.link.Link`); see the module docstring for the sequence.

    ``options`` / keyword overrides: :class:`ReplayOptions`. ``on_tick(TickInfo)`` is called
    before every setpoint from this thread (a KeyboardInterrupt raised there aborts like
    Ctrl-C). ``log_path`` (``.parquet`` or ``.csv``) receives the telemetry log, also when
    the replay aborts. Raises FlightError for problems found before take-off.
    """
    if not isinstance(traj, Trajectory):
        raise FlightError(f"replay: traj must be a studykit.shot.Trajectory, got {type(traj).__name__}")
    opts = _options(options, overrides)
    recorder = FlightRecorder()
    if isinstance(connect, LinkBase):
        link, owned = connect, False
    elif isinstance(connect, str):
        link, owned = None, True
    else:
        raise FlightError(f"replay: connect must be a connection string or a Link, got {type(connect).__name__}")
    if owned:
        # Check the plan before touching the radio (the vehicle's own limits come later).
        if opts.retime is None and not opts.read_limits:
            check_limits(traj, opts.limits)
        home = default_home(traj) if opts.home is None else np.asarray(opts.home, float)
        check_geofence(traj, home, opts.fence)
        check_scene_clearance(traj)
        link = Link(connect, heartbeat_timeout_s=opts.heartbeat_timeout_s, recorder=recorder)
    else:
        previous = getattr(link, "recorder", None)
        link.recorder = recorder
    try:
        result = _run(traj, link, opts, on_tick, recorder)
    finally:
        if owned:
            link.close()
        else:
            link.recorder = previous
    if log_path is not None:
        result.log.save(Path(log_path))
    return result


def dry_run(traj: Trajectory, path, autopilot: str = "ardupilot", gimbal_protocol: str = "v2",
            options: ReplayOptions | None = None, log_path=None, **overrides) -> ReplayResult:  # fmt: skip
    """Run the replay against :class:`~studykit.flight.dryrun.DryRunLink`: every message it
    would send goes to the JSON-lines file ``path``; no vehicle, no waiting."""
    if not isinstance(traj, Trajectory):
        raise FlightError(f"dry_run: traj must be a studykit.shot.Trajectory, got {type(traj).__name__}")
    opts = _options(options, overrides)
    recorder = FlightRecorder()
    with DryRunLink(path, autopilot=autopilot, gimbal_protocol=gimbal_protocol, recorder=recorder) as link:
        result = _run(traj, link, opts, None, recorder)
    if log_path is not None:
        result.log.save(Path(log_path))
    return result
