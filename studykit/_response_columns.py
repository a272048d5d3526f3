"""The columns of a response file: the one contract between the survey's export and the
analysis. Standard library only, so that the survey server can name them without loading the
analysis' pandas and SciPy, and the analysis can stand apart."""

from __future__ import annotations

__all__ = ["RESPONSE_COLUMNS"]

#: One row per answer (long format), in this order.
RESPONSE_COLUMNS: tuple[str, ...] = (
    "participant",
    "questionnaire",
    "item",
    "shot_id",
    "left_method",
    "right_method",
    "answer",
    "started_at",
    "answered_at",
    "age",
    "gender",
    "experience",
    "placement_seed",
)
