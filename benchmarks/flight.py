"""Benchmark of the flight module against the simulated vehicle (``make bench``).

What issue 13 asks of a replay, measured on :class:`~studykit.flight.sim.SimVehicle` (the
ArduPilot Copter personality with its default parameters):

- the vehicle's limits read from its parameters over MAVLink (``read_envelope``), every
  benchmark shot (``data/benchmarks``) planned with them (``ours``; time-scaled along its
  path only where a bound the planner does not model, e.g. ``WPNAV_ACCEL_Z``, is exceeded);
- each replayed (simulator in its own process, 2x real time): completes; flown vs planned
  position RMS (target <= 0.3 m) and camera-angle RMS of the *achieved* camera (the vehicle's
  ATTITUDE composed with the servo mount's body-frame report; target <= 1 deg); then the
  end's hold over 10 s of the vehicle's time (altitude within 0.5 m, position within 1 m);
- every abort path (Ctrl-C, tracking error, link loss, autopilot freeze, companion freeze)
  on one shot, with its hold numbers;
- on the first shots, without yaw-rate feed-forward (type_mask 2048) against the default (0);
- one 60 s orbit in real time for the setpoint jitter (p95 of ``|period - 50 ms|``).

Each row carries the wall time, the CPU time of this process and its children, and the load
average at its start. Writes ``reports/bench/flight.csv``. ``--quick``: 3 shots, no real-time run.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import resource
import time
from pathlib import Path

import numpy as np

__all__ = ["main"]

_TARGETS = {"position_rms_m": 0.3, "camera_angle_rms_deg": 1.0, "hold_altitude_m": 0.5, "hold_position_m": 1.0,
            "jitter_p95_ms": 5.0}  # fmt: skip
SPEEDUP = 2.0  # a loaded 2-core machine starves a faster simulator (see the CPU and load columns)
HOLD_S = 10.0


def _cpu() -> float:
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def _home_and_fence(plan):
    from studykit.flight import Geofence

    # Home on the ground under the plan's start (take off into it); a fence wide enough for the
    # benchmark shots' 100+ m spans.
    from studykit.flight.setpoints import default_home

    return default_home(plan), Geofence(radius_m=300.0)


def _hold_numbers(history, t0: float, seconds: float = HOLD_S) -> dict[str, float]:
    w = history[(history["t_vehicle_s"] >= t0) & (history["t_vehicle_s"] <= t0 + seconds)]
    if len(w) < 2 or w["t_vehicle_s"].iloc[-1] - w["t_vehicle_s"].iloc[0] < seconds - 0.2:
        return {"hold_altitude_m": float("nan"), "hold_position_m": float("nan"), "hold_s": 0.0}
    ned = w[["north_m", "east_m", "down_m"]].to_numpy()
    return {
        "hold_altitude_m": float(np.max(np.abs(ned[:, 2] - ned[0, 2]))),
        "hold_position_m": float(np.max(np.hypot(ned[:, 0] - ned[0, 0], ned[:, 1] - ned[0, 1]))),
        "hold_s": float(w["t_vehicle_s"].iloc[-1] - w["t_vehicle_s"].iloc[0]),
    }


def _vehicle_envelope():
    """The simulated vehicle's limits, read over MAVLink as from any autopilot."""
    from studykit.flight import Link
    from studykit.flight.params import read_envelope
    from studykit.flight.sim import SimVehicle

    with SimVehicle("udpin:127.0.0.1:0", estimate_delay_s=0.5) as sim, Link(f"udpout:127.0.0.1:{sim.address[1]}") as link:
        return read_envelope(link)


def _plans(envelope, n: int, start: int = 0):
    from studykit.flight.retime import retime
    from studykit.planner import plan as plan_shot
    from studykit.shot import Shot

    files = sorted((Path.cwd() / "data" / "benchmarks").glob("bench-*.json"))[start : start + n]
    out = []
    for f in files:
        shot = Shot.from_dict(json.loads(f.read_text()))
        t0 = time.process_time()
        try:
            planned = plan_shot(dataclasses.replace(shot, limits=envelope.limits), "ours")
        except Exception as exc:  # noqa: BLE001 - report and go on with the rest
            print(f"planner failed on {f.name}: {exc}")
            continue
        fitted = retime(planned, envelope=envelope)
        out.append((f.stem, fitted, time.process_time() - t0, fitted.stats.get("retimed", "")))
    return out


