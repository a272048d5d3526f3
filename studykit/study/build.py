"""Build a study definition from a clip selection and its rendered media (``studykit survey build``).

:func:`build_survey` turns the table of :func:`studykit.study.select_clips` and a media
folder written by :func:`studykit.study.render_items` into a definition file
(:mod:`studykit.study.definition`), with the paper's two questionnaires (§8.1) and their
default texts below.

The paper gives one question text for both questionnaires ("which shot frames the objects
aesthetically more pleasing?"). INTENT measured the match with the videographer's intent,
so our INTENT question asks about that explicitly and keeps the paper's answer labels.
"""

from __future__ import annotations

import json
import os
import secrets
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from studykit.errors import SurveyError

from .definition import (
    _TARGET_SUFFIX,
    ANSWER_LABELS,
    ITEM_META,
    QUESTIONNAIRES,
    Item,
    Questionnaire,
    StudyDefinition,
    clip_path,
    item_id_for,
    item_meta,
    save_definition,
    target_path,
)
from .placement import SEED_BITS

__all__ = ["DEFAULT_QUESTIONNAIRE_TEXT", "DEFAULT_CONSENT", "build_survey"]

DEFAULT_QUESTIONNAIRE_TEXT: dict[str, dict[str, str]] = {
    "INTENT": {
        "title": "Does the shot frame the objects as the videographer intended?",
        "instructions": (
            "Each page shows the same aerial shot twice, flown in two different ways. The "
            "pictures above the videos show the objects the videographer wanted to film. "
            "The thin cross in each video marks where on the screen the videographer wanted "
            "the object to be. Watch both videos, then say which one frames the objects "
            "better as the videographer intended."
        ),
        "question": (
            "Which shot frames the objects more pleasing in the way the videographer intended "
            "(object at the thin cross)?"
        ),
        "overlay": "intended-cross",
    },
    "AESTHETICS": {
        "title": "Which shot frames the objects more pleasingly?",
        "instructions": (
            "Each page shows the same aerial shot twice, flown in two different ways. The "
            "pictures above the videos show the objects the videographer wanted to film. "
            "Watch both videos, then say which one frames these objects more pleasingly."
        ),
        "question": "Which shot frames the objects aesthetically more pleasing?",
        "overlay": "none",
    },
}

DEFAULT_CONSENT = {
    "paragraphs": [
        "This study is about aerial videos filmed by drones. You will watch pairs of short "
        "videos and say which one you prefer. It takes about 10 to 15 minutes.",
        "We record your answers, the time at which you gave them, and the age, gender and "
        "photo/video experience you state. We do not record your name, e-mail or IP address. "
        "The data are used for research only and are published only in anonymous form.",
        "Taking part is voluntary. You can stop at any time by closing the page; the answers "
        "you gave until then are kept.",
    ],
    "agree_label": "I am at least 18 years old, I have read the information above and I agree to take part.",
}


def _selection_rows(selection) -> list[dict[str, Any]]:
    import pandas as pd

    if isinstance(selection, (str, os.PathLike)):
        path = Path(selection)
        if not path.is_file():
            raise SurveyError(f"{path}: selection file not found; write it from studykit.study.select_clips")
        frame = pd.read_csv(path, dtype={"shot_id": str, "participant": str, "baseline": str})
        origin = str(path)
    else:
        frame = pd.DataFrame(selection)
        origin = "selection"
    needed = ["shot_id", "participant", "baseline", "discrepancy", "rank"]
    missing = [c for c in needed if c not in frame.columns]
    if missing:
        raise SurveyError(f"{origin}: missing columns {missing}; expected the table of select_clips with {needed}")
    if frame.empty:
        raise SurveyError(f"{origin}: no rows; select at least one clip per baseline")
    rows = []
    for index, row in frame.iterrows():
        try:
            rank = int(row["rank"])
            disc = float(row["discrepancy"])
        except (TypeError, ValueError):
            raise SurveyError(f"{origin}: row {index}: rank must be an integer and discrepancy a number") from None
        participant = row["participant"]
        rows.append(
            {
                "shot_id": str(row["shot_id"]),
                "participant": None if pd.isna(participant) else str(participant),
                "baseline": str(row["baseline"]),
                # NaN: no discrepancy was computed (placeholder selections); left out of the file.
                "discrepancy": None if disc != disc else disc,
                "rank": rank,
            }
        )
    return rows


