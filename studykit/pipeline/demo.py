"""Run the example study end to end: ``python -m studykit.pipeline.demo`` (what ``make demo`` runs).

Executes the study notebooks in order with papermill — their source is the jupytext percent
script ``notebooks/NN_name.py`` (paired with ``NN_name.ipynb``, see ``notebooks/README.md``) —
each into ``<out>/notebooks/`` with its parameters injected, all writing into one study output
folder (default ``study-output/``): session table, identified targets, plans, clips, the clip
selection and survey definition, simulated responses and the analysis. Then it builds the
report (default ``reports/index.html``) with every table and figure, the parameters and the
environment. ``--small`` runs the tiny parameter set the tests use (2 shots, N = 30,
160×90 renders).

The notebooks resolve relative paths against the repository root (:func:`locate`), so they
run the same from the repo root, from ``notebooks/`` and from here.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..errors import DemoError, StudykitError

__all__ = [
    "DemoError",
    "repo_root",
    "locate",
    "notebooks",
    "read_notebook",
    "KERNEL_ENV",
    "run",
    "main",
    "DEFAULT_OUT",
    "DEFAULT_REPORT",
]

DEFAULT_OUT = "study-output"
DEFAULT_REPORT = "reports/index.html"



def repo_root(start: str | os.PathLike | None = None) -> Path:
    """The studykit repository root: the first folder at or above ``start`` (default: the
    working directory) holding ``pyproject.toml`` and ``notebooks/``, else the folder above
    this package (an editable install)."""
    here = Path(start or Path.cwd()).resolve()
    for folder in (here, *here.parents):
        if (folder / "pyproject.toml").is_file() and (folder / "notebooks").is_dir():
            return folder
    fallback = Path(__file__).resolve().parents[2]
    if (fallback / "notebooks").is_dir():
        return fallback
    raise DemoError(
        f"cannot find the studykit repository (a folder with pyproject.toml and notebooks/) at or above {here}; "
        "pass absolute paths instead"
    )


def locate(path: str | os.PathLike, *, must_exist: bool = False) -> Path:
    """``path`` as an absolute path: unchanged when absolute, else relative to the repository
    root (so a notebook's ``"data/example-study"`` works from the root and from ``notebooks/``)."""
    p = Path(path).expanduser()
    if not p.is_absolute():
        p = repo_root() / p
    if must_exist and not p.exists():
        raise DemoError(f"{path}: not found (looked at {p})")
    return p


def notebooks(folder: str | os.PathLike | None = None) -> list[Path]:
    """The study notebooks of ``folder`` (default ``<repo>/notebooks``) in order: each
    ``NN_name.py`` jupytext percent script (the source), else ``NN_name.ipynb`` when a notebook
    has no script."""
    nb_dir = Path(folder) if folder is not None else repo_root() / "notebooks"
    found: dict[str, Path] = {p.stem: p for p in nb_dir.glob("[0-9][0-9]_*.ipynb")}
    found.update({p.stem: p for p in nb_dir.glob("[0-9][0-9]_*.py")})
    if not found:
        raise DemoError(f"no study notebooks (NN_name.py or NN_name.ipynb) in {nb_dir}")
    return [found[name] for name in sorted(found)]


def read_notebook(path: str | os.PathLike):
    """The notebook ``path`` (a jupytext ``.py`` script or an ``.ipynb``) as an nbformat node."""
    import jupytext

    path = Path(path)
    try:
        return jupytext.read(path)
    except (OSError, ValueError) as exc:
        raise DemoError(f"{path}: cannot be read as a notebook ({exc})") from None


#: Environment of the notebook kernels the demo starts: no progress bars in the saved
#: notebooks (tqdm would store them frozen at 0 %) and no open3d banner.
KERNEL_ENV = {"TQDM_DISABLE": "1", "STUDYKIT_NOTEBOOK_PROGRESS": "0", "OPEN3D_DISABLE_WEB_VISUALIZER": "true"}


def _declared(path: Path) -> dict[str, Any]:
    """The notebook's parameters and their default values (literals evaluated, other
    expressions kept as their source text)."""
    import ast

    import papermill

    out: dict[str, Any] = {}
    for name, info in papermill.inspect_notebook(str(path)).items():
        try:
            out[name] = ast.literal_eval(info["default"])
        except (ValueError, SyntaxError):
            out[name] = info["default"]
    return out


def _failure(nb: Path, exc: BaseException) -> str:
    ename = getattr(exc, "ename", type(exc).__name__)
    evalue = getattr(exc, "evalue", str(exc))
    cell = getattr(exc, "exec_count", None)
    where = f" in cell [{cell}]" if cell is not None else ""
    return f"{nb.name}{where}: {ename}: {evalue}"


def run(
    out: str | os.PathLike = DEFAULT_OUT,
    *,
    small: bool = False,
    parameters: Mapping[str, Any] | None = None,
    only: Sequence[str] | None = None,
    report: str | os.PathLike | None = DEFAULT_REPORT,
    notebook_dir: str | os.PathLike | None = None,
    kernel: str = "python3",
    progress: bool = True,
) -> dict[str, Any]:
    """Execute the study notebooks into the study folder ``out`` and build the report.

    ``parameters`` are given to every notebook that declares them (papermill ``parameters``
    cell) on top of ``OUT_DIR`` and ``SMALL``; the run record lists every notebook's
    parameters with the values it ran with (defaults where nothing was injected); ``only`` restricts the run to notebooks whose
    name starts with one of the given prefixes (``["03", "05"]``). Stops at the first failing
    notebook with :class:`DemoError` (later notebooks read its outputs); the executed
    notebook with the error is kept in ``<out>/notebooks/``. Returns the run record written
    to ``<out>/run.json``.
    """
    from .report import build_report, write_json

    out_dir = locate(out)
    executed = out_dir / "notebooks"
    executed.mkdir(parents=True, exist_ok=True)
    chosen = notebooks(notebook_dir)
    if only:
        chosen = [nb for nb in chosen if any(nb.name.startswith(p) for p in only)]
        if not chosen:
            raise DemoError(f"--only {list(only)} matches no notebook")
    common = {"OUT_DIR": str(out_dir), "SMALL": bool(small), **dict(parameters or {})}
    record: dict[str, Any] = {
        "simulated": True,
        "small": bool(small),
        "parameters": common,
        "notebooks": [],
    }
    run_path = out_dir / "run.json"
    previous = {}
    if only and run_path.exists():  # keep the timings of the notebooks not re-run
        try:
            previous = {nb["name"]: nb for nb in json.loads(run_path.read_text()).get("notebooks", [])}
        except (OSError, ValueError, AttributeError):
            previous = {}
    start = time.perf_counter()
    # tqdm reads TQDM_* variables when it is imported: import it (through papermill) before
    # setting them, so that this process keeps its own progress bar over the cells
    import papermill  # noqa: F401

    saved_env = {k: os.environ.get(k) for k in KERNEL_ENV}
    os.environ.update(KERNEL_ENV)  # kernels inherit the environment of this process
    try:
        _run_all(chosen, executed, common, record, previous, run_path, kernel, progress)
    finally:
        for k, v in saved_env.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    if previous:
        record["notebooks"] = sorted(record["notebooks"] + list(previous.values()), key=lambda e: e["name"])
    record["seconds"] = round(time.perf_counter() - start, 2)
    write_json(run_path, record)
    if report is not None:
        title = "studykit example study (small parameter set)" if small else "studykit example study"
        path = build_report(out_dir, locate(report), title=title)
        record["report"] = str(path)
    return record


class _QuietComms(logging.Filter):
    """Drops nbclient's "No handler found for comm target 'dash'": a widget library in the
    kernel opens a comm that a headless run has no front end for (one line per notebook)."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "No handler found for comm target" not in record.getMessage()


def _run_all(chosen, executed, common, record, previous, run_path, kernel, progress) -> None:
    """Execute ``chosen`` in order into ``executed``, appending to ``record`` (see :func:`run`)."""
    quiet = _QuietComms()
    for name in ("papermill", "nbclient"):  # papermill hands nbclient its own logger
        if not any(isinstance(f, _QuietComms) for f in logging.getLogger(name).filters):
            logging.getLogger(name).addFilter(quiet)
    import nbformat
    import papermill

    from .report import write_json

    for i, nb in enumerate(chosen, 1):
        if progress:  # papermill draws a bar over each notebook's cells below this line
            print(f"[{i}/{len(chosen)}] {nb.stem}", file=sys.stderr, flush=True)
        target = executed / f"{nb.stem}.ipynb"
        # the source as a notebook file first: papermill reads its parameters cell from there
        # and executes it in place; the kernel's working folder is the executed notebook's,
        # so the relative media paths it displays resolve next to it
        nbformat.write(read_notebook(nb), target)
        declared = _declared(target)
        params = {k: v for k, v in common.items() if k in declared}
        entry: dict[str, Any] = {"name": nb.stem, "parameters": {**declared, **params},
                                 "injected": sorted(params), "status": "running"}
        t0 = time.perf_counter()
        try:
            papermill.execute_notebook(
                str(target),
                str(target),
                parameters=params,
                kernel_name=kernel,
                cwd=str(executed),
                progress_bar=progress,
                request_save_on_cell_execute=False,
                # the kernel's own log (the TCP-transport notice, comm targets a headless run
                # has no front end for) printed two lines per notebook into the demo's
                # output; a cell's error still reaches the notebook and fails the run
                extra_arguments=["--IPKernelApp.log_level=CRITICAL"],
            )
        except Exception as exc:  # papermill wraps the cell's error; name the notebook and cell
            entry.update(status="failed", seconds=time.perf_counter() - t0, error=_failure(nb, exc))
            record["notebooks"].append(entry)
            write_json(run_path, record)
            raise DemoError(
                f"study notebook failed: {entry['error']}\n(executed notebook with the traceback: {target})"
            ) from None
        entry.update(status="ok", seconds=round(time.perf_counter() - t0, 2))
        record["notebooks"].append(entry)
        previous.pop(nb.stem, None)
        # with the notebooks not re-run, so that an interrupted run loses none of their timings
        write_json(run_path, {**record, "notebooks": sorted(record["notebooks"] + list(previous.values()),
                                                            key=lambda e: e["name"])})


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m studykit.pipeline.demo", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default=DEFAULT_OUT, help=f"study output folder (default: {DEFAULT_OUT})")
    parser.add_argument("--report", default=DEFAULT_REPORT, help=f"report file (default: {DEFAULT_REPORT})")
    parser.add_argument("--small", action="store_true", help="the tiny parameter set of the tests")
    parser.add_argument("--only", nargs="+", metavar="NN", help="run only notebooks starting with these prefixes")
    parser.add_argument(
        "--param", action="append", default=[], metavar="NAME=JSON",
        help="a notebook parameter, value as JSON (e.g. --param WORKERS=2); repeatable",
    )
    args = parser.parse_args(argv)
    params: dict[str, Any] = {}
    for item in args.param:
        name, sep, value = item.partition("=")
        if not sep or not name.isidentifier():
            parser.error(f"--param {item!r}: expected NAME=JSON")
        try:
            params[name] = json.loads(value)
        except json.JSONDecodeError:
            params[name] = value
    try:
        record = run(args.out, small=args.small, parameters=params, only=args.only, report=args.report)
    except StudykitError as exc:
        print(f"studykit demo: error: {exc}", file=sys.stderr)
        return 1
    total = record["seconds"]
    print(f"study done in {total:.0f} s ({total / 60:.1f} min): {locate(args.out)}")
    for nb in record["notebooks"]:
        print(f"  {nb['name']:<28} {nb['status']:<6} {nb.get('seconds', 0):7.1f} s")
    if "report" in record:
        print(f"report: {record['report']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
