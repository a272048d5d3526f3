"""The study output folder and the report built from it (``reports/index.html``).

Every notebook of a study writes what a reader should see through a :class:`StudyOutput`
for its section (``"03-planning"``): tables as CSV, figures as PNG (and SVG), short notes and
media files (clips), each with a title, plus a manifest that keeps their order. The report
builder (:func:`build_report`) then turns the whole folder into one HTML page: the key results
first (items marked ``key=True``), then every table and figure, section by section, the
parameters each notebook ran with, and the environment (Python, platform, package versions,
git commit).

The report travels: figures are embedded in the page, and every clip and CSV it links is
copied next to it into ``<report stem>_files/`` (``reports/index_files/`` for
``reports/index.html``) with relative links, so the folder holding the page can be zipped,
moved or served as it is.

Layout of a study output folder::

    <root>/run.json                      what the demo ran: parameters, notebooks, timings
    <root>/sections/<section>.json       title + ordered items of one notebook's output
    <root>/tables/<section>/<name>.csv   one table
    <root>/figures/<section>/<name>.png  one figure (and .svg)

All writes are atomic (temporary file beside the target, then ``os.replace``). The CSV
writer is deterministic (fixed float format, no index), so identical results give identical
files; the reproducibility test compares their hashes.
"""

from __future__ import annotations

import base64
import datetime as _dt
import math
import shutil
import html
import importlib.metadata
import json
import os
import platform
import subprocess
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .._atomic import atomic_open
from ..errors import ReportError

__all__ = [
    "ReportError",
    "StudyOutput",
    "atomic_write",
    "write_json",
    "environment",
    "git_info",
    "build_report",
    "check_in_browser",
    "KEY_PACKAGES",
]

#: Packages whose versions the report lists first (the full list follows, folded).
KEY_PACKAGES = (
    "numpy", "scipy", "pandas", "casadi", "open3d", "matplotlib", "opencv-contrib-python-headless",
    "pymavlink", "fastapi", "papermill", "nbclient", "dask", "distributed", "pingouin", "torch",
    "imageio-ffmpeg", "pymap3d",
)


# --------------------------------------------------------------------------- atomic files


def atomic_write(path: str | os.PathLike, mode: str = "w"):
    """Open a temporary file beside ``path`` and move it onto ``path`` when the block succeeds."""
    return atomic_open(path, mode)


def write_json(path: str | os.PathLike, data: Any) -> Path:
    """Write ``data`` as indented, key-sorted JSON (deterministic) atomically."""
    with atomic_write(path) as fh:
        json.dump(data, fh, indent=2, sort_keys=True, default=_json_default)
        fh.write("\n")
    return Path(path)


def _json_default(obj: Any) -> Any:
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


def _read_json(path: Path, what: str) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ReportError(f"{path}: {what} is missing") from None
    except json.JSONDecodeError as exc:
        raise ReportError(f"{path}: {what} is not valid JSON (line {exc.lineno}: {exc.msg})") from None


# --------------------------------------------------------------------------- writing


def _key(key: bool | int) -> dict[str, int]:
    """The manifest entry of ``key``: ``True`` = a key result, a number = a key result at that
    place (smaller first; ``True`` counts as 100), ``False`` = none."""
    if key is False or key is None:
        return {}
    if key is True:
        return {"key": 100}
    if isinstance(key, int) and key >= 0:
        return {"key": key}
    raise ReportError(f"key must be True, False or a non-negative integer (its place), got {key!r}")


def _check_name(name: str, what: str) -> str:
    if not name or any(c in name for c in '/\\:*?"<>|') or name.startswith("."):
        raise ReportError(f"{what} {name!r} must be a plain file name (no slashes, not starting with '.')")
    return name


