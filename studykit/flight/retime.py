"""Fit a plan to the vehicle's limits: slow it down along the same path, or re-plan it.

:func:`time_scale` stretches a model trajectory in time by a factor ``k`` exactly: every
stage polynomial ``q(τ)`` becomes ``q(τ / k)``, so positions and angles (the path and what
the camera sees along it) stay and velocities divide by ``k``, net accelerations by ``k²``,
jerks by ``k³`` and the input by ``k⁴``. :func:`retime` picks the smallest ``k`` that brings
every rate and acceleration within the vehicle's bounds (:func:`~studykit.flight.checks.
limit_peaks`); a gimbal range no time can fix still refuses.

Re-planning is the other way (the issue's "planner re-solved with the vehicle's limits"):
the planner lives on the same floor as the flight layer, so it is passed in —
``retime(traj, envelope, replan=lambda shot: studykit.planner.plan(shot, "ours"))`` plans
the plan's shot again with ``shot.limits`` replaced by the vehicle's, and falls back to
time scaling only if that plan still exceeds a bound.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from .. import model
from ..errors import FlightError
from ..shot import Shot, Trajectory
from .checks import limit_peaks

__all__ = ["time_scale", "scale_needed", "retime"]

# Headroom on top of the exact factor so that the scaled plan is not *at* a bound.
_MARGIN = 1.01


def time_scale(traj: Trajectory, k: float) -> Trajectory:
    """``traj`` flown ``k`` times slower (k > 1) along the same path (exact for the model)."""
    if not (isinstance(k, (int, float)) and math.isfinite(k) and k > 0):
        raise FlightError(f"time_scale: k must be a positive number, got {k!r}")
    s = np.array(traj.states, float)
    nd = model.N_DOF
    g = np.zeros(nd)
    g[1] = -model.GRAVITY
    s[:, nd : 2 * nd] /= k
    # The translational "a" is the specific thrust: scale the net acceleration a + g.
    s[:, 2 * nd : 3 * nd] = (s[:, 2 * nd : 3 * nd] + g) / k**2 - g
    s[:, 3 * nd :] /= k**3
    stats = dict(traj.stats)
    stats["time_scale"] = float(k) * float(stats.get("time_scale", 1.0))
    return Trajectory(
        t=traj.t[0] + (np.asarray(traj.t) - traj.t[0]) * k,
        states=s,
        inputs=np.asarray(traj.inputs) / k**4,
        theta=traj.theta,
        theta_rate=np.asarray(traj.theta_rate) / k,
        progress_input=np.asarray(traj.progress_input) / k**2,
        method=traj.method,
        shot=traj.shot,
        stats=stats,
    )


def scale_needed(traj: Trajectory, envelope=None, limits=None) -> float:
    """The slow-down factor (>= 1) that brings every rate and acceleration of ``traj``
    within the bounds; FlightError when a range (gimbal pitch or yaw) is exceeded."""
    k = 1.0
    for p in limit_peaks(traj, limits, envelope):
        if p.power == 0:
            if p.exceeded:
                raise FlightError(f"{p.message()}; slowing the plan down cannot fix a range, re-plan it")
            continue
        if p.bound > 0 and p.value > p.bound:
            k = max(k, (p.value / p.bound) ** (1.0 / p.power))
    return k


def retime(traj: Trajectory, envelope=None, limits=None, replan: Callable[[Shot], Trajectory] | None = None) -> Trajectory:
    """``traj`` fitted to the vehicle: unchanged when it is within the bounds; else, with
    ``replan``, the plan's shot re-planned with the vehicle's limits; else (or when the
    re-plan still exceeds a bound) slowed down by :func:`scale_needed` (plus 1 %).
    ``stats["retimed"]`` says which happened."""
    k = scale_needed(traj, envelope, limits)
    if k <= 1.0:
        return traj
    lim = envelope.limits if envelope is not None else limits
    if replan is not None and traj.shot is not None and lim is not None:
        new = replan(dataclasses.replace(traj.shot, limits=lim))
        if not isinstance(new, Trajectory):
            raise FlightError(f"retime: replan must return a Trajectory, got {type(new).__name__}")
        k2 = scale_needed(new, envelope, limits)
        if k2 <= 1.0:
            new.stats["retimed"] = "re-planned with the vehicle's limits"
            return new
        out = time_scale(new, k2 * _MARGIN)
        out.stats["retimed"] = f"re-planned, then slowed down {k2 * _MARGIN:.3f}x"
        return out
    out = time_scale(traj, k * _MARGIN)
    out.stats["retimed"] = f"slowed down {k * _MARGIN:.3f}x along the same path"
    return out
