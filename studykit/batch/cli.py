"""``studykit batch``: plan or render many shots at once through the batch layer.

``register(subparsers)`` adds the commands to the ``studykit`` CLI::

    studykit batch plan data/example-study -o plans/ [--methods ours ang] [--N 100]
        [--workers 2 | --dask local | --dask tcp://scheduler:8786] [--cache DIR | --no-cache]
    studykit batch render plans/ -o clips/ [--methods ours ang] [--resolution 1280x720] [--fps 30]
        [--overlays label intent] [--workers 2 | --dask ...]
    studykit batch cache [--cache DIR] [--clear]

Sources of ``plan`` are session folders, session files or any file ``studykit.io`` imports.
Results are cached by a hash of their inputs (default folder: ``studykit.batch.default_cache_dir()``),
so a repeated command recomputes only what changed. A failed job is named with its cause; the
others are still written, and the command exits with status 1.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import BatchError, StudykitError

__all__ = ["register", "main"]


def _resolution(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"resolution {text!r}: expected WIDTHxHEIGHT, e.g. 640x360") from None
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"resolution {text!r}: width and height must be positive")
    return w, h


def _antialias(text: str):
    if text == "adaptive":
        return text
    try:
        k = int(text)
    except ValueError:
        k = 0
    if not 1 <= k <= 4:
        raise argparse.ArgumentTypeError(f"antialias {text!r}: expected 'adaptive' or 1, 2, 3 or 4")
    return k


def _executor_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--workers", type=int, default=None, help="processes (default: one per CPU; 1 = in this process)")
    p.add_argument("--dask", metavar="ADDRESS", default=None,
                   help="run on a Dask cluster: a scheduler address (tcp://host:8786) or 'local' for a LocalCluster")
    p.add_argument("--cache", type=Path, default=None, help="cache folder (default: studykit.batch.default_cache_dir())")
    p.add_argument("--no-cache", action="store_true", help="neither read nor write the cache")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _cache(args):
    return False if args.no_cache else args.cache


def _load_table(sources: list[Path]):
    """One shots table (workflow.load_study's columns) from folders and files."""
    import pandas as pd

    from .. import io
    from ..pipeline import workflow

    frames = []
    for src in sources:
        if src.is_dir():
            frames.append(workflow.load_study(src))
        elif src.is_file():
            shots = io.load_shots(src)
            expertise = None
            if src.name.endswith(".json"):
                try:
                    expertise = io.load_session(src).expertise
                except StudykitError:
                    expertise = None
            frames.append(pd.DataFrame({
                "participant": [s.participant for s in shots], "expertise": expertise,
                "scene": [s.scene for s in shots], "shot_id": [s.shot_id for s in shots], "shot": shots,
            }))
        else:
            raise BatchError(f"{src}: no such file or folder; give session folders or shot files")
    table = pd.concat(frames, ignore_index=True)
    dupes = sorted(table["shot_id"][table["shot_id"].duplicated()].unique())
    if dupes:
        raise BatchError(f"shot ids must be unique across the sources; repeated: {dupes}")
    return table


def _plan(args) -> int:
    from .. import batch
    from ..pipeline import workflow
    from ..planner import PlannerOptions

    table = _load_table(args.sources)
    try:
        options = PlannerOptions(N=args.N, rule=args.rule)
    except StudykitError as exc:
        raise BatchError(f"--N / --rule: {exc}") from None
    executor = batch.make_executor(args.workers, args.dask)
    try:
        result = batch.plan_all(list(table["shot"]), args.methods, options, scene=args.scene, executor=executor,
                                cache=_cache(args), progress=not args.quiet, errors="collect", scene_aware=not args.scene_free)
        plans = workflow.plans_table(result, table)
        workflow.save_plans(plans, args.out, options)
        print(f"{len(plans)} of {len(result)} plans written to {args.out} ({result.n_cached} from the cache, "
              f"{result.wall_s:.1f} s)")
        # the planner's warnings came back with the plans (see batch.planning._plan): shown
        # here as the command shows its own, one line each
        import warnings

        from ..errors import StudykitWarning

        for text in workflow.plan_warnings(result)["warning"]:
            warnings.warn(text, StudykitWarning, stacklevel=1)
        if args.metrics is not None and len(plans):
            from .._atomic import atomic_open as atomic_write

            metrics = workflow.metrics_table(plans, executor=executor, cache=_cache(args), progress=not args.quiet)
            with atomic_write(args.metrics) as fh:
                metrics.to_csv(fh, index=False)
            print(f"metrics: {args.metrics}")
    finally:
        executor.shutdown()
    if result.failed:
        result.raise_for_errors()
    return 0


def _render(args) -> int:
    from .. import batch
    from ..pipeline import workflow

    plans = workflow.load_plans(args.plans)
    if args.methods:
        plans = plans[plans["method"].isin(args.methods)]
    if plans.empty:
        raise BatchError(f"{args.plans}: no plans of methods {args.methods}")
    executor = batch.make_executor(args.workers, args.dask)
    try:
        clips = workflow.render_clips(plans, args.out, resolution=args.resolution, fps=args.fps,
                                      overlays=tuple(args.overlays), antialias=args.antialias, executor=executor, cache=_cache(args),
                                      progress=not args.quiet)
    finally:
        executor.shutdown()
    print(f"{len(clips)} clips in {args.out}")
    return 0


def _cache_cmd(args) -> int:
    from .. import batch

    cache = batch.Cache(args.cache or batch.default_cache_dir())
    if args.clear:
        print(f"deleted {cache.clear()} entries from {cache.directory}")
    else:
        print(f"{cache.directory}: {len(cache)} entries")
    return 0


def register(subparsers) -> None:
    """Add ``studykit batch plan|render|cache``."""
    from .. import batch as batch_mod

    parser = subparsers.add_parser("batch", help="plan or render many shots in parallel, cached",
                                   description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="batch_command", metavar="COMMAND", required=True)

    p = sub.add_parser("plan", help="plan every shot with every method")
    p.add_argument("sources", nargs="+", type=Path, help="session folders, session files or shot files")
    p.add_argument("-o", "--out", type=Path, required=True, help="folder for <shot_id>/<method>.csv|.json")
    from ..planner import methods

    p.add_argument("--methods", nargs="+", default=list(methods()), choices=list(methods()))
    p.add_argument("--N", type=int, default=100, help="planner horizon in stages (default 100)")
    p.add_argument("--rule", default="thirds", help="composition rule (thirds, thirds-lines, golden, keep)")
    p.add_argument("--scene", default=None, help="scene the plans keep clearance_m from and LOOK-AT casts its rays into "
                                                  "(default: each shot's own scene)")
    p.add_argument("--scene-free", action="store_true",
                   help="plan as the paper does, ignoring the scene's geometry (LOOK-AT still casts its rays into it)")
    p.add_argument("--metrics", type=Path, default=None, help="also write the metrics of every plan to this CSV")
    _executor_args(p)
    p.set_defaults(func=_plan)

    r = sub.add_parser("render", help="render every plan of a plans folder to MP4")
    r.add_argument("plans", type=Path, help="a folder written by 'studykit batch plan'")
    r.add_argument("-o", "--out", type=Path, required=True, help="folder for <shot_id>/<method>.mp4")
    r.add_argument("--methods", nargs="+", default=None)
    r.add_argument("--resolution", type=_resolution, default=(1280, 720), help="WIDTHxHEIGHT of the clips")
    r.add_argument("--fps", type=float, default=30.0, help="frames per second")
    r.add_argument("--antialias", type=_antialias, default="adaptive",
                   help="'adaptive' (extra rays on edges only) or 1..4 rays per pixel side")
    r.add_argument("--overlays", nargs="*", default=["label"], choices=list(batch_mod.OVERLAYS))
    _executor_args(r)
    r.set_defaults(func=_render)

    c = sub.add_parser("cache", help="show or clear the batch cache")
    c.add_argument("--cache", type=Path, default=None)
    c.add_argument("--clear", action="store_true")
    c.set_defaults(func=_cache_cmd)


def main(argv: list[str] | None = None) -> int:
    from ..cli import main as cli_main

    return cli_main(["batch", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    raise SystemExit(main())
