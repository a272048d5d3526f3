"""The pre-flight report: what the vehicle will fly, how the plan was fitted to it, its guard.

:func:`fit_plan` compares a plan with the vehicle's :class:`~studykit.flight.params.
VehicleEnvelope` and refuses it — naming the quantity, the planned value, the plan time and
the parameter — or, when asked (``retime``), fits it (:func:`~studykit.flight.retime.retime`).
:class:`PreflightReport` collects that with the guard (:mod:`~studykit.flight.guard`), the
streams asked for (:mod:`~studykit.flight.streams`) and the gimbal; the replay puts it in the
log's metadata (``preflight``) and :meth:`PreflightReport.lines` is what the CLI prints.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

from ..errors import FlightError
from ..shot import Trajectory
from .checks import check_limits, limit_peaks
from .retime import retime as _retime

__all__ = ["PreflightReport", "fit_plan"]


@dataclasses.dataclass
class PreflightReport:
    """Filled in by the replay as it goes; every part optional (None: not done)."""

    envelope: Any = None
    peaks: list = dataclasses.field(default_factory=list)
    retimed: str = ""
    original_end_time_s: float | None = None
    guard: Any = None
    streams: Any = None
    gimbal_protocol: str = "none"
    gimbal_frame: str = ""
    gimbal_check: str = ""

    def summary(self) -> dict:
        env = self.envelope
        return {
            "limits_from": dict(env.sources) if env is not None else {},
            "params": dict(env.params) if env is not None else {},
            "peaks": [{"quantity": p.quantity, "value": p.value, "bound": p.bound, "time_s": p.time_s,
                       "unit": p.unit, "source": p.source} for p in self.peaks],  # fmt: skip
            "retimed": self.retimed,
            "original_end_time_s": self.original_end_time_s,
            "guard": self.guard.summary() if self.guard is not None else None,
            "streams": self.streams.summary() if self.streams is not None else None,
            "gimbal_protocol": self.gimbal_protocol,
            "gimbal_frame": self.gimbal_frame,
            "gimbal_check": self.gimbal_check,
        }

    def lines(self) -> list[str]:
        """The report as sentences, one per line."""
        out = []
        if self.envelope is not None:
            out.append("vehicle limits: " + "; ".join(f"{k} from {v}" for k, v in sorted(self.envelope.sources.items())))
            worst = sorted((p for p in self.peaks if p.power > 0 and p.bound > 0), key=lambda p: -p.value / p.bound)[:3]
            for p in worst:
                out.append(f"plan peak {p.quantity} {p.value:.2f} {p.unit} at t = {p.time_s:.1f} s "
                           f"({100 * p.value / p.bound:.0f} % of {p.source})")  # fmt: skip
        if self.retimed:
            out.append(f"plan fitted to the vehicle: {self.retimed}")
        if self.guard is not None:
            state = "set" if self.guard.ok else "INCOMPLETE"
            out.append(f"companion-loss guard {state}: " + ", ".join(self.guard.lines()))
        if self.streams is not None:
            out.append("streams: " + ", ".join(f"{k} {v['hz']:g} Hz ({v['method']})" for k, v in self.streams.summary().items()))
        if self.gimbal_protocol != "none":
            out.append(f"gimbal: protocol {self.gimbal_protocol}, reports in the {self.gimbal_frame or 'flagged'} frame"
                       + (f"; {self.gimbal_check}" if self.gimbal_check else ""))  # fmt: skip
        return out


def fit_plan(traj: Trajectory, envelope, retime: str | Callable | None, report: PreflightReport | None = None) -> Trajectory:
    """``traj`` if it is within ``envelope``; else FlightError naming what it exceeds
    (``retime`` None), the plan slowed down along its path (``"scale"``) or re-planned by
    the callable ``retime(shot) -> Trajectory`` with the vehicle's limits."""
    if retime not in (None, "scale") and not callable(retime):
        raise FlightError(f"retime must be None, 'scale' or a callable replan(shot) -> Trajectory, got {retime!r}")
    if report is not None:
        report.envelope = envelope
        report.peaks = limit_peaks(traj, envelope=envelope)
    if retime is None:
        check_limits(traj, envelope=envelope)
        return traj
    fitted = _retime(traj, envelope=envelope, replan=retime if callable(retime) else None)
    if fitted is not traj and report is not None:
        report.retimed = f"{fitted.stats.get('retimed', 'retimed')} ({traj.end_time:.1f} s -> {fitted.end_time:.1f} s)"
        report.original_end_time_s = traj.end_time
        report.peaks = limit_peaks(fitted, envelope=envelope)
    check_limits(fitted, envelope=envelope)
    return fitted
