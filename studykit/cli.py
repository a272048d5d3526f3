"""The ``studykit`` command line.

Each area contributes its subcommands through ``register(subparsers)`` in its own ``cli``
module. Only the module of the command being run is imported, so a missing optional part
(say, pymavlink for ``studykit flight``) stops that one command with the ``pip install``
line that brings it, while every other command keeps working; ``studykit --help`` lists every
command without importing any of them.

Help texts show their defaults; docstrings' reStructuredText markup is removed on the way out.
Errors from the library are printed as one line, with the library's argument names replaced by
the flag the user typed (``method=`` → ``--method``).
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import re
import sys
import warnings
from dataclasses import dataclass

from .errors import MissingDependency, StudykitError, StudykitWarning

__all__ = ["main", "build_parser", "COMMANDS"]


@dataclass(frozen=True)
class Command:
    """A top-level command: the module whose ``register(subparsers)`` adds it, the install
    extra it needs and its one-line help (shown without importing the module)."""

    module: str
    extra: str
    help: str


COMMANDS: dict[str, Command] = {
    "plan": Command("studykit.cli", "planner,io,scene", "plan the shots of a keyframe file with one or all methods"),
    "identify": Command("studykit.identify.cli", "identify,io", "find each keyframe's target in a scene from its box"),
    "io": Command("studykit.io.cli", "io", "keyframe files: list formats, show a file, export a plan"),
    "render": Command("studykit.render.cli", "render", "render frames of a scene and the renderer's figures"),
    "survey": Command("studykit.study.cli", "survey", "build, serve and export the perceptual study's questionnaires"),
    "flight": Command("studykit.flight.cli", "flight", "fly plans over MAVLink (replay, dry run, simulated vehicle)"),
    "batch": Command("studykit.batch.cli", "batch", "plan or render many shots in parallel, cached"),
}

_ROLE = re.compile(r":(?:[a-z]+:)+`~?([^`<]*?)(?:\s*<[^>]*>)?`")
_LITERAL = re.compile(r"``([^`]*)``")


def plain(text: str | None) -> str | None:
    """``text`` without reStructuredText roles and literals (``:func:`x``` → ``x``)."""
    if text is None:
        return None
    text = inspect.cleandoc(text)
    return _LITERAL.sub(r"\1", _ROLE.sub(lambda m: m.group(1).rsplit(".", 1)[-1] if m.group(0).find("~") > 0 else m.group(1), text))


class _Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Defaults shown after each help text (not for flags without a meaningful default)."""

    def _get_help_string(self, action):
        help_text = action.help or ""
        if "%(default)" in help_text or action.default in (None, False, argparse.SUPPRESS) or not action.option_strings:
            return help_text
        if "default" in help_text.lower():
            return help_text
        if isinstance(action.default, (list, tuple)):
            sep = "x" if "resolution" in action.dest else " "  # WIDTHxHEIGHT, as the flag is typed
            return help_text + f" (default: {sep.join(map(str, action.default))})"
        return help_text + " (default: %(default)s)"


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose subcommands inherit its formatter, get their help as
    description when they have none, and print plain text."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _Formatter)
        for key in ("description", "epilog"):
            kwargs[key] = plain(kwargs.get(key))
        super().__init__(*args, **kwargs)

    def add_subparsers(self, **kwargs):
        kwargs.setdefault("parser_class", Parser)
        action = super().add_subparsers(**kwargs)
        add_parser = action.add_parser

        def add_with_description(name, **kw):
            kw["help"] = plain(kw.get("help"))
            if kw.get("help") and not kw.get("description"):
                kw["description"] = kw["help"][:1].upper() + kw["help"][1:] + "."
            return add_parser(name, **kw)

        action.add_parser = add_with_description
        return action

    def add_argument(self, *args, **kwargs):
        if "help" in kwargs:
            kwargs["help"] = plain(kwargs["help"])
        return super().add_argument(*args, **kwargs)

    def add_argument_group(self, *args, **kwargs):
        group = super().add_argument_group(*args, **kwargs)
        add = group.add_argument

        def add_plain(*a, **kw):
            if "help" in kw:
                kw["help"] = plain(kw["help"])
            return add(*a, **kw)

        group.add_argument = add_plain
        return group


