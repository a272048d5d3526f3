"""Per-frame metric work for many frames at once, bit for bit what the one-frame helpers give.

The metrics sample a target cylinder at every video frame and project or ray-cast the
samples; done one frame at a time that is thousands of small NumPy calls per plan (most of
the time of :func:`studykit.metrics.visibility` and of the scene metrics' occlusion). Here
the samples of all frames are built in one broadcast and projected with one stacked
``matmul`` (the samples by :func:`studykit.geometry.cylinder_points_many`, which the scene's
sight test shares). Every element goes through the same floating-point operations in the same order
as :func:`studykit.geometry.cylinder_surface_points` and :func:`studykit.geometry.project_world`
(the camera rotations are even built per frame with the same scalar calls), so the metrics
do not change by a single bit; ``tests/metrics`` checks that against the one-frame helpers.
"""

from __future__ import annotations

import math

import numpy as np

from ..geometry import cylinder_points_many, view_rotation

__all__ = ["cylinder_points_many", "inside_many", "FRAME_CHUNK"]

#: Frames handled per broadcast: bounds the memory of a long clip at a high frame rate
#: (256 frames x 962 samples x 3 floats = 6 MB per array).
FRAME_CHUNK = 256


def _rotations(yaw, pitch) -> np.ndarray:
    """(F, 3, 3) world-to-view rotations, each built by the one-camera call (the scalar
    trigonometry of :func:`studykit.geometry.view_rotation`, not a vectorised one that may
    round differently)."""
    return np.stack([view_rotation(y, p) for y, p in zip(np.asarray(yaw).reshape(-1), np.asarray(pitch).reshape(-1))])


def inside_many(points, positions, yaw, pitch, fov_y: float, aspect: float) -> np.ndarray:
    """(F, M) bool: which of each frame's points (F, M, 3) project inside its camera's image
    (positions (F, 3) m, yaw and pitch (F,) rad): ``metrics._inside`` of every frame."""
    pts = np.asarray(points, float)
    d = pts - np.asarray(positions, float)[:, None, :]
    pv = np.matmul(d, _rotations(yaw, pitch).transpose(0, 2, 1))  # per frame: d @ R.T
    ty = math.tan(float(fov_y) / 2.0)  # as geometry.project
    tx = aspect * ty
    x, y, z = pv[..., 0], pv[..., 1], pv[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u, v = (z / x) / tx, (y / x) / ty
        return (x > 0) & (np.abs(u) <= 1.0) & (np.abs(v) <= 1.0)
