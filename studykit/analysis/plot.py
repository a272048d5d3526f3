"""The paper's Figure 8: mean preference for OURS with 95 % CIs, a zero line and stars.

Figures are built on :class:`matplotlib.figure.Figure` directly (no pyplot), so the library
never touches the interactive backend; :func:`save_figure` writes PNG and SVG atomically.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

import pandas as pd

from studykit._atomic import atomic_path
from studykit.analysis.scoring import comparison_label
from studykit.analysis.tables import SIMULATED_TITLE
from studykit.errors import AnalysisError

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["METHOD_COLOURS", "METHOD_MARKERS", "plot_results", "save_figure"]

#: The colour and marker of each method, the same as ``studykit.render.METHOD_COLOURS`` (the
#: analysis imports nothing of the renderer; a test checks that the two tables agree).
METHOD_COLOURS = {"ours": "#2ca02c", "ours-cf": "#9467bd", "ang": "#1f77b4", "lookat": "#d62728"}
METHOD_MARKERS = {"ours": "o", "ours-cf": "^", "ang": "s", "lookat": "D"}


def _ci_columns(table: pd.DataFrame, ci: str) -> tuple[str, str]:
    lows = [c for c in table.columns if c.startswith("ci") and c.endswith(f"_{ci}_low")]
    if not lows:
        raise AnalysisError(
            f"plot_results: the table has no '{ci}' confidence interval columns "
            f"(ci*_{ci}_low/high); pass the output of results_table and ci='t' or 'boot'"
        )
    low = lows[0]
    return low, low[: -len("low")] + "high"


def plot_results(
    table: pd.DataFrame, *, ci: str = "t", title: str | None = None,
    figsize: tuple[float, float] = (6.0, 3.6), colours: dict[str, str] | None = None,
    note: str | None = None,
) -> Figure:
    """Figure 8 from :func:`results_table`: one point per questionnaire × comparison.

    x: questionnaire (INTENT, AESTHETICS), comparisons side by side within each; y: mean
    preference score on −2…2 (positive = OURS preferred) with its confidence interval
    (``ci="t"`` or ``"boot"``); stars above each interval from ``p_holm`` if the table has
    it, else ``p_val``. The title says SIMULATED DATA when the table is simulated.
    ``colours`` overrides :data:`METHOD_COLOURS` per comparison; ``note`` is printed under
    the axes (e.g. the simulator's parameters that produced the answers).
    """
    from matplotlib.figure import Figure

    if ci not in ("t", "boot"):
        raise AnalysisError(f"plot_results: ci={ci!r} must be 't' or 'boot'")
    needed = {"questionnaire", "comparison", "mean", "stars"}
    if not needed <= set(table.columns):
        raise AnalysisError(
            f"plot_results: the table lacks columns {sorted(needed - set(table.columns))}; "
            "pass the output of results_table"
        )
    low_col, high_col = _ci_columns(table, ci)
    level = low_col[len("ci"): -len(f"_{ci}_low")].replace("_", ".")
    questionnaires = list(dict.fromkeys(table["questionnaire"]))
    comparisons = list(dict.fromkeys(table["comparison"]))
    width = 0.7 / max(1, len(comparisons))

    fig = Figure(figsize=figsize, layout="constrained")
    ax = fig.subplots()
    ax.axhline(0.0, color="0.3", linewidth=0.8, zorder=0)
    top = 0.0
    for j, comparison in enumerate(comparisons):
        rows = table[table["comparison"] == comparison]
        xs = [questionnaires.index(q) + (j - (len(comparisons) - 1) / 2) * width
              for q in rows["questionnaire"]]
        mean = rows["mean"].to_numpy(dtype=float)
        low = rows[low_col].to_numpy(dtype=float)
        high = rows[high_col].to_numpy(dtype=float)
        ax.errorbar(
            xs, mean, yerr=[mean - low, high - mean], fmt=METHOD_MARKERS.get(comparison, "v"),
            color={**METHOD_COLOURS, **(colours or {})}.get(comparison, "0.2"), capsize=4,
            label=comparison_label(comparison),
        )
        for x, h, mark in zip(xs, high, rows["stars"], strict=True):
            ax.annotate(mark, (x, h), xytext=(0, 3), textcoords="offset points",
                        ha="center", va="bottom", fontsize=9)
            top = max(top, h)
    ax.set_xticks(range(len(questionnaires)), questionnaires)
    ax.set_xlim(-0.6, len(questionnaires) - 0.4)
    bottom = min(0.0, float(table[low_col].min()))
    span = max(top - bottom, 0.2)
    ax.set_ylim(bottom - 0.1 * span, top + 0.25 * span)
    ax.set_ylabel("preference for OURS (−2 … 2)")
    ax.legend(loc="best", fontsize=8, frameon=False)
    text = title or f"Mean and {level} % CI ({'t' if ci == 't' else 'bootstrap'})"
    if table.attrs.get("simulated", False) or (
        "data" in table.columns and (table["data"] == "SIMULATED").any()
    ):
        text = f"{text} — {SIMULATED_TITLE}"
    ax.set_title(text, fontsize=10)
    if note:
        fig.text(0.01, 0.0, note, fontsize=7, color="0.3", ha="left", va="top", wrap=True)
    return fig


def save_figure(fig: Figure, path: str | os.PathLike[str], *, dpi: int = 200) -> tuple[Path, Path]:
    """Save ``fig`` as ``<stem>.png`` and ``<stem>.svg`` (each written atomically).

    ``path`` may end in ``.png``, ``.svg`` or have no suffix. Returns (png path, svg path).
    """
    import matplotlib

    target = Path(path)
    stem = target.with_suffix("") if target.suffix.lower() in (".png", ".svg") else target
    written = []
    for fmt in ("png", "svg"):
        out = stem.with_name(f"{stem.name}.{fmt}")
        # Text stays text in the SVG, so titles can be searched and edited for the paper.
        with (atomic_path(out, make_dirs=False, error=AnalysisError) as tmp,
              matplotlib.rc_context({"svg.fonttype": "none"})):
            fig.savefig(tmp, format=fmt, dpi=dpi)
        written.append(out)
    return written[0], written[1]