# --------------------------------------------------------------------------- flag names in errors

#: Whole phrases of library advice and what the user types instead (checked first).
PHRASES: tuple[tuple[str, str], ...] = (
    ("origin=GeoOrigin(lat_deg, lon_deg, alt_m)", "--origin LAT_DEG,LON_DEG[,ALT_M]"),
    ("origin=(lat_deg, lon_deg, alt_m)", "--origin LAT_DEG,LON_DEG[,ALT_M]"),
    ("pitch='clamp'", "--clamp-pitch"),
    ("duplicates='drop'", "--drop-duplicates"),
    ("gimbal=False", "--no-gimbal"),
    ("plan with PlannerOptions(push_out_keyframes=True)", "plan with --push-out-keyframes"),
    ("(PlannerOptions.push_out_keyframes)", "(--push-out-keyframes)"),
    ("format=...", "--format NAME (see `studykit io formats`)"),
)

#: Library argument names → the flag the CLI takes for them, per command (``*`` = every command).
FLAG_NAMES: dict[str, dict[str, str]] = {
    "*": {"method": "--method", "format": "--format", "scene": "--scene", "origin": "--origin",
          "resolution": "--resolution", "fps": "--fps", "out": "--out", "extent": "--extent",
          "boxes": "--boxes", "assign": "--assign"},
    "plan": {"N": "--stages", "solver": "--solver", "export": "--export"},
    "flight": {"radius_m": "--fence-radius", "connection": "--connect"},
    "batch": {"N": "--N", "rule": "--rule", "methods": "--methods", "workers": "--workers"},
}


def cli_message(message: str, command: str | None) -> str:
    """``message`` with Python keyword syntax (``method='ang'``, ``format=...``) turned into the
    command's flags (``--method ang``), so that the fix it suggests can be typed as is."""
    for phrase, typed in PHRASES:
        message = message.replace(phrase, typed)
    names = {**FLAG_NAMES["*"], **FLAG_NAMES.get(command or "", {})}
    for name, flag in names.items():
        # name='value' / name="value" / name=value  →  --flag value
        message = re.sub(rf"(?<![\w.-]){re.escape(name)}=(['\"]?)([^'\",)\s]+)\1", rf"{flag} \2", message)
        # a bare `name=` (e.g. "pass origin=") → the flag
        message = re.sub(rf"(?<![\w.-]){re.escape(name)}=(?=[\s,.)]|$)", flag, message)
    return message


# --------------------------------------------------------------------------- studykit plan


