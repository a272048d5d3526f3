"""Per-frame metric work for many frames at once, bit for bit what the one-frame helpers give.

The metrics sample a target cylinder at every video frame and project or ray-cast the
samples; done one frame at a time that is thousands of small NumPy calls per plan (most of
the time of :func:`studykit.metrics.visibility` and of the scene metrics' occlusion). Here
the samples of all frames are built in one broadcast and projected with one stacked
``matmul``. Every element goes through the same floating-point operations in the same order
as :func:`studykit.geometry.cylinder_surface_points` and :func:`studykit.geometry.project_world`
(the camera rotations are even built per frame with the same scalar calls), so the metrics
do not change by a single bit; ``tests/metrics`` checks that against the one-frame helpers.
"""

from __future__ import annotations

import math

import numpy as np

from ..geometry import view_rotation

__all__ = ["cylinder_points_many", "inside_many", "FRAME_CHUNK"]

#: Frames handled per broadcast: bounds the memory of a long clip at a high frame rate
#: (256 frames x 962 samples x 3 floats = 6 MB per array).
FRAME_CHUNK = 256


def cylinder_points_many(centers, radii, heights, n_around: int = 64, n_height: int = 9, n_rings: int = 3) -> np.ndarray:
    """(F, M, 3): :func:`studykit.geometry.cylinder_surface_points` of F cylinders, centres
    (F, 3) m, radii and heights (F,) m; row ``i`` equals that function's result for cylinder
    ``i`` exactly (same operations, same order)."""
    c = np.asarray(centers, float).reshape(-1, 3)
    r = np.asarray(radii, float).reshape(-1)
    h = np.asarray(heights, float).reshape(-1)
    n = len(c)
    a = np.linspace(0.0, 2 * np.pi, n_around, endpoint=False)
    ring = np.stack([np.cos(a), np.zeros_like(a), np.sin(a)], axis=1)
    up_ = np.array([0.0, 1.0, 0.0])
    # np.linspace(-h/2, h/2, n) element by element: start + arange * step, last = stop
    lo, hi = -h / 2, h / 2
    ys = np.linspace(lo, hi, n_height, axis=-1)  # (F, H)
    side = (r[:, None, None, None] * ring[None, None, :, :] + ys[:, :, None, None] * up_).reshape(n, -1, 3)
    radii_k = r[:, None] * np.arange(n_rings) / max(n_rings, 1)  # (F, R)
    signs = np.array([1.0, -1.0])
    offset = (signs[None, :] * h[:, None] / 2)[:, None, :, None, None] * up_  # (F, 1, 2, 1, 3)
    caps = (radii_k[:, :, None, None, None] * ring[None, None, None, :, :] + offset).reshape(n, -1, 3)
    ends = np.zeros((n, 2, 3))
    ends[:, 0, 1] = h / 2
    ends[:, 1, 1] = -h / 2
    return np.concatenate([side, caps, ends], axis=1) + c[:, None, :]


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
