"""``studykit identify``: give every keyframe of a session's shots its target cylinder.

``register(subparsers)`` adds the command to the ``studykit`` CLI::

    studykit identify session.json --scene riverside -o with-targets.session.json \\
        [--boxes keyframe|center] [--assign box|paper] [--no-object-ids] [--report report.csv]

The scene is an example name (``studykit.scene.available_examples()``), a scene file or
``city:<seed>`` for a procedural city. Boxes come from each keyframe's ``target_box``
(``keyframe``, the default) or are the paper's centre baseline (``center``).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from .._atomic import atomic_path
from ..errors import IdentifyError
from .extent import EXTENTS

__all__ = ["register", "main", "resolve_scene"]


def resolve_scene(ref: str):
    """The scene named by ``ref``: ``city:<seed>``, an example name or a scene file."""
    from .. import scene as scene_mod

    if ref.startswith("city:"):
        try:
            seed = int(ref.split(":", 1)[1])
        except ValueError:
            raise IdentifyError(f"--scene {ref!r}: expected city:<integer seed>") from None
        return scene_mod.city(seed)
    if ref in scene_mod.available_examples():
        return scene_mod.example(ref)
    if Path(ref).is_file():
        return scene_mod.load_scene(ref)
    raise IdentifyError(
        f"--scene {ref!r}: not city:<seed>, an example ({', '.join(scene_mod.available_examples())}) or a scene file"
    )


def _run(args: argparse.Namespace) -> int:
    import pandas as pd

    from .. import io
    from .pipeline import identify

    session = io.load_session(args.session)
    scene = resolve_scene(args.scene)
    boxes = "center" if args.boxes == "center" else None
    shots, reports = [], []
    for shot in session.shots:
        res = identify(shot, scene, boxes, assign=args.assign, object_ids=not args.no_object_ids, extent=args.extent)
        shots.append(res.shot)
        rep = res.report()
        rep.insert(0, "shot_id", shot.shot_id)
        reports.append(rep)
    out = Path(args.out)
    io.save_session(dataclasses.replace(session, shots=tuple(shots)), out)
    table = pd.concat(reports, ignore_index=True)
    if args.report:
        with atomic_path(args.report, make_dirs=False, error=IdentifyError) as tmp:
            table.to_csv(tmp, index=False)
    n = len(table)
    found = int((table["cluster"] >= 0).sum())
    print(f"wrote {out}: {found}/{n} keyframes of {len(shots)} shot(s) have a target")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "identify",
        help="identify each keyframe's target cylinder (paper §5)",
        description=__doc__.split("\n\n")[0],
    )
    p.add_argument("session", help="participant session file (.session.json)")
    p.add_argument("--scene", required=True, help="example name, scene file or city:<seed>")
    p.add_argument("-o", "--out", required=True, help="output session file with targets")
    p.add_argument("--boxes", choices=("keyframe", "center"), default="keyframe", help="where the 2D boxes come from")
    p.add_argument("--assign", choices=("box", "paper"), default="box", help="assignment rule (default: box)")
    p.add_argument("--no-object-ids", action="store_true", help="plain DBSCAN, ignore the scene's object ids (the paper)")
    p.add_argument("--extent", choices=EXTENTS, default="auto",
                   help="target cylinder: auto (whole object with ids, else completed from more views), object, views, "
                        "or hits (the paper's: the box hits only)")
    p.add_argument("--report", help="write the per-keyframe report table to this CSV")
    p.set_defaults(func=_run)


def main(argv: list[str] | None = None) -> int:
    from ..errors import StudykitError

    parser = argparse.ArgumentParser(prog="studykit")
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except StudykitError as exc:
        print(f"studykit identify: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