class StudyOutput:
    """The output of one notebook (``section``, e.g. ``"03-planning"``) inside the study
    output folder ``root``.

    Creating it starts the section afresh (its manifest is rewritten), so re-running a
    notebook replaces its items instead of appending duplicates. Paths for other files the
    notebook writes (plans, clips) come from :meth:`path`.
    """

    def __init__(self, root: str | os.PathLike, section: str, title: str) -> None:
        self.root = Path(root)
        self.section = _check_name(section, "section")
        self.title = title
        self.items: list[dict[str, Any]] = []
        self._save()

    def __repr__(self) -> str:
        return f"StudyOutput({str(self.root)!r}, {self.section!r}, {len(self.items)} items)"

    @property
    def manifest_path(self) -> Path:
        return self.root / "sections" / f"{self.section}.json"

    def path(self, *parts: str) -> Path:
        """``root / parts...`` with its parent folder created."""
        p = self.root.joinpath(*parts)
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def _save(self) -> None:
        write_json(self.manifest_path, {"section": self.section, "title": self.title, "items": self.items})

    def _add(self, item: dict[str, Any]) -> None:
        self.items = [i for i in self.items if not (i["kind"] == item["kind"] and i.get("name") == item.get("name"))]
        self.items.append(item)
        self._save()

    def table(self, frame, name: str, title: str, caption: str = "", float_format: str = "%.6g",
              key: bool | int = False) -> Path:
        """Write a pandas DataFrame to ``tables/<section>/<name>.csv`` (no index, floats with
        ``float_format``, so equal numbers give equal bytes) and list it in the report;
        ``key=True`` also shows it among the key results at the top of the report."""
        import pandas as pd

        if not isinstance(frame, pd.DataFrame):
            raise ReportError(f"StudyOutput.table({name!r}): expected a pandas DataFrame, got {type(frame).__name__}")
        path = self.root / "tables" / self.section / f"{_check_name(name, 'table name')}.csv"
        with atomic_write(path) as fh:
            frame.to_csv(fh, index=False, float_format=float_format, lineterminator="\n")
        self._add({"kind": "table", "name": name, "title": title, "caption": caption,
                   "path": path.relative_to(self.root).as_posix(), **_key(key)})
        return path

    def figure(self, fig, name: str, title: str, caption: str = "", dpi: int = 110, key: bool | int = False) -> Path:
        """Save a matplotlib figure as PNG (and SVG) under ``figures/<section>/`` and list it
        (``key=True``: also among the key results at the top of the report)."""
        if not hasattr(fig, "savefig"):
            raise ReportError(f"StudyOutput.figure({name!r}): expected a matplotlib Figure, got {type(fig).__name__}")
        base = self.root / "figures" / self.section / _check_name(name, "figure name")
        with atomic_write(base.with_suffix(".png"), "wb") as fh:
            fig.savefig(fh, format="png", dpi=dpi, bbox_inches="tight", metadata={"Software": None})
        import matplotlib

        # no date and a fixed id salt in the SVG, so an unchanged figure is an unchanged file
        with atomic_write(base.with_suffix(".svg"), "wb") as fh, matplotlib.rc_context({"svg.hashsalt": "studykit"}):
            fig.savefig(fh, format="svg", bbox_inches="tight", metadata={"Date": None})
        path = base.with_suffix(".png")
        self._add({"kind": "figure", "name": name, "title": title, "caption": caption,
                   "path": path.relative_to(self.root).as_posix(), **_key(key)})
        return path

    def image(self, source: str | os.PathLike, name: str, title: str, caption: str = "") -> Path:
        """List an existing PNG/JPEG under the study folder (e.g. a rendered frame strip)."""
        path = self._inside(source, "image")
        self._add({"kind": "figure", "name": name, "title": title, "caption": caption, "path": path.relative_to(self.root).as_posix()})
        return path

    def media(self, source: str | os.PathLike, name: str, title: str, caption: str = "") -> Path:
        """List a video file under the study folder; the report links it (not embedded)."""
        path = self._inside(source, "media file")
        self._add({"kind": "media", "name": name, "title": title, "caption": caption, "path": path.relative_to(self.root).as_posix()})
        return path

    def note(self, text: str, name: str | None = None, key: bool | int = False) -> None:
        """A short paragraph of text in the report (plain text, escaped); ``key=True`` also
        shows it among the key results at the top."""
        self._add({"kind": "note", "name": name or f"note-{len(self.items)}", "text": str(text),
                   **_key(key)})

    def _inside(self, source: str | os.PathLike, what: str) -> Path:
        path = Path(source).resolve()
        if not path.is_file():
            raise ReportError(f"StudyOutput: {what} {source} does not exist")
        try:
            path.relative_to(self.root.resolve())
        except ValueError:
            raise ReportError(f"StudyOutput: {what} {source} must lie inside the study folder {self.root}") from None
        return self.root / path.relative_to(self.root.resolve())


