"""2D target boxes on the screen, and the plain-code refinement path.

A box is ``(u0, v0, u1, v1)`` in screen coordinates (docs/design.md §1: ``u`` right, ``v`` up,
both in [−1, 1], the image centre at (0, 0)) with ``u0 < u1`` and ``v0 < v1``; this is the
layout of :attr:`studykit.shot.Keyframe.target_box`. Widgets and images count pixels from
the top-left corner instead; :func:`pixel_box_to_screen` and :func:`screen_box_to_pixel`
convert between the two at the pixel *edges* (not centres), so that the full image is
exactly (−1, −1, 1, 1).
"""

from __future__ import annotations

import warnings

import numpy as np

from ..errors import IdentifyError, StudykitWarning
from ..geometry import project_world
from ..shot import Keyframe

__all__ = [
    "FULL_SCREEN",
    "check_box",
    "center_box",
    "refine",
    "pixel_box_to_screen",
    "screen_box_to_pixel",
    "projected_box",
    "jitter_box",
    "JITTER_DISTRIBUTIONS",
    "box_area",
]

FULL_SCREEN = (-1.0, -1.0, 1.0, 1.0)

# A box narrower than this (screen units; 1e-6 of the half-width) is "zero area".
_MIN_SIDE = 1e-6


def box_area(box) -> float:
    """Area of a screen box in screen units² (the full screen is 4)."""
    u0, v0, u1, v1 = box
    return max(u1 - u0, 0.0) * max(v1 - v0, 0.0)