def _cmd_plan(args: argparse.Namespace) -> int:
    """Plan every shot of a file with the chosen methods; writes ``OUT/<shot_id>/<method>.csv``
    and ``.json`` (the layout ``studykit batch plan`` writes and ``studykit batch render``
    reads). The scene is ``--scene``, else the example scene the file's shots name; the plans
    keep ``PlannerOptions.clearance_m`` from it, route around buildings and (``ours``) keep the
    target in sight, unless ``--scene-free`` asks for the paper's planner. Methods
    that frame targets need each keyframe's target: in a scene they are identified from the
    keyframes' boxes first; without one, those methods are skipped with the command that
    identifies them, and the others are still planned."""
    from pathlib import Path

    from . import batch, io
    from . import scene as scene_mod
    from .pipeline import workflow
    from .planner import PlannerOptions

    methods = list(_methods()) if "all" in args.method else list(dict.fromkeys(args.method))
    shots = list(io.load_shots(args.file, args.format))
    scene_ref = args.scene or _session_scene(shots)
    scene = scene_mod.resolve(scene_ref, where="--scene") if scene_ref else None
    named = {s.scene for s in shots if s.scene}
    if args.scene and named and named != {args.scene}:
        print(f"note: the file's shots say scene {', '.join(sorted(named))}; planning in --scene {args.scene}", file=sys.stderr)
    options = PlannerOptions(N=args.stages, solver=args.solver, push_out_keyframes=args.push_out_keyframes)
    aware = scene is not None and not args.scene_free
    if scene is not None:
        print(f"planning {'in' if aware else 'scene-free (--scene-free), LOOK-AT rays from'} {scene_ref}"
              + (f", {options.clearance_m:g} m clear of it" if aware else ""))

    needs = [m for m in methods if _needs_targets(m)]
    untargeted = [s for s in shots if any(k.target is None for k in s.keyframes)]
    boxed = [s for s in untargeted if all(k.target is not None or k.target_box is not None for k in s.keyframes)]
    if needs and boxed and scene is not None:
        from .identify import identify_targets

        print(f"identifying the targets of {len(boxed)} shot(s) in {scene_ref} from the keyframes' boxes")
        found = {s.shot_id: identify_targets(s, scene) for s in boxed}
        shots = [found.get(s.shot_id, s) for s in shots]
    still = [s.shot_id for s in shots if any(k.target is None for k in s.keyframes)]
    if needs and still:
        how = ("their keyframes have no target boxes either: draw them (studykit.editor) or use the image centres:\n"
               f"  studykit identify {args.file} --scene SCENE --boxes center -o with-targets.json"
               if scene is not None else
               f"identify them first:\n  studykit identify {args.file} --scene SCENE -o with-targets.json\n"
               "or pass --scene so that plan identifies them from the keyframes' boxes")
        print(f"skipping {', '.join(needs)} for {', '.join(still)}: keyframes without targets; {how}", file=sys.stderr)
    jobs = [
        batch.plan_job(s, m, options, scene=scene_ref, scene_aware=aware)
        for s in shots for m in methods
        if not (_needs_targets(m) and any(k.target is None for k in s.keyframes))
    ]
    if not jobs:
        print("nothing to plan", file=sys.stderr)
        return 1
    result = batch.run(jobs, executor=batch.SerialExecutor(), cache=False, progress=not args.quiet, errors="collect")
    # the planner's warnings come back with each plan (batch.planning._plan): one line each
    for text in workflow.plan_warnings(result)["warning"]:
        warnings.warn(text, StudykitWarning, stacklevel=1)
    table = _shots_table(shots)
    plans = workflow.plans_table(result, table)
    out = Path(args.out)
    workflow.save_plans(plans, out, options)
    for name in result:
        r = result[name]
        if not r.ok:
            print(f"{r.name:>28s}  failed: {cli_message(str(r.error), 'plan')}", file=sys.stderr)
            continue
        traj = r.value
        line = (f"{r.name:>28s}  T = {traj.end_time:6.2f} s  {traj.stats.get('iterations', '?'):>4} it  "
                f"-> {out / traj.shot.shot_id / traj.method}.csv")
        if args.export:
            target = out / traj.shot.shot_id / f"{traj.method}.{args.export}"
            report = io.export(traj, target, args.export)
            line += f"  ({args.export}: {report.n_waypoints} waypoints)"
        print(line)
    failed = len(result.failed)
    print(f"{len(result) - failed} of {len(result)} plans written to {out}")
    return 1 if failed or len(jobs) < len(shots) * len(methods) else 0


def _session_scene(shots) -> str | None:
    """The example scene every shot of the file names, if there is one (else None)."""
    from . import scene as scene_mod

    named = {s.scene for s in shots}
    if len(named) == 1 and (name := named.pop()) in scene_mod.available_examples():
        print(f"planning in the file's scene {name!r} (pass --scene to choose another)")
        return name
    return None


def _shots_table(shots):
    import pandas as pd

    return pd.DataFrame({
        "participant": [s.participant for s in shots], "expertise": None,
        "scene": [s.scene for s in shots], "shot_id": [s.shot_id for s in shots], "shot": shots,
    })


def _methods() -> tuple[str, ...]:
    from .planner import methods

    return methods()


