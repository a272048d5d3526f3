"""Small analytic meshes the scene, planner and framing tests build their scenes from."""

from __future__ import annotations

import numpy as np

__all__ = ["box"]


def box(x0, x1, y0, y1, z0, z1) -> tuple[np.ndarray, np.ndarray]:
    """``(vertices (8, 3), triangles (12, 3))`` of the axis-aligned box, wound outwards."""
    v = np.array([[x, y, z] for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)], dtype=float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return v, np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])