def check_box(box, where: str = "box") -> tuple[float, float, float, float]:
    """Validate a screen box and clip it to the screen.

    Raises :class:`IdentifyError` (naming ``where``) when the box is not four finite
    numbers, has ``u0 >= u1`` or ``v0 >= v1`` (zero area or swapped corners) or lies
    entirely outside the screen. A box sticking out of the screen is clipped to it with a
    :class:`StudykitWarning` that gives both boxes.
    """
    try:
        b = np.asarray(box, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise IdentifyError(f"{where}: target box must be four numbers (u0, v0, u1, v1), got {box!r}") from None
    if b.shape != (4,) or not np.all(np.isfinite(b)):
        raise IdentifyError(f"{where}: target box must be four finite numbers (u0, v0, u1, v1), got {box!r}")
    u0, v0, u1, v1 = (float(x) for x in b)
    if not (u1 - u0 > _MIN_SIDE and v1 - v0 > _MIN_SIDE):
        raise IdentifyError(
            f"{where}: target box {b.tolist()} has zero area or swapped corners; expected "
            "(u0, v0, u1, v1) with u0 < u1 and v0 < v1 in screen coordinates (u right, v up, [-1, 1])"
        )
    c = (max(u0, -1.0), max(v0, -1.0), min(u1, 1.0), min(v1, 1.0))
    if not (c[2] - c[0] > _MIN_SIDE and c[3] - c[1] > _MIN_SIDE):
        raise IdentifyError(
            f"{where}: target box {b.tolist()} lies outside the image; the screen is [-1, 1] in u and v"
        )
    if c != (u0, v0, u1, v1):
        warnings.warn(
            f"{where}: target box {b.tolist()} sticks out of the image; clipped to {list(c)}",
            StudykitWarning,
            stacklevel=2,
        )
    return c


def center_box(width_share: float = 1 / 3, height_share: float | None = None) -> tuple[float, float, float, float]:
    """The paper's baseline box: centred on the image, ``width_share`` of its width and
    ``height_share`` (default: the same share) of its height."""
    hs = width_share if height_share is None else height_share
    for name, s in (("width_share", width_share), ("height_share", hs)):
        if not 0.0 < s <= 1.0:
            raise IdentifyError(f"center_box: {name} must be in (0, 1], got {s}")
    return (-width_share, -hs, width_share, hs)


def refine(keyframe: Keyframe, box, *, name: str = "keyframe") -> Keyframe:
    """The keyframe with its ``target_box`` set to the (validated, clipped) ``box``.

    This is the batch path of the paper's step 2 (the user adjusts the proposed box); the
    widget in :mod:`studykit.identify.widget` ends in the same call. ``name`` (e.g.
    ``"shot 'a' keyframe 2"``) is used in error messages.
    """
    if not isinstance(keyframe, Keyframe):
        raise IdentifyError(f"refine: {name} must be a studykit.shot.Keyframe, got {type(keyframe).__name__}")
    return keyframe.replace(target_box=check_box(box, name))


def pixel_box_to_screen(x: float, y: float, width: float, height: float, resolution) -> tuple[float, float, float, float]:
    """Screen box of a pixel rectangle (left ``x``, top ``y``, ``width``, ``height`` px) in an
    image of ``resolution`` (w, h) pixels."""
    w, h = resolution
    return (2.0 * x / w - 1.0, 1.0 - 2.0 * (y + height) / h, 2.0 * (x + width) / w - 1.0, 1.0 - 2.0 * y / h)


def screen_box_to_pixel(box, resolution) -> tuple[float, float, float, float]:
    """Pixel rectangle ``(x, y, width, height)`` of a screen box (inverse of the above)."""
    u0, v0, u1, v1 = box
    w, h = resolution
    x0, x1 = (u0 + 1.0) * w / 2.0, (u1 + 1.0) * w / 2.0
    y0, y1 = (1.0 - v1) * h / 2.0, (1.0 - v0) * h / 2.0
    return (x0, y0, x1 - x0, y1 - y0)


def projected_box(points, keyframe: Keyframe, fov_y: float, aspect: float) -> tuple[float, float, float, float] | None:
    """Screen box around world points (N, 3) seen from ``keyframe``, clipped to the screen;
    ``None`` when no point lies in front of the camera or the box misses the screen.

    Points behind the camera are dropped (a pinhole projection of them is meaningless).
    """
    u, v, depth = project_world(np.asarray(points, float), keyframe.position, keyframe.yaw, keyframe.pitch, fov_y, aspect)
    front = depth > 1e-6
    if not np.any(front):
        return None
    u, v = u[front], v[front]
    box = (max(float(u.min()), -1.0), max(float(v.min()), -1.0), min(float(u.max()), 1.0), min(float(v.max()), 1.0))
    if box[2] - box[0] <= _MIN_SIDE or box[3] - box[1] <= _MIN_SIDE:
        return None
    return box


JITTER_DISTRIBUTIONS = ("gauss", "uniform")


def jitter_box(
    box, noise: float, rng: np.random.Generator, distribution: str = "gauss"
) -> tuple[float, float, float, float]:
    """Simulated user refinement: each edge moved by ``noise`` × the box's size along that
    axis — Gaussian noise with that standard deviation (``"gauss"``) or uniform within ±
    that (``"uniform"``, "± 10 %" for ``noise=0.1``) — then clipped to the screen. The
    result keeps at least a tenth of each original side so the box never collapses."""
    if distribution not in JITTER_DISTRIBUTIONS:
        raise IdentifyError(f"jitter_box: distribution must be one of {JITTER_DISTRIBUTIONS}, got {distribution!r}")
    u0, v0, u1, v1 = box
    wu, wv = u1 - u0, v1 - v0
    if distribution == "gauss":
        du = rng.normal(0.0, noise * wu, 2)
        dv = rng.normal(0.0, noise * wv, 2)
    else:
        du = rng.uniform(-noise * wu, noise * wu, 2)
        dv = rng.uniform(-noise * wv, noise * wv, 2)
    a0, a1 = u0 + du[0], u1 + du[1]
    b0, b1 = v0 + dv[0], v1 + dv[1]
    if a1 - a0 < 0.1 * wu:
        mid = (a0 + a1) / 2.0
        a0, a1 = mid - 0.05 * wu, mid + 0.05 * wu
    if b1 - b0 < 0.1 * wv:
        mid = (b0 + b1) / 2.0
        b0, b1 = mid - 0.05 * wv, mid + 0.05 * wv
    out = (max(a0, -1.0), max(b0, -1.0), min(a1, 1.0), min(b1, 1.0))
    if out[2] - out[0] <= _MIN_SIDE or out[3] - out[1] <= _MIN_SIDE:
        return tuple(float(x) for x in box)
    return tuple(float(x) for x in out)

