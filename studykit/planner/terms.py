"""The framing and visibility cost terms (paper Eq. 3–11 with docs/design.md §3 corrections 1, 3, 4).

Every function works on NumPy arrays and on CasADi symbols (column vectors (3, 1)), so that
the optimiser, the tests and the metrics share one definition.

Framing (Eq. 3, correction 1 — camera *to* target)::

    p_v = R(ψ_q + ψ_g, φ_g) (p_t(θ) − r)            target centre in the view frame
    c_f = ‖ p_v/‖p_v‖ − v_d(θ)/‖v_d(θ)‖ ‖²          zero iff the centre projects onto the
                                                    desired screen point

Visibility (Eq. 4–11 replaced; corrections 3 and 4). The cylinder's axis is vertical in the
*world*, which is ``e_v = (sin φ, cos φ, 0)`` in view coordinates (zero roll), so its rim
centres are ``p_v ± h/2 · e_v`` (not ``± h/2`` along view y). For a frustum side plane through
the camera with inward unit normal ``n`` (view frame), the rim point deepest outside the plane
lies ``r`` along the horizontal part of the normal, whose length is
``‖n_h‖ = sqrt((n_x cos φ − n_y sin φ)² + n_z²)``; so the signed distances::

    d_{k,±} = n_k · (p_v ± h/2 · e_v) − r ‖n_{k,h}‖         (k = right, left, top, bottom)

are all ≥ 0 exactly when the whole cylinder is inside the frustum. For ``n_k`` perpendicular to
the view direction's horizontal plane this reduces to the silhouette points ``p_t ± r e`` of
docs/design.md (``e`` horizontal, perpendicular to the camera-to-target direction). The smooth
penalty is::

    c_v = [x(p_v) > 0] · Σ_{k,±} max(0, −d_{k,±} / ‖p_v‖)²

with the planes of a *safe frame* shrunk by ``margin`` (screen units) so that a small residual
of the penalty still leaves the target inside the real image. Distances are divided by the
distance to the target so that the term measures roughly an angle, alike for near and far
targets.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "safe_frame_normals",
    "target_in_view",
    "framing_cost",
    "cylinder_plane_distances",
    "visibility_cost",
    "view_yaw_pitch_for_direction",
]

# Smooths ‖n_h‖ where a top/bottom plane is horizontal (the norm's kink); over-estimates the
# reach of the rim by at most radius·1e-3.
_EPS_HORIZONTAL = 1e-3


def _is_casadi(*xs) -> bool:
    return any(type(x).__module__.startswith("casadi") for x in xs)


def safe_frame_normals(fov_y: float, aspect: float, margin: float = 0.0) -> np.ndarray:
    """Inward unit normals (4, 3) — right, left, top, bottom — of the frustum whose image
    border is shrunk by ``margin`` (screen units, 0 = the real border) on every side."""
    s = 1.0 - float(margin)
    ty = math.tan(float(fov_y) / 2.0) * s
    tx = aspect * math.tan(float(fov_y) / 2.0) * s
    n = np.array([[tx, 0.0, -1.0], [tx, 0.0, 1.0], [ty, -1.0, 0.0], [ty, 1.0, 0.0]])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def target_in_view(target_center, camera_position, yaw, pitch):
    """View-frame position ``p_v`` of a world point: (3,) NumPy or (3, 1) CasADi."""
    from .. import geometry

    return geometry.world_to_view(target_center, camera_position, yaw, pitch)


def framing_cost(p_view, v_desired):
    """``‖p̂_v − v̂_d‖²`` (dimensionless, in [0, 4]) for view points (…, 3) or CasADi (3, 1)."""
    if _is_casadi(p_view, v_desired):
        import casadi as ca

        # the same value as below, as 2 − 2 cos(angle) of two unit vectors: one square root
        # instead of two norms and six divisions, which makes the optimiser's Hessian of the
        # framing term cheaper to evaluate
        cos = ca.dot(p_view, v_desired) / ca.sqrt(ca.sumsqr(p_view) * ca.sumsqr(v_desired))
        return 2.0 - 2.0 * cos
    a = np.asarray(p_view, float)
    b = np.asarray(v_desired, float)
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return np.sum((a - b) ** 2, axis=-1)


def cylinder_plane_distances(p_view, radius, height, pitch, normals):
    """Signed distances (m) of the cylinder's extreme points to the frustum planes.

    ``p_view``: cylinder centre in the view frame; ``normals`` (4, 3) inward unit normals
    (NumPy, or with CasADi inputs also a CasADi matrix or nested list). Returns 8 values ordered ``[k=0..3 top rim, k=0..3 bottom rim]``: (8,) NumPy or
    an (8, 1) CasADi expression. All ≥ 0 ⇔ the whole cylinder is inside.
    """
    if _is_casadi(p_view, radius, height, pitch):
        import casadi as ca

        sp, cp = ca.sin(pitch), ca.cos(pitch)
        rows = [[normals[k][j] if isinstance(normals, list) else normals[k, j] for j in range(3)] for k in range(4)]
        # n · (p ± h/2 e_v) − r ‖n_h‖ = (n · p − r ‖n_h‖) ± h/2 (n · e_v): each plane's centre
        # distance and axis reach once, for both rims
        centre, reach = [], []
        for n in rows:
            hz = ca.sqrt((n[0] * cp - n[1] * sp) ** 2 + n[2] ** 2 + _EPS_HORIZONTAL**2)
            centre.append(n[0] * p_view[0] + n[1] * p_view[1] + n[2] * p_view[2] - radius * hz)
            reach.append(height / 2 * (n[0] * sp + n[1] * cp))
        return ca.vertcat(*[c + r for c, r in zip(centre, reach)], *[c - r for c, r in zip(centre, reach)])
    normals = np.asarray(normals, float)
    p = np.asarray(p_view, float)
    sp, cp = np.sin(pitch), np.cos(pitch)
    axis = np.stack(np.broadcast_arrays(sp, cp, 0.0 * sp), axis=-1)
    out = []
    for sign in (1.0, -1.0):
        rim = p + sign * np.asarray(height)[..., None] / 2 * axis
        for n in normals:
            horiz = np.sqrt((n[0] * cp - n[1] * sp) ** 2 + n[2] ** 2 + _EPS_HORIZONTAL**2)
            out.append(rim @ n - np.asarray(radius) * horiz)
    return np.stack(out, axis=-1)


def visibility_cost(p_view, radius, height, pitch, normals):
    """Smooth visibility penalty ``c_v`` (dimensionless) — see the module docstring."""
    d = cylinder_plane_distances(p_view, radius, height, pitch, normals)
    if _is_casadi(p_view, radius, height, pitch):
        import casadi as ca

        # Σ max(0, −d/ρ)² = Σ max(0, −d)² / ρ² (ρ > 0): no square root, one division
        pen = ca.sumsqr(ca.fmax(0, -d)) / ca.sumsqr(p_view)
        return ca.if_else(p_view[0] > 0, pen, 0)
    p = np.asarray(p_view, float)
    rho = np.linalg.norm(p, axis=-1)
    pen = np.sum(np.maximum(0.0, -d / rho[..., None]) ** 2, axis=-1)
    return np.where(p[..., 0] > 0, pen, 0.0)


def view_yaw_pitch_for_direction(world_direction, view_direction):
    """Camera yaw and pitch (rad) that see the world direction (…, 3) along the view-frame
    direction (…, 3) — the orientation that frames a target exactly (NumPy only).

    Pitch solves ``v_x sin φ + v_y cos φ = d_y`` (the world elevation of the ray); yaw then
    turns the ray's horizontal part onto the target's heading. When the elevation is out of
    reach the closest pitch is returned.
    """
    d = np.asarray(world_direction, float)
    v = np.asarray(view_direction, float)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    v = v / np.linalg.norm(v, axis=-1, keepdims=True)
    a, b = v[..., 0], v[..., 1]
    amp = np.hypot(a, b)
    delta = np.arctan2(b, a)
    pitch = np.arcsin(np.clip(d[..., 1] / amp, -1.0, 1.0)) - delta
    h = a * np.cos(pitch) - b * np.sin(pitch)
    heading = np.arctan2(d[..., 2], d[..., 0])
    yaw = heading - np.arctan2(v[..., 2], h)
    return yaw, pitch
