"""The export's columns are the analysis' response contract (both import them from the
standard-library-only studykit._response_columns; the survey schema document lists the same)."""

from __future__ import annotations

from pathlib import Path

from studykit.analysis.responses import COLUMNS
from studykit.study.export import EXPORT_COLUMNS


def test_export_columns_are_the_analysis_columns():
    assert EXPORT_COLUMNS == tuple(COLUMNS)
    assert len(EXPORT_COLUMNS) == 13


def test_responses_schema_document_lists_the_same_columns():
    doc = (Path(__file__).resolve().parents[2] / "survey" / "responses-schema.md").read_text(encoding="utf-8")
    positions = [doc.find(f"`{c}`") for c in EXPORT_COLUMNS]
    assert all(p >= 0 for p in positions), [c for c, p in zip(EXPORT_COLUMNS, positions) if p < 0]