# --------------------------------------------------------------------------- environment


def git_info(repo: str | os.PathLike | None = None) -> dict[str, Any]:
    """``{"commit", "branch", "dirty"}`` of the git work tree at ``repo`` (default: the one
    holding this package), or ``{"commit": None, "reason": ...}`` outside a work tree."""
    where = Path(repo) if repo is not None else Path(__file__).resolve().parent

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", *args], cwd=where, capture_output=True, text=True, check=True, timeout=20
        ).stdout.strip()

    try:
        commit = git("rev-parse", "HEAD")
        branch = git("rev-parse", "--abbrev-ref", "HEAD")
        dirty = bool(git("status", "--porcelain", "--untracked-files=no"))
    except (OSError, subprocess.SubprocessError) as exc:
        return {"commit": None, "branch": None, "dirty": None, "reason": f"{type(exc).__name__}: {exc}"[:200]}
    return {"commit": commit, "branch": branch, "dirty": dirty}


def environment() -> dict[str, Any]:
    """Python, platform, CPU count, git commit and the versions of every installed package."""
    packages = {}
    for dist in importlib.metadata.distributions():
        name = dist.metadata.get("Name")
        if name:
            packages[name.lower()] = dist.version
    from .. import __version__

    return {
        "studykit": __version__,
        "python": sys.version.split()[0],
        "implementation": platform.python_implementation(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "cpu_count": os.cpu_count(),
        "git": git_info(),
        "key_packages": {p: packages.get(p) for p in KEY_PACKAGES if p in packages},
        "packages": dict(sorted(packages.items())),
    }


# --------------------------------------------------------------------------- building


def _load_sections(root: Path) -> list[dict[str, Any]]:
    folder = root / "sections"
    if not folder.is_dir():
        raise ReportError(f"{root}: no 'sections' folder; run the notebooks (python -m studykit.pipeline.demo) first")
    sections = []
    for path in sorted(folder.glob("*.json")):
        data = _read_json(path, "section manifest")
        if not isinstance(data, dict) or not isinstance(data.get("items"), list):
            raise ReportError(f"{path}: a section manifest needs 'section', 'title' and a list 'items'")
        sections.append(data)
    return sections


#: Tables with more columns than this are folded (click to open); the CSV link stays visible.
WIDE_COLUMNS = 10


def _is_p_column(name: str) -> bool:
    n = name.lower()
    return n in ("p", "p_val", "pval", "p_value", "p-unc", "p_holm", "p_adj") or n.startswith(("p_holm", "p_adj"))


def _format_number(x: Any, column: str) -> str:
    """Digits a reader can take in: p-values to 3 decimals (below 0.001 as 1.2e-05), other
    numbers to 3 significant digits (at most 1 decimal above 100), integers as they are."""
    if isinstance(x, bool) or x is None:
        return "" if x is None else str(x)
    if isinstance(x, int) or (isinstance(x, float) and x.is_integer() and abs(x) < 1e15 and not _is_p_column(column)):
        return f"{int(x):d}"
    if not isinstance(x, float):
        return str(x)
    if math.isnan(x):
        return ""
    if math.isinf(x):
        return "∞" if x > 0 else "−∞"
    if _is_p_column(column):
        return f"{x:.3f}" if x >= 0.001 else f"{x:.1e}"
    a = abs(x)
    if a >= 100:
        return f"{x:.1f}"
    if a >= 0.01 or a == 0:
        return f"{x:.3g}" if a < 1 else f"{x:.2f}" if a < 10 else f"{x:.1f}"
    return f"{x:.2e}"


def _table_html(path: Path, max_rows: int) -> tuple[str, int, int]:
    import pandas as pd

    try:
        frame = pd.read_csv(path)
    except (OSError, ValueError) as exc:
        raise ReportError(f"{path}: table cannot be read as CSV ({exc})") from None
    shown = frame.head(max_rows)
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in shown.columns)
    rows = []
    for rec in shown.itertuples(index=False):
        cells = []
        for col, value in zip(shown.columns, rec):
            text = _format_number(value.item() if hasattr(value, "item") else value, str(col))
            cls = " class='text'" if isinstance(value, str) and len(value) > 24 else ""
            cells.append(f"<td{cls}>{html.escape(text)}</td>")
        rows.append("<tr>" + "".join(cells) + "</tr>")
    text = f"<table class='data'><thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>"
    return text, len(frame), len(frame.columns)