def _needs_targets(method: str) -> bool:
    """Whether ``method`` frames the keyframes' targets (the registry says; LOOK-AT and ANG
    need none)."""
    from .planner.registry import get

    return get(method).needs_targets


def register(sub) -> None:
    """Add ``studykit plan``."""
    p = sub.add_parser("plan", help=COMMANDS["plan"].help, description=plain(_cmd_plan.__doc__))
    p.add_argument("file", help="a keyframe file studykit can import (session JSON, KML, Litchi CSV, .plan, ...)")
    p.add_argument("--format", default=None, help="file format name, see `studykit io formats` (default: by suffix and content)")
    p.add_argument("--method", nargs="+", default=["ours"], choices=[*_methods(), "all"], help="method(s) to plan with")
    p.add_argument("--scene", default=None,
                   help="scene the shot is in: an example name, city:SEED or a scene file (targets from boxes, LOOK-AT's rays); "
                        "the plans keep PlannerOptions.clearance_m from it and route around buildings (default: the file's example scene)")
    p.add_argument("--scene-free", action="store_true",
                   help="plan as the paper does, ignoring the scene's geometry (LOOK-AT still casts its rays into it)")
    p.add_argument("--push-out-keyframes", action="store_true",
                   help="move keyframes closer than the clearance to the scene out to it (each move is printed as a warning) "
                        "instead of refusing the shot")
    p.add_argument("--stages", type=int, default=100, help="horizon length N")
    p.add_argument("--solver", default="ipopt", choices=["ipopt", "fatrop"], help="NLP solver")
    p.add_argument("--out", default="plans", help="output folder, created if missing")
    p.add_argument("--export", default=None, help="also export each plan to a mission format (e.g. litchi, qgc-plan, wpml, kml)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_plan)


# --------------------------------------------------------------------------- the parser


def _command_of(argv: list[str]) -> str | None:
    for arg in argv:
        if not arg.startswith("-"):
            return arg if arg in COMMANDS else None
    return None


def _load(name: str):
    command = COMMANDS[name]
    try:
        return importlib.import_module(command.module)
    except ModuleNotFoundError as exc:
        missing = exc.name or ""
        if missing.split(".")[0] == "studykit":  # our own package is broken: that is a bug, show it
            raise
        raise MissingDependency(
            f"`studykit {name}` needs the optional dependency {missing!r}, which is not installed; "
            f"install it with:  pip install 'studykit[{command.extra}]'"
        ) from None


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser with every command listed; only ``command``'s module is imported to add its
    arguments (all of them when ``command`` is ``"*"``, as the tests use it)."""
    parser = Parser(
        prog="studykit",
        description="Plan drone camera shots that frame their targets, and run perceptual studies of them.",
        epilog="Run `studykit COMMAND --help` for a command's options.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, spec in COMMANDS.items():
        if command == "*" or name == command:
            module = _load(name)
            module.register(sub) if name != "plan" else register(sub)
        else:
            sub.add_parser(name, help=spec.help, add_help=False)
    return parser


def _warning_printer(command: str, fallback):
    """``warnings.showwarning`` for a command: a studykit warning is a message for the person
    at the terminal (in flag terms), not a source line of the library; others as usual."""

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, StudykitWarning):
            print(f"studykit {command}: warning: {cli_message(str(message), command)}", file=sys.stderr)
        else:
            fallback(message, category, filename, lineno, file, line)

    return show


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    command = _command_of(argv)
    try:
        parser = build_parser(command)
    except MissingDependency as exc:
        print(f"studykit {command}: error: {exc}", file=sys.stderr)
        return 1
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _warning_printer(args.command, warnings.showwarning)
            result = args.func(args)
    except StudykitError as exc:
        print(f"studykit {args.command}: error: {cli_message(str(exc), args.command)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"studykit {args.command}: interrupted", file=sys.stderr)
        return 130
    return int(result or 0)


if __name__ == "__main__":
    raise SystemExit(main())
