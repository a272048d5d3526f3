"""The long-format response CSV the analysis reads (one row per answer).

Columns, exactly and in this order (``survey/responses-schema.md``): participant,
questionnaire, item, shot_id, left_method, right_method, answer (1–5, 1 = the left shot
much more pleasing), started_at (item first shown), answered_at (both ISO 8601 UTC, e.g.
``2026-05-04T13:02:11.123456Z``), age, gender, experience, placement_seed. Missing
demographics are empty cells.
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

from studykit._atomic import atomic_path
from studykit._response_columns import RESPONSE_COLUMNS
from studykit.errors import SurveyError

from .storage import export_rows

__all__ = ["EXPORT_COLUMNS", "responses_csv", "export_responses"]

#: The long-format columns the analysis reads: the contract lives in the standard-library-only
#: :mod:`studykit._response_columns`, which both sides import (importing it from the analysis
#: would load pandas and SciPy, which made every survey server start take seconds).
EXPORT_COLUMNS: tuple[str, ...] = RESPONSE_COLUMNS


def responses_csv(db_path: str | os.PathLike[str]) -> tuple[str, int]:
    """The CSV text of every answer in the database and the number of answers."""
    rows = export_rows(db_path)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(EXPORT_COLUMNS)
    for row in rows:
        writer.writerow(["" if row[c] is None else row[c] for c in EXPORT_COLUMNS])
    return buffer.getvalue(), len(rows)


def export_responses(db_path: str | os.PathLike[str], out: str | os.PathLike[str]) -> tuple[Path, int]:
    """Write the response CSV of ``db_path`` to ``out`` atomically; returns (path, answers)."""
    text, n = responses_csv(db_path)
    with atomic_path(out, suffix=".csv", make_dirs=False, error=SurveyError) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(out), n
