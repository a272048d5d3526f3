"""Read, validate and write the survey's long-format response CSV (one row per answer).

The column layout is documented in :mod:`studykit.analysis` and ``survey/responses-schema.md``.
Every problem found is reported at once, each naming the offending CSV lines (line 1 is the
header) or, for a DataFrame given directly, its index labels.
"""

from __future__ import annotations

import csv
import os
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from studykit._atomic import atomic_path
from studykit._response_columns import RESPONSE_COLUMNS
from studykit.errors import AnalysisError, StudykitWarning

__all__ = [
    "COLUMNS",
    "QUESTIONNAIRES",
    "METHODS",
    "EXPERIENCE_LEVELS",
    "EXPERT_LEVELS",
    "SIMULATED_PREFIX",
    "load_responses",
    "write_responses",
]

COLUMNS: tuple[str, ...] = RESPONSE_COLUMNS
QUESTIONNAIRES: tuple[str, ...] = ("INTENT", "AESTHETICS")
METHODS: tuple[str, ...] = ("ours", "ours-cf", "ang", "lookat")
EXPERIENCE_LEVELS: tuple[str, ...] = ("professional", "hobby", "none")
# The paper's §8.2 pools professionals and hobbyists as "experts" against "novices" (none).
EXPERT_LEVELS: tuple[str, ...] = ("professional", "hobby")
# Participant tokens of simulate_responses start with this, so that a simulated CSV that was
# written and read back is still recognised as simulated (the CSV has no other place for it).
SIMULATED_PREFIX = "SIM-"

_REQUIRED_TEXT = ("participant", "questionnaire", "item", "shot_id")
_MAX_LISTED = 8
_MAX_AGE = 130


def _row_names(labels: Sequence[object], *, lines: Sequence[int] | None) -> str:
    """``'lines 2, 5 and 3 more'`` for CSV rows (``lines``: the file line each row starts
    on), ``'rows a, b'`` for DataFrame labels."""
    labels = list(labels)
    if lines is not None:
        shown = [str(lines[int(label)]) for label in labels[:_MAX_LISTED]]
        noun = "line" if len(labels) == 1 else "lines"
    else:
        shown = [str(label) for label in labels[:_MAX_LISTED]]
        noun = "row" if len(labels) == 1 else "rows"
    more = f" and {len(labels) - _MAX_LISTED} more" if len(labels) > _MAX_LISTED else ""
    return f"{noun} {', '.join(shown)}{more}"


def _unique_names(header: list[str]) -> list[str]:
    """Header names with repeats renamed ``name.1``, ``name.2`` (as pandas does)."""
    seen: dict[str, int] = {}
    out = []
    for name in header:
        k = seen.get(name, 0)
        seen[name] = k + 1
        out.append(name if k == 0 else f"{name}.{k}")
    return out


def _read_csv(path: Path) -> tuple[pd.DataFrame, np.ndarray]:
    """The CSV as text columns, with the file line (1 = header) where each row starts.

    Read with the csv module rather than pandas so that the line numbers are the file's: a
    blank line or a quoted line break inside a field shifts every later row, and pandas'
    row index cannot say where a row was.
    """
    if not path.is_file():
        raise AnalysisError(
            f"{path}: response file not found; expected the survey's long-format CSV export"
        )
    header: list[str] | None = None
    rows: list[list[str]] = []
    lines: list[int] = []
    try:
        with path.open(newline="", encoding="utf-8-sig") as handle:
            reader = csv.reader(handle)
            end = 0  # the last line of the previous record
            for record in reader:
                start, end = end + 1, reader.line_num
                if not record or (len(record) == 1 and not record[0].strip()):
                    continue  # a blank line: no row (pandas skips them too)
                if header is None:
                    header = [name.strip() for name in record]
                    continue
                if len(record) > len(header):
                    raise AnalysisError(
                        f"{path}: line {start} has {len(record)} fields; the header has "
                        f"{len(header)} ({','.join(header)})"
                    )
                rows.append(record + [""] * (len(header) - len(record)))
                lines.append(start)
    except (csv.Error, UnicodeDecodeError) as exc:
        raise AnalysisError(f"{path}: not a readable UTF-8 CSV file ({exc})") from None
    if header is None:
        raise AnalysisError(f"{path}: file is empty; expected a header line {','.join(COLUMNS)}")
    frame = pd.DataFrame(rows, columns=_unique_names(header), dtype=object)
    return frame, np.asarray(lines, dtype=int)


def _as_text(raw: pd.DataFrame) -> pd.DataFrame:
    """Every column as stripped text, missing values as ''."""
    text = pd.DataFrame(index=raw.index)
    for column in raw.columns:
        values = raw[column]
        missing = values.isna()
        values = values.astype(object).where(~missing, "")
        text[column] = values.map(lambda v: str(v).strip()).astype(object)
    return text


