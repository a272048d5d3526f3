"""The autopilot's own guard for a silent companion: configured before a replay, restored after.

A companion process that freezes stops streaming *and* stops its heartbeat. Without a
guard the vehicle extrapolates the last velocity target for ArduPilot's ``GUID_TIMEOUT``
(3 s by default; issue 13: 8 m/s for 3 s, 36.6 m before it stopped) and nothing else
happens. :func:`configure_guard` sets, and remembers the values it replaced:

- ArduPilot Copter: ``GUID_TIMEOUT`` (the velocity/acceleration target timeout, s) short;
  ``FS_GCS_ENABLE = 7`` ("brake or land": BRAKE holds position and altitude without a pilot)
  with ``FS_GCS_TIMEOUT`` — the GCS failsafe fires when no heartbeat of the ground station
  (this link, system id ``MAV_GCS_SYSID``, 255) arrived for that long;
- PX4: ``COM_OF_LOSS_T`` (offboard loss timeout, s) short and ``COM_OBL_RC_ACT = 5`` (Hold,
  which holds position and altitude), ``NAV_DLL_ACT = 1`` (data link loss: Hold).

:func:`restore_guard` writes the old values back. The :class:`GuardReport` goes into the
pre-flight report and the log's metadata.
"""

from __future__ import annotations

import dataclasses
import math

from ..errors import FlightError
from .params import read_params, set_param

__all__ = ["GuardReport", "guard_settings", "configure_guard", "restore_guard"]


def guard_settings(autopilot: str, timeout_s: float = 0.5, gcs_timeout_s: float = 2.0) -> dict[str, float]:
    """The parameter values :func:`configure_guard` sets for ``autopilot``."""
    for name, v in (("timeout_s", timeout_s), ("gcs_timeout_s", gcs_timeout_s)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise FlightError(f"guard: {name} must be a positive number of seconds, got {v!r}")
    if autopilot == "ardupilot":
        return {"GUID_TIMEOUT": float(timeout_s), "FS_GCS_ENABLE": 7.0, "FS_GCS_TIMEOUT": float(gcs_timeout_s)}
    if autopilot == "px4":
        return {"COM_OF_LOSS_T": float(timeout_s), "COM_OBL_RC_ACT": 5.0, "NAV_DLL_ACT": 1.0,
                "COM_DL_LOSS_T": float(max(1.0, round(gcs_timeout_s)))}  # fmt: skip
    raise FlightError(f"guard: autopilot must be 'ardupilot' or 'px4', got {autopilot!r}")


@dataclasses.dataclass
class GuardReport:
    """``wanted``: the values asked for; ``previous``: what the vehicle had (restored after);
    ``now``: what it confirmed; ``missing``: parameters it does not have."""

    wanted: dict[str, float]
    previous: dict[str, float]
    now: dict[str, float]
    missing: list[str]

    @property
    def ok(self) -> bool:
        return not self.missing and all(math.isclose(self.now.get(k, math.nan), v, rel_tol=1e-5) for k, v in self.wanted.items())

    def summary(self) -> dict:
        return {"ok": self.ok, "set": dict(self.now), "previous": dict(self.previous), "missing": list(self.missing)}

    def lines(self) -> list[str]:
        out = [f"{k} = {self.now[k]:g} (was {self.previous[k]:g})" for k in self.wanted if k in self.now]
        out += [f"{k}: the vehicle has no such parameter" for k in self.missing]
        return out


def configure_guard(link, timeout_s: float = 0.5, gcs_timeout_s: float = 2.0) -> GuardReport:
    """Set the guard parameters (see the module docstring) on the vehicle of ``link``.
    FlightError when the vehicle refuses a value it has (so the replay does not start
    unguarded); parameters it does not have are reported as missing."""
    wanted = guard_settings(link.autopilot.key, timeout_s, gcs_timeout_s)
    previous = read_params(link, wanted)
    missing = [k for k in wanted if k not in previous]
    now = {}
    try:
        for name, value in wanted.items():
            if name in previous:
                now[name] = set_param(link, name, value)
    except FlightError:
        # Leave the vehicle as it was rather than half guarded.
        restore_guard(link, GuardReport(wanted, {k: previous[k] for k in now}, now, missing))
        raise
    return GuardReport(wanted, previous, now, missing)


def restore_guard(link, report: GuardReport) -> list[str]:
    """Write back the values :func:`configure_guard` replaced; returns what failed."""
    failed = []
    for name, value in report.previous.items():
        try:
            set_param(link, name, value)
        except FlightError as exc:
            failed.append(str(exc))
    return failed
