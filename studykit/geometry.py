"""Frames, rotations, projection and the camera frustum (docs/design.md §1).

World frame ``I``: right-handed, y up, x north, z east. Camera view frame ``V``: x forward,
y up, z right; at zero yaw and pitch it coincides with ``I``. Yaw is a compass heading
(0 looks north, +pi/2 looks east), pitch is positive above the horizon. Screen coordinates
``u`` (right) and ``v`` (up) lie in [-1, 1] with (0, 0) the image centre.

Every function here is pure and works on NumPy arrays; the ones the planner needs inside
its optimisation problem (``forward``, ``world_to_view``, ``project``, frustum normals) also
accept CasADi symbols, so that the planner and the metrics share one definition.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = [
    "wrap_angle",
    "unwrap_angles",
    "forward",
    "right",
    "up",
    "view_rotation",
    "world_to_view",
    "view_to_world",
    "fov_x_from_fov_y",
    "project",
    "project_world",
    "unproject",
    "pixel_to_screen",
    "screen_to_pixel",
    "pixel_rays",
    "yaw_pitch_from_direction",
    "frustum_normals",
    "quaternion_from_yaw_pitch",
    "quaternion_angle",
    "angle_between",
    "cylinder_surface_points",
    "cylinder_points_many",
]


def _xp(x: Any):
    """The array namespace of ``x``: casadi for CasADi symbols, numpy otherwise."""
    mod = type(x).__module__
    if mod.startswith("casadi"):
        import casadi

        return casadi
    return np


def wrap_angle(angle):
    """Wrap angles (rad) to [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def unwrap_angles(angles) -> np.ndarray:
    """Unwrap a sequence of angles (rad) so consecutive values differ by less than pi."""
    return np.unwrap(np.asarray(angles, dtype=float))


def forward(yaw, pitch):
    """Unit forward vector ``(cos p cos y, sin p, cos p sin y)`` of a camera, shape (3,)."""
    xp = _xp(yaw) if _xp(yaw) is not np else _xp(pitch)
    cp, sp, cy, sy = xp.cos(pitch), xp.sin(pitch), xp.cos(yaw), xp.sin(yaw)
    if xp is np:
        return np.stack(np.broadcast_arrays(cp * cy, sp, cp * sy), axis=-1)
    return xp.vertcat(cp * cy, sp, cp * sy)


def right(yaw, pitch=0.0):
    """Unit right vector (view +z) of a camera with zero roll, shape (3,)."""
    xp = _xp(yaw)
    cy, sy = xp.cos(yaw), xp.sin(yaw)
    if xp is np:
        return np.stack(np.broadcast_arrays(-sy, np.zeros_like(cy), cy), axis=-1)
    return xp.vertcat(-sy, 0, cy)


def up(yaw, pitch):
    """Unit up vector (view +y) of a camera with zero roll, shape (3,)."""
    xp = _xp(yaw) if _xp(yaw) is not np else _xp(pitch)
    cp, sp, cy, sy = xp.cos(pitch), xp.sin(pitch), xp.cos(yaw), xp.sin(yaw)
    if xp is np:
        return np.stack(np.broadcast_arrays(-sp * cy, cp, -sp * sy), axis=-1)
    return xp.vertcat(-sp * cy, cp, -sp * sy)


def view_rotation(yaw, pitch):
    """Rotation ``R`` (3, 3) from world to view coordinates: ``p_view = R @ (p - camera)``.

    Its rows are the camera's forward, up and right axes expressed in the world frame.
    """
    f, u, r = forward(yaw, pitch), up(yaw, pitch), right(yaw, pitch)
    xp = _xp(f)
    if xp is np:
        return np.stack([f, u, r], axis=-2)
    return xp.horzcat(f, u, r).T


def world_to_view(points, camera_position, yaw, pitch):
    """World points (..., 3) into the view frame of a camera (x forward, y up, z right).

    With CasADi inputs, ``points`` and ``camera_position`` are column vectors (3, 1).
    """
    R = view_rotation(yaw, pitch)
    xp = _xp(R)
    if xp is np:
        d = np.asarray(points, dtype=float) - np.asarray(camera_position, dtype=float)
        return d @ R.T if R.ndim == 2 else np.einsum("...ij,...j->...i", R, d)
    return xp.mtimes(R, points - camera_position)


def view_to_world(points_view, camera_position, yaw, pitch) -> np.ndarray:
    """Inverse of :func:`world_to_view` (NumPy only): view points (..., 3) to world."""
    R = view_rotation(yaw, pitch)
    return np.asarray(points_view, dtype=float) @ R + np.asarray(camera_position, dtype=float)


def fov_x_from_fov_y(fov_y, aspect):
    """Horizontal field of view (rad) of a pinhole camera with vertical ``fov_y`` and
    ``aspect`` = width / height."""
    return 2.0 * np.arctan(aspect * np.tan(np.asarray(fov_y) / 2.0))


def project(points_view, fov_y, aspect):
    """Screen coordinates of view-frame points.

    ``points_view``: (..., 3) array (or a CasADi (3, 1) vector) with x > 0 in front.
    Returns ``(u, v)``: ``u = (z/x) / tan(fov_x/2)``, ``v = (y/x) / tan(fov_y/2)``.
    Points behind the camera (x <= 0) give meaningless values; callers check ``x`` first.
    """
    ty = math.tan(float(fov_y) / 2.0)
    tx = aspect * ty
    xp = _xp(points_view)
    if xp is np:
        p = np.asarray(points_view, dtype=float)
        x, y, z = p[..., 0], p[..., 1], p[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            return (z / x) / tx, (y / x) / ty
    x, y, z = points_view[0], points_view[1], points_view[2]
    return (z / x) / tx, (y / x) / ty


def project_world(points, camera_position, yaw, pitch, fov_y, aspect):
    """Screen coordinates and depth of world points: returns ``(u, v, depth)`` arrays."""
    pv = world_to_view(points, camera_position, yaw, pitch)
    u, v = project(pv, fov_y, aspect)
    return u, v, np.asarray(pv)[..., 0]


def unproject(u, v, fov_y, aspect) -> np.ndarray:
    """Unit view-frame directions (..., 3) through screen points ``(u, v)``."""
    ty = math.tan(float(fov_y) / 2.0)
    tx = aspect * ty
    u, v = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float))
    d = np.stack([np.ones_like(u), v * ty, u * tx], axis=-1)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def pixel_to_screen(col, row, width: int, height: int):
    """Screen ``(u, v)`` of pixel centres; ``col`` counts right, ``row`` counts down from 0."""
    u = 2.0 * (np.asarray(col, float) + 0.5) / width - 1.0
    v = 1.0 - 2.0 * (np.asarray(row, float) + 0.5) / height
    return u, v