def _parse_int(
    values: pd.Series, field: str, problems: list[str], where, *, low=None, high=None
) -> pd.Series:
    """Integer column from text; '' becomes <NA>; non-integers and out-of-range are problems."""
    present = values != ""
    number = pd.to_numeric(values.where(present, None), errors="coerce")
    not_number = present & number.isna()
    if not_number.any():
        problems.append(
            f"{field}: not a number at {where(values.index[not_number])} "
            f"(got {values[not_number].iloc[0]!r}); expected an integer"
        )
    ok = present & ~not_number
    fractional = ok & (number.where(ok, 0) % 1 != 0)
    if fractional.any():
        problems.append(
            f"{field}: not a whole number at {where(values.index[fractional])} "
            f"(got {values[fractional].iloc[0]!r}); expected an integer"
        )
    ok &= ~fractional
    outside = pd.Series(False, index=values.index)
    if low is not None:
        outside |= ok & (number < low)
    if high is not None:
        outside |= ok & (number > high)
    if outside.any():
        problems.append(
            f"{field}: outside {low}–{high} at {where(values.index[outside])} "
            f"(got {values[outside].iloc[0]!r})"
        )
    ok &= ~outside
    return number.where(ok).astype("Int64")


def _parse_time(values: pd.Series, field: str, problems: list[str], where) -> pd.Series:
    present = values != ""
    parsed = pd.to_datetime(
        values.where(present, None), utc=True, format="ISO8601", errors="coerce"
    )
    bad = present & parsed.isna()
    if bad.any():
        problems.append(
            f"{field}: not an ISO 8601 time at {where(values.index[bad])} "
            f"(got {values[bad].iloc[0]!r}); expected e.g. 2026-05-04T13:02:11Z"
        )
    return parsed


def _check_choices(
    values: pd.Series, field: str, allowed: Sequence[str], problems: list[str], where,
    *, allow_empty: bool = False,
) -> None:
    bad = ~values.isin(allowed)
    if allow_empty:
        bad &= values != ""
    if bad.any():
        seen = sorted(set(values[bad]))
        problems.append(
            f"{field}: unknown values {seen} at {where(values.index[bad])}; "
            f"expected one of {list(allowed)}" + (" or empty" if allow_empty else "")
        )


def _validate(text: pd.DataFrame, origin: str, *, lines: np.ndarray | None) -> pd.DataFrame:
    def where(labels) -> str:
        return _row_names(labels, lines=lines)

    missing_columns = [c for c in COLUMNS if c not in text.columns]
    if missing_columns:
        raise AnalysisError(
            f"{origin}: missing columns {missing_columns}; the response CSV needs exactly "
            f"{list(COLUMNS)}"
        )
    extra = [c for c in text.columns if c not in COLUMNS]
    if extra:
        warnings.warn(
            f"{origin}: ignoring unknown columns {extra}", StudykitWarning, stacklevel=3
        )
    problems: list[str] = []

    for field in _REQUIRED_TEXT:
        empty = text[field] == ""
        if empty.any():
            problems.append(f"{field}: empty at {where(text.index[empty])}; expected a value")
    _check_choices(text["questionnaire"], "questionnaire", QUESTIONNAIRES, problems, where)
    for side in ("left_method", "right_method"):
        empty = text[side] == ""
        if empty.any():
            problems.append(
                f"{side}: no recorded placement at {where(text.index[empty])}; every "
                "answer needs the methods shown left and right to be scored"
            )
        _check_choices(text[side], side, METHODS, problems, where, allow_empty=True)
    left, right = text["left_method"], text["right_method"]
    known = left.isin(METHODS) & right.isin(METHODS)
    not_one_ours = known & ((left == "ours") == (right == "ours"))
    if not_one_ours.any():
        problems.append(
            f"left_method/right_method: 'ours' not on exactly one side at "
            f"{where(text.index[not_one_ours])}; each item must compare 'ours' with one "
            "baseline"
        )
    _check_choices(
        text["experience"], "experience", EXPERIENCE_LEVELS, problems, where, allow_empty=True
    )

    answer = _parse_int(text["answer"], "answer", problems, where, low=1, high=5)
    age = _parse_int(text["age"], "age", problems, where, low=0, high=_MAX_AGE)
    seed = _parse_int(text["placement_seed"], "placement_seed", problems, where)
    started = _parse_time(text["started_at"], "started_at", problems, where)
    answered = _parse_time(text["answered_at"], "answered_at", problems, where)
    backwards = started.notna() & answered.notna() & (answered < started)
    if backwards.any():
        problems.append(
            f"answered_at: earlier than started_at at {where(text.index[backwards])}"
        )

    key = ["participant", "questionnaire", "item"]
    twice = text.duplicated(key, keep=False) & (text["item"] != "")
    if twice.any():
        first = text.loc[twice, key].iloc[0]
        problems.append(
            f"participant/questionnaire/item: same item answered more than once at "
            f"{where(text.index[twice])} (e.g. participant {first['participant']!r}, "
            f"{first['questionnaire']} item {first['item']!r}); keep one answer per item"
        )

    pair = text["left_method"].where(
        text["left_method"] != "ours", text["right_method"]
    )
    per_item = pair[known].groupby(
        [text.loc[known, "questionnaire"], text.loc[known, "item"]]
    ).nunique()
    mixed = per_item[per_item > 1]
    if not mixed.empty:
        names = [f"{q} item {i!r}" for q, i in mixed.index[:_MAX_LISTED]]
        problems.append(
            f"item: {', '.join(names)} compare 'ours' with different baselines in different "
            "rows; an item id must always name the same comparison"
        )

    for field in ("age", "gender", "experience"):
        values = text[field]
        changing = values.groupby(text["participant"]).nunique()
        changing = changing[changing > 1]
        if not changing.empty:
            problems.append(
                f"{field}: participants {list(changing.index[:_MAX_LISTED])} give different "
                f"values in different rows; demographics must be constant per participant"
            )

    if problems:
        raise AnalysisError(
            f"{origin}: {len(problems)} problem(s) in the responses:\n  - "
            + "\n  - ".join(problems)
        )

    no_answer = text["answer"] == ""
    if no_answer.any():
        warnings.warn(
            f"{origin}: {int(no_answer.sum())} of {len(text)} answers are missing "
            f"({where(text.index[no_answer])}); they are kept as NaN and left out of the "
            "participant means",
            StudykitWarning,
            stacklevel=3,
        )

    out = pd.DataFrame(
        {
            "participant": text["participant"].astype(str),
            "questionnaire": text["questionnaire"].astype(str),
            "item": text["item"].astype(str),
            "shot_id": text["shot_id"].astype(str),
            "left_method": text["left_method"].astype(str),
            "right_method": text["right_method"].astype(str),
            "answer": answer.astype("float64"),
            "started_at": started,
            "answered_at": answered,
            "age": age,
            "gender": text["gender"].replace("", np.nan),
            "experience": text["experience"].replace("", np.nan),
            "placement_seed": seed,
        }
    )
    return out.reset_index(drop=True)


