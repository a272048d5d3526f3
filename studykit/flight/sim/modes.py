"""ArduCopter's flight modes in the simulated vehicle: what each one follows, and its failsafes.

A mixin of :class:`~studykit.flight.sim.vehicle.SimVehicle` (it works on the vehicle's state):

- GUIDED follows the latest ``SET_POSITION_TARGET_LOCAL_NED``, extrapolated with its velocity
  and acceleration; velocity/acceleration targets time out after ``GUID_TIMEOUT`` (the vehicle
  stops where the target then was), position-only targets are held indefinitely;
- BRAKE stops at the stopping point the lean limit allows and holds it;
- LOITER, POSHOLD, ALT_HOLD (and the manual modes) hold position and follow the throttle stick
  in altitude: at rest at the bottom (no pilot) they descend at ``PILOT_SPEED_DN`` (0:
  ``PILOT_SPEED_UP``) to the ground and land — what issue 13 saw on SITL;
- RTL climbs to ``RTL_ALT`` over home; LAND descends at ``LAND_SPEED`` and disarms;
- the GCS failsafe: ``FS_GCS_ENABLE`` set and no heartbeat of the ground station
  (``MAV_GCS_SYSID``) for ``FS_GCS_TIMEOUT`` → BRAKE (7), RTL (1, 3, 6) or LAND (4, 5);
- arming refused until the position estimate is ready; GUIDED take-off to an altitude.
"""

from __future__ import annotations

import math

import numpy as np

from ...model import GRAVITY
from .._mav import ARDUPILOT_COPTER_MODES, mavlink
from .physics import Reference

__all__ = ["CopterModes"]

_MODES = ARDUPILOT_COPTER_MODES
_MODE_NAMES = {v: k for k, v in _MODES.items()}
_NEEDS_POSITION = ("GUIDED", "LOITER", "BRAKE", "RTL", "AUTO", "POSHOLD", "CIRCLE")
_THROTTLE_MODES = ("LOITER", "POSHOLD", "ALT_HOLD", "STABILIZE", "ACRO", "CIRCLE")


