"""How a replay ends and aborts: in a mode that holds position and altitude without a pilot.

- End (ArduPilot): stay in GUIDED and send a *position-only* target at the plan's final
  state — GUIDED holds it indefinitely, where velocity targets time out (``GUID_TIMEOUT``)
  and LOITER follows the throttle stick down (issue 13: 20 m to the ground at 2.5 m/s).
- Abort (ArduPilot): BRAKE (stops as fast as the lean limit allows), wait until stopped,
  then GUIDED holding a position-only target where it stopped.
- PX4: AUTO.LOITER (Hold) for both; it holds position and altitude without sticks.
- ``pilot_on_sticks``: LOITER (after BRAKE on an abort) — for a pilot who wants the sticks.

Each function returns the name of the hold it confirmed, e.g. ``"BRAKE, then GUIDED hold"``,
and raises FlightError when the vehicle did not take it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..errors import FlightError
from .setpoints import TYPE_MASK_POSITION_YAW

__all__ = ["send_position_hold", "end_hold", "abort_hold"]


def send_position_hold(link, ned, yaw: float, repeats: int = 3) -> None:
    """A position-only ``SET_POSITION_TARGET_LOCAL_NED`` (type_mask position + yaw) at
    ``ned`` (3,) m with heading ``yaw`` rad, sent ``repeats`` times (UDP may lose one)."""
    n, e, d = (float(v) for v in ned)
    row = {"north": n, "east": e, "down": d, "vn": 0.0, "ve": 0.0, "vd": 0.0, "an": 0.0, "ae": 0.0, "ad": 0.0,
           "yaw": float(yaw), "yaw_rate": 0.0}  # fmt: skip
    for _ in range(repeats):
        t = link.clock.now() if link.clock.ready else 0.0
        link.send_setpoint(row, TYPE_MASK_POSITION_YAW, t)


def end_hold(link, final_row: dict, pilot_on_sticks: bool, event: Callable[[str], None]) -> str:
    """Leave the vehicle holding the plan's final state; see the module docstring."""
    ap = link.autopilot
    if pilot_on_sticks:
        link.set_mode(ap.pilot_hold_mode, timeout=2.0)
        event(f"mode {ap.pilot_hold_mode} set (end; a pilot is on the sticks)")
        return ap.pilot_hold_mode
    if ap.hold_in_offboard:
        send_position_hold(link, (final_row["north"], final_row["east"], final_row["down"]), final_row["yaw"])
        if not link.is_mode(ap.offboard_mode):
            raise FlightError(f"end: the vehicle is in {link.mode}, not {ap.offboard_mode}; cannot hold the final setpoint")
        event(f"{ap.offboard_mode} hold of the final position (position-only target)")
        return f"{ap.offboard_mode} hold"
    link.set_mode(ap.hold_mode, timeout=2.0)
    event(f"mode {ap.hold_mode} set (end)")
    return ap.hold_mode


def _wait_stopped(link, timeout: float, speed_m_s: float = 0.2) -> None:
    try:
        link.wait(lambda: link.position() is not None and float(np.linalg.norm(link.position().velocity)) < speed_m_s,
                  timeout, "the vehicle to stop")  # fmt: skip
    except FlightError:
        pass  # hold anyway; the caller's log shows the speed


def abort_hold(link, pilot_on_sticks: bool, event: Callable[[str], None], stop_timeout_s: float = 5.0) -> str:
    """Stop and hold where the vehicle stops; see the module docstring."""
    ap = link.autopilot
    target = ap.pilot_hold_mode if pilot_on_sticks else ap.hold_mode
    if ap.brake_mode == target:  # PX4: Hold stops and holds by itself
        link.set_mode(target, timeout=2.0)
        event(f"mode {target} set (abort)")
        return target
    link.set_mode(ap.brake_mode, timeout=2.0)
    event(f"mode {ap.brake_mode} set (abort)")
    _wait_stopped(link, stop_timeout_s)
    link.set_mode(target, timeout=2.0)
    if target == ap.offboard_mode and ap.hold_in_offboard:
        pos = link.position()
        yaw = link.yaw()
        send_position_hold(link, pos.ned, yaw if yaw is not None else 0.0)
        event(f"{target} hold where the vehicle stopped (NED {np.round(pos.ned, 2).tolist()} m)")
        return f"{ap.brake_mode}, then {target} hold"
    event(f"mode {target} set (hold)")
    return f"{ap.brake_mode}, then {target}"
