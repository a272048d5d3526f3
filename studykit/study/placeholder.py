"""A placeholder study: tiny test-pattern clips instead of rendered ones.

For trying the survey app, its tests and its load benchmark without planning and rendering
anything. The clips show a coloured square moving across a grey frame (one colour per
method) and the word PLACEHOLDER, so nobody mistakes them for study material; the
definition's title says so too. Real studies use :func:`studykit.study.render_items`.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from studykit.errors import SurveyError

from .build import build_survey
from .definition import QUESTIONNAIRES, StudyDefinition, clip_path, item_id_for, target_path

__all__ = ["placeholder_selection", "write_placeholder_media", "placeholder_study"]

_COLOURS = {"ours": (40, 160, 60), "ours-cf": (140, 160, 40), "ang": (200, 60, 40), "lookat": (40, 80, 200)}


def placeholder_selection(per_baseline: int = 5, baselines: Sequence[str] = ("ang", "lookat")):
    """A selection table of the shape :func:`select_clips` returns, for placeholder shots
    ``SIM-P<r>-S1``; no trajectories exist, so ``discrepancy`` is NaN."""
    import pandas as pd

    rows = [
        {"shot_id": f"SIM-P{r:02d}-S1", "participant": f"SIM-P{r:02d}", "baseline": b,
         "discrepancy": float("nan"), "rank": r}
        for b in baselines
        for r in range(1, per_baseline + 1)
    ]
    return pd.DataFrame(rows)


def _clip_frames(colour, n_frames: int, size: tuple[int, int]):
    import cv2

    w, h = size
    for i in range(n_frames):
        frame = np.full((h, w, 3), 225, np.uint8)
        x = int(round(8 + i * (w - 8 - 8 - h // 3) / max(n_frames - 1, 1)))
        frame[h // 3 : 2 * h // 3, x : x + h // 3] = colour
        cv2.putText(frame, "PLACEHOLDER", (4, h - 6), cv2.FONT_HERSHEY_SIMPLEX, max(0.3, h / 300), (90, 90, 90), 1,
                    cv2.LINE_AA)
        yield frame


def _write_clip(path: Path, colour, n_frames: int, size: tuple[int, int], fps: float) -> None:
    import imageio_ffmpeg

    from studykit._atomic import atomic_path

    with atomic_path(path, suffix=".mp4", make_dirs=False, error=SurveyError) as tmp:
        writer = imageio_ffmpeg.write_frames(
            str(tmp), size, fps=fps, codec="libx264", pix_fmt_in="rgb24", pix_fmt_out="yuv420p",
            macro_block_size=1, quality=None, ffmpeg_log_level="error",
            output_params=["-preset", "ultrafast", "-movflags", "+faststart"],
        )
        writer.send(None)
        try:
            for frame in _clip_frames(colour, n_frames, size):
                writer.send(np.ascontiguousarray(frame))
        finally:
            writer.close()


def _write_png(path: Path, colour, size: tuple[int, int]) -> None:
    from PIL import Image

    from studykit._atomic import atomic_path

    w, h = size
    img = np.full((h, w, 3), 40, np.uint8)
    img[h // 5 : 4 * h // 5, w // 3 : 2 * w // 3] = colour
    with atomic_path(path, suffix=".png", make_dirs=False, error=SurveyError) as tmp:
        Image.fromarray(img).save(tmp, format="PNG")


def write_placeholder_media(
    media: str | os.PathLike[str],
    selection,
    questionnaires: Sequence[str] = QUESTIONNAIRES,
    reference: str = "ours",
    size: tuple[int, int] = (160, 90),
    n_frames: int = 8,
    fps: float = 8.0,
) -> Path:
    """Write placeholder clips and target stills for ``selection`` in the layout of
    :func:`render_items`; returns the media folder."""
    import json

    from studykit._atomic import atomic_write_text
    from .definition import ITEM_META, item_meta

    media = Path(media)
    for row in selection.itertuples(index=False):
        item = item_id_for(row.baseline, row.rank)
        (media / item).mkdir(parents=True, exist_ok=True)
        _write_png(media / target_path(item, 0), (220, 200, 40), size)
        for q in questionnaires:
            for method in (reference, row.baseline):
                _write_clip(media / clip_path(item, method, q), _COLOURS[method], n_frames, size, fps)
        meta = item_meta(str(row.shot_id), str(row.participant), str(row.baseline), reference)
        atomic_write_text(media / item / ITEM_META, json.dumps(meta, indent=2) + "\n",
                          make_dirs=False, error=SurveyError)
    return media


def placeholder_study(
    folder: str | os.PathLike[str],
    per_baseline: int = 5,
    study_seed: int = 20210508,
    questionnaires: Sequence[str] = QUESTIONNAIRES,
    shuffle_items: bool = True,
    title: str = "Framing of aerial videos (PLACEHOLDER clips)",
) -> StudyDefinition:
    """Write ``folder/study.json`` and ``folder/media/`` of a placeholder study; returns its
    definition (``per_baseline`` items per baseline, i.e. 10 items by default)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    selection = placeholder_selection(per_baseline)
    write_placeholder_media(folder / "media", selection, questionnaires)
    return build_survey(selection, folder / "media", folder / "study.json", study_seed=study_seed, title=title,
                        questionnaires=questionnaires, shuffle_items=shuffle_items)
