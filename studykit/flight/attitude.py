"""Attitudes of the vehicle, its gimbal and the camera, with :class:`scipy.spatial.transform.Rotation`.

Frames: the earth frame is local NED, the vehicle's body frame FRD (x forward, y right,
z down); MAVLink attitudes are Z-Y-X Euler angles (yaw, then pitch, then roll), so a body
vector ``b`` is ``R(roll, pitch, yaw) b`` in NED. The camera looks along the x axis of the
gimbal's frame; its *pitch* is positive up and its *yaw* a compass heading (clockwise seen
from above), as the plan's camera angles are.

Gimbals report their angles in one of three frames (``GIMBAL_FRAMES``):

- ``"body"``: roll, pitch and yaw relative to the vehicle's body — what ArduPilot's servo
  mounts send in ``GIMBAL_DEVICE_ATTITUDE_STATUS`` / ``MOUNT_STATUS`` even when their
  flags say earth frame (issue 13: reading them as earth-frame angles made the vehicle's tilt
  look like a gimbal pitch error);
- ``"vehicle_yaw"``: roll and pitch relative to the horizon, yaw relative to the vehicle's
  heading (the MAVLink gimbal protocol v2 with ``GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME``);
- ``"earth"``: roll and pitch relative to the horizon, yaw relative to north
  (``GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME``).

:func:`camera_angles` composes a vehicle attitude with reported gimbal angles into the
camera's achieved yaw and pitch; :func:`body_angles` is the inverse the simulated servo
mount uses to report.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ..errors import FlightError

__all__ = [
    "GIMBAL_FRAMES",
    "quaternion_to_euler",
    "euler_to_quaternion",
    "vehicle_rotation",
    "camera_angles",
    "body_angles",
    "wrap",
]

GIMBAL_FRAMES = ("body", "vehicle_yaw", "earth")


def wrap(a):
    """Angles (rad) wrapped to [-pi, pi)."""
    return (np.asarray(a, float) + np.pi) % (2 * np.pi) - np.pi


def _zyx(roll, pitch, yaw) -> Rotation:
    angles = np.stack(np.broadcast_arrays(*(np.asarray(v, float) for v in (yaw, pitch, roll))), axis=-1)
    return Rotation.from_euler("ZYX", angles)


def quaternion_to_euler(q) -> tuple[float, float, float]:
    """(roll, pitch, yaw) rad, Z-Y-X order, of a MAVLink quaternion ``(w, x, y, z)`` that
    rotates the body (FRD) frame into NED."""
    w, x, y, z = (float(v) for v in q)
    if not np.isfinite([w, x, y, z]).all() or w * w + x * x + y * y + z * z < 1e-12:
        raise FlightError(f"quaternion must be four finite numbers, not all zero; got {tuple(q)!r}")
    yaw, pitch, roll = Rotation.from_quat([x, y, z, w]).as_euler("ZYX")
    return float(roll), float(pitch), float(yaw)


def euler_to_quaternion(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """Inverse of :func:`quaternion_to_euler`: ``(w, x, y, z)`` with ``w >= 0``."""
    x, y, z, w = _zyx(roll, pitch, yaw).as_quat()
    if w < 0:
        x, y, z, w = -x, -y, -z, -w
    return float(w), float(x), float(y), float(z)


def vehicle_rotation(roll, pitch, yaw) -> Rotation:
    """Body (FRD) to NED rotation(s) of vehicle attitudes (arrays broadcast, rad)."""
    return _zyx(roll, pitch, yaw)


def _forward_angles(rot: Rotation) -> tuple[np.ndarray, np.ndarray]:
    f = rot.apply(np.array([1.0, 0.0, 0.0]))
    f = np.atleast_2d(f)
    yaw = np.arctan2(f[:, 1], f[:, 0])
    pitch = np.arctan2(-f[:, 2], np.hypot(f[:, 0], f[:, 1]))
    return yaw, pitch


def camera_angles(vehicle_rpy, gimbal_rpy, frame: str) -> tuple[np.ndarray, np.ndarray]:
    """The camera's achieved (yaw, pitch) rad, each (K,), from vehicle attitudes
    ``vehicle_rpy`` (K, 3) roll, pitch, yaw and gimbal angles ``gimbal_rpy`` (K, 3) roll,
    pitch, yaw as the gimbal reports them in ``frame`` (see :data:`GIMBAL_FRAMES`)."""
    if frame not in GIMBAL_FRAMES:
        raise FlightError(f"gimbal frame must be one of {GIMBAL_FRAMES}, got {frame!r}")
    v = np.atleast_2d(np.asarray(vehicle_rpy, float))
    g = np.atleast_2d(np.asarray(gimbal_rpy, float))
    if v.shape[-1] != 3 or g.shape[-1] != 3:
        raise FlightError(f"vehicle_rpy and gimbal_rpy must have shape (K, 3), got {v.shape} and {g.shape}")
    if frame == "body":
        rot = _zyx(v[:, 0], v[:, 1], v[:, 2]) * _zyx(g[:, 0], g[:, 1], g[:, 2])
    elif frame == "vehicle_yaw":
        rot = _zyx(g[:, 0], g[:, 1], v[:, 2] + g[:, 2])
    else:
        rot = _zyx(g[:, 0], g[:, 1], g[:, 2])
    return _forward_angles(rot)


def body_angles(vehicle_rpy, camera_rpy) -> np.ndarray:
    """(K, 3) roll, pitch, yaw of the gimbal relative to the vehicle body, for cameras at
    earth-frame attitudes ``camera_rpy`` (K, 3) on vehicles at ``vehicle_rpy`` (K, 3)."""
    v = np.atleast_2d(np.asarray(vehicle_rpy, float))
    c = np.atleast_2d(np.asarray(camera_rpy, float))
    rel = _zyx(v[:, 0], v[:, 1], v[:, 2]).inv() * _zyx(c[:, 0], c[:, 1], c[:, 2])
    ypr = np.atleast_2d(rel.as_euler("ZYX"))
    return ypr[:, ::-1]