def load_responses(
    source: str | os.PathLike[str] | pd.DataFrame, *, simulated: bool | None = None
) -> pd.DataFrame:
    """Read and validate the survey's response CSV (or check a DataFrame with its columns).

    Parameters
    ----------
    source
        Path of the long-format CSV export, or a DataFrame with the same columns.
    simulated
        Mark the result as simulated data (``df.attrs["simulated"]``). ``None`` decides from
        the data: simulated if the DataFrame was already marked, or if every participant token
        starts with ``"SIM-"`` (as :func:`simulate_responses` writes them).

    Returns
    -------
    DataFrame with the columns in :data:`COLUMNS`: ``answer`` float (1–5, NaN = missing),
    ``age`` and ``placement_seed`` nullable integers, ``started_at``/``answered_at`` UTC
    timestamps, ``gender``/``experience`` text or NaN.

    Raises
    ------
    AnalysisError
        Listing every problem with the rows (CSV line numbers) where it occurs: missing
        columns, answers outside 1–5, unknown methods, missing placement, an item answered
        twice by one participant, bad times, demographics changing within a participant.

    Warns
    -----
    StudykitWarning
        With the number (and rows) of missing answers, which are kept as NaN.
    """
    if isinstance(source, pd.DataFrame):
        origin, lines = "responses DataFrame", None
        text = _as_text(source)
        marked = bool(source.attrs.get("simulated", False))
    else:
        path = Path(source)
        raw, lines = _read_csv(path)
        origin = str(path)
        text = _as_text(raw)
        marked = False
    if text.empty:
        raise AnalysisError(f"{origin}: contains no responses (no rows under the header)")
    out = _validate(text, origin, lines=lines)
    if simulated is None:
        simulated = marked or bool(out["participant"].str.startswith(SIMULATED_PREFIX).all())
    out.attrs = dict(source.attrs) if isinstance(source, pd.DataFrame) else {}
    out.attrs["source"] = origin
    out.attrs["simulated"] = bool(simulated)
    return out


def _time_text(values: pd.Series) -> pd.Series:
    times = pd.to_datetime(values, utc=True)
    text = times.dt.strftime("%Y-%m-%dT%H:%M:%S.%fZ")
    return text.where(times.notna(), "")


def write_responses(responses: pd.DataFrame, path: str | os.PathLike[str]) -> Path:
    """Write responses in the survey's CSV layout (atomically); returns the path written.

    The frame is validated first (:func:`load_responses`), so that a file this writes always
    reads back.
    """
    with warnings.catch_warnings():
        # Missing answers are legitimate data here; the warning belongs to the analysis.
        warnings.filterwarnings("ignore", message=".*answers are missing", category=StudykitWarning)
        checked = load_responses(responses)
    table = pd.DataFrame(index=checked.index)
    for column in COLUMNS:
        values = checked[column]
        if column in ("started_at", "answered_at"):
            table[column] = _time_text(values)
        elif column == "answer":
            table[column] = values.astype("Int64").astype(object).where(values.notna(), "")
        elif column in ("age", "placement_seed"):
            table[column] = values.astype(object).where(values.notna(), "")
        else:
            table[column] = values.astype(object).where(values.notna(), "")
    target = Path(path)
    with atomic_path(target, make_dirs=False, error=AnalysisError) as tmp:
        table.to_csv(tmp, index=False, lineterminator="\n")
    return target