def screen_to_pixel(u, v, width: int, height: int):
    """Continuous pixel coordinates ``(col, row)`` of screen points (inverse of the above)."""
    col = (np.asarray(u, float) + 1.0) * width / 2.0 - 0.5
    row = (1.0 - np.asarray(v, float)) * height / 2.0 - 0.5
    return col, row


def pixel_rays(camera_position, yaw, pitch, fov_y, width: int, height: int):
    """World-frame ray origins and unit directions through every pixel centre.

    Returns ``(origins, directions)``, each (height, width, 3), row 0 at the top.
    """
    cols, rows = np.meshgrid(np.arange(width), np.arange(height))
    u, v = pixel_to_screen(cols, rows, width, height)
    d_view = unproject(u, v, fov_y, width / height)
    d_world = d_view @ view_rotation(yaw, pitch)
    origins = np.broadcast_to(np.asarray(camera_position, float), d_world.shape)
    return origins, d_world


def yaw_pitch_from_direction(direction):
    """Heading and pitch (rad) of world directions (..., 3): inverse of :func:`forward`."""
    d = np.asarray(direction, dtype=float)
    horizontal = np.hypot(d[..., 0], d[..., 2])
    return np.arctan2(d[..., 2], d[..., 0]), np.arctan2(d[..., 1], horizontal)


