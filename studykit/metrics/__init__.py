"""The numbers every comparison reports (docs/design.md §4): pure functions on trajectories.

They measure any trajectory — planned, flown or imported — against the shot's framing
references (:mod:`studykit.framing`), never against the planner's internals.

All per-frame metrics evaluate the trajectory at video frames (``Trajectory.resample(fps)``,
exact for the model) against the shot's references at each frame's progress θ:

* :func:`framing_error` — angle (deg) between the camera-to-target-centre direction and the
  desired direction of the composition rule, and the screen distance between the projected
  target centre and the desired screen point;
* :func:`intent_error` — the same against the keyframes' ``intended_screen``;
* :func:`visibility` — share of frames in which the whole target cylinder, sampled densely on
  its surface, lies inside the image;
* :func:`smoothness` / :func:`jerk_cost` — integrated squared jerk (exact for the model);
* :func:`feasibility` — peak speed, acceleration, jerk, input and rates against the limits;
* :func:`discrepancy` — the paper's §8.1 distance between two trajectories of a shot;
* :func:`summary` — one row of all of these.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from .. import geometry
from ..errors import ShotError
from ..framing import reference
from ..framing.sampling import limit_peaks
from ..geometry import cylinder_surface_points
from ..model import STATE, VehicleLimits
from ..shot import Samples, Shot, Trajectory
from ._frames import FRAME_CHUNK, cylinder_points_many, inside_many

__all__ = [
    "FrameErrors",
    "VisibilityResult",
    "keyframe_knots",
    "cylinder_surface_points",
    "cylinder_fully_visible",
    "framing_error",
    "intent_error",
    "visibility",
    "jerk_cost",
    "smoothness",
    "feasibility",
    "discrepancy",
    "summary",
]


@dataclasses.dataclass(frozen=True)
class FrameErrors:
    """Per-frame errors: ``t`` (F,) s, ``angle_deg`` (F,), ``screen_distance`` (F,) in screen
    units (NaN where the target is behind the camera)."""

    t: np.ndarray
    angle_deg: np.ndarray
    screen_distance: np.ndarray

    @property
    def median_deg(self) -> float:
        return float(np.median(self.angle_deg))

    @property
    def p95_deg(self) -> float:
        return float(np.percentile(self.angle_deg, 95))

    @property
    def max_deg(self) -> float:
        return float(np.max(self.angle_deg))


@dataclasses.dataclass(frozen=True)
class VisibilityResult:
    """``fully_visible`` (F,) bool per frame, ``inside_fraction`` (F,) of the surface samples
    inside the image, and ``share`` = fraction of frames fully visible."""

    t: np.ndarray
    fully_visible: np.ndarray
    inside_fraction: np.ndarray

    @property
    def share(self) -> float:
        return float(np.mean(self.fully_visible))


def _shot_of(traj: Trajectory) -> Shot:
    if not isinstance(traj, Trajectory):
        raise ShotError(f"metrics: expected a Trajectory, got {type(traj).__name__}")
    if traj.shot is None:
        raise ShotError("metrics: trajectory.shot is None; the metrics need the shot it was planned for")
    return traj.shot


def _frames(traj: Trajectory, fps: float) -> Samples:
    return traj.resample(fps)


def _inside(points, camera_position, yaw, pitch, fov_y, aspect) -> np.ndarray:
    u, v, depth = geometry.project_world(points, camera_position, yaw, pitch, fov_y, aspect)
    with np.errstate(invalid="ignore"):
        return (depth > 0) & (np.abs(u) <= 1.0) & (np.abs(v) <= 1.0)


def cylinder_fully_visible(center, radius, height, camera_position, yaw, pitch, fov_y, aspect, **sampling) -> bool:
    """Whether every surface sample of the cylinder projects inside the image."""
    pts = cylinder_surface_points(center, radius, height, **sampling)
    return bool(np.all(_inside(pts, camera_position, yaw, pitch, fov_y, aspect)))


def keyframe_knots(traj: Trajectory) -> np.ndarray:
    """Progress θ (K,) m of each keyframe in ``traj``: what its planner recorded in
    ``stats["keyframe_theta"]`` (a route with via-points), else the chord-length knots of the
    keyframes (:func:`studykit.framing.reference.chord_knots`)."""
    shot = _shot_of(traj)
    knots = traj.stats.get("keyframe_theta")
    if knots is None:
        return reference.chord_knots(shot.positions)
    knots = np.asarray(knots, float)
    if knots.shape != (len(shot.keyframes),):
        raise ShotError(
            f"metrics: trajectory.stats['keyframe_theta'] must hold {len(shot.keyframes)} values (one per keyframe), "
            f"got shape {knots.shape}"
        )
    return knots


def _references(traj: Trajectory, rule: str):
    shot, knots = _shot_of(traj), keyframe_knots(traj)
    return reference.target_spline(shot, knots=knots), reference.direction_spline(shot, rule, knots=knots)


def _rule_of(traj: Trajectory, rule: str | None) -> str:
    return rule if rule is not None else str(traj.stats.get("composition_rule", "thirds"))


def _direction_errors(smp: Samples, shot: Shot, target_center: np.ndarray, desired_view: np.ndarray) -> FrameErrors:
    pv = geometry.world_to_view(target_center, smp.position, smp.camera_yaw, smp.camera_pitch)
    vd = desired_view / np.linalg.norm(desired_view, axis=1, keepdims=True)
    angle = np.degrees(geometry.angle_between(pv, vd))
    u, v = geometry.project(pv, shot.fov_y, shot.aspect)
    du, dv = geometry.project(vd, shot.fov_y, shot.aspect)
    dist = np.where(pv[:, 0] > 0, np.hypot(u - du, v - dv), np.nan)
    return FrameErrors(t=smp.t, angle_deg=angle, screen_distance=dist)


def framing_error(traj: Trajectory, fps: float = 30.0, rule: str | None = None) -> FrameErrors:
    """Framing error per video frame against the composition ``rule`` (default: the rule the
    trajectory was planned with, else ``thirds``)."""
    shot = _shot_of(traj)
    targets, dirs = _references(traj, _rule_of(traj, rule))
    smp = _frames(traj, fps)
    return _direction_errors(smp, shot, targets(smp.theta)[:, 0:3], dirs(smp.theta))


def intent_error(traj: Trajectory, fps: float = 30.0) -> FrameErrors | None:
    """Error against the participant's ``intended_screen`` (interpolated over θ between the
    keyframes that state one); None when no keyframe states one."""
    from scipy.interpolate import PchipInterpolator

    shot = _shot_of(traj)
    idx = [i for i, kf in enumerate(shot.keyframes) if kf.intended_screen is not None]
    if not idx:
        return None
    knots = keyframe_knots(traj)
    views = np.stack([geometry.unproject(*shot.keyframes[i].intended_screen, shot.fov_y, shot.aspect) for i in idx])
    smp = _frames(traj, fps)
    if len(idx) == 1:
        desired = np.tile(views[0], (len(smp.t), 1))
    else:
        desired = PchipInterpolator(knots[idx], views, axis=0, extrapolate=True)(np.clip(smp.theta, knots[idx[0]], knots[idx[-1]]))
    targets = reference.target_spline(shot, knots=knots)
    return _direction_errors(smp, shot, targets(smp.theta)[:, 0:3], desired)


def visibility(traj: Trajectory, fps: float = 30.0, n_around: int = 64, n_height: int = 9) -> VisibilityResult:
    """Per-frame visibility of the interpolated target cylinder ``f_t(θ)``, by dense sampling."""
    shot = _shot_of(traj)
    targets, _ = _references(traj, "keep")
    smp = _frames(traj, fps)
    ft = targets(smp.theta)
    full = np.zeros(len(smp.t), dtype=bool)
    frac = np.zeros(len(smp.t))
    # all frames of a chunk in one broadcast: the same numbers as one frame at a time (_frames)
    for lo in range(0, len(smp.t), FRAME_CHUNK):
        sl = slice(lo, lo + FRAME_CHUNK)
        pts = cylinder_points_many(ft[sl, 0:3], ft[sl, 3], ft[sl, 4], n_around=n_around, n_height=n_height)
        ins = inside_many(pts, smp.position[sl], smp.camera_yaw[sl], smp.camera_pitch[sl], shot.fov_y, shot.aspect)
        full[sl] = np.all(ins, axis=1)
        frac[sl] = np.mean(ins, axis=1)
    return VisibilityResult(t=smp.t, fully_visible=full, inside_fraction=frac)


def jerk_cost(traj: Trajectory) -> dict[str, float]:
    """Integrated squared jerk, exact for the model (jerk is linear over a stage):
    ``∫ ‖j‖² dt`` linear (m²/s⁵) and angular (rad²/s⁵)."""
    if not isinstance(traj, Trajectory):
        raise ShotError(f"jerk_cost: expected a Trajectory, got {type(traj).__name__}")
    dt = traj.dt[:, None]
    j = traj.states[:-1, STATE.jerks]
    u = traj.inputs
    per_dof = j**2 * dt + j * u * dt**2 + u**2 * dt**3 / 3.0
    return {"jerk_linear": float(per_dof[:, 0:3].sum()), "jerk_angular": float(per_dof[:, 3:6].sum())}


def smoothness(traj: Trajectory) -> dict[str, float]:
    """Smoothness numbers: integrated squared jerk (see :func:`jerk_cost`) and its value per
    second of flight."""
    jc = jerk_cost(traj)
    T = traj.end_time
    return {**jc, "jerk_linear_per_s": jc["jerk_linear"] / T, "jerk_angular_per_s": jc["jerk_angular"] / T}


def feasibility(traj: Trajectory, limits: VehicleLimits | None = None, samples_per_stage: int = 4) -> dict[str, float]:
    """Peak values against the vehicle limits (sampled ``samples_per_stage`` times per stage,
    exactly for the model). ``worst_violation`` is the largest ``value / limit − 1`` (≤ 0 when
    every limit holds), ``worst_quantity`` names it and ``worst_time_s`` says when it peaks."""
    if not isinstance(traj, Trajectory):
        raise ShotError(f"feasibility: expected a Trajectory, got {type(traj).__name__}")
    if not isinstance(samples_per_stage, int) or samples_per_stage < 1:
        raise ShotError(f"feasibility: samples_per_stage must be an integer >= 1, got {samples_per_stage!r}")
    if limits is None:
        limits = traj.shot.limits if traj.shot is not None else VehicleLimits()
    res = limit_peaks(traj, limits, samples_per_stage)
    out: dict[str, Any] = {f"max_{name}": value for name, (value, _, _) in res["peaks"].items()}
    out["min_altitude"] = res["min_altitude"]
    out["worst_violation"] = res["worst_violation"]
    out["worst_quantity"] = res["worst_quantity"]
    out["worst_time_s"] = res["worst_time_s"]
    return out


def discrepancy(traj_a: Trajectory, traj_b: Trajectory, n: int = 101) -> float:
    """``Σ_i ‖p_i − p'_i‖ + angle(q_i, q'_i)`` (m + degrees, paper §8.1) over ``n`` stages at
    the same fractions of each trajectory's duration."""
    if not isinstance(n, int) or n < 2:
        raise ShotError(f"discrepancy: n must be an integer >= 2, got {n!r}")
    frac = np.linspace(0.0, 1.0, n)
    a = traj_a.sample(traj_a.t[0] + frac * traj_a.end_time)
    b = traj_b.sample(traj_b.t[0] + frac * traj_b.end_time)
    dpos = np.linalg.norm(a.position - b.position, axis=1)
    qa = geometry.quaternion_from_yaw_pitch(a.camera_yaw, a.camera_pitch)
    qb = geometry.quaternion_from_yaw_pitch(b.camera_yaw, b.camera_pitch)
    dang = np.degrees(geometry.quaternion_angle(qa, qb))
    return float(np.sum(dpos + dang))


