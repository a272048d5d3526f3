"""``studykit survey build | serve | export``.

``register(subparsers)`` adds the ``survey`` command to the ``studykit`` CLI; this module can
also run on its own (``python -m studykit.study.cli survey serve study.json``), which the
tests use to start the server as a separate process.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from studykit.errors import StudykitError

__all__ = ["register", "main"]


def _build(args: argparse.Namespace) -> int:
    from .build import build_survey

    definition = build_survey(
        args.selection,
        args.media,
        args.out,
        study_seed=args.seed,
        title=args.title,
        questionnaires=args.questionnaires,
        shuffle_items=not args.keep_order,
        min_age=args.min_age,
    )
    n = sum(len(q.items) for q in definition.questionnaires)
    print(f"wrote {args.out}: {len(definition.questionnaires)} questionnaire(s), {n} items, study_seed {definition.study_seed}")
    return 0


def _serve(args: argparse.Namespace) -> int:
    from .web.serve import serve

    db = Path(args.db) if args.db else Path(args.definition).with_suffix(".sqlite")
    print(f"serving {args.definition} on http://{args.host}:{args.port}{args.root_path} (answers in {db})", flush=True)
    return serve(args.definition, db, host=args.host, port=args.port, root_path=args.root_path,
                 proxy_headers=args.proxy_headers, forwarded_allow_ips=args.forwarded_allow_ips,
                 synchronous=args.synchronous, log_level=args.log_level, access_log=args.access_log,
                 supervise=args.supervise)


def _export(args: argparse.Namespace) -> int:
    from .export import export_responses

    path, n = export_responses(args.db, args.out)
    print(f"wrote {path}: {n} answers")
    return 0


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``survey build|serve|export`` to an argparse subparsers object."""
    survey = subparsers.add_parser("survey", help="build, serve and export the perceptual study's questionnaires",
                                   description="Build, serve and export the perceptual study's questionnaires.")
    sub = survey.add_subparsers(dest="survey_command", metavar="SUBCOMMAND")
    survey.set_defaults(func=lambda _args: (survey.print_help(), 2)[1])

    build = sub.add_parser("build", help="turn a clip selection and its media into a study definition")
    build.add_argument("selection", help="CSV of studykit.study.select_clips (shot_id, participant, baseline, discrepancy, rank)")
    build.add_argument("--media", required=True, help="folder written by studykit.study.render_items")
    build.add_argument("--out", required=True, help="study definition to write (JSON)")
    build.add_argument("--seed", type=int, default=None, help="study seed of the left/right placement (default: random, recorded)")
    build.add_argument("--title", default="Framing of aerial videos")
    build.add_argument("--questionnaires", nargs="+", default=["INTENT", "AESTHETICS"], choices=["INTENT", "AESTHETICS"])
    build.add_argument("--keep-order", action="store_true", help="show items in the definition's order (default: shuffled per participant)")
    build.add_argument("--min-age", type=int, default=18)
    build.set_defaults(func=_build)

    serve = sub.add_parser("serve", help="run the survey web app (see survey/README.md for running behind a proxy)")
    serve.add_argument("definition", help="study definition (JSON or YAML)")
    serve.add_argument("--db", default=None, help="SQLite response database (default: <definition>.sqlite)")
    serve.add_argument("--host", default="127.0.0.1")
    serve.add_argument("--port", type=int, default=8000)
    serve.add_argument("--root-path", default="", help="URL prefix when served under a sub-path by a reverse proxy, e.g. /study")
    serve.add_argument("--proxy-headers", action="store_true", help="trust X-Forwarded-Proto/For from --forwarded-allow-ips")
    serve.add_argument("--forwarded-allow-ips", default="127.0.0.1")
    serve.add_argument("--synchronous", default="FULL", choices=["NORMAL", "FULL", "EXTRA"],
                       help="SQLite durability: FULL survives power loss, NORMAL only a crashed process")
    serve.add_argument("--log-level", default="info", choices=["critical", "error", "warning", "info", "debug"])
    serve.add_argument("--access-log", action=argparse.BooleanOptionalAction, default=False,
                       help="log every request (off by default: URLs contain participant tokens)")
    serve.add_argument("--supervise", action=argparse.BooleanOptionalAction, default=True,
                       help="a supervisor keeps a worker serving and a standby that takes over at once "
                            "when the worker dies (default; --no-supervise: one process)")
    serve.set_defaults(func=_serve)

    export = sub.add_parser("export", help="write the long-format response CSV the analysis reads")
    export.add_argument("--db", required=True, help="SQLite response database of `survey serve`")
    export.add_argument("--out", required=True, help="CSV file to write")
    export.set_defaults(func=_export)
    return survey


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m studykit.study.cli")
    register(parser.add_subparsers(dest="command", metavar="COMMAND"))
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except StudykitError as exc:
        print(f"studykit survey: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