def frustum_normals(fov_y, aspect) -> np.ndarray:
    """Inward unit normals (4, 3) of the frustum's side planes in the view frame.

    Rows: right, left, top, bottom plane. A view point ``p`` is inside the image when
    ``n @ p >= 0`` for all four rows (e.g. right plane: ``z <= x tan(fov_x/2)``).
    """
    ty = math.tan(float(fov_y) / 2.0)
    tx = aspect * ty
    n = np.array(
        [[tx, 0.0, -1.0], [tx, 0.0, 1.0], [ty, -1.0, 0.0], [ty, 1.0, 0.0]], dtype=float
    )
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def quaternion_from_yaw_pitch(yaw, pitch) -> np.ndarray:
    """Unit quaternions (..., 4) as (w, x, y, z) of the view-to-world rotation.

    The view-to-world rotation is a rotation by ``-yaw`` about world y (heading is clockwise
    seen from above in this y-up frame) followed by ``pitch`` about the camera's right axis.
    """
    yaw = np.asarray(yaw, float)
    pitch = np.asarray(pitch, float)
    # q_yaw: rotation by -yaw about +y; q_pitch: rotation by +pitch about +z (view right axis
    # before yaw), so that R(q_yaw * q_pitch) maps view x to forward(yaw, pitch).
    hy, hp = -yaw / 2.0, pitch / 2.0
    qy = np.stack(np.broadcast_arrays(np.cos(hy), 0 * hy, np.sin(hy), 0 * hy), axis=-1)
    qp = np.stack(np.broadcast_arrays(np.cos(hp), 0 * hp, 0 * hp, np.sin(hp)), axis=-1)
    return _qmul(qy, qp)


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quaternion_angle(q1, q2) -> np.ndarray:
    """Rotation angle (rad) between unit quaternions (..., 4), in [0, pi]."""
    q1 = np.asarray(q1, float)
    q2 = np.asarray(q2, float)
    # q and -q are the same rotation: compare with the nearer sign. The quarter-angle from
    # |q1 - q2| and |q1 + q2| via atan2 stays exact near 0, where arccos of a dot product that
    # rounds to just below 1 would give ~1e-6 degrees for identical rotations.
    sign = np.where(np.sum(q1 * q2, axis=-1, keepdims=True) < 0.0, -1.0, 1.0)
    diff = np.linalg.norm(q1 - sign * q2, axis=-1)
    summ = np.linalg.norm(q1 + sign * q2, axis=-1)
    return 4.0 * np.arctan2(diff, summ)


def angle_between(a, b) -> np.ndarray:
    """Angle (rad) between vectors (..., 3), robust near 0 and pi."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    return np.arctan2(cross, np.sum(a * b, axis=-1))


def cylinder_surface_points(center, radius: float, height: float, n_around: int = 64, n_height: int = 9, n_rings: int = 3) -> np.ndarray:
    """Points (M, 3) densely covering a vertical cylinder's surface (world frame, y up):
    ``n_height`` circles of ``n_around`` points on the side (the top and bottom rims
    included), ``n_rings`` concentric circles on each cap and the two cap centres."""
    c = np.asarray(center, float)
    a = np.linspace(0.0, 2 * np.pi, n_around, endpoint=False)
    ring = np.stack([np.cos(a), np.zeros_like(a), np.sin(a)], axis=1)
    up_ = np.array([0.0, 1.0, 0.0])
    ys = np.linspace(-height / 2, height / 2, n_height)
    side = (radius * ring[None, :, :] + ys[:, None, None] * up_).reshape(-1, 3)
    radii = radius * np.arange(n_rings) / max(n_rings, 1)
    caps = [(rr * ring + sign * height / 2 * up_) for rr in radii for sign in (1.0, -1.0)]
    return np.vstack([side] + caps + [np.array([[0.0, height / 2, 0.0], [0.0, -height / 2, 0.0]])]) + c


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
