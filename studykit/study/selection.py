"""Discrepancy-based clip selection (paper §8.1).

The paper picked, for each baseline, the 5 shots whose baseline trajectory differs most from
the ``ours`` trajectory of the same keyframes, so that viewers see a visible difference. The
discrepancy of two trajectories is docs/design.md §4's
``Σ_i ‖p_i − p'_i‖ + angle(q_i, q'_i)`` (metres plus degrees, both resampled to the same
stages), computed by :func:`studykit.metrics.discrepancy`.

The selection is deterministic: the same plans give the same table. Shots are ordered by
discrepancy, largest first; discrepancies equal after rounding to ``tie_decimals`` decimals
count as tied and are ordered by the ``tie_break`` columns ascending (by default designer
participant, then shot id, compared as text), so that neither the row order of ``plans``
nor floating-point noise in the last digits changes which shots are picked.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Iterable, Sequence
from typing import Any

from studykit.errors import SurveyError, StudykitWarning
from studykit.shot import METHODS, Trajectory

__all__ = ["PLAN_COLUMNS", "SELECTION_COLUMNS", "TIE_BREAK_COLUMNS", "discrepancy", "select_clips"]

PLAN_COLUMNS = ("shot_id", "participant", "method", "trajectory")
SELECTION_COLUMNS = ("shot_id", "participant", "baseline", "discrepancy", "rank")
TIE_BREAK_COLUMNS = ("participant", "shot_id")

Metric = Callable[[Trajectory, Trajectory], float]


def discrepancy(traj_a: Trajectory, traj_b: Trajectory, n: int | None = None) -> float:
    """Discrepancy (m + deg, summed over stages) of two trajectories of the same shot.

    Delegates to :func:`studykit.metrics.discrepancy` (the one definition in studykit);
    ``n`` is the number of stages both are resampled to (that function's default if None).
    """
    from studykit.metrics import discrepancy as metric

    if n is None:
        return float(metric(traj_a, traj_b))
    return float(metric(traj_a, traj_b, n=n))


def _as_frame(plans):
    import pandas as pd

    if isinstance(plans, pd.DataFrame):
        return plans
    try:
        return pd.DataFrame(list(plans))
    except (TypeError, ValueError) as exc:
        raise SurveyError(f"plans must be a DataFrame or rows with columns {list(PLAN_COLUMNS)} ({exc})") from None


def _baselines(baseline: str | Iterable[str], reference: str) -> list[str]:
    names = [baseline] if isinstance(baseline, str) else list(baseline)
    if not names:
        raise SurveyError("baseline: name at least one baseline method, e.g. 'ang'")
    for name in names:
        if name not in METHODS:
            raise SurveyError(f"baseline: unknown method {name!r}; expected one of {list(METHODS)}")
        if name == reference:
            raise SurveyError(f"baseline: {name!r} is the reference method; compare it with another method")
    if len(set(names)) != len(names):
        raise SurveyError(f"baseline: {names} names a method twice")
    return names


def _text(value: Any) -> str:
    return "" if value is None or (isinstance(value, float) and math.isnan(value)) else str(value)


def select_clips(
    plans,
    baseline: str | Sequence[str] = ("ang", "lookat"),
    k: int = 5,
    tie_break: Sequence[str] = TIE_BREAK_COLUMNS,
    *,
    reference: str = "ours",
    metric: Metric | None = None,
    n: int | None = None,
    tie_decimals: int = 6,
):
    """The ``k`` shots per baseline whose trajectories differ most from ``reference``'s.

    Parameters
    ----------
    plans
        Tidy table (DataFrame or iterable of dicts) with columns ``shot_id``,
        ``participant`` (the designer), ``method`` and ``trajectory`` (a
        :class:`~studykit.shot.Trajectory`); one row per shot, designer and method.
    baseline
        One baseline method or several (each gets its own ``k`` shots).
    k
        Shots per baseline (the paper: 5).
    tie_break
        Columns (``participant``, ``shot_id``) ordering shots of equal discrepancy,
        ascending as text. Every permutation of the two is allowed.
    reference
        The method every baseline is compared with (``ours``).
    metric
        ``metric(traj_reference, traj_baseline) -> float``; by default
        :func:`discrepancy` with ``n`` stages.
    tie_decimals
        Discrepancies equal when rounded to this many decimals are ties.

    Returns
    -------
    DataFrame with columns ``shot_id, participant, baseline, discrepancy, rank`` (rank 1 =
    largest discrepancy), baselines in the order given, ranks ascending.

    Raises
    ------
    SurveyError
        Missing columns, duplicate rows, values that are not trajectories, or fewer than
        ``k`` shots with both methods for a baseline. Shots that lack one of the two methods
        are left out with a :class:`StudykitWarning` naming them.
    """
    import pandas as pd

    frame = _as_frame(plans)
    missing = [c for c in PLAN_COLUMNS if c not in frame.columns]
    if missing:
        raise SurveyError(f"plans: missing columns {missing}; expected a tidy table with {list(PLAN_COLUMNS)}")
    if isinstance(k, bool) or not isinstance(k, int) or k < 1:
        raise SurveyError(f"k must be a positive integer (shots per baseline), got {k!r}")
    tie_break = list(tie_break)
    if sorted(tie_break) != sorted(TIE_BREAK_COLUMNS):
        raise SurveyError(f"tie_break must order the columns {list(TIE_BREAK_COLUMNS)} (any order), got {tie_break}")
    if reference not in METHODS:
        raise SurveyError(f"reference: unknown method {reference!r}; expected one of {list(METHODS)}")
    baselines = _baselines(baseline, reference)
    if metric is None:

        def metric(a: Trajectory, b: Trajectory) -> float:
            return discrepancy(a, b, n=n)

    table: dict[tuple[str, str], dict[str, Trajectory]] = {}
    for index, row in frame.iterrows():
        shot_id, participant, method = _text(row["shot_id"]), _text(row["participant"]), _text(row["method"])
        if not shot_id:
            raise SurveyError(f"plans: row {index}: shot_id is empty")
        if method not in METHODS:
            raise SurveyError(f"plans: row {index}: unknown method {method!r}; expected one of {list(METHODS)}")
        if not isinstance(row["trajectory"], Trajectory):
            raise SurveyError(
                f"plans: row {index} (shot {shot_id!r}, method {method!r}): trajectory must be a "
                f"studykit.shot.Trajectory, got {type(row['trajectory']).__name__}"
            )
        methods = table.setdefault((participant, shot_id), {})
        if method in methods:
            raise SurveyError(
                f"plans: row {index}: shot {shot_id!r} of participant {participant!r} has a second "
                f"{method!r} trajectory; keep one row per shot, participant and method"
            )
        methods[method] = row["trajectory"]

    out = []
    for name in baselines:
        scored = []
        incomplete = []
        for (participant, shot_id), methods in table.items():
            if reference not in methods or name not in methods:
                incomplete.append(f"{participant or '-'}/{shot_id}")
                continue
            value = float(metric(methods[reference], methods[name]))
            if not math.isfinite(value) or value < 0:
                raise SurveyError(
                    f"discrepancy of shot {shot_id!r} ({participant!r}) {reference} vs {name} is "
                    f"{value!r}; expected a finite number >= 0"
                )
            scored.append({"shot_id": shot_id, "participant": participant, "baseline": name, "discrepancy": value})
        if incomplete:
            warnings.warn(
                f"select_clips: {len(incomplete)} shot(s) lack a {reference!r} or {name!r} trajectory and "
                f"are left out: {sorted(incomplete)[:8]}",
                StudykitWarning,
                stacklevel=2,
            )
        if len(scored) < k:
            raise SurveyError(
                f"select_clips: only {len(scored)} shot(s) have both {reference!r} and {name!r} "
                f"trajectories, need k={k}; plan more shots or lower k"
            )
        scored.sort(key=lambda r: tuple(r[c] for c in tie_break))
        scored.sort(key=lambda r: -round(r["discrepancy"], tie_decimals))
        for rank, row in enumerate(scored[:k], start=1):
            out.append({**row, "rank": rank})
    return pd.DataFrame(out, columns=list(SELECTION_COLUMNS))
