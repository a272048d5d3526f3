"""Pre-flight checks of a plan: within the vehicle's limits and inside the geofence.

Both raise :class:`~studykit.errors.FlightError` naming the check, the plan time and the
value against its bound, before anything is sent to a vehicle.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import FlightError
from ..model import VehicleLimits
from ..shot import Trajectory
from .setpoints import world_to_ned

__all__ = ["Geofence", "LimitPeak", "check_limits", "check_geofence", "check_scene_clearance", "limit_peaks"]

# Relative slack for limits: a plan solved to tolerance may touch a bound by a hair.
_LIMIT_SLACK = 0.02


@dataclasses.dataclass(frozen=True)
class Geofence:
    """A vertical cylinder about home: horizontal ``radius_m`` and an altitude band
    ``[min_altitude_m, max_altitude_m]`` above home (m)."""

    radius_m: float = 150.0
    min_altitude_m: float = 1.0
    max_altitude_m: float = 120.0

    def __post_init__(self) -> None:
        for name in ("radius_m", "min_altitude_m", "max_altitude_m"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise FlightError(f"Geofence.{name} must be a finite number, got {v!r}")
        if self.radius_m <= 0:
            raise FlightError(f"Geofence.radius_m must be > 0, got {self.radius_m}")
        if not self.min_altitude_m < self.max_altitude_m:
            raise FlightError(
                f"Geofence.min_altitude_m ({self.min_altitude_m}) must be below max_altitude_m ({self.max_altitude_m})"
            )

    def violations(self, ned: np.ndarray) -> np.ndarray:
        """Boolean mask (K,) of NED positions (K, 3) outside the fence."""
        ned = np.atleast_2d(ned)
        horizontal = np.hypot(ned[:, 0], ned[:, 1])
        alt = -ned[:, 2]
        return (horizontal > self.radius_m) | (alt < self.min_altitude_m) | (alt > self.max_altitude_m)


def _times(traj: Trajectory, dt: float = 0.05) -> np.ndarray:
    n = max(2, int(math.ceil(traj.end_time / dt)) + 1)
    return np.linspace(traj.t[0], traj.t[-1], n)


def check_geofence(traj: Trajectory, home, fence: Geofence) -> None:
    """Raise if any point of ``traj`` (sampled every 50 ms) leaves ``fence`` about ``home``."""
    times = _times(traj)
    ned = world_to_ned(traj.sample(times).position, home)
    bad = fence.violations(ned)
    if bad.any():
        i = int(np.argmax(bad))
        n, e, d = ned[i]
        raise FlightError(
            f"geofence: the plan leaves the fence at t = {times[i] - traj.t[0]:.2f} s: "
            f"{math.hypot(n, e):.1f} m from home (radius {fence.radius_m:.1f} m), altitude {-d:.1f} m "
            f"(band [{fence.min_altitude_m:.1f}, {fence.max_altitude_m:.1f}] m); "
            "move home, enlarge the fence (Geofence(radius_m=..., ...)) or change the plan"
        )


@dataclasses.dataclass(frozen=True)
class LimitPeak:
    """The largest value of one limited quantity over a plan.

    ``value`` and ``bound`` in ``unit`` (SI, angles in degrees for the message), ``time_s``
    from the plan's start, ``source`` the parameter or VehicleLimits field of the bound,
    ``power`` how the quantity scales when the plan is slowed down by a factor k (divides by
    k**power: 1 for speeds and rates, 2 for accelerations; 0 for ranges time cannot fix).
    """

    quantity: str
    value: float
    bound: float
    time_s: float
    unit: str
    source: str
    power: int

    @property
    def exceeded(self) -> bool:
        if self.power == 0:
            return self.value > self.bound + 0.5  # degrees of range
        return self.value > self.bound + max(abs(self.bound) * _LIMIT_SLACK, 1e-6)

    def message(self) -> str:
        return (
            f"limits: the plan's {self.quantity} is {self.value:.2f} {self.unit} at t = {self.time_s:.2f} s, "
            f"above {self.bound:.2f} {self.unit} allowed by {self.source}"
        )


def limit_peaks(traj: Trajectory, limits: VehicleLimits | None = None, envelope=None) -> list[LimitPeak]:
    """Peaks (sampled every 50 ms) of every quantity the vehicle limits: speed, vertical
    speed, acceleration, yaw and gimbal rates, gimbal range; with ``envelope`` (a
    :class:`~studykit.flight.params.VehicleEnvelope`) also horizontal and vertical
    acceleration, climb and descent speed against the vehicle's parameters."""
    if envelope is not None:
        lim = envelope.limits
        src = envelope.source
    else:
        lim = limits or (traj.shot.limits if traj.shot is not None else VehicleLimits())
        src = lambda name: f"VehicleLimits.{name}"  # noqa: E731
    if not isinstance(lim, VehicleLimits):
        raise FlightError(f"limits must be VehicleLimits, got {type(lim).__name__}")
    times = _times(traj)
    rel = times - traj.t[0]
    s = traj.sample(times)
    v, a = s.velocity, s.acceleration  # world frame, y up

    def peak(quantity, values, bound, unit, source, power):
        i = int(np.argmax(values))
        return LimitPeak(quantity, float(values[i]), float(bound), float(rel[i]), unit, source, power)

    deg = math.degrees
    out = [
        peak("speed", np.linalg.norm(v, axis=1), lim.max_speed, "m/s", src("max_speed"), 1),
        peak("vertical speed", np.abs(v[:, 1]), lim.max_vertical_speed, "m/s", src("max_vertical_speed"), 1),
        peak("acceleration", np.linalg.norm(a, axis=1), lim.max_acceleration, "m/s²", src("max_acceleration"), 2),
        peak("yaw rate", np.degrees(np.abs(s.quad_yaw_rate)), deg(lim.max_yaw_rate), "°/s", src("max_yaw_rate"), 1),
        peak("gimbal pitch rate", np.degrees(np.abs(s.gimbal_pitch_rate)), deg(lim.max_gimbal_pitch_rate), "°/s",
             src("max_gimbal_pitch_rate"), 1),
        peak("gimbal yaw rate", np.degrees(np.abs(s.gimbal_yaw_rate)), deg(lim.max_gimbal_yaw_rate), "°/s",
             src("max_gimbal_yaw_rate"), 1),
        peak("gimbal yaw", np.degrees(np.abs(s.gimbal_yaw)), deg(lim.gimbal_yaw_max), "°", src("gimbal_yaw_max"), 0),
        peak("gimbal pitch", np.degrees(s.gimbal_pitch), deg(lim.gimbal_pitch_max), "°", src("gimbal_pitch_max"), 0),
        peak("gimbal pitch (down)", -np.degrees(s.gimbal_pitch), -deg(lim.gimbal_pitch_min), "° below horizon",
             src("gimbal_pitch_min"), 0),
    ]  # fmt: skip
    if envelope is not None:
        e = envelope
        out += [
            peak("horizontal acceleration", np.hypot(a[:, 0], a[:, 2]), e.max_horizontal_acceleration, "m/s²",
                 src("max_horizontal_acceleration"), 2),
            peak("vertical acceleration", np.abs(a[:, 1]), e.max_vertical_acceleration, "m/s²",
                 src("max_vertical_acceleration"), 2),
            peak("climb speed", v[:, 1], e.max_climb_speed, "m/s", src("max_climb_speed"), 1),
            peak("descent speed", -v[:, 1], e.max_descent_speed, "m/s", src("max_descent_speed"), 1),
        ]  # fmt: skip
    return out


