"""The ``studykit`` command line.

Each area contributes its subcommands through ``register(subparsers)`` in its own ``cli``
module; this file only collects them, so that a missing optional part shows up as a clear
message instead of an import error at start-up.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .errors import StudykitError

__all__ = ["main", "build_parser"]

# Modules that contribute subcommands, in the order they appear in --help.
_AREAS = ("studykit.io.cli", "studykit.identify.cli", "studykit.render.cli", "studykit.study.cli", "studykit.flight.cli", "studykit.batch.cli")


def _load_scene(name_or_path: str):
    from pathlib import Path

    from . import scene

    if Path(name_or_path).exists():
        return scene.load_scene(name_or_path)
    return scene.example(name_or_path)


def _cmd_plan(args: argparse.Namespace) -> int:
    """Plan every shot of a file with the chosen methods; write trajectory CSV + JSON pairs."""
    from pathlib import Path

    from . import io
    from .planner import PlannerOptions, plan
    from .shot import METHODS

    methods = list(METHODS) if "all" in args.method else args.method
    shots = io.load_shots(args.file, args.format)
    ray_cast = _load_scene(args.scene).center_ray_cast if args.scene else None
    options = PlannerOptions(N=args.stages, solver=args.solver)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for shot in shots:
        for method in methods:
            traj = plan(shot, method, options, ray_cast=ray_cast)
            csv_path, _ = io.save_trajectory(traj, out / f"{shot.shot_id}.{method}")
            line = (
                f"{shot.shot_id:>20s} {method:>8s}  T = {traj.end_time:6.2f} s  "
                f"{traj.stats.get('iterations', '?'):>4} it  {traj.stats.get('solve_time_s', float('nan')):6.3f} s  -> {csv_path}"
            )
            if args.export:
                report = io.export(traj, out / f"{shot.shot_id}.{method}.{args.export}", args.export)
                line += f"  ({args.export}: {report.n_waypoints} waypoints)"
            print(line)
    return 0


def _register_plan(sub) -> None:
    from .shot import METHODS

    p = sub.add_parser("plan", help="plan the shots of a keyframe file", description=_cmd_plan.__doc__)
    p.add_argument("file", help="a keyframe file studykit can import (session JSON, KML, Litchi CSV, .plan, ...)")
    p.add_argument("--format", default=None, help="file format name (default: by suffix and content)")
    p.add_argument("--method", nargs="+", default=["ours"], choices=[*METHODS, "all"], help="method(s) to plan with")
    p.add_argument("--scene", default=None, help="example scene name or mesh file, for LOOK-AT's centre rays")
    p.add_argument("--stages", type=int, default=100, help="horizon length N (default 100)")
    p.add_argument("--solver", default="ipopt", choices=["ipopt", "fatrop"], help="NLP solver")
    p.add_argument("--out", default="plans", help="output folder (default ./plans)")
    p.add_argument("--export", default=None, help="also export each plan to a mission format (e.g. litchi, qgc-plan, wpml, kml)")
    p.set_defaults(func=_cmd_plan)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="studykit",
        description="Plan drone camera shots that frame their targets, and run perceptual studies of them.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    _register_plan(sub)
    for name in _AREAS:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:  # the area exists but one of its dependencies is missing
                raise
            continue
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        result = args.func(args)
    except StudykitError as exc:
        print(f"studykit {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"studykit {args.command}: interrupted", file=sys.stderr)
        return 130
    return int(result or 0)


if __name__ == "__main__":
    raise SystemExit(main())