def build_survey(
    selection,
    media_folder: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    study_seed: int | None = None,
    title: str = "Framing of aerial videos",
    reference: str = "ours",
    questionnaires: Sequence[str] = QUESTIONNAIRES,
    shuffle_items: bool = True,
    min_age: int = 18,
) -> StudyDefinition:
    """Write the study definition ``out`` (JSON) for a clip selection and its media.

    ``selection``: the table of :func:`select_clips` (DataFrame or CSV path) with columns
    shot_id, participant, baseline, discrepancy, rank. ``media_folder``: where
    :func:`render_items` wrote ``<item>/<method>-<questionnaire>.mp4`` and
    ``<item>/target-<j>.png``; it is referenced relative to ``out``'s folder. Every
    questionnaire gets every item (the paper's design). ``study_seed`` fixes the left/right
    placement; by default a fresh random seed is drawn and recorded in the file.

    Raises :class:`SurveyError` listing every missing media file.
    """
    rows = _selection_rows(selection)
    unknown = [q for q in questionnaires if q not in DEFAULT_QUESTIONNAIRE_TEXT]
    if unknown or not questionnaires:
        raise SurveyError(f"questionnaires: unknown {unknown}; expected a subset of {list(QUESTIONNAIRES)}")
    out = Path(out)
    media = Path(media_folder)
    if not media.is_dir():
        raise SurveyError(f"media_folder {media}: not a folder; render the clips with studykit.study.render_items")
    relative_media = Path(os.path.relpath(media.resolve(), out.parent.resolve()))
    if study_seed is None:
        study_seed = secrets.randbits(SEED_BITS)

    missing: list[str] = []
    built: dict[str, list[Item]] = {q: [] for q in questionnaires}
    for row in rows:
        item_id = item_id_for(row["baseline"], row["rank"])
        record = media / item_id / ITEM_META
        if record.is_file():
            expected = item_meta(row["shot_id"], row["participant"], row["baseline"], reference)
            try:
                held = json.loads(record.read_text(encoding="utf-8"))
            except (ValueError, UnicodeDecodeError):
                held = None
            if held != expected:
                raise SurveyError(
                    f"{record}: the media of item {item_id} are of {held!r}, but the selection puts {expected!r} "
                    "there; render the selection again (render_items(..., overwrite=True))"
                )
        stills = sorted(media.glob(f"{item_id}/target-*{_TARGET_SUFFIX}"), key=lambda p: (len(p.name), p.name))
        if not stills:
            missing.append(str(media / target_path(item_id, 0)))
        for q in questionnaires:
            clips = {}
            for method in (reference, row["baseline"]):
                rel = clip_path(item_id, method, q)
                if not (media / rel).is_file():
                    missing.append(str(media / rel))
                clips[method] = (relative_media / rel).as_posix()
            built[q].append(
                Item(
                    id=item_id,
                    shot_id=row["shot_id"],
                    designer=row["participant"],
                    baseline=row["baseline"],
                    clips=clips,
                    targets=tuple((relative_media / item_id / p.name).as_posix() for p in stills),
                    discrepancy=row["discrepancy"],
                    rank=row["rank"],
                )
            )
    if missing:
        raise SurveyError(
            f"media_folder {media}: {len(missing)} media file(s) missing, e.g. {missing[:4]}; "
            "render them with studykit.study.render_items(selection, plans, scene, media_folder)"
        )
    definition = StudyDefinition(
        title=title,
        study_seed=int(study_seed),
        reference_method=reference,
        consent_paragraphs=tuple(DEFAULT_CONSENT["paragraphs"]),
        agree_label=DEFAULT_CONSENT["agree_label"],
        questionnaires=tuple(
            Questionnaire(
                id=q,
                title=DEFAULT_QUESTIONNAIRE_TEXT[q]["title"],
                instructions=DEFAULT_QUESTIONNAIRE_TEXT[q]["instructions"],
                question=DEFAULT_QUESTIONNAIRE_TEXT[q]["question"],
                answer_labels=ANSWER_LABELS,
                overlay=DEFAULT_QUESTIONNAIRE_TEXT[q]["overlay"],
                items=tuple(built[q]),
            )
            for q in questionnaires
        ),
        shuffle_items=shuffle_items,
        min_age=min_age,
        root=out.parent.resolve(),
    )
    # The output folder is created (`studykit survey build --out new/study.json`).
    out.parent.mkdir(parents=True, exist_ok=True)
    save_definition(definition, out)
    return definition
