"""Flown versus planned: align a flight log with its plan, report tracking errors, and turn
the flown trajectory into camera poses the renderer can film.

Alignment: plan time ``τ`` of a telemetry sample at vehicle time ``t`` is
``t - plan_start_vehicle_s`` (the moment the first plan setpoint was scheduled on the
vehicle's clock), so errors include the vehicle's lag — they are what a viewer would see.
Telemetry at other times (ATTITUDE, gimbal) is interpolated to the ``LOCAL_POSITION_NED``
samples; angles are unwrapped before interpolation.

The camera's angles are the *achieved* ones: the vehicle's ATTITUDE composed with the
gimbal's reported angles in the frame they are reported in
(:func:`~studykit.flight.attitude.camera_angles`) — an ArduPilot servo mount reports
body-frame angles, so reading its pitch as the camera's would take the vehicle's tilt for a
gimbal error (issue 13). The gimbal's reported angles stay in ``samples`` as
``reported_gimbal_pitch_rad`` / ``reported_gimbal_yaw_rad``.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from .. import geometry
from .._atomic import atomic_path
from ..errors import FlightError
from ..shot import Shot, Trajectory
from .attitude import GIMBAL_FRAMES, camera_angles
from .log import FlightLog, read_log
from .setpoints import ned_to_world, world_to_ned

__all__ = ["Comparison", "FlownTrajectory", "compare", "flown_trajectory", "target_angle_error", "render_flown"]


def _wrap(a):
    return (np.asarray(a, float) + np.pi) % (2 * np.pi) - np.pi


def _interp_angle(t, t_src, a_src) -> np.ndarray:
    if len(t_src) == 0:
        return np.full(len(t), np.nan)
    return _wrap(np.interp(t, t_src, np.unwrap(a_src)))


@dataclasses.dataclass(frozen=True, eq=False)
class FlownTrajectory:
    """Camera poses of a flown trajectory, Trajectory-like for the renderer.

    ``t`` (K,) s plan time; ``position`` (K, 3) world m; ``quad_yaw``, ``gimbal_yaw``,
    ``gimbal_pitch`` (K,) rad; derived ``camera_yaw`` and ``camera_pitch``. ``shot`` is
    the plan's shot (intrinsics and targets), ``method`` ``"flown"``.
    """

    t: np.ndarray
    position: np.ndarray
    quad_yaw: np.ndarray
    gimbal_yaw: np.ndarray
    gimbal_pitch: np.ndarray
    shot: Shot | None = None
    method: str = "flown"

    @property
    def camera_yaw(self) -> np.ndarray:
        return self.quad_yaw + self.gimbal_yaw

    @property
    def camera_pitch(self) -> np.ndarray:
        return self.gimbal_pitch

    @property
    def end_time(self) -> float:
        return float(self.t[-1] - self.t[0])

    def __len__(self) -> int:
        return len(self.t)

    def sample(self, times) -> "FlownTrajectory":
        """Poses at ``times`` (K,) s, linear between telemetry samples (angles unwrapped)."""
        times = np.atleast_1d(np.asarray(times, float))
        if np.any(times < self.t[0] - 1e-9) or np.any(times > self.t[-1] + 1e-9):
            raise FlightError(f"FlownTrajectory.sample: times must lie within [{self.t[0]:.3f}, {self.t[-1]:.3f}] s")
        pos = np.stack([np.interp(times, self.t, self.position[:, k]) for k in range(3)], axis=1)
        return FlownTrajectory(
            t=times,
            position=pos,
            quad_yaw=np.interp(times, self.t, np.unwrap(self.quad_yaw)),
            gimbal_yaw=np.interp(times, self.t, np.unwrap(self.gimbal_yaw)),
            gimbal_pitch=np.interp(times, self.t, self.gimbal_pitch),
            shot=self.shot,
            method=self.method,
        )

    def resample(self, fps: float = 30.0) -> "FlownTrajectory":
        """Video frames at ``fps`` from the first pose: ``floor(T fps) + 1`` of them."""
        if not fps > 0:
            raise FlightError(f"FlownTrajectory.resample: fps must be > 0, got {fps}")
        n = int(math.floor(self.end_time * fps + 1e-9)) + 1
        return self.sample(self.t[0] + np.arange(n) / fps)


def _as_log(log) -> FlightLog:
    if isinstance(log, FlightLog):
        return log
    if isinstance(log, (str, Path)):
        return read_log(log)
    raise FlightError(f"log must be a FlightLog or a path to one, got {type(log).__name__}")


def _plan_start(log: FlightLog) -> float:
    t0 = log.meta.get("plan_start_vehicle_s")
    if t0 is None:
        raise FlightError(
            f"flight log has no plan start (status {log.status!r}, reason {log.reason!r}): "
            "the replay ended before streaming the plan, so there is nothing to compare"
        )
    return float(t0)


def flown_trajectory(log, plan: Trajectory | None = None) -> FlownTrajectory:
    """Camera poses of the flown part of ``log`` that overlaps the plan, in world frame.

    Uses ``LOCAL_POSITION_NED`` for positions, ``ATTITUDE`` yaw for the quadrotor and the
    camera's achieved attitude (ATTITUDE composed with the gimbal's report, see the module
    docstring) as ``gimbal_pitch`` (to the horizon) and ``gimbal_yaw`` (relative to the
    vehicle's heading); a log without gimbal telemetry gives NaN gimbal angles. ``plan``
    (optional) bounds the times and provides the shot.
    """
    log = _as_log(log)
    t0 = _plan_start(log)
    pos = log.rows("position")
    if len(pos) < 2:
        raise FlightError("flight log has fewer than 2 LOCAL_POSITION_NED rows; nothing was flown")
    tau = pos["t_vehicle_s"].to_numpy() - t0
    end = plan.end_time if plan is not None else float(log.meta.get("plan_end_time_s", tau[-1]))
    keep = (tau >= -1e-9) & (tau <= end + 1e-9)
    if keep.sum() < 2:
        raise FlightError(f"flight log has no position telemetry during the plan (0 to {end:.2f} s)")
    tau = tau[keep]
    ned = pos[["north_m", "east_m", "down_m"]].to_numpy()[keep]
    att = log.rows("attitude")
    gim = log.rows("gimbal")
    a_t = att["t_vehicle_s"].to_numpy() - t0
    quad_yaw = _interp_angle(tau, a_t, att["yaw_rad"].to_numpy())
    n = len(tau)
    reported = np.full((n, 2), np.nan)
    if len(gim) and len(att):
        g_t = gim["t_vehicle_s"].to_numpy() - t0
        vehicle = np.stack([np.interp(tau, a_t, np.nan_to_num(att["roll_rad"].to_numpy())),
                            np.interp(tau, a_t, np.nan_to_num(att["pitch_rad"].to_numpy())), quad_yaw], axis=1)  # fmt: skip
        gimbal = np.stack([np.interp(tau, g_t, np.nan_to_num(gim["gimbal_roll_rad"].to_numpy())),
                           np.interp(tau, g_t, gim["gimbal_pitch_rad"].to_numpy()),
                           _interp_angle(tau, g_t, gim["gimbal_yaw_rad"].to_numpy())], axis=1)  # fmt: skip
        frames = [f for f in gim["text"].tolist() if f in GIMBAL_FRAMES]
        # Logs from before frames were recorded hold pitch to the horizon, yaw to the vehicle.
        frame = max(set(frames), key=frames.count) if frames else "vehicle_yaw"
        cam_yaw, cam_pitch = camera_angles(vehicle, gimbal, frame)
        gimbal_yaw = _wrap(cam_yaw - quad_yaw)
        gimbal_pitch = cam_pitch
        reported = gimbal[:, 1:]
    else:
        gimbal_pitch = np.full(n, np.nan)
        gimbal_yaw = np.full(n, np.nan)
    flown = FlownTrajectory(
        t=tau,
        position=ned_to_world(ned, log.home),
        quad_yaw=np.unwrap(quad_yaw) if np.all(np.isfinite(quad_yaw)) else quad_yaw,
        gimbal_yaw=gimbal_yaw,
        gimbal_pitch=gimbal_pitch,
        shot=plan.shot if plan is not None else None,
    )
    object.__setattr__(flown, "_reported", reported)
    return flown


def _rms(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x**2))) if len(x) else math.nan


def _max(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.max(np.abs(x))) if len(x) else math.nan


@dataclasses.dataclass(frozen=True, eq=False)
class Comparison:
    """Tracking errors of one flight against its plan.

    ``samples``: DataFrame, one row per position sample in the plan (plan time, flown and
    planned NED and angles, errors); ``table``: tidy DataFrame with columns ``quantity``,
    ``unit``, ``rms``, ``max``, ``n``; ``flown``: the :class:`FlownTrajectory`.
    """

    samples: Any
    table: Any
    flown: FlownTrajectory
    plan: Trajectory

    def value(self, quantity: str, stat: str = "rms") -> float:
        row = self.table[self.table["quantity"] == quantity]
        if row.empty:
            raise FlightError(f"Comparison.value: unknown quantity {quantity!r}; have {self.table['quantity'].tolist()}")
        return float(row[stat].iloc[0])

    def figure(self):
        """A matplotlib Figure: top view and altitude of flown vs planned, camera yaw and
        pitch over time, and the position and camera-angle errors."""
        import matplotlib

        matplotlib.use("Agg", force=False)
        from matplotlib.figure import Figure

        s = self.samples
        fig = Figure(figsize=(11, 7), constrained_layout=True)
        axes = fig.subplots(2, 2)
        ax = axes[0, 0]
        ax.plot(s["plan_east_m"], s["plan_north_m"], "--", color="0.4", label="planned")
        ax.plot(s["east_m"], s["north_m"], color="C0", label="flown")
        ax.set_xlabel("east (m)")
        ax.set_ylabel("north (m)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title("top view")
        ax.legend()
        ax = axes[0, 1]
        ax.plot(s["plan_t_s"], -s["plan_down_m"], "--", color="0.4", label="planned")
        ax.plot(s["plan_t_s"], -s["down_m"], color="C0", label="flown")
        ax.set_xlabel("plan time (s)")
        ax.set_ylabel("altitude above home (m)")
        ax.legend()
        ax = axes[1, 0]
        ax.plot(s["plan_t_s"], np.degrees(np.unwrap(s["plan_camera_yaw_rad"])), "--", color="0.4", label="planned yaw")
        ax.plot(s["plan_t_s"], np.degrees(np.unwrap(s["camera_yaw_rad"].fillna(0))), color="C1", label="flown yaw")
        ax.plot(s["plan_t_s"], np.degrees(s["plan_camera_pitch_rad"]), "--", color="0.6", label="planned pitch")
        ax.plot(s["plan_t_s"], np.degrees(s["camera_pitch_rad"]), color="C2", label="flown pitch")
        ax.set_xlabel("plan time (s)")
        ax.set_ylabel("camera angle (°)")
        ax.legend(fontsize="small")
        ax = axes[1, 1]
        ax.plot(s["plan_t_s"], s["position_error_m"], color="C0", label="position error (m)")
        ax.set_xlabel("plan time (s)")
        ax.set_ylabel("position error (m)")
        ax2 = ax.twinx()
        ax2.plot(s["plan_t_s"], s["camera_angle_error_deg"], color="C3", label="camera angle error (°)")
        ax2.set_ylabel("camera angle error (°)")
        # One legend for the two axes' lines.
        lines = ax.get_lines() + ax2.get_lines()
        ax.legend(lines, [ln.get_label() for ln in lines], fontsize="small")
        ax.set_title(
            f"RMS {self.value('position_m'):.2f} m, camera {self.value('camera_angle_deg'):.2f}°"
        )
        return fig

    def save_figure(self, path) -> Path:
        """Write :meth:`figure` to ``path`` (PNG, SVG or PDF by suffix), atomically."""
        path = Path(path)
        # matplotlib picks the format from the temporary file's extension.
        with atomic_path(path, suffix=path.suffix) as tmp:
            self.figure().savefig(tmp, dpi=110)
        return path


def compare(log, plan: Trajectory) -> Comparison:
    """Align ``log`` (a :class:`FlightLog` or its path) with ``plan`` and compute tracking
    errors: position (norm, horizontal, vertical), quadrotor yaw, gimbal pitch and yaw,
    camera yaw and pitch, and the camera angle (between flown and planned forward axes)."""
    import pandas as pd

    if not isinstance(plan, Trajectory):
        raise FlightError(f"compare: plan must be a Trajectory, got {type(plan).__name__}")
    log = _as_log(log)
    flown = flown_trajectory(log, plan)
    tau = flown.t
    planned = plan.sample(plan.t[0] + np.clip(tau, 0.0, plan.end_time))
    home = log.home
    ned = world_to_ned(flown.position, home)
    pned = world_to_ned(planned.position, home)
    err = ned - pned
    cam_yaw = flown.camera_yaw
    cam_pitch = flown.camera_pitch
    f_fl = geometry.forward(cam_yaw, cam_pitch)
    f_pl = geometry.forward(planned.camera_yaw, planned.camera_pitch)
    samples = pd.DataFrame(
        {
            "plan_t_s": tau,
            "north_m": ned[:, 0], "east_m": ned[:, 1], "down_m": ned[:, 2],
            "plan_north_m": pned[:, 0], "plan_east_m": pned[:, 1], "plan_down_m": pned[:, 2],
            "position_error_m": np.linalg.norm(err, axis=1),
            "horizontal_error_m": np.hypot(err[:, 0], err[:, 1]),
            "vertical_error_m": err[:, 2],
            "quad_yaw_rad": _wrap(flown.quad_yaw), "plan_quad_yaw_rad": _wrap(planned.quad_yaw),
            "gimbal_pitch_rad": flown.gimbal_pitch, "plan_gimbal_pitch_rad": planned.gimbal_pitch,
            "gimbal_yaw_rad": flown.gimbal_yaw, "plan_gimbal_yaw_rad": _wrap(planned.gimbal_yaw),
            "camera_yaw_rad": _wrap(cam_yaw), "plan_camera_yaw_rad": _wrap(planned.camera_yaw),
            "camera_pitch_rad": cam_pitch, "plan_camera_pitch_rad": planned.camera_pitch,
            "yaw_error_deg": np.degrees(_wrap(flown.quad_yaw - planned.quad_yaw)),
            "gimbal_pitch_error_deg": np.degrees(flown.gimbal_pitch - planned.gimbal_pitch),
            "gimbal_yaw_error_deg": np.degrees(_wrap(flown.gimbal_yaw - planned.gimbal_yaw)),
            "camera_yaw_error_deg": np.degrees(_wrap(cam_yaw - planned.camera_yaw)),
            "camera_pitch_error_deg": np.degrees(cam_pitch - planned.camera_pitch),
            "camera_angle_error_deg": np.degrees(geometry.angle_between(f_fl, f_pl)),
            "reported_gimbal_pitch_rad": getattr(flown, "_reported", np.full((len(tau), 2), np.nan))[:, 0],
            "reported_gimbal_yaw_rad": getattr(flown, "_reported", np.full((len(tau), 2), np.nan))[:, 1],
        }
    )  # fmt: skip
    quantities = [
        ("position_m", "m", "position_error_m"),
        ("horizontal_m", "m", "horizontal_error_m"),
        ("vertical_m", "m", "vertical_error_m"),
        ("yaw_deg", "deg", "yaw_error_deg"),
        ("gimbal_pitch_deg", "deg", "gimbal_pitch_error_deg"),
        ("gimbal_yaw_deg", "deg", "gimbal_yaw_error_deg"),
        ("camera_yaw_deg", "deg", "camera_yaw_error_deg"),
        ("camera_pitch_deg", "deg", "camera_pitch_error_deg"),
        ("camera_angle_deg", "deg", "camera_angle_error_deg"),
    ]
    table = pd.DataFrame(
        [
            {"quantity": q, "unit": u, "rms": _rms(samples[c].to_numpy()), "max": _max(samples[c].to_numpy()),
             "n": int(np.isfinite(samples[c].to_numpy()).sum())}
            for q, u, c in quantities
        ]
    )  # fmt: skip
    return Comparison(samples=samples, table=table, flown=flown, plan=plan)


def target_angle_error(poses, target_center) -> np.ndarray:
    """Angle (deg, (K,)) between each camera's forward axis and the direction from the
    camera to ``target_center`` (3,) world m — a framing error for a look-at composition.
    ``poses``: anything with ``position``, ``camera_yaw``, ``camera_pitch``."""
    fwd = geometry.forward(np.asarray(poses.camera_yaw), np.asarray(poses.camera_pitch))
    to_target = np.asarray(target_center, float) - np.asarray(poses.position)
    return np.degrees(geometry.angle_between(fwd, to_target))


def render_flown(comparison: Comparison, scene, path, fps: float = 30.0, resolution=(320, 180), **render_kw) -> Path:
    """Render the planned and the flown video side by side into ``path`` (MP4).

    Needs :mod:`studykit.render` (``render_video``, ``side_by_side``); raises FlightError
    naming what is missing when it is not installed.
    """
    try:
        from ..render import render_video, side_by_side
    except ImportError as exc:
        raise FlightError(f"render_flown needs studykit.render (render_video, side_by_side): {exc}") from None
    import tempfile

    path = Path(path)
    with tempfile.TemporaryDirectory(dir=path.parent if path.parent.exists() else None) as tmp:
        planned = render_video(scene, comparison.plan, Path(tmp) / "planned.mp4", fps, resolution, **render_kw)
        flown = render_video(scene, comparison.flown, Path(tmp) / "flown.mp4", fps, resolution, **render_kw)
        return side_by_side(planned, flown, path, labels=("planned", "flown"))
