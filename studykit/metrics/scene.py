"""Scene metrics of a trajectory, measured at video frames with open3d's exact queries (never
the planner's distance grid):

* :func:`clearance` — signed distance (m) from the camera to the nearest scene triangle per
  frame; the minimum, when and where, and which object;
* :func:`occlusion` — per frame, the share of the target cylinder's surface samples (from
  10 % of its height + 0.5 m above its foot up) hidden behind *another* object: the ray from the camera to the sample first hits the scene before
  the sample and outside the target's cylinder (grown by ``own_margin_m``, so that the
  target's own walls, roof and the ground at its foot never count as occluders); a frame is
  *occluded* when that share exceeds ``threshold``;
* :func:`keyframe_occlusion` — the same at the keyframes, from their own views;
* :func:`scene_summary` — the columns :func:`studykit.metrics.summary` adds with ``scene=``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import ShotError
from ..scene import Scene
from ..scene import distance as sd
from ..shot import Shot, Trajectory
from ..scene.sight import hidden_fraction

__all__ = ["ClearanceResult", "OcclusionResult", "clearance", "occlusion", "keyframe_occlusion", "hidden_fraction", "scene_summary"]

#: A frame is occluded when more than this share of the target's samples is hidden.
OCCLUDED_THRESHOLD = 0.2


@dataclasses.dataclass(frozen=True)
class ClearanceResult:
    """``t`` (F,) s, ``distance_m`` (F,) signed (negative inside geometry); the minimum
    ``min_m`` at ``time_s`` and ``point`` (3,) m, nearest to ``object_name``."""

    t: np.ndarray
    distance_m: np.ndarray
    min_m: float
    time_s: float
    point: np.ndarray
    object_name: str


@dataclasses.dataclass(frozen=True)
class OcclusionResult:
    """``t`` (F,) s, ``hidden_fraction`` (F,) of the target's samples hidden by another
    object, ``occluded`` (F,) bool (``hidden_fraction > threshold``)."""

    t: np.ndarray
    hidden_fraction: np.ndarray
    occluded: np.ndarray

    @property
    def share(self) -> float:
        """Share of frames with the target occluded."""
        return float(np.mean(self.occluded)) if len(self.occluded) else 0.0


def _check(traj, scene, where: str) -> Shot:
    if not isinstance(traj, Trajectory):
        raise ShotError(f"{where}: expected a Trajectory, got {type(traj).__name__}")
    if not isinstance(scene, Scene):
        raise ShotError(f"{where}: scene must be a studykit.scene.Scene, got {type(scene).__name__}")
    return traj.shot


def clearance(traj: Trajectory, scene, fps: float = 30.0) -> ClearanceResult:
    """The camera's clearance to ``scene`` at every video frame (exact distances)."""
    _check(traj, scene, "metrics.clearance")
    smp = traj.resample(fps)
    d = sd.signed_distance(scene, smp.position)
    k = int(np.argmin(d))
    near = sd.nearest(scene, smp.position[k])
    return ClearanceResult(t=smp.t, distance_m=d, min_m=float(d[k]), time_s=float(smp.t[k]), point=smp.position[k],
                           object_name=near.object_names(scene)[0])


def occlusion(traj: Trajectory, scene, fps: float = 30.0, threshold: float = OCCLUDED_THRESHOLD, **sampling) -> OcclusionResult:
    """Per video frame, how much of the interpolated target ``f_t(θ)`` another object hides."""
    from . import _references

    shot = _check(traj, scene, "metrics.occlusion")
    if shot is None or not shot.has_targets:
        raise ShotError("metrics.occlusion: the trajectory's shot has no targets")
    targets, _ = _references(traj, "keep")
    smp = traj.resample(fps)
    frac = hidden_fraction(scene, smp.position, targets(smp.theta), **sampling)
    return OcclusionResult(t=smp.t, hidden_fraction=frac, occluded=frac > threshold)


def keyframe_occlusion(shot: Shot, scene, **sampling) -> np.ndarray:
    """(K,) hidden fraction of each keyframe's target from the keyframe's position."""
    if not shot.has_targets:
        raise ShotError(f"shot {shot.shot_id!r}: keyframe_occlusion needs a target on every keyframe")
    return hidden_fraction(scene, shot.positions, np.stack([kf.target.vector for kf in shot.keyframes]), **sampling)


def scene_summary(traj: Trajectory, scene, fps: float = 30.0, fully_visible=None) -> dict:
    """``min_clearance_m`` (and ``_time_s``, ``_object``), ``occluded_share``,
    ``hidden_fraction_mean``, ``keyframes_unoccluded`` and ``visible_unoccluded_share`` (fully
    in frame and not occluded; ``fully_visible`` (F,) from :func:`studykit.metrics.visibility`
    at the same ``fps``, computed when not given)."""
    cl = clearance(traj, scene, fps)
    row = {"min_clearance_m": cl.min_m, "min_clearance_time_s": cl.time_s, "min_clearance_object": cl.object_name}
    shot = traj.shot
    if shot is not None and shot.has_targets:
        occ = occlusion(traj, scene, fps)
        if fully_visible is None:
            from . import visibility

            fully_visible = visibility(traj, fps).fully_visible
        row.update(
            occluded_share=occ.share,
            hidden_fraction_mean=float(np.mean(occ.hidden_fraction)),
            keyframes_unoccluded=bool(np.all(keyframe_occlusion(shot, scene) <= OCCLUDED_THRESHOLD)),
            visible_unoccluded_share=float(np.mean(np.asarray(fully_visible, bool) & ~occ.occluded)),
        )
    return row
