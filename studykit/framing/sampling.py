"""Dense sampling of a trajectory between its stages, and its peak values against the limits.

A trajectory of the model moves smoothly, and exactly (see
:func:`studykit.model.interpolate_stage`), between its stages. :func:`dense_samples` evaluates
that motion at equal steps inside every stage; :func:`limit_peaks` measures speed,
acceleration, jerk, rates, the gimbal's ranges and the altitude there against
:class:`~studykit.model.VehicleLimits`. This is the vehicle's yardstick, independent of how a
trajectory was made: :mod:`studykit.metrics` reports it for any trajectory.
"""

from __future__ import annotations

import numpy as np

from .. import model
from ..model import INPUT, VehicleLimits
from ..shot import Samples, Trajectory

__all__ = ["dense_samples", "limit_peaks"]


def dense_samples(traj: Trajectory, samples_per_stage: int):
    """``(times (M,), states (M, 24), theta (M,))`` at ``samples_per_stage`` equal steps in
    every stage and the end, M = N·samples_per_stage + 1, exact for the model: per stage
    ``s(τ) = A(τ) s_k + B(τ) u_k + c(τ)`` (:func:`studykit.model.discrete_matrices`) for all
    stages at once."""
    n = samples_per_stage
    dt = traj.dt
    frac = np.arange(n) / n
    N = traj.n_stages
    states = np.empty((N, n, model.N_STATE))
    uniform = np.allclose(dt, dt[0], rtol=1e-12, atol=0.0)
    for j, f in enumerate(frac):
        if uniform:
            A, B, c = model.discrete_matrices(f * dt[0])
            states[:, j] = traj.states[:-1] @ A.T + traj.inputs @ B.T + c
        else:
            for k in range(N):
                states[k, j] = model.step(traj.states[k], traj.inputs[k], f * dt[k])
    tau = frac[None, :] * dt[:, None]
    theta = traj.theta[:-1, None] + traj.theta_rate[:-1, None] * tau + traj.progress_input[:, None] * tau**2 / 2
    times = (traj.t[:-1, None] + tau).ravel()
    return (
        np.concatenate([times, traj.t[-1:]]),
        np.vstack([states.reshape(N * n, model.N_STATE), traj.states[-1:]]),
        np.concatenate([theta.ravel(), traj.theta[-1:]]),
    )


def limit_peaks(traj: Trajectory, limits: VehicleLimits, samples_per_stage: int = 4) -> dict:
    """Peak values against ``limits``, sampled ``samples_per_stage`` times per stage (exact
    for the model).

    Returns ``{"peaks": {quantity: (peak, limit, time_s)}, "worst_violation": float,
    "worst_quantity": str, "worst_time_s": float, "min_altitude": float}``;
    ``worst_violation`` is the largest ``peak / limit − 1`` (≤ 0 when every limit holds); the
    gimbal-pitch and altitude ranges count relative to the pitch span and to
    ``max(1, min_altitude)``."""
    times, states, theta = dense_samples(traj, samples_per_stage)
    s = Samples(t=times, states=states, theta=theta, theta_rate=np.zeros_like(theta))
    u = traj.inputs
    stage_t = traj.t[:-1]

    def peak(values: np.ndarray, at: np.ndarray):
        a = np.abs(values)
        if a.ndim > 1:
            a = a.max(axis=1)
        i = int(np.argmax(a))
        return float(a[i]), float(at[i])

    sampled = {
        "speed": s.speed,
        "vertical_speed": s.velocity[:, 1],
        "acceleration": np.linalg.norm(s.acceleration, axis=1),
        "jerk": s.jerk,
        "yaw_rate": s.quad_yaw_rate,
        "gimbal_yaw_rate": s.gimbal_yaw_rate,
        "gimbal_pitch_rate": s.gimbal_pitch_rate,
        "angular_acceleration": s.angular_acceleration,
        "angular_jerk": s.angular_jerk,
        "gimbal_yaw": s.gimbal_yaw,
    }
    bounds = {
        "speed": limits.max_speed,
        "vertical_speed": limits.max_vertical_speed,
        "acceleration": limits.max_acceleration,
        "jerk": limits.max_jerk,
        "snap": limits.max_snap,
        "yaw_rate": limits.max_yaw_rate,
        "gimbal_yaw_rate": limits.max_gimbal_yaw_rate,
        "gimbal_pitch_rate": limits.max_gimbal_pitch_rate,
        "angular_acceleration": limits.max_angular_acceleration,
        "angular_jerk": limits.max_angular_jerk,
        "angular_snap": limits.max_angular_snap,
        "gimbal_yaw": max(limits.gimbal_yaw_max, 1e-9),
    }
    peaks = {}
    for name in bounds:
        if name == "snap":
            value, at = peak(u[:, INPUT.snap_linear], stage_t)
        elif name == "angular_snap":
            value, at = peak(u[:, INPUT.snap_angular], stage_t)
        else:
            value, at = peak(sampled[name], times)
        peaks[name] = (value, bounds[name], at)
    worst, worst_name, worst_t = -np.inf, "", float("nan")
    for name, (value, lim, at) in peaks.items():
        if value / lim - 1.0 > worst:
            worst, worst_name, worst_t = value / lim - 1.0, name, at
    span = limits.gimbal_pitch_max - limits.gimbal_pitch_min
    pitch = s.gimbal_pitch
    over = np.maximum(pitch - limits.gimbal_pitch_max, limits.gimbal_pitch_min - pitch) / span
    low = (limits.min_altitude - s.position[:, 1]) / max(1.0, limits.min_altitude)
    for name, v in (("gimbal_pitch", over), ("altitude", low)):
        i = int(np.argmax(v))
        if v[i] > worst:
            worst, worst_name, worst_t = float(v[i]), name, float(times[i])
    return {
        "peaks": peaks,
        "worst_violation": float(worst),
        "worst_quantity": worst_name,
        "worst_time_s": float(worst_t),
        "min_altitude": float(np.min(s.position[:, 1])),
    }
