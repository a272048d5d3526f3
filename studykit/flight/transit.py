"""The moves before and after a plan: a rest-to-rest transit to its start, and "still" setpoints.

:func:`transit_rows` is a quintic (zero velocity and acceleration at both ends) from the
vehicle's state to the plan's first setpoint, its peak speed the transit speed and its yaw
going the short way; :func:`still` is a setpoint with its rates zeroed (settle and hold).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["still", "transit_rows"]


def _quintic(tau: np.ndarray, T: float):
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    ds = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T
    dds = (60 * tau - 180 * tau**2 + 120 * tau**3) / T**2
    return s, ds, dds


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def transit_rows(start_ned, start_yaw, start_gimbal, goal: dict, rate_hz: float, speed_m_s: float,
                 yaw_rate_rad_s: float) -> list[dict]:  # fmt: skip
    """Setpoints (dicts as :meth:`SetpointStream.row`) of a rest-to-rest quintic move from
    the vehicle's state to the setpoint ``goal``; its peak speed is ``speed_m_s``."""
    p0 = np.asarray(start_ned, float)
    p1 = np.array([goal["north"], goal["east"], goal["down"]])
    dist = float(np.linalg.norm(p1 - p0))
    dyaw = _wrap(goal["yaw"] - start_yaw)
    dgim = np.array([goal["gimbal_pitch"] - start_gimbal[0], _wrap(goal["gimbal_yaw"] - start_gimbal[1])])
    # A quintic's peak rate is 15/8 of its mean rate.
    T = max(2.0, 1.875 * dist / speed_m_s, 1.875 * abs(dyaw) / yaw_rate_rad_s, 1.875 * float(np.max(np.abs(dgim))))
    n = int(math.ceil(T * rate_hz)) + 1
    tau = np.linspace(0.0, 1.0, n)
    s, ds, dds = _quintic(tau, T)
    rows = []
    for k in range(n):
        p = p0 + (p1 - p0) * s[k]
        v = (p1 - p0) * ds[k]
        a = (p1 - p0) * dds[k]
        rows.append({
            "t": math.nan, "north": p[0], "east": p[1], "down": p[2], "vn": v[0], "ve": v[1], "vd": v[2],
            "an": a[0], "ae": a[1], "ad": a[2], "yaw": _wrap(start_yaw + dyaw * s[k]), "yaw_rate": dyaw * ds[k],
            "gimbal_pitch": start_gimbal[0] + dgim[0] * s[k], "gimbal_yaw": _wrap(start_gimbal[1] + dgim[1] * s[k]),
        })  # fmt: skip
    return rows


def still(row: dict) -> dict:
    r = dict(row)
    for k in ("vn", "ve", "vd", "an", "ae", "ad", "yaw_rate"):
        r[k] = 0.0
    return r
