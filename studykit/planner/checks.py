"""Checks around a solve: can each keyframe frame its target at all (before), and does the
solution keep the limits and the target *between* the stages (after).

Before: a 40 m tower 30 m away does not fit a 50° field of view from any orientation. The
visibility term, scaled to be near-hard, then dominates every other term and the optimiser
bends the whole trajectory to reduce a penalty it can never remove. :func:`keyframe_fits`
finds such keyframes from the geometry alone: the largest factor ``s`` by which the target
cylinder, scaled about its centre, still fits inside the safe frame from the keyframe's
position (over every camera pitch within the gimbal range). ``s >= 1`` means it fits.

After: the problem imposes the limits at the N+1 stages only; the model moves smoothly (and
exactly, see :func:`studykit.model.interpolate_stage`) between them. The row table checks the
limits there (:meth:`studykit.planner.instance.ProblemInstance.dense_check`) and
:func:`dense_visibility` checks the target there.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .. import geometry
from ..framing.sampling import dense_samples
from ..shot import Samples, Shot, Trajectory
from . import terms

__all__ = [
    "KeyframeFit",
    "fit_scale",
    "back_off_distance",
    "keyframe_fits",
    "dense_visibility",
]

_PITCH_GRID = 181
_MAX_BACK_OFF_M = 10_000.0


@dataclasses.dataclass(frozen=True)
class KeyframeFit:
    """Whether keyframe ``index`` can frame its whole target.

    ``scale``: the largest factor by which the target (scaled about its centre) fits inside
    the safe frame from the keyframe's position; ``back_off_m``: how far the keyframe would
    have to move away from the target centre (along the line through both) for the whole
    target to fit, 0 when it fits and ``inf`` when no distance does (the gimbal's pitch range)."""

    index: int
    target_name: str | None
    scale: float
    back_off_m: float

    @property
    def fits(self) -> bool:
        return self.scale >= 1.0


def _plane_scale(p_view: np.ndarray, radius: float, height: float, pitch: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Largest scale (M,) of the cylinder about its centre that keeps it inside every plane,
    for view positions ``p_view`` (M, 3) at camera pitches ``pitch`` (M,).

    For a plane with inward normal ``n`` the scaled cylinder's signed distance is
    ``n·p_v − s (h/2 |n·e_v| + r ‖n_h‖)`` (see :mod:`studykit.planner.terms`), so the plane
    allows ``s = n·p_v / (h/2 |n·e_v| + r ‖n_h‖)``."""
    sp, cp = np.sin(pitch), np.cos(pitch)
    out = np.full(len(pitch), np.inf)
    for n in normals:
        centre = p_view @ n
        axis = np.abs(n[0] * sp + n[1] * cp)  # |n · e_v|, e_v = (sin φ, cos φ, 0)
        horizontal = np.sqrt((n[0] * cp - n[1] * sp) ** 2 + n[2] ** 2)
        reach = height / 2 * axis + radius * horizontal
        out = np.minimum(out, np.where(centre > 0, centre / reach, 0.0))
    return np.where(p_view[:, 0] > 0, out, 0.0)


def fit_scale(camera_position, target_vector, fov_y: float, aspect: float, margin: float, pitch_range: tuple[float, float]) -> tuple[float, float, float]:
    """``(scale, yaw, pitch)``: the largest factor by which the cylinder ``target_vector``
    ``[p_t (3), r, h]`` fits the safe frame (image shrunk by ``margin`` screen units) from
    ``camera_position`` (3,), and the camera orientation (rad) that achieves it.

    The camera heads for the target centre (the frustum and the cylinder are both symmetric
    about that vertical plane, and any turn away lowers the centre's depth); the pitch is
    searched on a grid over ``pitch_range``, then on finer grids around the best point
    (to ~1e-6 rad)."""
    c = np.asarray(camera_position, float)
    tv = np.asarray(target_vector, float)
    centre, radius, height = tv[0:3], float(tv[3]), float(tv[4])
    d = centre - c
    yaw = math.atan2(d[2], d[0]) if math.hypot(d[0], d[2]) > 1e-9 else 0.0
    normals = terms.safe_frame_normals(fov_y, aspect, margin)
    lo, hi = pitch_range

    def scale(pitch):
        pitch = np.atleast_1d(np.asarray(pitch, float))
        pv = geometry.world_to_view(centre, c, np.full_like(pitch, yaw), pitch)
        return _plane_scale(np.atleast_2d(pv), radius, height, pitch, normals)

    grid = np.linspace(lo, hi, _PITCH_GRID)
    values = scale(grid)
    best_value, best_pitch = -np.inf, lo
    for _ in range(4):  # each pass narrows the bracket 20-fold: 0.67° -> ~1e-6 rad
        i = int(np.argmax(values))
        if values[i] > best_value:
            best_value, best_pitch = float(values[i]), float(grid[i])
        step = grid[1] - grid[0]
        grid = np.linspace(max(lo, grid[i] - step), min(hi, grid[i] + step), 41)
        values = scale(grid)
    i = int(np.argmax(values))
    if values[i] > best_value:
        best_value, best_pitch = float(values[i]), float(grid[i])
    return best_value, yaw, best_pitch


def back_off_distance(camera_position, target_vector, fov_y: float, aspect: float, margin: float, pitch_range: tuple[float, float]) -> float:
    """Smallest distance (m) to move ``camera_position`` away from the target centre (along
    the line through both) for the whole target to fit; 0 if it fits, ``inf`` if it does
    not within 10 km."""
    from scipy.optimize import brentq

    c = np.asarray(camera_position, float)
    centre = np.asarray(target_vector, float)[0:3]
    away = c - centre
    dist = float(np.linalg.norm(away))
    if dist < 1e-9:
        return math.inf
    away = away / dist

    def excess(delta: float) -> float:
        return fit_scale(c + delta * away, target_vector, fov_y, aspect, margin, pitch_range)[0] - 1.0

    if excess(0.0) >= 0.0:
        return 0.0
    hi = max(1.0, dist)
    while excess(hi) < 0.0:
        hi *= 2.0
        if hi > _MAX_BACK_OFF_M:
            return math.inf
    return float(brentq(excess, 0.0, hi, xtol=0.05))


def keyframe_fits(shot: Shot, margin: float) -> list[KeyframeFit]:
    """:class:`KeyframeFit` of every keyframe with a target (keyframes without one are left
    out)."""
    lim = shot.limits
    pitch_range = (lim.gimbal_pitch_min, lim.gimbal_pitch_max)
    out = []
    for i, kf in enumerate(shot.keyframes):
        if kf.target is None:
            continue
        s, _, _ = fit_scale(kf.position, kf.target.vector, shot.fov_y, shot.aspect, margin, pitch_range)
        back = 0.0 if s >= 1.0 else back_off_distance(kf.position, kf.target.vector, shot.fov_y, shot.aspect, margin, pitch_range)
        out.append(KeyframeFit(index=i, target_name=kf.target.name, scale=s, back_off_m=back))
    return out


def dense_visibility(traj: Trajectory, target_reference, samples_per_stage: int = 4) -> dict:
    """Whether the target cylinder ``target_reference(θ)`` (a callable returning (M, 5)
    ``[p_t, r, h]``) lies wholly inside the real image, at ``samples_per_stage`` samples per
    stage (the stages included).

    Uses the exact plane distances of :func:`studykit.planner.terms.cylinder_plane_distances`
    on the unshrunk frustum (equal to dense surface sampling, see the tests). Returns
    ``{"share": fraction of samples fully visible, "stage_share": the same at the stages,
    "first_crop_time_s": time of the first cropped sample or NaN, "inside": (M,) bool per
    sample, "times": (M,) s, "positions": (M, 3) m, "targets": (M, 5)}``."""
    shot = traj.shot
    times, states, theta = dense_samples(traj, samples_per_stage)
    s = Samples(t=times, states=states, theta=theta, theta_rate=np.zeros_like(theta))
    ft = np.asarray(target_reference(s.theta), float)
    pv = geometry.world_to_view(ft[:, 0:3], s.position, s.camera_yaw, s.camera_pitch)
    normals = terms.safe_frame_normals(shot.fov_y, shot.aspect, 0.0)
    d = terms.cylinder_plane_distances(pv, ft[:, 3], ft[:, 4], s.camera_pitch, normals)
    # relative tolerance: the solver stops at 1e-6-ish residuals of the penalty
    inside = (pv[:, 0] > 0) & np.all(d >= -1e-6 * np.linalg.norm(pv, axis=1)[:, None], axis=1)
    stage = inside[::samples_per_stage]
    crop = np.flatnonzero(~inside)
    return {
        "share": float(np.mean(inside)),
        "stage_share": float(np.mean(stage)),
        "first_crop_time_s": float(times[crop[0]]) if len(crop) else float("nan"),
        "inside": inside,
        "times": times,
        "positions": s.position,
        "targets": ft,
    }
