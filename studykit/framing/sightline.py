"""Via-points that keep the target in sight: a reference path that flies around an occluder
instead of through the shadow it casts on the view.

The planner's occlusion term (:mod:`studykit.planner.scene_terms`) linearises the scene's
distance along the lines of sight around its initial guess, the reference path. Where that
path stays long in an occluder's shadow — a tall target behind a row of buildings — the local
term finds no way out: every small move keeps the view blocked. :func:`sight_via` looks for
one before the solve. It samples the reference between the keyframes, and for every run of
samples from which another object hides the target (the metric's test,
:func:`studykit.scene.sight.hidden_fraction`) it tries one shift for the whole run — up, or
sideways across the line of sight, or both, a few sizes — and takes the smallest that clears
every sample of the run and keeps them ``free_m`` from the scene. The shifted samples, eased in
and out over the neighbouring ones, become via-points of their segment (the keyframes stay
knots and are never moved). Runs no shift clears are left to the optimiser.
"""

from __future__ import annotations

import numpy as np

from ..scene import distance as sd
from ..scene.sight import hidden_fraction
from ..shot import Shot
from . import reference

__all__ = ["sight_via", "SHIFT_SIZES_M"]

#: Shift sizes (m) tried, smallest first.
SHIFT_SIZES_M = (3.0, 6.0, 10.0, 15.0, 22.0, 30.0)
# Directions tried (in the frame of the run's mean line of sight: up, across, towards): up;
# across either way; up and across either way.
_DIRECTIONS = ((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (0.7071, 0.7071, 0.0), (-0.7071, 0.7071, 0.0))
# A sample is in shadow above this hidden share (the metric's occluded threshold) and is
# cleared at or below _CLEARED (margin for the motion between the samples).
_SHADOW = 0.2
_CLEARED = 0.05
# Samples per segment; the shift eases in and out over at least _EASE samples and at least
# _RAMP_PER_M metres of path per metre of shift (a gentle bend, not a step in the path).
_PER_SEGMENT = 24
_EASE = 3
_RAMP_PER_M = 4.0
# Every how many shifted samples becomes a via-point.
_STRIDE = 3
# Passes over the path (each looks at the path the previous one made).
_ROUNDS = 3


def sight_via(shot: Shot, scene, via, free_m: float, keyframe_weight=None, min_height_m: float = 0.5) -> dict[int, np.ndarray]:
    """``via`` (``{segment j: points (n, 3)}``, may be empty) with via-points added where the
    reference path loses the target behind another object (see the module docstring). ``free_m``:
    how far the shifted points keep from the scene (m); ``keyframe_weight`` (K,) in [0, 1], linear
    in progress between the keyframes: where the caller cares (below 0.5 the path is left as it
    is, e.g. towards a keyframe whose own view is hidden); shifted
    points stay ``min_height_m`` above y = 0. The segments with no run to shift keep their
    via-points as given."""
    out = {int(j): np.asarray(v, float).reshape(-1, 3) for j, v in (via or {}).items()}
    for _ in range(_ROUNDS):
        # a shift changes the path next to the run (the spline through the new points) and the
        # run's neighbours: look again at the path with the new via-points
        new = _one_round(shot, scene, out, free_m, keyframe_weight, min_height_m)
        if all(j in out and len(new[j]) == len(out[j]) and np.array_equal(new[j], out[j]) for j in new) and new.keys() == out.keys():
            break
        out = new
    return out


def _one_round(shot: Shot, scene, via: dict, free_m: float, keyframe_weight, min_height_m: float) -> dict[int, np.ndarray]:
    """One pass of :func:`sight_via` over the segments of the reference with ``via``."""
    r = reference.route(shot, via or None)
    path = reference.path_spline(shot, r)
    target = reference.target_spline(shot, knots=r.keyframe_knots)
    kt = r.keyframe_knots
    out = dict(via)
    for j in range(len(shot.keyframes) - 1):
        if not np.allclose(shot.keyframes[j].target.vector, shot.keyframes[j + 1].target.vector):
            # a target switch: what the planner frames in between is the interpolation of two
            # objects' cylinders, which stands in the buildings between them — not a view to
            # fly a detour for
            continue
        theta = np.linspace(kt[j], kt[j + 1], _PER_SEGMENT + 2)[1:-1]
        spacing = float(np.mean(np.linalg.norm(np.diff(path(theta), axis=0), axis=1)))
        cams, tgt = path(theta), target(theta)
        weight = np.ones(len(theta)) if keyframe_weight is None else np.interp(theta, kt, np.asarray(keyframe_weight, float))
        hidden = hidden_fraction(scene, cams, tgt, n_around=12, n_height=3, n_rings=1)
        shadow = (hidden > _SHADOW) & (weight >= 0.5)
        if not shadow.any():
            continue
        shift = np.zeros_like(cams)
        for a, b in _runs(shadow):
            d = _shift_for_run(scene, cams[a:b], tgt[a:b], free_m, min_height_m)
            if d is None:
                continue
            ramp = max(_EASE, int(np.ceil(_RAMP_PER_M * np.linalg.norm(d) / max(spacing, 1e-6))))
            lo, hi = max(0, a - ramp), min(len(theta), b + ramp)
            ease = np.ones(hi - lo)
            ease[: a - lo] = (np.arange(a - lo) + 1) / (a - lo + 1)
            if hi - b:
                ease[b - lo:] = (np.arange(hi - b, 0, -1)) / (hi - b + 1)
            shift[lo:hi] = np.where((np.linalg.norm(d * ease[:, None], axis=1) > np.linalg.norm(shift[lo:hi], axis=1))[:, None],
                                    d * ease[:, None], shift[lo:hi])
        moved = np.linalg.norm(shift, axis=1) > 0
        if not moved.any():
            continue
        pts = cams + shift
        # the eased points must keep clear as well; the ones that do not are dropped
        keep = moved & (sd.signed_distance(scene, pts) >= free_m) & (pts[:, 1] >= min_height_m)
        if not keep.any():
            continue
        # every _STRIDE-th shifted sample and the last: the spline through them follows the
        # shifted path, and every via-point costs the problem a spline segment
        idx = np.flatnonzero(keep)
        keep = np.zeros_like(keep)
        keep[np.unique(np.concatenate([idx[::_STRIDE], idx[-1:]]))] = True
        old = via.get(j, np.zeros((0, 3)))
        old_theta = _theta_of(path, theta, old)
        merged_theta = np.concatenate([old_theta, theta[keep]])
        merged = np.concatenate([old, pts[keep]])
        order = np.argsort(merged_theta, kind="stable")
        merged, merged_theta = merged[order], merged_theta[order]
        # a routed via-point near a shifted sample would fold the spline: keep the shifted one
        close = np.zeros(len(merged), bool)
        is_old = np.concatenate([np.ones(len(old), bool), np.zeros(int(keep.sum()), bool)])[order]
        step = (kt[j + 1] - kt[j]) / (_PER_SEGMENT + 1)
        for i in np.flatnonzero(is_old):
            others = ~is_old
            close[i] = bool(np.any(np.abs(merged_theta[others] - merged_theta[i]) < step))
        out[j] = merged[~close]
    return out


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[(start, stop)]`` of the runs of True in ``mask``."""
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def _shift_for_run(scene, cams: np.ndarray, tgt: np.ndarray, free_m: float, min_height_m: float) -> np.ndarray | None:
    """The smallest shift (3,) m (of :data:`SHIFT_SIZES_M` × the directions) that clears the
    target from every camera of the run and keeps them ``free_m`` from the scene; None if none does."""
    sight = tgt[:, 0:3].mean(axis=0) - cams.mean(axis=0)
    sight[1] = 0.0
    norm = float(np.linalg.norm(sight))
    if norm < 1e-6:
        return None
    towards = sight / norm
    across = np.array([-towards[2], 0.0, towards[0]])
    up = np.array([0.0, 1.0, 0.0])
    for size in SHIFT_SIZES_M:
        for a, u, t in _DIRECTIONS:
            d = size * (a * across + u * up + t * towards)
            moved = cams + d
            if np.any(moved[:, 1] < min_height_m) or np.any(sd.signed_distance(scene, moved) < free_m):
                continue
            if np.all(hidden_fraction(scene, moved, tgt, n_around=12, n_height=3, n_rings=1) <= _CLEARED):
                return d
    return None


def _theta_of(path, theta: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Progress (n,) of ``points`` (n, 3) on the segment: that of the nearest of a fine sampling."""
    if len(points) == 0:
        return np.zeros(0)
    fine = np.linspace(theta[0], theta[-1], 200)
    p = path(fine)
    return fine[np.argmin(np.linalg.norm(points[:, None, :] - p[None, :, :], axis=-1), axis=1)]
