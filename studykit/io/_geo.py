"""Geodetic <-> local world frame (docs/design.md §1).

Geodetic points convert with pymap3d to ENU about a :class:`~studykit.shot.GeoOrigin` and
then to the world frame ``x = north, y = up, z = east``. Directions (a camera's heading and
pitch at some point) go through ECEF, so that a heading measured against the local north of
a point far from the origin (meridian convergence) still lands right in the origin's frame.

Altitudes are heights above the WGS84 ellipsoid throughout; files that give heights above
sea level (KML ``absolute``, QGC AMSL) are taken as ellipsoidal heights, which shifts the
whole shot by the local geoid undulation but keeps its geometry.
"""

from __future__ import annotations

import math

import numpy as np
import pymap3d

from ..geometry import forward, right, wrap_angle, yaw_pitch_from_direction
from ..shot import GeoOrigin

__all__ = [
    "WGS84",
    "geodetic_to_local",
    "local_to_geodetic",
    "ecef_to_local",
    "local_to_ecef",
    "direction_to_local",
    "direction_to_geodetic",
    "ecef_direction_to_local",
    "heading_between",
    "vertical_tilt",
]

WGS84 = pymap3d.Ellipsoid.from_name("wgs84")


def _enu_to_world(e, n, u) -> np.ndarray:
    return np.stack(np.broadcast_arrays(np.asarray(n, float), np.asarray(u, float), np.asarray(e, float)), axis=-1)


def geodetic_to_local(lat_deg, lon_deg, alt_m, origin: GeoOrigin, ell=None) -> np.ndarray:
    """World-frame points (..., 3) m of geodetic points (degrees, ellipsoidal height m)."""
    e, n, u = pymap3d.geodetic2enu(
        np.asarray(lat_deg, float), np.asarray(lon_deg, float), np.asarray(alt_m, float),
        origin.lat_deg, origin.lon_deg, origin.alt_m, ell=ell or WGS84,
    )
    return _enu_to_world(e, n, u)


def local_to_geodetic(points, origin: GeoOrigin, ell=None):
    """Geodetic ``(lat_deg, lon_deg, alt_m)`` arrays of world-frame points (..., 3)."""
    p = np.asarray(points, float)
    lat, lon, alt = pymap3d.enu2geodetic(
        p[..., 2], p[..., 0], p[..., 1], origin.lat_deg, origin.lon_deg, origin.alt_m, ell=ell or WGS84
    )
    return np.asarray(lat, float), np.asarray(lon, float), np.asarray(alt, float)


def ecef_to_local(xyz, origin: GeoOrigin, ell=None) -> np.ndarray:
    """World-frame points (..., 3) of ECEF points (..., 3) m (of ellipsoid ``ell``)."""
    p = np.asarray(xyz, float)
    e, n, u = pymap3d.ecef2enu(p[..., 0], p[..., 1], p[..., 2], origin.lat_deg, origin.lon_deg, origin.alt_m, ell=ell or WGS84)
    return _enu_to_world(e, n, u)


def local_to_ecef(points, origin: GeoOrigin, ell=None) -> np.ndarray:
    p = np.asarray(points, float)
    x, y, z = pymap3d.enu2ecef(p[..., 2], p[..., 0], p[..., 1], origin.lat_deg, origin.lon_deg, origin.alt_m, ell=ell or WGS84)
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1)


def ecef_direction_to_local(vectors, origin: GeoOrigin) -> np.ndarray:
    """World-frame directions (..., 3) of ECEF direction vectors (..., 3)."""
    v = np.asarray(vectors, float)
    e, n, u = pymap3d.ecef2enuv(v[..., 0], v[..., 1], v[..., 2], origin.lat_deg, origin.lon_deg)
    return _enu_to_world(e, n, u)


def _enu_to_ecef_direction(e, n, u, lat_deg, lon_deg) -> np.ndarray:
    x, y, z = pymap3d.enu2uvw(e, n, u, lat_deg, lon_deg)
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1)