def check_limits(traj: Trajectory, limits: VehicleLimits | None = None, envelope=None) -> None:
    """Raise if ``traj`` exceeds ``limits`` (default: its shot's, else ``VehicleLimits()``)
    or, when given, the vehicle's ``envelope`` read from its parameters: the message names
    the quantity, the planned value, the plan time and the parameter of the bound."""
    for p in limit_peaks(traj, limits, envelope):
        if p.exceeded:
            hint = "re-plan with the vehicle's limits, or retime the plan (ReplayOptions(retime=...), --retime)"
            if p.power == 0:
                hint = "re-plan within the gimbal's range"
            raise FlightError(f"{p.message()}; {hint}")


def check_scene_clearance(traj: Trajectory, scene=None, dt: float = 0.05) -> None:
    """Refuse a plan that comes closer to the scene it was planned in than the clearance it
    was planned with (``traj.stats["scene_name"]`` / ``["scene_clearance_m"]``, written by
    ``plan(..., scene=...)``), sampled every ``dt`` s with exact distances. Plans that name no
    scene pass; ``scene`` (a Scene or reference) overrides the one the plan names."""
    name = traj.stats.get("scene_name")
    if scene is None and not name:
        return
    from ..scene import distance as sd
    from ..scene import resolve

    clearance = float(traj.stats.get("scene_clearance_m", 0.0))
    try:
        world = resolve(scene if scene is not None else name, where="plan stats['scene_name']")
    except Exception as exc:  # any reason the scene cannot be built: refuse, saying which
        raise FlightError(
            f"pre-flight scene clearance: the plan was made in scene {name!r}, which cannot be loaded ({exc}); pass the "
            f"scene explicitly to check the plan against it"
        ) from exc
    t = _times(traj, dt)
    pos = traj.sample(t).position
    d = sd.signed_distance(world, pos)
    k = int(np.argmin(d))
    if d[k] < clearance - 0.05:
        near = sd.nearest(world, pos[k]).object_names(world)[0]
        raise FlightError(
            f"pre-flight scene clearance: at t = {t[k]:.1f} s the plan passes {d[k]:.2f} m from {near!r} in scene "
            f"{world.name!r}, closer than the {clearance:g} m it was planned to keep; re-plan it with the scene"
        )
