"""The perceptual study (paper §8.1): clip selection, questionnaires and the survey web app.

- :func:`select_clips` picks, per baseline, the shots whose trajectories differ most from
  ``ours`` (:func:`discrepancy`); :func:`render_items` renders their clips and target stills.
- :func:`build_survey` (:mod:`.build`) writes the study definition (:class:`StudyDefinition`
  of :mod:`.definition`, JSON Schema in ``study-definition.schema.json``);
  :func:`load_definition` reads and validates one.
- :func:`create_app` (:mod:`studykit.study.web`) is the survey web app (``studykit survey
  serve``), storing answers in SQLite (:class:`ResponseStore`); :func:`export_responses`
  writes the long-format CSV of :mod:`studykit.analysis` (``studykit survey export``).
- Left/right placement is reproducible from recorded seeds (:mod:`studykit.study.placement`).

The names are loaded on first use, so that the survey server (``studykit.study.web``)
starts without importing NumPy, pandas or the planner's modules that the clip selection and
rendering need (a restart after a crash must take well under a second).
"""

from __future__ import annotations

import importlib
from typing import Any

# Eager (hashlib only): the function ``placement`` must shadow the submodule of that name.
from .placement import item_order, item_url_id, participant_seed, placement

_LAZY = {
    "ANSWER_LABELS": ".definition",
    "QUESTIONNAIRES": ".definition",
    "Item": ".definition",
    "Questionnaire": ".definition",
    "StudyDefinition": ".definition",
    "load_definition": ".definition",
    "save_definition": ".definition",
    "validate_definition": ".definition",
    "build_survey": ".build",
    "create_app": ".web",
    "app_from_files": ".web",
    "EXPORT_COLUMNS": ".export",
    "export_responses": ".export",
    "responses_csv": ".export",
    "placeholder_study": ".placeholder",
    "render_items": ".render",
    "discrepancy": ".selection",
    "select_clips": ".selection",
    "ResponseStore": ".storage",
}

__all__ = [
    "ANSWER_LABELS",
    "EXPORT_COLUMNS",
    "Item",
    "QUESTIONNAIRES",
    "Questionnaire",
    "ResponseStore",
    "StudyDefinition",
    "app_from_files",
    "build_survey",
    "create_app",
    "discrepancy",
    "export_responses",
    "item_order",
    "item_url_id",
    "load_definition",
    "participant_seed",
    "placeholder_study",
    "placement",
    "render_items",
    "responses_csv",
    "save_definition",
    "select_clips",
    "validate_definition",
]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'studykit.study' has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__
