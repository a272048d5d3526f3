"""The simulated vehicle's physics and its autopilot's controllers, without any MAVLink.

Translation: a point mass per axis, ``p' = v``, ``v' = a - k_drag (v - wind)``, where the
realised acceleration ``a`` follows the command with a first-order lag (the attitude loop).
The command is a cascade built from an LQR state feedback (``solve_continuous_are``) on
position, velocity and integrated position error — a velocity demand ``v_ref + K_p e`` and an
acceleration ``a_ref + K_v (v_dem - v) + K_i ∫e`` — plus the vehicle's own drag at its
estimated velocity. As in ArduPilot's position controller the demands are limited by the
parameters (:class:`ControlLimits`): the velocity demand by ``WPNAV_SPEED`` / ``_UP`` /
``_DN``, the target's acceleration by ``WPNAV_ACCEL`` / ``_ACCEL_Z`` and the horizontal
thrust by the lean limit ``ANGLE_MAX`` — so a plan faster than those falls behind, as on
SITL. Yaw is a second-order axis by LQR, rate-limited, with the yaw-rate feed-forward when
the setpoint carries it. The gimbal holds an earth-frame pitch (a stabilised mount) and a
yaw relative to the vehicle or, yaw-locked, to north, following its command at a fixed
bandwidth within the mount's range. Wind is a mean vector plus Gauss–Markov gusts; GPS noise
a Gauss–Markov error of the position estimate (the controller follows the estimate).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.linalg import solve_continuous_are

from ...model import GRAVITY

_TWO_PI = 2.0 * math.pi


def _wrap(a: float) -> float:
    # Scalar and fast: called several times per physics step.
    return (a + math.pi) % _TWO_PI - math.pi

__all__ = ["ControlLimits", "Reference", "Airframe"]


def _lqr(A, B, Q, R=1.0) -> np.ndarray:
    R = np.atleast_2d(R)
    P = solve_continuous_are(A, B, Q, R)
    return np.linalg.solve(R, B.T @ P).ravel()


# Translational axis: state [integral of position error, position error, velocity error].
_K_POS = _lqr(np.array([[0.0, 1, 0], [0, 0, 1], [0, 0, 0]]), np.array([[0.0], [0], [1]]), np.diag([4.0, 36.0, 6.0]))
# Yaw: state [angle error, rate error]; ~10 rad/s bandwidth like an attitude loop.
_K_YAW0, _K_YAW1 = (float(k) for k in _lqr(np.array([[0.0, 1], [0, 0]]), np.array([[0.0], [1]]), np.diag([1e4, 0.0])))


@dataclasses.dataclass(frozen=True)
class ControlLimits:
    """The autopilot's limits, SI: horizontal speed, climb and descent speed (m/s), target
    accelerations (m/s²), lean angle and yaw rate (rad, rad/s)."""

    speed_xy: float
    speed_up: float
    speed_down: float
    accel_xy: float
    accel_z: float
    lean: float
    yaw_rate: float

    @classmethod
    def from_params(cls, p: dict[str, float]) -> "ControlLimits":
        rate_y = p.get("ATC_RATE_Y_MAX", 0.0)
        yaw_rate = math.radians(rate_y) if rate_y > 0 else math.radians(p["ATC_SLEW_YAW"] / 100.0)
        return cls(
            speed_xy=p["WPNAV_SPEED"] / 100.0,
            speed_up=p["WPNAV_SPEED_UP"] / 100.0,
            speed_down=p["WPNAV_SPEED_DN"] / 100.0,
            accel_xy=p["WPNAV_ACCEL"] / 100.0,
            accel_z=p["WPNAV_ACCEL_Z"] / 100.0,
            lean=math.radians(p["ANGLE_MAX"] / 100.0),
            yaw_rate=yaw_rate,
        )


@dataclasses.dataclass(frozen=True)
class Reference:
    """What the controllers follow now: NED position (3,), velocity, acceleration, yaw and
    yaw-rate feed-forward (rad, rad/s)."""

    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    yaw: float
    yaw_rate: float = 0.0


def _clip_norm(x: np.ndarray, limit: float) -> tuple[np.ndarray, bool]:
    n = float(np.hypot(x[0], x[1]))
    if n > limit:
        x = x.copy()
        x[:2] *= limit / n
        return x, True
    return x, False


class Airframe:
    """State and one physics step of the vehicle (NED, SI). ``estimate`` is what its
    navigation believes (truth plus GPS error)."""

    def __init__(self, cfg, rng: np.random.Generator):
        self.cfg = cfg
        self.rng = rng
        self.p = np.zeros(3)
        self.v = np.zeros(3)
        self.a = np.zeros(3)
        self.integral = np.zeros(3)
        self.yaw = 0.0
        self.yaw_rate = 0.0
        self.gimbal = [0.0, 0.0]  # earth-frame pitch, yaw relative to the vehicle (rad)
        self.gimbal_rate = [0.0, 0.0]
        self.gust = np.zeros(3)
        self.gps_err = np.zeros(3)

    @property
    def estimate(self) -> np.ndarray:
        return self.p + self.gps_err

    @property
    def wind(self) -> np.ndarray:
        return np.asarray(self.cfg.wind_ned_m_s, float) + self.gust

    def disturbances(self, dt: float) -> None:
        cfg = self.cfg
        if cfg.gust_std_m_s > 0:
            phi = math.exp(-dt / cfg.gust_tau_s)
            self.gust = phi * self.gust + cfg.gust_std_m_s * math.sqrt(1 - phi**2) * self.rng.standard_normal(3)
        if cfg.gps_noise_m > 0:
            phi = math.exp(-dt / cfg.gps_noise_tau_s)
            self.gps_err = phi * self.gps_err + cfg.gps_noise_m * math.sqrt(1 - phi**2) * self.rng.standard_normal(3)

    def on_ground(self) -> None:
        self.p[2] = 0.0
        self.v[:] = 0.0
        self.a[:] = 0.0
        self.integral[:] = 0.0

    def step(self, dt: float, ref: Reference, lim: ControlLimits) -> None:
        """Advance translation and yaw by ``dt`` following ``ref`` within ``lim``."""
        cfg = self.cfg
        k_i, k_p, k_v = _K_POS
        e = ref.p - self.estimate
        n = np.linalg.norm(e)
        if n > cfg.position_leash_m:
            e = e * (cfg.position_leash_m / n)
        v_dem = ref.v + (k_p / k_v) * e
        v_dem, sat_v = _clip_norm(v_dem, lim.speed_xy)
        v_dem[2] = min(max(v_dem[2], -lim.speed_up), lim.speed_down)
        a_ref, _ = _clip_norm(ref.a, lim.accel_xy)
        a_ref[2] = min(max(a_ref[2], -lim.accel_z), lim.accel_z)
        a_cmd = a_ref + k_v * (v_dem - self.v) + k_i * self.integral + cfg.drag_per_s * self.v
        a_cmd, sat_a = _clip_norm(a_cmd, GRAVITY * math.tan(lim.lean))
        a_cmd[2] = min(max(a_cmd[2], -0.8 * GRAVITY), 0.8 * GRAVITY)
        if not (sat_v or sat_a):
            self.integral += e * dt  # no integration while saturated (anti-windup)
        self.a += (a_cmd - self.a) * min(1.0, dt / cfg.response_lag_s)
        self.v += (self.a - cfg.drag_per_s * (self.v - self.wind)) * dt
        speed = np.linalg.norm(self.v)
        if speed > cfg.max_speed_m_s:
            self.v *= cfg.max_speed_m_s / speed
        self.p += self.v * dt
        ey = _wrap(ref.yaw - self.yaw)
        yaw_acc = _K_YAW0 * ey + _K_YAW1 * (ref.yaw_rate - self.yaw_rate)
        self.yaw_rate = min(max(self.yaw_rate + yaw_acc * dt, -lim.yaw_rate), lim.yaw_rate)
        self.yaw = _wrap(self.yaw + self.yaw_rate * dt)

    def gimbal_step(self, dt: float, pitch_cmd: float, yaw_rel_cmd: float, pitch_range, yaw_range) -> None:
        """The mount's angles (earth pitch, relative yaw) towards the command, in range."""
        w = self.cfg.gimbal_bandwidth_rad_s
        r = self.cfg.max_gimbal_rate_rad_s
        targets = (min(max(pitch_cmd, pitch_range[0]), pitch_range[1]),
                   min(max(_wrap(yaw_rel_cmd), yaw_range[0]), yaw_range[1]))  # fmt: skip
        for k in (0, 1):
            err = targets[k] - self.gimbal[k]
            if k == 1:
                err = _wrap(err)
            # Semi-implicit Euler is stable here for w*dt < 2.
            rate = self.gimbal_rate[k] + (w * w * err - 2 * w * self.gimbal_rate[k]) * dt
            self.gimbal_rate[k] = min(max(rate, -r), r)
            self.gimbal[k] += self.gimbal_rate[k] * dt

    def tilt(self) -> tuple[float, float]:
        """(roll, pitch) rad that put the thrust along ``a - g`` at the current yaw."""
        f = self.a - np.array([0.0, 0.0, GRAVITY])
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        forward = c * f[0] + s * f[1]
        right = -s * f[0] + c * f[1]
        # Accelerating forward needs the nose down (negative pitch), right needs roll right.
        pitch = -math.atan2(forward, -f[2])
        roll = math.atan2(right, math.hypot(forward, f[2]))
        return roll, pitch

    def stopping_point(self, decel: float) -> np.ndarray:
        """Where the vehicle can stop from its estimated position and speed at ``decel``."""
        return self.estimate + self.v * np.abs(self.v) / (2.0 * decel)
