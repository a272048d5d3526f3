"""What a camera sees of a target: the share of the target's surface another object hides.

One test for everyone who asks (the metrics' occlusion, the planner's exact check after a
solve and its choice of where the occlusion term applies, the scene benchmark shots' design):
rays from the camera to samples on the target cylinder from a little above its foot up; a
sample is hidden when its ray first hits the scene before it and outside the target's own
cylinder grown by ``own_margin_m`` (so the target's own walls and roof and the ground at its
foot never count as occluders).
"""

from __future__ import annotations

import numpy as np

from ..geometry import cylinder_points_many

__all__ = ["hidden_fraction"]

# Frames cast at once: bounds the memory of a long clip (256 frames x 962 samples x 3 floats).
_CHUNK = 256


def hidden_fraction(scene, cameras, targets, n_around: int = 24, n_height: int = 5, own_margin_m: float = 0.5,
                    n_rings: int = 2) -> np.ndarray:
    """(F,) share of each target cylinder's surface samples hidden from its camera by another
    object. ``cameras`` (F, 3) m; ``targets`` (F, 5) ``[centre (3), radius, height]`` m; the
    samples: ``n_height`` circles of ``n_around`` on the side, ``n_rings`` on each cap."""
    cams = np.asarray(cameras, float).reshape(-1, 3)
    tg = np.asarray(targets, float).reshape(-1, 5)
    out = np.zeros(len(cams))
    # every frame of a chunk in one cast: the rays and the numbers are the ones of a cast per
    # frame (cylinder_points_many is, element for element, cylinder_surface_points)
    for lo in range(0, len(cams), _CHUNK):
        cam, t = cams[lo:lo + _CHUNK], tg[lo:lo + _CHUNK]
        c, r, h = t[:, 0:3], t[:, 3], t[:, 4]
        # the cylinder from a little above its foot: rays that graze the ground just in front
        # of the foot are the terrain meeting the target, not something hiding it
        lift = np.minimum(0.1 * h + 0.5, h / 2)
        base = c + np.stack([np.zeros_like(lift), lift / 2, np.zeros_like(lift)], axis=1)
        pts = cylinder_points_many(base, r, h - lift, n_around=n_around, n_height=n_height, n_rings=n_rings)
        ray = pts - cam[:, None, :]
        length = np.linalg.norm(ray, axis=-1)
        hits = scene.cast(np.broadcast_to(cam[:, None, :], pts.shape).reshape(-1, 3), ray.reshape(-1, 3))
        shape = pts.shape[:2]
        before = hits.distance.reshape(shape) < length - own_margin_m
        hit = hits.hit.reshape(shape)
        q = np.where(hit[..., None], hits.point.reshape(pts.shape), c[:, None, :])
        radial = np.hypot(q[..., 0] - c[:, None, 0], q[..., 2] - c[:, None, 2])
        own = (radial <= r[:, None] + own_margin_m) & (np.abs(q[..., 1] - c[:, None, 1]) <= h[:, None] / 2 + own_margin_m)
        out[lo:lo + _CHUNK] = np.mean(before & ~own, axis=1)
    return out
