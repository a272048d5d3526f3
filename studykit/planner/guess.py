"""Initial guesses: a minimum-jerk flight along the reference spline, or a previous trajectory.

The cold guess flies ``r_d(θ(t))`` with a near time-optimal progress profile (speed limits
along the path, bounded acceleration, rest to rest) and the method's own reference
orientation at each stage.
"""

from __future__ import annotations

import numpy as np

from .. import geometry, model
from ..framing.reference import PiecewiseCubic, path_length
from ..model import STATE
from ..shot import Shot, Trajectory
from .layout import NU, NX, U, X

__all__ = [
    "guess_end_time",
    "progress_profile",
    "limited_profile",
    "cold_guess",
    "guess_from_trajectory",
    "orientation_reference",
]


def guess_end_time(path: PiecewiseCubic, shot: Shot, options) -> float:
    """End time T0 (s): length / cruise speed, at least what keeps the min-jerk profile's peak
    acceleration (5.77 L/T²) and jerk (60 L/T³) within 80 % of the limits."""
    length = max(path_length(path), 1e-3)
    lim = shot.limits
    t_cruise = length / options.cruise_speed
    t_acc = np.sqrt(5.774 * length / (0.8 * lim.max_acceleration))
    t_jerk = np.cbrt(60.0 * length / (0.8 * lim.max_jerk))
    t_speed = 1.875 * length / (0.8 * lim.max_speed)
    T0 = max(t_cruise, t_acc, t_jerk, t_speed)
    return float(np.clip(T0, options.min_end_time * 1.01, options.max_end_time * 0.99))


