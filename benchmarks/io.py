"""Export waypoint reduction: how many waypoints each mission format needs to keep the flown
interpolation of a plan within tolerance, the error achieved, and the error after the file
is read back by studykit's own importer.

The plans are trajectories of the vehicle model (N = 100 stages): an orbit around a point
with the camera on it, a climbing reveal, and random-snap trajectories like the tests'. The
planner is not used, so that the numbers measure the exporter alone.

``python -m benchmarks io [--quick]``
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from studykit import model
from studykit.errors import StudykitWarning
from studykit.geometry import angle_between, forward
from studykit.io import export, load_shot
from studykit.shot import GeoOrigin, Keyframe, Shot, Trajectory

from . import write_csv

ORIGIN = GeoOrigin(47.3769, 8.5417, 408.0)
SUFFIX = {"litchi": ".csv", "qgc-plan": ".plan", "wpml": ".kmz", "kml": ".kml"}
TOLERANCES = ((0.1, 1.0), (0.5, 2.0), (2.0, 5.0))


def _integrate(start, inputs, dt, name):
    states = [start]
    for u in inputs:
        states.append(model.step(states[-1], u, dt))
    states = np.array(states)
    n = len(inputs)
    shot = Shot((Keyframe(states[0, :3], states[0, 3] + states[0, 4], states[0, 5]),
                 Keyframe(states[-1, :3], states[-1, 3] + states[-1, 4], float(np.clip(states[-1, 5], -1.5, 0.5)))),
                origin=ORIGIN, shot_id=name)
    return Trajectory(t=np.arange(n + 1) * dt, states=states, inputs=inputs, theta=np.zeros(n + 1),
                      theta_rate=np.zeros(n + 1), progress_input=np.zeros(n), method="integrated", shot=shot)


def orbit(n: int = 100, radius: float = 30.0, period: float = 40.0, height: float = 25.0) -> Trajectory:
    """Half an orbit at constant speed around (0, 0, 0), the camera on the centre:
    inputs are the circle's snap, so the integrated path stays on it to within millimetres."""
    w = 2 * math.pi / period
    dt = period / 2 / n  # half an orbit
    start = model.hover_state([radius, height, 0.0], math.pi, 0.0, -math.atan2(height, radius))
    start[6:9] = [0.0, 0.0, radius * w]  # velocity
    start[12:15] = [-radius * w**2, model.GRAVITY, 0.0]  # thrust = centripetal acceleration + hover
    start[18:21] = [0.0, 0.0, -radius * w**3]  # jerk
    start[9] = w  # heading turns with the orbit
    ts = (np.arange(n) + 0.5) * dt
    inputs = np.zeros((n, model.N_INPUT))
    inputs[:, 0] = radius * w**4 * np.cos(w * ts)
    inputs[:, 2] = radius * w**4 * np.sin(w * ts)
    return _integrate(start, inputs, dt, "orbit")


def reveal(n: int = 100, duration: float = 15.0) -> Trajectory:
    """A climb with a pitch sweep from looking down to the horizon (smooth bump inputs)."""
    dt = duration / n
    start = model.hover_state([0.0, 5.0, 0.0], 0.5, 0.0, -1.2)
    t = (np.arange(n) + 0.5) * dt
    bump = np.sin(2 * math.pi * t / duration)
    inputs = np.zeros((n, model.N_INPUT))
    inputs[:, 0] = 0.03 * bump
    inputs[:, 1] = 0.01 * bump
    inputs[:, 5] = 0.001 * bump
    inputs[:, 3] = 0.002 * np.cos(2 * math.pi * t / duration)
    return _integrate(start, inputs, dt, "reveal")


def random_snap(seed: int, n: int = 100, dt: float = 0.15) -> Trajectory:
    rng = np.random.default_rng(seed)
    start = model.hover_state([0.0, 20.0, 0.0], rng.uniform(-math.pi, math.pi), 0.0, -0.4)
    start[6:9] = [2.0, 0.0, 0.0]
    inputs = rng.normal(0.0, 1.0, (n, model.N_INPUT)) * np.array([0.3, 0.1, 0.3, 0.02, 0.005, 0.005])
    return _integrate(start, inputs, dt, f"random-{seed}")


def _reimport_error(traj: Trajectory, path: Path, report) -> tuple[float, float]:
    """Max distance (m) and view angle (deg) between the reimported waypoints and the plan at
    the waypoints' own times (the exported values after the file's rounding)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StudykitWarning)
        back = load_shot(path, origin=ORIGIN)
    s = traj.sample(np.linspace(traj.t[0], traj.t[-1], 2))
    first, last = back.keyframes[0], back.keyframes[-1]
    e_pos = max(np.linalg.norm(first.position - s.position[0]), np.linalg.norm(last.position - s.position[1]))
    e_ang = max(angle_between(forward(k.yaw, k.pitch), forward(s.camera_yaw[i], s.camera_pitch[i]))
                for k, i in ((first, 0), (last, 1)))
    return float(e_pos), math.degrees(float(e_ang))


def main(argv=None) -> None:
    import pandas as pd
    from tqdm import tqdm

    parser = argparse.ArgumentParser(prog="python -m benchmarks io", description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="one random trajectory and one tolerance")
    args = parser.parse_args(argv)
    plans = [orbit(), reveal(), random_snap(0)] + ([] if args.quick else [random_snap(1), random_snap(2)])
    tolerances = TOLERANCES[1:2] if args.quick else TOLERANCES
    jobs = [(p, f, tol) for p in plans for f in SUFFIX for tol in tolerances]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k, (plan, fmt, (tp, ta)) in enumerate(tqdm(jobs, desc="io bench", unit="export")):
            path = Path(tmp) / f"m{k}{SUFFIX[fmt]}"
            start, cpu = time.perf_counter(), time.process_time()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", StudykitWarning)
                report = export(plan, path, position_tolerance_m=tp, angle_tolerance_deg=ta)
            elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu
            back_pos, back_ang = _reimport_error(plan, path, report)
            rows.append({
                "plan": plan.shot.shot_id, "format": fmt, "n_stages": plan.n_stages,
                "position_tolerance_m": tp, "angle_tolerance_deg": ta,
                "n_plan_samples": report.n_plan_samples, "n_waypoints": report.n_waypoints,
                "max_position_error_m": round(report.max_position_error_m, 4),
                "max_angle_error_deg": round(report.max_angle_error_deg, 4),
                "reimport_endpoint_position_error_m": back_pos, "reimport_endpoint_angle_error_deg": back_ang,
                "export_time_s": round(elapsed, 4), "export_cpu_s": round(cpu, 4), "load_1min": os.getloadavg()[0],
                "file_bytes": path.stat().st_size,
            })
    df = pd.DataFrame(rows)
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(df.to_string(index=False))
    out = write_csv(df, "io")
    print(f"\nwrote {out}")


if __name__ == "__main__":
    main()