def _data_uri(path: Path) -> str:
    mime = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".svg": "image/svg+xml"}.get(path.suffix.lower())
    if mime is None:
        raise ReportError(f"{path}: figures must be PNG, JPEG or SVG")
    return f"data:{mime};base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def _publish(path: Path, root: Path, files_dir: Path, out_dir: Path) -> str:
    """Copy ``path`` (inside the study folder ``root``) to the same place under ``files_dir``
    unless an equal copy is there, and return its link relative to the page's folder."""
    target = files_dir / path.resolve().relative_to(root.resolve())
    src = path.stat()
    if not (target.is_file() and target.stat().st_size == src.st_size and target.stat().st_mtime >= src.st_mtime):
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = target.with_name(f".{target.name}.tmp")
        shutil.copy2(path, tmp)
        os.replace(tmp, target)
    return Path(os.path.relpath(target, out_dir)).as_posix()


def _render_item(item: Mapping[str, Any], root: Path, out_dir: Path, max_rows: int, files_dir: Path | None = None,
                 fold: bool = True) -> str:
    kind = item.get("kind")
    title = html.escape(str(item.get("title", item.get("name", ""))))
    caption = item.get("caption") or ""
    cap = f'<p class="caption">{html.escape(caption)}</p>' if caption else ""
    if kind == "note":
        return f'<p class="note">{html.escape(item.get("text", ""))}</p>'
    path = root / str(item.get("path", ""))
    if not path.is_file():
        return f'<p class="missing">{title}: file {html.escape(str(item.get("path", "")))} is missing from the study folder</p>'
    files_dir = files_dir if files_dir is not None else out_dir / "index_files"
    if kind == "table":
        rel = html.escape(_publish(path, root, files_dir, out_dir))
        table, n, n_cols = _table_html(path, max_rows)
        more = f" (first {max_rows} of {n} rows" if n > max_rows else f" ({n} rows"
        more += f", {n_cols} columns)"
        head = f'<b>{title}</b>{more} — <a href="{rel}">CSV</a>'
        if fold and n_cols > WIDE_COLUMNS:
            return (f'<figure class="table"><details><summary>{head} <span class="hint">(wide table: click to '
                    f'show)</span></summary><div class="scroll">{table}</div></details>{cap}</figure>')
        return f'<figure class="table"><figcaption>{head}</figcaption><div class="scroll">{table}</div>{cap}</figure>'
    if kind == "figure":
        return f'<figure><img alt="{title}" src="{_data_uri(path)}"><figcaption><b>{title}</b></figcaption>{cap}</figure>'
    if kind == "media":
        rel = html.escape(_publish(path, root, files_dir, out_dir))
        return (
            f'<figure><video controls muted preload="metadata" src="{rel}"></video>'
            f'<figcaption><b>{title}</b> — <a href="{rel}">{html.escape(path.name)}</a></figcaption>{cap}</figure>'
        )
    raise ReportError(f"{root}: section item {item.get('name')!r} has unknown kind {kind!r} (table, figure, media, note)")


_CSS = """
body{font-family:system-ui,sans-serif;max-width:1340px;margin:1.2em auto;padding:0 1em;color:#222}
h1{margin:.1em 0 .2em} h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
figure{margin:1.2em 0} img{max-width:100%} video{max-width:100%;max-height:360px}
.scroll{overflow-x:auto} table.data{border-collapse:collapse;font-size:.85em}
table.data th,table.data td{padding:.15em .55em;border-bottom:1px solid #e4e4e4;text-align:right;white-space:nowrap}
table.data td.text{white-space:normal;text-align:left;min-width:24em;max-width:60em}
table.data th{background:#f4f4f4} .caption,.note{color:#444} .missing{color:#b00} .hint{color:#777;font-size:.85em}
.sim{background:#fff3cd;border:1px solid #e0c36c;padding:.4em 1em;margin:.4em 0}
#key{border:1px solid #cfd8e3;background:#f8fafc;padding:.2em 1em;margin-top:.6em}
#key h2{margin-top:.4em} #key figure{margin:.6em 0} #key img{max-height:420px}
summary{cursor:pointer} code,pre{background:#f6f6f6} pre{padding:.6em;overflow-x:auto} nav li{margin:.15em 0}
"""