def _fly(name, plan, *, speedup=SPEEDUP, yaw_ff=True, hold=True, **sim_kw) -> dict:
    from studykit.flight import compare, replay
    from studykit.flight.sim import SimProcess

    home, fence = _home_and_fence(plan)
    load = os.getloadavg()[0]
    cpu0, t0 = _cpu(), time.monotonic()
    sim = SimProcess(speedup=speedup, estimate_delay_s=2.0, **sim_kw)
    try:
        result = replay(plan, sim.connect, yaw_rate_feedforward=yaw_ff, hold_s=1.0, home=home, fence=fence)
        end_vehicle_s = None
        if result.ok and hold:
            rows = result.log.rows("position")
            end_vehicle_s = float(rows["t_vehicle_s"].iloc[-1])
            time.sleep((HOLD_S + 1.0) / speedup)
    finally:
        receipts = sim.stop()
    wall = time.monotonic() - t0
    row = {"case": name, "plan_s": round(plan.end_time, 2), "speedup": speedup, "type_mask": result.log.meta["type_mask"],
           "status": result.status, "reason": result.reason, "hold_mode": result.hold_mode,
           "skipped": result.log.meta["skipped_setpoints"]}  # fmt: skip
    if result.ok:
        c = compare(result.log, plan)
        row.update(position_rms_m=c.value("position_m"), position_max_m=c.value("position_m", "max"),
                   camera_angle_rms_deg=c.value("camera_angle_deg"), yaw_rms_deg=c.value("yaw_deg"),
                   gimbal_pitch_rms_deg=c.value("gimbal_pitch_deg"),
                   reported_vs_achieved_pitch_rms_deg=float(np.degrees(np.sqrt(np.nanmean(
                       (c.samples["reported_gimbal_pitch_rad"] - c.samples["gimbal_pitch_rad"]) ** 2)))))  # fmt: skip
        if end_vehicle_s is not None and sim.history is not None:
            row.update(_hold_numbers(sim.history, end_vehicle_s))
    if speedup == 1.0:
        sent = result.log.setpoint_periods()
        nominal = 1.0 / result.log.meta["rate_hz"]
        row["jitter_sent_p95_ms"] = float(np.percentile(np.abs(sent - nominal) * 1e3, 95))
        rx = np.diff(receipts[:, 1]) if len(receipts) > 2 else np.array([nominal])
        rx = rx[rx < 5 * nominal]
        row["jitter_received_p95_ms"] = float(np.percentile(np.abs(rx - nominal) * 1e3, 95))
    row.update(wall_s=round(wall, 1), cpu_s=round(_cpu() - cpu0, 1), load_1min=round(load, 2))
    return row


def _abort_paths(plan) -> list[dict]:
    """Each abort path on the in-process simulator (it has to be poked), with the hold after."""
    from studykit.flight import Link, replay
    from studykit.flight.sim import SimVehicle

    home, fence = _home_and_fence(plan)
    start = 0.3 * plan.end_time
    rows = []

    def ctrl_c(sim, link):
        def tick(t):
            if t.phase == "plan" and t.plan_t >= start:
                raise KeyboardInterrupt
        return tick

    def link_loss(sim, link):
        done = []

        def tick(t):
            if t.phase == "plan" and t.plan_t >= start and not done:
                done.append(1)
                sim.cut_link(12.0)
        return tick

    def autopilot_freeze(sim, link):
        done = []

        def tick(t):
            if t.phase == "plan" and t.plan_t >= start and not done:
                done.append(1)
                sim.freeze(10.0)
        return tick

    def companion_freeze(sim, link):
        done = []

        def tick(t):
            if t.phase == "plan" and t.plan_t >= start and not done:
                done.append(1)
                with link._send_lock:
                    time.sleep(12.0 / SPEEDUP)
        return tick

    cases = [("Ctrl-C", ctrl_c, {}, {}), ("link loss 12 s", link_loss, {}, {}),
             ("autopilot freeze 10 s", autopilot_freeze, {}, {}), ("companion freeze 12 s", companion_freeze, {}, {}),
             ("tracking error", None, {"params": {"WPNAV_SPEED": 200.0}}, {"read_limits": False, "max_tracking_error_m": 1.0})]  # fmt: skip
    for name, make_tick, sim_kw, replay_kw in cases:
        load = os.getloadavg()[0]
        cpu0, t0 = _cpu(), time.monotonic()
        with SimVehicle("udpin:127.0.0.1:0", speedup=SPEEDUP, estimate_delay_s=1.0, **sim_kw) as sim:
            with Link(f"udpout:127.0.0.1:{sim.address[1]}") as link:
                tick = make_tick(sim, link) if make_tick else None
                result = replay(plan, link, on_tick=tick, home=home, fence=fence, **replay_kw)
                t_hold = sim.sim_time
                time.sleep((HOLD_S + 1.0) / SPEEDUP)
                row = {"case": f"abort: {name}", "plan_s": round(plan.end_time, 2), "speedup": SPEEDUP,
                       "status": result.status, "reason": result.reason, "hold_mode": result.hold_mode}  # fmt: skip
                row.update(_hold_numbers(sim.history(), t_hold))
        row.update(wall_s=round(time.monotonic() - t0, 1), cpu_s=round(_cpu() - cpu0, 1), load_1min=round(load, 2))
        rows.append(row)
        print(f"  {row['case']}: {row['reason'][:70]} -> {row['hold_mode']}; hold {row['hold_altitude_m']:.2f} m / "
              f"{row['hold_position_m']:.2f} m", flush=True)  # fmt: skip
    return rows