def progress_profile(L: float, T: float, t: np.ndarray) -> tuple[np.ndarray, ...]:
    """θ and its first three time derivatives (min-jerk, rest to rest) at times ``t``."""
    tau = np.clip(t / T, 0.0, 1.0)
    th = L * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)
    th1 = L * (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T
    th2 = L * (60 * tau - 180 * tau**2 + 120 * tau**3) / T**2
    th3 = L * (60 - 360 * tau + 360 * tau**2) / T**3
    return th, th1, th2, th3


def orientation_reference(inst, theta: np.ndarray, positions: np.ndarray):
    """Camera yaw and pitch (rad, (M,) each) that the instance's method asks for at progress
    ``theta`` (M,) and camera ``positions`` (M, 3)."""
    r = inst.reference(theta)
    channels = {name: r[:, i] for i, name in enumerate(inst.spec.channels)}
    return inst.method.guess_orientation(inst, channels, positions)


def _angle_chain(values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Angle, rate, acceleration, jerk (4, M) by finite differences (rest at both ends)."""
    out = [values]
    for _ in range(3):
        d = np.gradient(out[-1], t, edge_order=2)
        d[0] = d[-1] = 0.0
        out.append(d)
    return np.stack(out)


def _states(t, positions, vel, acc_net, jerk, cam_yaw, pitch) -> np.ndarray:
    M = len(t)
    s = np.zeros((M, model.N_STATE))
    s[:, STATE.position] = positions
    s[:, STATE.velocity] = vel
    s[:, STATE.thrust] = acc_net + np.array([0.0, model.GRAVITY, 0.0])
    s[:, STATE.jerk_linear] = jerk
    yaw_chain = _angle_chain(geometry.unwrap_angles(cam_yaw), t)
    pitch_chain = _angle_chain(pitch, t)
    # the four derivative blocks of the angles: the quadrotor yaw carries the heading (the
    # gimbal yaw starts at 0), the gimbal pitch the pitch
    for i, block in enumerate(("angles", "angular_rates", "angular_acceleration", "jerk_angular")):
        base = STATE.indices(block)[0]
        s[:, base] = yaw_chain[i]
        s[:, base + 2] = pitch_chain[i]
    return s


def _inputs(xs: np.ndarray, dt: float) -> np.ndarray:
    us = np.zeros((len(xs) - 1, NU))
    us[:, U.snap] = np.diff(xs[:, STATE.jerks], axis=0) / dt
    us[:, U.progress_acceleration] = np.diff(xs[:, X.theta_rate]) / dt
    return us


def _clip_pitch(pitch: np.ndarray, shot: Shot) -> np.ndarray:
    return np.clip(pitch, shot.limits.gimbal_pitch_min + 1e-3, shot.limits.gimbal_pitch_max - 1e-3)


def limited_profile(ref: PiecewiseCubic, shot: Shot, N: int, options, n_grid: int = 400):
    """Progress ``(t, θ, θ̇, θ̈)`` at N+1 uniform times of a near time-optimal flight: as fast
    as 90 % of the speed limits along the path allow (the vertical limit on climbs, the
    acceleration limit in curves), accelerating and braking at 40 % of ``max_acceleration``.
    The optimum of the end-time cost flies close to that, so T0 lands near the optimal T."""
    lim = shot.limits
    L = float(ref.breaks[-1])
    th = np.linspace(0.0, L, n_grid)
    d1, d2 = ref(th, 1)[:, 0:3], ref(th, 2)[:, 0:3]
    speed_scale = np.maximum(np.linalg.norm(d1, axis=1), 1e-6)  # |dr/dθ|
    tangent = d1 / speed_scale[:, None]
    curvature = np.linalg.norm(np.cross(d1, d2), axis=1) / speed_scale**3
    a = 0.4 * lim.max_acceleration
    v_lim = np.minimum(0.9 * lim.max_speed, 0.9 * lim.max_vertical_speed / np.maximum(np.abs(tangent[:, 1]), 1e-6))
    v_lim = np.minimum(v_lim, np.sqrt(a / np.maximum(curvature, 1e-9)))
    ds = np.diff(th) * speed_scale[:-1]  # path length per grid step
    v = v_lim.copy()
    v[0] = v[-1] = 0.0
    for i in range(1, n_grid):  # accelerate forward, brake backward
        v[i] = min(v[i], np.sqrt(v[i - 1] ** 2 + 2 * a * ds[i - 1]))
    for i in range(n_grid - 2, -1, -1):
        v[i] = min(v[i], np.sqrt(v[i + 1] ** 2 + 2 * a * ds[i]))
    dt = 2 * ds / np.maximum(v[:-1] + v[1:], 1e-9)
    t_grid = np.concatenate([[0.0], np.cumsum(dt)])
    T0 = float(np.clip(1.1 * t_grid[-1], options.min_end_time * 1.01, options.max_end_time * 0.99))
    t = np.linspace(0.0, T0, N + 1)
    theta = np.interp(t, t_grid * T0 / t_grid[-1], th)
    theta_rate = np.gradient(theta, t, edge_order=2)
    theta_rate[0] = theta_rate[-1] = 0.0
    theta_acc = np.gradient(theta_rate, t, edge_order=2)
    return t, theta, np.maximum(theta_rate, 0.0), theta_acc


def cold_guess(inst, yaw0: float | None = None):
    """``(X (N+1, NX), U (N, NU))`` of a near time-optimal flight along the instance's path
    with its method's reference orientation (see :func:`limited_profile`)."""
    ref, shot, N = inst.reference, inst.shot, inst.options.N
    t, th, th1, th2 = inst.profile
    T0 = float(t[-1])
    r0, r1, r2 = (ref(th, nu)[:, 0:3] for nu in range(3))  # r_d and its θ-derivatives
    pos = r0
    vel = r1 * th1[:, None]
    acc = r2 * th1[:, None] ** 2 + r1 * th2[:, None]
    acc[0] = acc[-1] = 0.0
    jerk = np.gradient(acc, t, axis=0, edge_order=2)
    jerk[0] = jerk[-1] = 0.0
    yaw, pitch = orientation_reference(inst, th, pos)
    yaw = geometry.unwrap_angles(yaw)
    if yaw0 is not None:  # keep the guess on the branch of the initial heading
        yaw = yaw + 2 * np.pi * np.round((yaw0 - yaw[0]) / (2 * np.pi))
    xs = np.zeros((N + 1, NX))
    xs[:, X.state] = _states(t, pos, vel, acc, jerk, yaw, _clip_pitch(pitch, shot))
    xs[:, X.theta], xs[:, X.theta_rate], xs[:, X.end_time] = th, th1, T0
    return xs, _inputs(xs, T0 / N)


def guess_from_trajectory(traj: Trajectory, inst, keep_orientation: bool):
    """``(X, U)`` from a previous trajectory (resampled to N stages, progress rescaled to the
    new path length). Unless ``keep_orientation``, the camera angles are replaced by the
    method's reference orientation along the previous positions."""
    N, L = inst.options.N, inst.length
    T = traj.end_time
    t = np.linspace(traj.t[0], traj.t[-1], N + 1)
    # the same horizon: the stages themselves (sampling them would only cost time)
    smp = traj if traj.n_stages == N else traj.sample(t)
    scale = L / max(float(traj.theta[-1]), 1e-9)
    xs = np.zeros((N + 1, NX))
    xs[:, X.state] = smp.states
    xs[:, X.theta] = np.clip(smp.theta * scale, 0.0, L)
    xs[:, X.theta_rate] = np.maximum(smp.theta_rate * scale, 0.0)
    xs[:, X.end_time] = T
    if not keep_orientation:
        yaw, pitch = orientation_reference(inst, xs[:, X.theta], smp.position)
        s = _states(t - t[0], smp.position, smp.velocity, smp.acceleration, smp.jerk, yaw, _clip_pitch(pitch, inst.shot))
        for block in ("angles", "angular_rates", "angular_acceleration", "jerk_angular"):
            xs[:, getattr(STATE, block)] = s[:, getattr(STATE, block)]
    if traj.n_stages == N and keep_orientation:
        us = np.zeros((N, NU))
        us[:, U.snap] = traj.inputs
        us[:, U.progress_acceleration] = traj.progress_input * scale
        return xs, us
    return xs, _inputs(xs, T / N)