def build_report(
    root: str | os.PathLike,
    out: str | os.PathLike = "reports/index.html",
    *,
    title: str = "studykit study report",
    max_rows: int = 25,
    env: Mapping[str, Any] | None = None,
) -> Path:
    """Build the HTML report of the study output folder ``root`` into ``out``.

    Reads ``root/run.json`` (parameters and notebook timings, when the demo wrote it) and
    every section manifest; shows the items marked ``key`` first, embeds figures, shows
    tables (the first ``max_rows`` rows, numbers to sensible digits, tables wider than
    :data:`WIDE_COLUMNS` folded, each with a link to its full CSV) and links media; the CSVs
    and media are copied into ``<out stem>_files/`` beside ``out``, so the page's folder stands
    alone. ``env`` overrides :func:`environment` (tests). Returns the path written.
    """
    root = Path(root)
    out = Path(out)
    if not root.is_dir():
        raise ReportError(f"build_report: study folder {root} does not exist; run the notebooks first")
    sections = _load_sections(root)
    run_path = root / "run.json"
    run = _read_json(run_path, "run record") if run_path.exists() else {}
    env = dict(env) if env is not None else environment()
    out_dir = out.resolve().parent
    out_dir.mkdir(parents=True, exist_ok=True)
    files_dir = out_dir / f"{out.stem}_files"

    parts = [
        "<!doctype html><html lang='en'><head><meta charset='utf-8'>",
        "<meta name='viewport' content='width=device-width, initial-scale=1'>",
        f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
    ]
    built = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    git = env.get("git", {})
    commit = git.get("commit") or "unknown"
    dirty = " (with uncommitted changes)" if git.get("dirty") else ""
    key_items = [(s, i) for s in sections for i in s["items"] if i.get("key") is not None and i.get("key") is not False]
    key_items.sort(key=lambda si: 100 if si[1]["key"] is True else int(si[1]["key"]))  # stable: notebook order within a place
    if run.get("simulated", False):
        parts.append(
            "<p class='sim'><b>SIMULATED DATA.</b> The participants' keyframes and the survey responses in this "
            "report were generated by studykit's seeded simulators (studykit.datasets.example_study; simulated "
            "respondents answering the built survey through its HTTP API, studykit.pipeline.respondents); they are "
            "not real people, and the preferences they express are inputs of the simulation.</p>"
        )
    if key_items:
        parts.append("<section id='key'><h2>Key results</h2>")
        for s, item in key_items:
            parts.append(_render_item(item, root, out_dir, max_rows, files_dir, fold=False))
        parts.append("</section>")
    parts.append(
        f"<p>Study folder <code>{html.escape(root.name)}</code>; built {built} from studykit "
        f"{html.escape(str(env.get('studykit')))} at commit <code>{html.escape(commit)}</code>{dirty}.</p>"
    )
    parts.append("<nav><h2>Contents</h2><ol>")
    for s in sections:
        parts.append(f"<li><a href='#{html.escape(s['section'])}'>{html.escape(str(s.get('title', s['section'])))}</a></li>")
    parts.append("<li><a href='#parameters'>Parameters</a></li><li><a href='#environment'>Environment</a></li></ol></nav>")

    for s in sections:
        parts.append(f"<section id='{html.escape(s['section'])}'><h2>{html.escape(str(s.get('title', s['section'])))}</h2>")
        if not s["items"]:
            parts.append("<p class='missing'>This notebook wrote no tables or figures.</p>")
        for item in s["items"]:
            parts.append(_render_item(item, root, out_dir, max_rows, files_dir))
        parts.append("</section>")

    parts.append("<section id='parameters'><h2>Parameters</h2>")
    if run.get("parameters") is not None:
        parts.append("<p>Study parameters:</p><pre>" + html.escape(json.dumps(run["parameters"], indent=2, sort_keys=True)) + "</pre>")
    notebooks = run.get("notebooks", [])
    if notebooks:
        parts.append("<table class='data'><tr><th>notebook</th><th>status</th><th>seconds</th><th>parameters</th></tr>")
        for nb in notebooks:
            params = html.escape(json.dumps(nb.get("parameters", {}), sort_keys=True))
            secs = nb.get("seconds")
            parts.append(
                f"<tr><td style='text-align:left'>{html.escape(str(nb.get('name')))}</td><td>{html.escape(str(nb.get('status')))}</td>"
                f"<td>{'' if secs is None else f'{secs:.1f}'}</td><td class='text'><code>{params}</code></td></tr>"
            )
        parts.append("</table>")
        total = sum(nb.get("seconds") or 0 for nb in notebooks)
        parts.append(f"<p>Total notebook time: {total:.1f} s.</p>")
    if run.get("parameters") is None and not notebooks:
        parts.append("<p>No run record (<code>run.json</code>) in the study folder: the notebooks were run by hand.</p>")
    parts.append("</section>")

    parts.append("<section id='environment'><h2>Environment</h2><table class='data'>")
    for key in ("python", "implementation", "platform", "machine", "cpu_count"):
        parts.append(f"<tr><th>{key}</th><td style='text-align:left'>{html.escape(str(env.get(key)))}</td></tr>")
    parts.append(
        f"<tr><th>git</th><td style='text-align:left'>{html.escape(commit)} on {html.escape(str(git.get('branch')))}{dirty}</td></tr></table>"
    )
    key_pkgs = env.get("key_packages", {})
    if key_pkgs:
        parts.append("<h3>Key packages</h3><table class='data'>")
        for name, version in key_pkgs.items():
            parts.append(f"<tr><th>{html.escape(name)}</th><td style='text-align:left'>{html.escape(str(version))}</td></tr>")
        parts.append("</table>")
    pkgs = env.get("packages", {})
    if pkgs:
        listing = "\n".join(f"{name}=={version}" for name, version in pkgs.items())
        parts.append(f"<details><summary>All {len(pkgs)} installed packages</summary><pre>{html.escape(listing)}</pre></details>")
    parts.append("</section></body></html>\n")

    with atomic_write(out) as fh:
        fh.write("\n".join(parts))
    return out


