"""Overlays drawn on finished frames, and the projected bounding box of a target.

An overlay is a callable ``overlay(image (h, w, 3) uint8, info: FrameInfo) -> None`` that
draws in place; the factories below make them, each optional and composable:
``overlays=(thirds_grid(), target_box(), intended_cross(), method_label())``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .. import geometry
from ..shot import Target
from ._camera import FrameInfo

__all__ = [
    "projected_target_box",
    "cylinder_box_points",
    "current_keyframe",
    "thirds_grid",
    "target_box",
    "intended_cross",
    "method_label",
]

# Circumscribed polygon sides: every cylinder point lies inside the prism over this polygon,
# so the projected prism corners bound the projected cylinder (tested).
_N_SIDES = 32
_NEAR_M = 1e-3


def cylinder_box_points(target: Target, n_sides: int = _N_SIDES) -> np.ndarray:
    """Corners (2 n, 3) of the vertical prism circumscribing the target cylinder."""
    a = 2.0 * math.pi * np.arange(n_sides) / n_sides
    r = target.radius / math.cos(math.pi / n_sides)
    ring = np.stack([r * np.cos(a), np.zeros(n_sides), r * np.sin(a)], axis=1)
    return np.concatenate([target.bottom + ring, target.top + ring])


def projected_target_box(target: Target, position, yaw: float, pitch: float, fov_y: float, aspect: float):
    """Screen box ``(u0, v0, u1, v1)`` that contains every point of the target cylinder.

    The cylinder lies inside a circumscribed 32-sided prism; projecting a convex body that
    is in front of the camera maps it inside the hull of its projected corners, so the
    corners' extremes bound it (conservative by at most 1/cos(pi/32) - 1 = 0.5 % of the
    radius). Returns ``None`` when part of the prism is at or behind the camera plane
    (its image is unbounded). The box is not clipped to the screen.
    """
    pts = cylinder_box_points(target)
    u, v, depth = geometry.project_world(pts, position, yaw, pitch, fov_y, aspect)
    if np.any(depth <= _NEAR_M):
        return None
    return float(u.min()), float(v.min()), float(u.max()), float(v.max())


def current_keyframe(info: FrameInfo):
    """The keyframe of ``info.shot`` (or the trajectory's shot) nearest in progress.

    Keyframe progress is the chord length along the keyframe positions, the same
    parameterisation as the planner's reference spline; without ``theta`` the keyframe
    nearest to the camera position is used.
    """
    shot = info.shot if info.shot is not None else getattr(info.trajectory, "shot", None)
    if shot is None:
        return None
    pos = shot.positions
    if info.theta is not None:
        chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pos, axis=0), axis=1))])
        i = int(np.argmin(np.abs(chord - info.theta)))
    else:
        i = int(np.argmin(np.linalg.norm(pos - info.camera.position, axis=1)))
    return shot.keyframes[i]


def _blend_line(img, p0, p1, color, thickness, alpha, dashed: bool = False, dash_px: int = 10) -> None:
    import cv2

    p0 = np.asarray(p0, float)
    p1 = np.asarray(p1, float)
    # only the strip around the line is blended (a whole-frame copy and blend per line cost
    # ~20 ms at 720p); pixels outside it would blend with themselves and stay as they are
    h, w = img.shape[:2]
    pad = int(thickness) + 2
    x0 = max(int(math.floor(min(p0[0], p1[0]))) - pad, 0)
    y0 = max(int(math.floor(min(p0[1], p1[1]))) - pad, 0)
    x1 = min(int(math.ceil(max(p0[0], p1[0]))) + pad + 1, w)
    y1 = min(int(math.ceil(max(p0[1], p1[1]))) + pad + 1, h)
    if x0 >= x1 or y0 >= y1:
        return
    roi = img[y0:y1, x0:x1]
    layer = roi.copy()
    segments = []
    if dashed:
        length = float(np.linalg.norm(p1 - p0))
        n = max(1, int(length // dash_px))
        for k in range(0, n, 2):
            segments.append((p0 + (p1 - p0) * (k / n), p0 + (p1 - p0) * (min(k + 1, n) / n)))
    else:
        segments.append((p0, p1))
    for a, b in segments:
        (ax, ay), (bx, by) = _pt(a), _pt(b)
        cv2.line(layer, (ax - x0, ay - y0), (bx - x0, by - y0), color, thickness, cv2.LINE_AA)
    np.copyto(roi, (roi * np.float32(1 - alpha) + layer * np.float32(alpha) + np.float32(0.5)).astype(np.uint8))


def _pt(p) -> tuple[int, int]:
    return int(round(float(p[0]))), int(round(float(p[1])))


def _to_px(u, v, w, h):
    col, row = geometry.screen_to_pixel(u, v, w, h)
    return float(col), float(row)


def thirds_grid(color=(255, 255, 255), thickness: int = 1, alpha: float = 0.75, dashed: bool = True) -> Callable:
    """The rule-of-thirds lines (u, v = ±1/3), dashed white by default."""

    def draw(img: np.ndarray, info: FrameInfo) -> None:
        h, w = img.shape[:2]
        for t in (-1.0 / 3.0, 1.0 / 3.0):
            a, b = _to_px(t, 1.0, w, h), _to_px(t, -1.0, w, h)
            _blend_line(img, a, b, color, thickness, alpha, dashed, dash_px=max(4, h // 40))
            a, b = _to_px(-1.0, t, w, h), _to_px(1.0, t, w, h)
            _blend_line(img, a, b, color, thickness, alpha, dashed, dash_px=max(4, h // 40))

    return draw


def target_box(target: Target | Callable | None = None, color=(255, 200, 40), thickness: int = 2) -> Callable:
    """The target's projected bounding box.

    ``target`` is a Target, a callable ``FrameInfo -> Target | None``, or ``None`` for the
    target of the current keyframe of the frame's shot (:func:`current_keyframe`).
    """

    def draw(img: np.ndarray, info: FrameInfo) -> None:
        import cv2

        tgt = target(info) if callable(target) else target
        if tgt is None:
            kf = current_keyframe(info)
            tgt = kf.target if kf is not None else None
        if tgt is None:
            return
        cam = info.camera
        box = projected_target_box(tgt, cam.position, cam.yaw, cam.pitch, cam.fov_y, cam.aspect)
        if box is None:
            return
        h, w = img.shape[:2]
        u0, v0, u1, v1 = (float(np.clip(x, -1.5, 1.5)) for x in box)
        c0, r1 = _to_px(u0, v0, w, h)
        c1, r0 = _to_px(u1, v1, w, h)
        cv2.rectangle(img, _pt((c0, r0)), _pt((c1, r1)), color, thickness, cv2.LINE_AA)

    return draw


def intended_cross(screen=None, color=(255, 60, 60), size_px: int | None = None, thickness: int = 1) -> Callable:
    """A thin cross at the participant's intended screen position (the INTENT question).

    ``screen`` is ``(u, v)``, a callable ``FrameInfo -> (u, v) | None``, or ``None`` for the
    current keyframe's ``intended_screen``.
    """

    def draw(img: np.ndarray, info: FrameInfo) -> None:
        import cv2

        uv = screen(info) if callable(screen) else screen
        if uv is None:
            kf = current_keyframe(info)
            uv = kf.intended_screen if kf is not None else None
        if uv is None:
            return
        h, w = img.shape[:2]
        c, r = _to_px(uv[0], uv[1], w, h)
        s = size_px or max(5, h // 30)
        cv2.line(img, _pt((c - s, r)), _pt((c + s, r)), color, thickness, cv2.LINE_AA)
        cv2.line(img, _pt((c, r - s)), _pt((c, r + s)), color, thickness, cv2.LINE_AA)

    return draw


def method_label(text: str | None = None, color=(255, 255, 255)) -> Callable:
    """A small label in the top-left corner (default: the trajectory's method name)."""

    def draw(img: np.ndarray, info: FrameInfo) -> None:
        import cv2

        label = text if text is not None else getattr(info.trajectory, "method", None)
        if not label:
            return
        h = img.shape[0]
        scale = max(0.35, h / 900.0)
        thick = max(1, int(round(h / 500)))
        (tw, th), base = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, scale, thick)
        pad = max(3, h // 120)
        x, y = pad * 2, pad * 2 + th
        region = img[y - th - pad : y + base + pad, x - pad : x + tw + pad]
        region[...] = (region * 0.45).astype(np.uint8)
        cv2.putText(img, label, (x, y), cv2.FONT_HERSHEY_SIMPLEX, scale, color, thick, cv2.LINE_AA)

    return draw