class CopterModes:
    """Flight-mode behaviour of :class:`SimVehicle` (see the module docstring)."""

    def _set_mode(self, number: int) -> bool:
        name = _MODE_NAMES.get(number)
        if name is None:
            return False
        if name in _NEEDS_POSITION and not self._estimate_ready:
            self._status(mavlink.MAV_SEVERITY_WARNING, f"Mode change failed: {name} requires position")
            return False
        self._mode = number
        if self._flying:
            if name == "LAND":
                self._hold_here(brake=False)
                self._phase, self._phase_t0 = "land", self._t
            elif name == "RTL":
                self._hold = np.array([0.0, 0.0, min(self._air.p[2], -self.params["RTL_ALT"] / 100.0)])
                self._hold_yaw = self._air.yaw
            elif name == "GUIDED":
                self._ref = None
                self._hold_here(brake=True)
            else:
                self._hold_here(brake=name == "BRAKE")
        return True

    def _arm(self, arm: bool, force: bool) -> int:
        if not arm:
            if self._flying and not force:
                self._status(mavlink.MAV_SEVERITY_CRITICAL, "Disarm: vehicle is flying")
                return mavlink.MAV_RESULT_FAILED
            self._armed = False
            self._flying = False
            return mavlink.MAV_RESULT_ACCEPTED
        if self._armed:
            return mavlink.MAV_RESULT_ACCEPTED
        if not self._estimate_ready:
            self._status(mavlink.MAV_SEVERITY_CRITICAL, "PreArm: Need Position Estimate")
            return mavlink.MAV_RESULT_FAILED
        if self.mode not in ("GUIDED", "LOITER", "STABILIZE", "ALT_HOLD", "POSHOLD", "BRAKE"):
            self._status(mavlink.MAV_SEVERITY_CRITICAL, "Arm: Mode not armable")
            return mavlink.MAV_RESULT_FAILED
        self._armed = True
        self._armed_at = self._t
        self._status(mavlink.MAV_SEVERITY_INFO, "Arming motors")
        return mavlink.MAV_RESULT_ACCEPTED

    def _takeoff(self, altitude: float) -> int:
        if self.mode != "GUIDED" or not self._armed or self._flying or not altitude > 0:
            why = "not armed" if not self._armed else "already flying" if self._flying else f"mode {self.mode}"
            self._status(mavlink.MAV_SEVERITY_WARNING, f"Takeoff failed: {why}")
            return mavlink.MAV_RESULT_FAILED
        self._flying = True
        self._phase, self._phase_t0 = "takeoff", self._t
        self._takeoff_alt = float(altitude)
        self._hold = self._air.p.copy()
        self._hold_yaw = self._air.yaw
        self._ref = None
        return mavlink.MAV_RESULT_ACCEPTED

    def _failsafes(self) -> None:
        p = self.params
        enabled = int(p.get("FS_GCS_ENABLE", 0))
        if not enabled or self._gcs_failsafe or not math.isfinite(self._gcs_seen):
            return
        if self._t - self._gcs_seen > p.get("FS_GCS_TIMEOUT", 5.0):
            self._gcs_failsafe = True
            self._status(mavlink.MAV_SEVERITY_CRITICAL, "GCS Failsafe")
            target = {1: "RTL", 3: "RTL", 4: "LAND", 5: "LAND", 6: "RTL", 7: "BRAKE"}.get(enabled, "RTL")
            self._set_mode(_MODES[target])

    def _throttle_climb(self) -> float:
        """Climb rate (m/s, up +) LOITER & co. make of the throttle stick."""
        p = self.params
        stick = 0.5 if self.config.pilot_on_sticks else 0.0
        dz = p.get("THR_DZ", 100.0) / 1000.0
        up = p["PILOT_SPEED_UP"] / 100.0
        down = (p["PILOT_SPEED_DN"] or p["PILOT_SPEED_UP"]) / 100.0
        if stick > 0.5 + dz:
            return up * (stick - 0.5 - dz) / (0.5 - dz)
        if stick < 0.5 - dz:
            return down * (stick - 0.5 + dz) / (0.5 - dz)
        return 0.0

    def _reference(self, dt: float) -> Reference:
        zero = np.zeros(3)
        air = self._air
        if self._phase == "takeoff":
            target_z = -self._takeoff_alt
            speed = self.config.takeoff_speed_m_s
            z = max(target_z, self._hold[2] - speed * (self._t - self._phase_t0))
            vz = -speed if z > target_z else 0.0
            return Reference(np.array([self._hold[0], self._hold[1], z]), np.array([0, 0, vz]), zero, self._hold_yaw)
        if self._phase == "land" or self.mode == "LAND":
            speed = self.params["LAND_SPEED"] / 100.0
            self._hold[2] = min(0.5, self._hold[2] + speed * dt)
            return Reference(self._hold.copy(), np.array([0, 0, speed]), zero, self._hold_yaw)
        if self.mode == "GUIDED" and self._ref is not None:
            r = self._ref
            tau = self._t - r["t"]
            timeout = self.params.get("GUID_TIMEOUT", 3.0)
            if r["moving"] and tau > timeout:
                # Velocity and acceleration targets time out: stop where the target then was.
                p = r["p"] + r["v"] * timeout + r["a"] * timeout**2 / 2
                return Reference(p, zero, zero, float(r["yaw"] + r["yaw_rate"] * timeout))
            p = r["p"] + r["v"] * tau + r["a"] * tau**2 / 2
            return Reference(p, r["v"] + r["a"] * tau, r["a"], float(r["yaw"] + r["yaw_rate"] * tau), r["yaw_rate"])
        if self.mode in _THROTTLE_MODES:
            climb = self._throttle_climb()
            self._hold[2] -= climb * dt
            if climb < 0 and air.p[2] > -0.05:
                self._land_complete()
            return Reference(self._hold.copy(), np.array([0.0, 0.0, -climb]), zero, self._hold_yaw)
        return Reference(self._hold.copy(), zero, zero, self._hold_yaw)

    def _land_complete(self) -> None:
        self._air.on_ground()
        self._flying = False
        self._armed = False
        self._phase = "ground"
        self._status(mavlink.MAV_SEVERITY_INFO, "Land complete, disarming")

    def _phase_step(self) -> None:
        air = self._air
        if self._phase == "takeoff" and -air.p[2] >= self._takeoff_alt - 0.05:
            self._phase = "air"
            self._hold_here(brake=False)
            self._hold[2] = -self._takeoff_alt
        elif (self._phase == "land" or self.mode == "LAND") and air.p[2] >= -0.02:
            self._land_complete()

    def _hold_here(self, brake: bool = True) -> None:
        # BRAKE and the loiter modes stop where the vehicle can: position plus stopping distance.
        air = self._air
        self._hold = air.stopping_point(0.5 * GRAVITY * math.tan(self._limits.lean)) if brake else air.estimate.copy()
        self._hold_yaw = air.yaw
        air.integral[:] = 0.0
