"""Benchmark of the flight module against the simulated vehicle (``make bench``).

Measures, on a 60 s orbit plan (synthetic, camera on a target) and on planner plans of
benchmark shots when the planner is available:

- setpoint period jitter at 20 Hz over the 60 s plan in real time (p95 of
  ``|period - 50 ms|``, on the sending side and as received by the vehicle);
- position and camera-angle tracking RMS without wind, with ``type_mask`` 2048 (yaw rate
  ignored, the ArduPilot default) and 0 (yaw-rate feed-forward);
- what wind (mean + gusts) and GPS noise do to tracking and to the framing error of the
  flown trajectory: the angle between the camera's forward axis and the target (orbit), and
  the shift of the target's direction in the image between flown and planned.

Writes ``reports/bench/flight.csv``. ``--quick`` runs everything at 4x real time.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

__all__ = ["main"]

_TARGETS = {"jitter_p95_ms": 5.0, "position_rms_m": 0.3, "camera_angle_rms_deg": 1.0}


def _fly(plan, *, speedup: float, yaw_ff: bool = False, **sim_kw):
    from studykit.flight import Geofence, compare, replay
    from studykit.flight.sim import SimProcess

    # Home on the ground under the middle of the plan, so the benchmark shots' 100+ m spans fit.
    centre = 0.5 * (plan.position.min(axis=0) + plan.position.max(axis=0))
    home = np.array([centre[0], 0.0, centre[2]])
    # The vehicle runs in its own process, as a real one would: no shared interpreter lock.
    sim = SimProcess(speedup=speedup, estimate_delay_s=2.0, **sim_kw)
    receipts = np.zeros((0, 2))
    try:
        t0 = time.monotonic()
        result = replay(plan, sim.connect, yaw_rate_feedforward=yaw_ff, hold_s=1.0,
                        max_tracking_error_m=10.0, home=home, fence=Geofence(radius_m=300.0))  # fmt: skip
        wall = time.monotonic() - t0
    finally:
        receipts = sim.stop()
    if not result.ok:
        raise RuntimeError(f"benchmark replay aborted: {result.reason}")
    return result, compare(result.log, plan), receipts, wall


def _jitter_ms(periods: np.ndarray, nominal: float) -> tuple[float, float]:
    dev = np.abs(periods - nominal) * 1000.0
    return float(np.percentile(dev, 95)), float(dev.max())


def _view_direction(position, yaw, pitch, target):
    from studykit import geometry

    d = geometry.world_to_view(target[None, :] if target.ndim == 1 else target, position, yaw, pitch)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def _framing(comparison, plan) -> dict[str, float]:
    """Framing numbers of the flown trajectory (degrees)."""
    from studykit import geometry
    from studykit.flight import target_angle_error

    flown = comparison.flown
    planned = plan.sample(plan.t[0] + np.clip(flown.t, 0, plan.end_time))
    out: dict[str, float] = {}
    shot = plan.shot
    if shot is None or shot.keyframes[0].target is None:
        return out
    centre = np.asarray(shot.keyframes[0].target.center)
    ok = np.all(np.isfinite(flown.camera_pitch)) and np.all(np.isfinite(flown.camera_yaw))
    if not ok:
        return out
    flown_dir = np.stack([_view_direction(flown.position[i], flown.camera_yaw[i], flown.camera_pitch[i], centre)
                          for i in range(len(flown.t))])  # fmt: skip
    plan_dir = np.stack([_view_direction(planned.position[i], planned.camera_yaw[i], planned.camera_pitch[i], centre)
                         for i in range(len(flown.t))])  # fmt: skip
    shift = np.degrees(geometry.angle_between(flown_dir.reshape(-1, 3), plan_dir.reshape(-1, 3)))
    out["framing_shift_rms_deg"] = float(np.sqrt(np.mean(shift**2)))
    out["framing_shift_p95_deg"] = float(np.percentile(shift, 95))
    out["target_angle_flown_median_deg"] = float(np.median(target_angle_error(flown, centre)))
    out["target_angle_planned_median_deg"] = float(np.median(target_angle_error(planned, centre)))
    try:  # the shot's composition references (studykit.framing)
        from studykit.framing import reference

        rule = str(plan.stats.get("composition_rule", "thirds"))
        targets = reference.target_spline(shot)(planned.theta)[:, 0:3]
        desired = reference.direction_spline(shot, rule)(planned.theta)
        desired = desired / np.linalg.norm(desired, axis=1, keepdims=True)
        for name, poses in (("flown", flown), ("planned", planned)):
            pv = geometry.world_to_view(targets, poses.position, np.asarray(poses.camera_yaw), np.asarray(poses.camera_pitch))
            err = np.degrees(geometry.angle_between(pv, desired))
            out[f"framing_error_{name}_median_deg"] = float(np.median(err))
    except Exception:  # noqa: BLE001 - optional part; the other numbers stand without it
        pass
    return out


def _row(name, plan, result, comparison, receipts, wall, *, speedup, yaw_ff, wind, gusts, gps) -> dict:
    rate = result.log.meta["rate_hz"]
    sent = result.log.setpoint_periods()
    row = {
        "case": name, "plan": plan.method, "plan_s": round(plan.end_time, 2), "speedup": speedup,
        "type_mask": result.log.meta["type_mask"], "wind_m_s": wind, "gust_std_m_s": gusts, "gps_noise_m": gps,
        "wall_s": round(wall, 1), "setpoints": len(sent) + 1, "skipped": result.log.meta["skipped_setpoints"],
    }  # fmt: skip
    if speedup == 1.0:
        row["jitter_sent_p95_ms"], row["jitter_sent_max_ms"] = _jitter_ms(sent, 1.0 / rate)
        plan_rx = receipts[-len(sent) - 1 - int(rate * 1.0) : -int(rate * 1.0)] if len(receipts) > len(sent) else receipts
        rx_periods = np.diff(plan_rx[:, 1])
        row["jitter_received_p95_ms"], _ = _jitter_ms(rx_periods, 1.0 / rate)
    for q in ("position_m", "yaw_deg", "gimbal_pitch_deg", "camera_angle_deg"):
        row[f"{q.rsplit('_', 1)[0]}_rms_{q.rsplit('_', 1)[1]}"] = comparison.value(q)
    row["position_max_m"] = comparison.value("position_m", "max")
    row.update(_framing(comparison, plan))
    return row


def _planner_plans(n: int):
    try:
        from studykit.planner import plan as plan_shot
    except ImportError:
        return []
    from studykit.shot import Shot

    files = sorted((Path.cwd() / "data" / "benchmarks").glob("bench-*.json"))[:n]
    out = []
    for f in files:
        shot = Shot.from_dict(json.loads(f.read_text()))
        try:
            out.append((f.stem, plan_shot(shot, "ours")))
        except Exception as exc:  # noqa: BLE001 - report and go on with the rest
            print(f"planner failed on {f.name}: {exc}")
    return out


def main(argv=None) -> int:
    import pandas as pd

    from benchmarks import write_csv
    from studykit.flight.synthetic import orbit_trajectory

    parser = argparse.ArgumentParser(prog="python -m benchmarks flight", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="no real-time run (all at 4x)")
    parser.add_argument("--shots", type=int, default=2, help="planner benchmark shots to fly (0: none)")
    args, _ = parser.parse_known_args(argv)
    orbit = orbit_trajectory(duration_s=60.0, radius_m=15.0, altitude_m=10.0, arc_deg=300.0)
    fast = 4.0
    cases = [
        ("orbit real time", orbit, 1.0 if not args.quick else fast, False, 0.0, 0.0, 0.0),
        ("orbit yaw-rate ff", orbit, fast, True, 0.0, 0.0, 0.0),
        ("orbit wind 5 m/s + gusts 2", orbit, fast, True, 5.0, 2.0, 0.0),
        ("orbit wind 10 m/s + gusts 4", orbit, fast, True, 10.0, 4.0, 0.0),
        ("orbit wind 5 + gusts 2 + GPS 0.5 m", orbit, fast, True, 5.0, 2.0, 0.5),
    ]
    for name, tr in _planner_plans(args.shots):
        cases.append((f"{name} (planner)", tr, fast, False, 0.0, 0.0, 0.0))
        cases.append((f"{name} (planner) yaw-rate ff", tr, fast, True, 0.0, 0.0, 0.0))
        cases.append((f"{name} (planner) wind 5 + gusts 2", tr, fast, True, 5.0, 2.0, 0.0))
    rows = []
    for name, tr, speedup, yaw_ff, wind, gusts, gps in cases:
        print(f"flying: {name} ({tr.end_time:.0f} s plan at {speedup:g}x)", flush=True)
        result, comparison, receipts, wall = _fly(
            tr, speedup=speedup, yaw_ff=yaw_ff, wind_ned_m_s=(wind * 0.8, wind * 0.6, 0.0), gust_std_m_s=gusts,
            gps_noise_m=gps, seed=7,
        )  # fmt: skip
        rows.append(_row(name, tr, result, comparison, receipts, wall, speedup=speedup, yaw_ff=yaw_ff,
                         wind=wind, gusts=gusts, gps=gps))  # fmt: skip
    df = pd.DataFrame(rows)
    path = write_csv(df, "flight")
    with pd.option_context("display.width", 200, "display.max_columns", 40, "display.float_format", "{:.3f}".format):
        print(df.drop(columns=["plan"]).to_string(index=False))
    print(f"targets: {_TARGETS}")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
