"""Bounding cylinders of point clusters (paper Appendix F with docs/design.md correction 5) and
the exact volume IoU of two vertical cylinders.

Appendix F takes the two points of a cluster that are farthest apart horizontally (in x/z),
puts the cylinder's axis through their midpoint and calls their distance the radius. That
distance is the *diameter*: we use half of it. The farthest pair always lies on the convex
hull of the x/z coordinates, so we search the hull's vertices only (O(n log n + h²) instead
of O(n²)). Height is the vertical extent and the centre sits at mid-height.

The Appendix-F cylinder need not contain every point (for an equilateral triangle it misses
the corners' neighbourhood); ``method="enclosing"`` gives the smallest enclosing circle
instead, for callers who need containment.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from ..errors import IdentifyError
from ..shot import Target

__all__ = ["fit_cylinder", "farthest_pair_xz", "cylinder_iou", "cylinder_volume", "FIT_METHODS"]

#: Cylinder fit rules: ``appendix-f`` (paper, radius = half the largest horizontal spread,
#: axis through the midpoint of the farthest pair) and ``enclosing`` (smallest enclosing circle).
FIT_METHODS = ("appendix-f", "enclosing")


def _as_points(points, where: str) -> np.ndarray:
    try:
        p = np.asarray(points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise IdentifyError(f"{where}: points must be an (N, 3) array of numbers") from exc
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] == 0:
        raise IdentifyError(f"{where}: points must have shape (N, 3) with N >= 1, got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise IdentifyError(f"{where}: points contain NaN or inf (drop ray misses before fitting)")
    return p


def _hull_vertices_xz(xz: np.ndarray) -> np.ndarray:
    """Indices of the x/z convex hull's vertices; all points when the set is degenerate."""
    if len(xz) < 3:
        return np.arange(len(xz))
    try:
        return ConvexHull(xz).vertices
    except QhullError:
        # Collinear or coincident points: the farthest pair is among the extremes along the
        # line, which the brute-force search over the unique points finds.
        _, idx = np.unique(np.round(xz, 12), axis=0, return_index=True)
        return idx


def farthest_pair_xz(points) -> tuple[int, int, float]:
    """Indices ``(i, j)`` of the two points (N, 3) farthest apart in x/z, and that distance (m)."""
    p = _as_points(points, "farthest_pair_xz")
    xz = p[:, [0, 2]]
    hull = _hull_vertices_xz(xz)
    h = xz[hull]
    d2 = np.sum((h[:, None, :] - h[None, :, :]) ** 2, axis=-1)
    a, b = np.unravel_index(int(np.argmax(d2)), d2.shape)
    return int(hull[a]), int(hull[b]), float(math.sqrt(d2[a, b]))


def _circle_two(a, b):
    c = (a + b) / 2.0
    return c, float(np.linalg.norm(a - c))


def _circle_three(a, b, c):
    d = 2.0 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
    if abs(d) < 1e-15:
        # collinear: the circle on the two farthest points
        pairs = [(a, b), (a, c), (b, c)]
        return max((_circle_two(p, q) for p, q in pairs), key=lambda t: t[1])
    sa, sb, sc = a @ a, b @ b, c @ c
    ux = (sa * (b[1] - c[1]) + sb * (c[1] - a[1]) + sc * (a[1] - b[1])) / d
    uy = (sa * (c[0] - b[0]) + sb * (a[0] - c[0]) + sc * (b[0] - a[0])) / d
    centre = np.array([ux, uy])
    return centre, float(np.linalg.norm(a - centre))


def _enclosing_circle(xz: np.ndarray, seed: int = 0) -> tuple[np.ndarray, float]:
    """Smallest enclosing circle (Welzl's algorithm, iterative, expected O(n))."""
    pts = xz[np.random.default_rng(seed).permutation(len(xz))]
    tol = 1e-9
    c, r = pts[0].copy(), 0.0
    for i in range(1, len(pts)):
        if np.linalg.norm(pts[i] - c) <= r + tol:
            continue
        c, r = pts[i].copy(), 0.0
        for j in range(i):
            if np.linalg.norm(pts[j] - c) <= r + tol:
                continue
            c, r = _circle_two(pts[i], pts[j])
            for k in range(j):
                if np.linalg.norm(pts[k] - c) > r + tol:
                    c, r = _circle_three(pts[i], pts[j], pts[k])
    return c, r


def fit_cylinder(
    points,
    *,
    method: str = "appendix-f",
    min_size: float = 1e-3,
    name: str | None = None,
    object_id: int | None = None,
) -> Target:
    """Vertical bounding cylinder of a cluster ``points`` (N, 3) m as a :class:`Target`.

    ``appendix-f``: radius = half the largest x/z distance between two points, axis through
    their midpoint; ``enclosing``: smallest enclosing circle of the x/z coordinates. Height
    = max(y) − min(y), centre at min(y) + height/2. Radius and height are floored at
    ``min_size`` m so that a single point or a flat roof still gives a valid Target.
    """
    if method not in FIT_METHODS:
        raise IdentifyError(f"fit_cylinder: method must be one of {FIT_METHODS}, got {method!r}")
    if not min_size > 0:
        raise IdentifyError(f"fit_cylinder: min_size must be > 0 m, got {min_size}")
    p = _as_points(points, "fit_cylinder")
    xz = p[:, [0, 2]]
    if method == "appendix-f":
        i, j, spread = farthest_pair_xz(p)
        centre_xz = (xz[i] + xz[j]) / 2.0
        radius = spread / 2.0
    else:
        hull = _hull_vertices_xz(xz)
        centre_xz, radius = _enclosing_circle(xz[hull])
    y0, y1 = float(p[:, 1].min()), float(p[:, 1].max())
    height = max(y1 - y0, min_size)
    centre = np.array([centre_xz[0], y0 + (y1 - y0) / 2.0, centre_xz[1]])
    return Target(center=centre, radius=max(radius, min_size), height=height, name=name, object_id=object_id)


def cylinder_volume(target: Target) -> float:
    """Volume (m³) of a target's cylinder."""
    return math.pi * target.radius**2 * target.height


def _lens_area(r1: float, r2: float, d: float) -> float:
    """Area of the intersection of two discs with radii r1, r2 and centre distance d."""
    if d >= r1 + r2:
        return 0.0
    if d <= abs(r1 - r2):
        return math.pi * min(r1, r2) ** 2
    a1 = r1 * r1 * math.acos(np.clip((d * d + r1 * r1 - r2 * r2) / (2 * d * r1), -1.0, 1.0))
    a2 = r2 * r2 * math.acos(np.clip((d * d + r2 * r2 - r1 * r1) / (2 * d * r2), -1.0, 1.0))
    k = 0.5 * math.sqrt(max((-d + r1 + r2) * (d + r1 - r2) * (d - r1 + r2) * (d + r1 + r2), 0.0))
    return a1 + a2 - k


def cylinder_iou(a: Target, b: Target) -> float:
    """Exact volume intersection over union of two vertical cylinders, in [0, 1].

    Both axes are vertical, so the intersection is a right prism: (overlap of the height
    intervals) × (area of the lens where the two base discs overlap).
    """
    overlap_y = min(a.top[1], b.top[1]) - max(a.bottom[1], b.bottom[1])
    if overlap_y <= 0:
        return 0.0
    d = float(np.hypot(a.center[0] - b.center[0], a.center[2] - b.center[2]))
    inter = overlap_y * _lens_area(a.radius, b.radius, d)
    union = cylinder_volume(a) + cylinder_volume(b) - inter
    return float(min(max(inter / union, 0.0), 1.0))