#: Chromium flags for a headless check on a shared machine without a sandbox or GPU.
CHROMIUM_ARGS = ("--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run")


def check_in_browser(page: str | os.PathLike, *, executable_path: str | None = "/usr/bin/chromium",
                     width: int = 1400, height: int = 900, timeout_s: float = 30.0,
                     screenshot: str | os.PathLike | None = None) -> dict[str, Any]:
    """Open the report ``page`` in headless Chromium (Playwright) at ``width`` × ``height`` and
    say what a reader gets: ``images`` (per ``<img>``: decoded), ``videos`` (per ``<video>``:
    its readyState once loaded, ≥ 1 = playable metadata, -1 = a load error), ``key_table``
    (the bounding box ``{x, y, width, height}`` in CSS pixels of the first table among the key
    results, None without one) and ``page_width`` (the document's scroll width). Optionally
    saves a ``screenshot`` of the first screen. Needs ``playwright`` (the ``notebooks`` extra)."""
    from playwright.sync_api import sync_playwright

    path = Path(page).resolve()
    if not path.is_file():
        raise ReportError(f"check_in_browser: {path} does not exist")
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=executable_path, args=list(CHROMIUM_ARGS))
        try:
            tab = browser.new_page(viewport={"width": int(width), "height": int(height)})
            tab.goto(path.as_uri(), wait_until="load")
            tab.wait_for_function(
                "Array.from(document.querySelectorAll('video')).every(v => v.readyState >= 1 || v.error)",
                timeout=timeout_s * 1000)
            images = tab.eval_on_selector_all("img", "els => els.map(e => e.complete && e.naturalWidth > 0)")
            videos = tab.eval_on_selector_all("video", "els => els.map(e => e.error ? -1 : e.readyState)")
            key = tab.query_selector("#key table")
            box = key.bounding_box() if key is not None else None
            page_width = tab.evaluate("document.documentElement.scrollWidth")
            if screenshot is not None:
                tab.screenshot(path=str(screenshot))
        finally:
            browser.close()
    return {"images": images, "videos": videos, "key_table": box, "page_width": page_width}
