"""Composition rules: where on the screen a keyframe's target should be (DESIGN.md §3 item 2).

The paper (Eq. 2) snaps the direction in which a keyframe sees its target to the nearest of
a set ``L`` of desirable screen positions. The rule is a parameter here:

``thirds`` (default)
    the image centre and the four rule-of-thirds intersections ``(±1/3, ±1/3)``;
``thirds-lines``
    snap only ``u`` to the nearest of the vertical lines ``-1/3, 0, +1/3`` and keep ``v``;
``golden``
    the centre and the four golden-section (phi grid) intersections ``(±g, ±g)`` with
    ``g = 2/phi - 1 ≈ 0.236`` (the lines at 38.2 % and 61.8 % of the frame width/height);
``keep``
    no snapping: the keyframe's own framing is the reference.

Screen coordinates are ``u`` right, ``v`` up in [-1, 1] (DESIGN.md §1).
"""

from __future__ import annotations

import math

import numpy as np

from .. import geometry
from ..errors import ShotError

__all__ = ["RULES", "GOLDEN_OFFSET", "candidates", "desired_screen", "desired_direction"]

RULES = ("thirds", "thirds-lines", "golden", "keep")

#: Golden-section lines in screen units: the line at 1/phi ≈ 61.8 % of the frame width lies at
#: u = 2·0.618 - 1 = +0.236, its mirror (38.2 %) at -0.236.
GOLDEN_OFFSET = 2.0 / ((1.0 + math.sqrt(5.0)) / 2.0) - 1.0


def _check_rule(rule: str) -> str:
    if rule not in RULES:
        raise ShotError(f"composition rule must be one of {RULES}, got {rule!r}")
    return rule


def candidates(rule: str) -> np.ndarray:
    """Candidate screen points (M, 2) of a point rule (``thirds`` or ``golden``)."""
    _check_rule(rule)
    if rule == "thirds":
        g = 1.0 / 3.0
    elif rule == "golden":
        g = GOLDEN_OFFSET
    else:
        raise ShotError(f"rule {rule!r} has no fixed candidate set (only 'thirds' and 'golden')")
    return np.array([[0.0, 0.0], [-g, g], [g, g], [-g, -g], [g, -g]])


def desired_screen(uv, rule: str = "thirds", *, fov_y: float | None = None, aspect: float | None = None) -> np.ndarray:
    """Snap screen points ``uv`` (..., 2) to the rule's nearest desirable position.

    With ``fov_y`` (rad) and ``aspect`` given, "nearest" is measured between the unit view
    directions through the points, as in the paper's Eq. 2; without them, as the Euclidean
    distance in screen coordinates. Returns an array of the same shape.
    """
    _check_rule(rule)
    uv = np.asarray(uv, dtype=float)
    if uv.shape[-1:] != (2,):
        raise ShotError(f"desired_screen: uv must have shape (..., 2), got {uv.shape}")
    if not np.all(np.isfinite(uv)):
        raise ShotError("desired_screen: uv must be finite")
    if rule == "keep":
        return uv.copy()
    if rule == "thirds-lines":
        lines = np.array([-1.0 / 3.0, 0.0, 1.0 / 3.0])
        if fov_y is not None and aspect is not None:
            # the horizontal angle of a screen column grows with atan(u tan(fov_x/2))
            tx = aspect * math.tan(fov_y / 2.0)
            dist = np.abs(np.arctan(uv[..., :1] * tx) - np.arctan(lines * tx))
        else:
            dist = np.abs(uv[..., :1] - lines)
        out = uv.copy()
        out[..., 0] = lines[np.argmin(dist, axis=-1)]
        return out
    cand = candidates(rule)
    if fov_y is not None and aspect is not None:
        d = geometry.unproject(uv[..., 0], uv[..., 1], fov_y, aspect)
        c = geometry.unproject(cand[:, 0], cand[:, 1], fov_y, aspect)
        dist = np.linalg.norm(d[..., None, :] - c, axis=-1)
    else:
        dist = np.linalg.norm(uv[..., None, :] - cand, axis=-1)
    return cand[np.argmin(dist, axis=-1)]


def desired_direction(direction_view, rule: str, fov_y: float, aspect: float) -> np.ndarray:
    """Snapped unit view-frame direction (3,) for a camera-to-target direction (3,) in view
    coordinates (x forward). Raises :class:`ShotError` when the target is behind the camera."""
    d = np.asarray(direction_view, dtype=float)
    if d[0] <= 1e-9:
        raise ShotError("the target is behind the camera (view x <= 0); a keyframe must look towards its target")
    if rule == "keep":
        return d / np.linalg.norm(d)
    u, v = geometry.project(d, fov_y, aspect)
    su, sv = desired_screen(np.array([u, v]), rule, fov_y=fov_y, aspect=aspect)
    return geometry.unproject(su, sv, fov_y, aspect)