def summary(traj: Trajectory, fps: float = 30.0, rule: str | None = None, *, scene=None) -> dict[str, Any]:
    """One row: method, shot, solver numbers, framing, visibility, smoothness, feasibility;
    with a ``scene`` also clearance and occlusion (:func:`studykit.metrics.scene.scene_summary`)."""
    shot = _shot_of(traj)
    row: dict[str, Any] = {
        "shot_id": shot.shot_id,
        "method": traj.method,
        "success": bool(traj.stats.get("success", True)),
        "solver": traj.stats.get("solver"),
        "iterations": traj.stats.get("iterations"),
        "solve_time_s": traj.stats.get("solve_time_s"),
        "end_time_s": traj.end_time,
    }
    if shot.has_targets:
        fe = framing_error(traj, fps, rule)
        vis = visibility(traj, fps)
        row.update(
            framing_median_deg=fe.median_deg,
            framing_p95_deg=fe.p95_deg,
            framing_max_deg=fe.max_deg,
            screen_distance_median=float(np.nanmedian(fe.screen_distance)),
            visible_share=vis.share,
            min_inside_fraction=float(np.min(vis.inside_fraction)),
        )
        ie = intent_error(traj, fps)
        if ie is not None:
            row.update(intent_median_deg=ie.median_deg, intent_p95_deg=ie.p95_deg)
    if scene is not None:
        from .scene import scene_summary

        row.update(scene_summary(traj, scene, fps, fully_visible=vis.fully_visible if shot.has_targets else None))
    row.update(jerk_cost(traj))
    feas = feasibility(traj)
    row.update(worst_violation=feas["worst_violation"], worst_quantity=feas["worst_quantity"], max_speed=feas["max_speed"])
    return row