def main(argv=None) -> int:
    import pandas as pd

    from benchmarks import write_csv
    from studykit.flight.synthetic import orbit_trajectory

    parser = argparse.ArgumentParser(prog="python -m benchmarks flight", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="3 shots, no real-time run")
    parser.add_argument("--shots", type=int, default=None, help="benchmark shots to fly (default: all)")
    parser.add_argument("--feedforward-shots", type=int, default=3, help="shots also flown without yaw-rate feed-forward")
    parser.add_argument("--start", type=int, default=0, help="first benchmark shot (to fly the set in parts)")
    parser.add_argument("--no-aborts", action="store_true", help="skip the abort paths")
    args, _ = parser.parse_known_args(argv)
    n = args.shots if args.shots is not None else (3 if args.quick else 1000)
    envelope = _vehicle_envelope()
    print("vehicle limits: " + "; ".join(f"{k} <- {v}" for k, v in sorted(envelope.sources.items())), flush=True)
    rows = []
    if not args.quick:
        orbit = orbit_trajectory(duration_s=60.0, radius_m=15.0, altitude_m=10.0, arc_deg=300.0)
        print("flying: orbit in real time (jitter)", flush=True)
        rows.append(_fly("orbit real time", orbit, speedup=1.0, hold=False))
    plans = _plans(envelope, n, args.start)
    for k, (name, plan, plan_cpu, retimed) in enumerate(plans):
        print(f"flying: {name} ({plan.end_time:.0f} s plan{'; ' + retimed if retimed else ''})", flush=True)
        row = _fly(name, plan)
        row.update(plan_cpu_s=round(plan_cpu, 2), retimed=retimed)
        rows.append(row)
        if k < args.feedforward_shots:
            row = _fly(f"{name} no yaw-rate ff", plan, yaw_ff=False, hold=False)
            rows.append(row)
    if plans and not args.no_aborts:
        print(f"abort paths on {plans[0][0]}", flush=True)
        rows += _abort_paths(plans[0][1])
    df = pd.DataFrame(rows)
    path = write_csv(df, "flight")
    with pd.option_context("display.width", 250, "display.max_columns", 40, "display.max_colwidth", 40,
                           "display.float_format", "{:.3f}".format):  # fmt: skip
        print(df.drop(columns=["reason"]).to_string(index=False))
    shots = df[~df["case"].str.startswith("abort") & ~df["case"].str.contains("yaw-rate ff")
               & (df["case"] != "orbit real time")]
    for _, r in df[df["status"] != "completed"].iterrows():
        print(f"  {r['case']}: {r['status']} - {r['reason']}")
    if len(shots) and "position_rms_m" in shots:
        done = shots["status"].eq("completed")
        print(f"shots completed: {int(done.sum())}/{len(shots)}; position RMS max {shots['position_rms_m'].max():.3f} m; "
              f"camera angle RMS max {shots['camera_angle_rms_deg'].max():.3f} deg; end hold worst "
              f"{shots['hold_altitude_m'].max():.3f} m alt / {shots['hold_position_m'].max():.3f} m pos")  # fmt: skip
    print(f"targets: {_TARGETS}")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