def _convert_vectors(v, lat_from, lon_from, lat_to, lon_to) -> np.ndarray:
    """World-frame vectors (..., 3) of the ENU frame at ``from`` expressed in that at ``to``."""
    # World is (north, up, east); ENU wants (east, north, up).
    d = _enu_to_ecef_direction(v[..., 2], v[..., 0], v[..., 1], lat_from, lon_from)
    e, n, u = pymap3d.ecef2enuv(d[..., 0], d[..., 1], d[..., 2], lat_to, lon_to)
    return _enu_to_world(e, n, u)


def vertical_tilt(lat_from, lon_from, lat_to, lon_to):
    """Angle (rad) between the verticals (ellipsoid normals) at two points."""
    up = _convert_vectors(np.array([0.0, 1.0, 0.0]), lat_from, lon_from, lat_to, lon_to)
    return np.arccos(np.clip(up[..., 1], -1.0, 1.0))


def _convert_direction(yaw, pitch, lat_from, lon_from, lat_to, lon_to):
    """Yaw and pitch (rad) of a zero-roll camera with ``yaw``/``pitch`` (rad) in the ENU frame
    at ``(lat_from, lon_from)``, expressed in the ENU frame at ``(lat_to, lon_to)``.

    The two frames' verticals differ by a tilt τ, so the converted camera has a little roll,
    which is dropped. Pitch, and yaw unless the camera looks (nearly) straight up or down,
    come from the converted forward axis: exact and invertible. Within ``cos² pitch < τ/2``
    of the vertical the forward axis's heading is dominated by the tilt, so the heading
    comes from the converted right axis instead; either way the camera's axes move by at
    most about τ.
    """
    yaw = np.asarray(yaw, float)
    pitch = np.asarray(pitch, float)
    f = _convert_vectors(forward(yaw, pitch), lat_from, lon_from, lat_to, lon_to)
    r = _convert_vectors(right(yaw), lat_from, lon_from, lat_to, lon_to)
    yaw_f, new_pitch = yaw_pitch_from_direction(f)
    yaw_r = np.arctan2(r[..., 2], r[..., 0]) - np.pi / 2
    tau = vertical_tilt(lat_from, lon_from, lat_to, lon_to)
    # (the floor keeps a camera looking exactly straight down in the same frame on its heading)
    near_vertical = np.cos(new_pitch) ** 2 < np.maximum(tau / 2, 1e-12)
    new_yaw = np.where(near_vertical, wrap_angle(yaw_r), yaw_f)
    return new_yaw, new_pitch


def direction_to_local(yaw_deg, pitch_deg, lat_deg, lon_deg, origin: GeoOrigin):
    """Camera ``(yaw, pitch)`` (rad) in the origin's frame of a heading and pitch (degrees)
    measured in the local ENU frame of the point ``(lat_deg, lon_deg)``."""
    return _convert_direction(
        np.radians(np.asarray(yaw_deg, float)), np.radians(np.asarray(pitch_deg, float)),
        np.asarray(lat_deg, float), np.asarray(lon_deg, float), origin.lat_deg, origin.lon_deg,
    )


def direction_to_geodetic(yaw, pitch, lat_deg, lon_deg, origin: GeoOrigin):
    """Inverse of :func:`direction_to_local`: heading and pitch (degrees, heading in
    [0, 360)) in the local ENU frame at ``(lat_deg, lon_deg)`` of a camera direction
    ``(yaw, pitch)`` (rad) of the origin's frame."""
    h, p = _convert_direction(yaw, pitch, origin.lat_deg, origin.lon_deg, np.asarray(lat_deg, float), np.asarray(lon_deg, float))
    return np.degrees(h) % 360.0, np.degrees(p)


def heading_between(p0, p1) -> float:
    """Heading (rad) from world point ``p0`` to ``p1`` (horizontal), 0 if they coincide."""
    d = np.asarray(p1, float) - np.asarray(p0, float)
    if math.hypot(d[0], d[2]) < 1e-9:
        return 0.0
    return math.atan2(d[2], d[0])
