"""``studykit flight ...``: the simulated vehicle, replays and dry runs.

- ``studykit flight sim [--connect udpout:127.0.0.1:14550] [--speedup 1] [--param NAME=VALUE] ...``
- ``studykit flight replay PLAN --connect udpin:0.0.0.0:14550 [--retime] --log flight.parquet``
- ``studykit flight dry-run PLAN --out messages.jsonl``

A replay reads the vehicle's limits from its parameters and refuses a plan beyond them,
naming the parameter, the planned value and the time; ``--retime`` slows such a plan down
along its path instead. It prints the pre-flight report (limits and where they came from, the
companion-loss guard it set, the streams it asked for, the gimbal check) before flying. A dry
run has no vehicle to read: without ``--fence-radius`` / ``--max-altitude`` its fence is
sized to contain the plan (it says so), so any plan can be inspected.

``PLAN`` is a trajectory file written by :func:`studykit.io.trajectory.save_trajectory`
(``.csv`` with its ``.json`` sidecar), or ``demo:line`` / ``demo:orbit`` for a built-in
synthetic plan.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from ..errors import FlightError

__all__ = ["register", "load_plan"]


def load_plan(spec: str):
    """A Trajectory from a trajectory file or ``demo:line`` / ``demo:orbit[:SECONDS]``."""
    if spec.startswith("demo:"):
        from .synthetic import line_trajectory, orbit_trajectory

        name, _, arg = spec[5:].partition(":")
        if name == "line":
            return line_trajectory()
        if name == "orbit":
            try:
                return orbit_trajectory(duration_s=float(arg) if arg else 60.0)
            except ValueError:
                raise FlightError(f"plan {spec!r}: demo:orbit takes a duration in seconds, e.g. demo:orbit:30") from None
        raise FlightError(f"plan {spec!r}: unknown demo; use demo:line or demo:orbit[:SECONDS]")
    from ..io.trajectory import load_trajectory

    return load_trajectory(spec)


def _add_replay_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("plan", help="trajectory file (.csv + .json sidecar) or demo:line / demo:orbit[:SECONDS]")
    p.add_argument("--rate", type=float, default=20.0, help="setpoint rate in Hz (max 50; default 20)")
    p.add_argument("--home", type=float, nargs=3, metavar=("X", "Y", "Z"),
                   help="world position (m) of the vehicle's local NED origin (default: ground under the start)")
    p.add_argument("--fence-radius", type=float, default=None, help="geofence radius about home, m (default 150)")
    p.add_argument("--min-altitude", type=float, default=1.0, help="geofence floor above home, m")
    p.add_argument("--max-altitude", type=float, default=None, help="geofence ceiling above home, m (default 120)")
    p.add_argument("--no-yaw-rate-feedforward", action="store_true",
                   help="do not send the yaw rate (type_mask 2048 instead of 0)")
    p.add_argument("--no-gimbal", action="store_true", help="do not point the gimbal")
    p.add_argument("--max-tracking-error", type=float, default=3.0, help="abort above this position error, m")
    p.add_argument("--retime", action="store_true",
                   help="slow a plan beyond the vehicle's limits down along its path instead of refusing it")
    p.add_argument("--no-read-limits", action="store_true",
                   help="do not read the vehicle's limit parameters (check against the plan's own limits)")
    p.add_argument("--no-guard", action="store_true",
                   help="do not set the autopilot's companion-loss guard (GUID_TIMEOUT, GCS failsafe)")
    p.add_argument("--pilot-on-sticks", action="store_true",
                   help="a pilot holds the sticks: end and abort in LOITER (default: holds that need no pilot)")
    p.add_argument("--gimbal-yaw-frame", choices=("earth", "vehicle"), default="earth",
                   help="gimbal yaw locked to north (default) or relative to the vehicle's heading")
    p.add_argument("--log", help="write the telemetry log here (.parquet or .csv)")


def _fence(args, plan=None, home=None):
    """The fence of the arguments; for a dry run without them, one that contains the plan."""
    from .checks import Geofence
    from .setpoints import default_home, world_to_ned

    radius, ceiling = args.fence_radius, args.max_altitude
    if plan is not None and radius is None and ceiling is None:
        ned = world_to_ned(plan.sample(plan.t).position, default_home(plan) if home is None else home)
        radius = max(150.0, float(np.hypot(ned[:, 0], ned[:, 1]).max()) + 10.0)
        ceiling = max(120.0, float((-ned[:, 2]).max()) + 10.0)
        print(f"dry run: fence sized to the plan (radius {radius:.0f} m, ceiling {ceiling:.0f} m); "
              "a replay uses --fence-radius / --max-altitude (default 150 m, 120 m)", file=sys.stderr)  # fmt: skip
    return Geofence(150.0 if radius is None else radius, args.min_altitude, 120.0 if ceiling is None else ceiling)


def _options(args, plan=None):
    from .replay import ReplayOptions

    return ReplayOptions(
        rate_hz=args.rate,
        home=args.home,
        fence=_fence(args, plan, None if args.home is None else np.asarray(args.home, float)),
        yaw_rate_feedforward=not args.no_yaw_rate_feedforward,
        gimbal=not args.no_gimbal,
        gimbal_yaw_frame=args.gimbal_yaw_frame,
        max_tracking_error_m=args.max_tracking_error,
        retime="scale" if args.retime else None,
        read_limits=not args.no_read_limits,
        guard=not args.no_guard,
        pilot_on_sticks=args.pilot_on_sticks,
        progress=True,
    )


def _cmd_sim(args) -> int:
    from .sim import run_forever

    print(f"simulated vehicle on {args.connect} (speed-up {args.speedup}); Ctrl-C to stop", file=sys.stderr)
    params = {}
    for item in args.param or []:
        name, _, value = item.partition("=")
        try:
            params[name.strip()] = float(value)
        except ValueError:
            raise FlightError(f"--param {item!r}: expected NAME=NUMBER, e.g. WPNAV_SPEED=1200") from None
    run_forever(
        args.connect,
        speedup=args.speedup,
        estimate_delay_s=args.estimate_delay,
        wind_ned_m_s=tuple(args.wind),
        gust_std_m_s=args.gusts,
        gps_noise_m=args.gps_noise,
        gimbal=args.gimbal,
        seed=args.seed,
        params=params,
        pilot_on_sticks=args.pilot_on_sticks,
        streams_on_request=not args.stream_by_default,
    )
    return 0


def _cmd_replay(args) -> int:
    from .replay import replay

    result = replay(load_plan(args.plan), args.connect, log_path=args.log, options=_options(args))
    for line in result.preflight.lines() if result.preflight is not None else []:
        print(f"pre-flight: {line}")
    print(result.message)
    if args.log:
        print(f"telemetry log: {args.log}")
    if result.ok:
        return 0
    return 130 if "Ctrl-C" in result.reason else 1


def _cmd_dry_run(args) -> int:
    from .replay import dry_run

    plan = load_plan(args.plan)
    result = dry_run(plan, args.out, autopilot=args.autopilot, options=_options(args, plan), log_path=args.log)
    n = len(result.log.rows("setpoint"))
    print(f"dry run {result.status}: {n} setpoints; every message written to {args.out}")
    return 0 if result.ok else 1


def register(subparsers) -> None:
    """Add ``flight sim``, ``flight replay`` and ``flight dry-run`` to the studykit CLI."""
    flight = subparsers.add_parser("flight", help="fly plans over MAVLink (replay, dry run, simulated vehicle)",
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = flight.add_subparsers(dest="flight_command", metavar="SUBCOMMAND")
    flight.set_defaults(func=lambda args: (flight.print_help(), 2)[1])

    p = sub.add_parser("sim", help="run the simulated vehicle (MAVLink 2 over UDP)")
    p.add_argument("--connect", default="udpout:127.0.0.1:14550",
                   help="udpout:HOST:PORT (send to a ground station, like SITL) or udpin:HOST:PORT (listen)")
    p.add_argument("--speedup", type=float, default=1.0, help="simulated seconds per real second")
    p.add_argument("--estimate-delay", type=float, default=40.0,
                   help="seconds until the position estimate is ready and arming is allowed (ArduPilot: ~40)")
    p.add_argument("--wind", type=float, nargs=3, default=(0.0, 0.0, 0.0), metavar=("N", "E", "D"),
                   help="mean wind, m/s NED")
    p.add_argument("--gusts", type=float, default=0.0, help="gust standard deviation, m/s")
    p.add_argument("--gps-noise", type=float, default=0.0, help="GPS position error standard deviation, m")
    p.add_argument("--gimbal", choices=("v2", "mount", "none"), default="v2", help="gimbal protocol it speaks")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--param", action="append", metavar="NAME=VALUE",
                   help="set an ArduPilot parameter of the simulated vehicle (repeatable), e.g. WPNAV_SPEED=1200")
    p.add_argument("--pilot-on-sticks", action="store_true", help="throttle at mid stick (LOITER holds altitude)")
    p.add_argument("--stream-by-default", action="store_true",
                   help="stream telemetry from boot (default: only once asked, as ArduPilot's defaults)")
    p.set_defaults(func=_cmd_sim)

    p = sub.add_parser("replay", help="fly a plan on a vehicle")
    _add_replay_options(p)
    p.add_argument("--connect", required=True, help="pymavlink connection string, e.g. udpin:0.0.0.0:14550")
    p.set_defaults(func=_cmd_replay)

    p = sub.add_parser("dry-run", help="write every message a replay would send to a JSON-lines file")
    _add_replay_options(p)
    p.add_argument("--out", required=True, help="output file (.jsonl)")
    p.add_argument("--autopilot", choices=("ardupilot", "px4"), default="ardupilot")
    p.set_defaults(func=_cmd_dry_run)
