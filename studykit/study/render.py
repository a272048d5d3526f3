"""Rendering the questionnaire items: both clips of every selected comparison and the
camera-target stills (paper §8.1).

For each row of a clip selection (:func:`studykit.study.select_clips`) and each
questionnaire this writes, in the media layout :func:`studykit.study.build_survey` reads:

- ``<item>/<method>-intent.mp4`` — the clip with a thin cross at the videographer's intended
  screen position of the current keyframe's target (INTENT);
- ``<item>/<method>-aesthetics.mp4`` — the unmodified clip (AESTHETICS);
- ``<item>/target-<j>.png`` — one still per distinct camera target of the shot, seen from
  the first keyframe that frames it, with its projected box drawn so viewers know which
  object is meant (the paper showed viewers the targets before each item).

Both clips of a pair use the same renderer settings, so they differ only by trajectory. A clip
is rendered once per (shot, participant, method, questionnaire) and call: when both baselines
select the same shot, the ``ours`` clips of the second item are hard links (or copies) of the
first item's, not a second rendering. The default resolution is the study's, 1280×720.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Sequence
from pathlib import Path

from studykit._atomic import atomic_write_text
from studykit.errors import SurveyError
from studykit.shot import Trajectory

from .definition import ITEM_META, QUESTIONNAIRES, clip_path, item_id_for, item_meta, target_path
from .selection import PLAN_COLUMNS, SELECTION_COLUMNS

__all__ = ["render_items"]


def _plan_index(plans) -> dict[tuple[str, str, str], Trajectory]:
    import pandas as pd

    frame = plans if isinstance(plans, pd.DataFrame) else pd.DataFrame(list(plans))
    missing = [c for c in PLAN_COLUMNS if c not in frame.columns]
    if missing:
        raise SurveyError(f"plans: missing columns {missing}; expected {list(PLAN_COLUMNS)}")
    index = {}
    for _, row in frame.iterrows():
        participant = "" if pd.isna(row["participant"]) else str(row["participant"])
        index[(participant, str(row["shot_id"]), str(row["method"]))] = row["trajectory"]
    return index


def _distinct_targets(shot):
    """``[(keyframe, target), ...]``: each distinct target with the first keyframe framing it."""
    seen = []
    for kf in shot.keyframes:
        if kf.target is not None and all(kf.target != t for _, t in seen):
            seen.append((kf, kf.target))
    return seen


def _prepare_item_folder(folder: Path, meta: dict, overwrite: bool) -> None:
    """Make ``folder`` ready for the item ``meta``: never reuse files of another shot."""
    record = folder / ITEM_META
    if record.is_file():
        try:
            old = json.loads(record.read_text(encoding="utf-8"))
        except (ValueError, UnicodeDecodeError):
            old = None
        if old != meta:
            if not overwrite:
                raise SurveyError(
                    f"{folder}: holds the media of {old!r}, not of {meta!r}; render into a new folder "
                    "or pass overwrite=True"
                )
    elif folder.is_dir() and any(folder.iterdir()) and not overwrite:
        raise SurveyError(f"{folder}: has files but no {ITEM_META}; render into a new folder or pass overwrite=True")
    if overwrite and folder.is_dir():
        for stale in [*folder.glob("target-*.png"), *folder.glob("*.mp4"), record]:
            stale.unlink(missing_ok=True)
    folder.mkdir(parents=True, exist_ok=True)


def _reuse(source: Path, path: Path) -> None:
    """``path`` becomes the same file as ``source`` (a hard link; a copy where links fail)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.unlink(missing_ok=True)
    try:
        os.link(source, path)
    except OSError:
        shutil.copyfile(source, path)


def render_items(
    selection,
    plans,
    scene,
    out_folder: str | os.PathLike[str],
    *,
    fps: float = 30.0,
    resolution: tuple[int, int] = (1280, 720),
    target_resolution: tuple[int, int] | None = None,
    questionnaires: Sequence[str] = QUESTIONNAIRES,
    reference: str = "ours",
    overwrite: bool = False,
    shadows: bool = True,
    antialias: int | str = "adaptive",
    workers: int | None = None,
    progress: bool = True,
):
    """Render the clips and target stills of every selected comparison into ``out_folder``.

    ``selection``: table of :func:`select_clips`; ``plans``: the tidy plans table it was
    selected from (its trajectories must carry their :class:`~studykit.shot.Shot`, which
    has the targets and the intended screen positions). ``scene``: a
    :class:`studykit.scene.Scene`. Files of an earlier run for the same comparison (as
    recorded in ``<item>/item.json``) rendered with the same settings (``<item>/render.json``:
    fps, resolutions, shadows, antialiasing) are kept unless ``overwrite``; a folder holding
    another comparison is an error unless ``overwrite`` (then its files are replaced).

    ``antialias`` and ``workers`` go to :func:`studykit.render.render_video` (``"adaptive"``:
    edges supersampled; ``workers=None``: frames rendered on every core).

    Each distinct clip (shot, participant, method, questionnaire) is rendered once per call
    and linked into the other items that show it; ``progress`` shows a bar over the clips.

    Returns a DataFrame ``item, questionnaire, kind, method, path`` (kind ``clip`` or
    ``target``; method empty for targets) of every file of the media folder.
    """
    import pandas as pd
    from tqdm.auto import tqdm

    from studykit.render import intended_cross, render_frame, render_video, save_png, target_box

    frame = pd.DataFrame(selection)
    missing = [c for c in SELECTION_COLUMNS if c not in frame.columns]
    if missing:
        raise SurveyError(f"selection: missing columns {missing}; expected the table of select_clips")
    unknown = [q for q in questionnaires if q not in QUESTIONNAIRES]
    if unknown:
        raise SurveyError(f"questionnaires: unknown {unknown}; expected a subset of {list(QUESTIONNAIRES)}")
    plan = _plan_index(plans)
    out = Path(out_folder)
    out.mkdir(parents=True, exist_ok=True)
    still_resolution = tuple(target_resolution or resolution)
    manifest = []

    rows = list(frame.itertuples(index=False))
    rendered: dict[tuple[str, str, str, str], Path] = {}  # (shot, participant, method, q) -> first file
    n_clips = len({(str(r.shot_id), m, q) for r in rows for m in (reference, r.baseline) for q in questionnaires})
    bar = tqdm(total=n_clips, desc="survey clips", unit="clip", disable=not progress)
    for row in rows:
        participant = "" if pd.isna(row.participant) else str(row.participant)
        item = item_id_for(row.baseline, row.rank)
        trajectories = {}
        for method in (reference, row.baseline):
            traj = plan.get((participant, str(row.shot_id), method))
            if not isinstance(traj, Trajectory):
                raise SurveyError(
                    f"plans: no {method!r} trajectory for shot {row.shot_id!r} of participant {participant!r} "
                    f"(selected as item {item})"
                )
            if traj.shot is None:
                raise SurveyError(
                    f"plans: the {method!r} trajectory of shot {row.shot_id!r} has no shot attached; the "
                    "intended-position cross and the target stills need Trajectory.shot"
                )
            trajectories[method] = traj
        shot = trajectories[reference].shot
        if "INTENT" in questionnaires and not any(kf.intended_screen is not None for kf in shot.keyframes):
            raise SurveyError(
                f"shot {row.shot_id!r}: no keyframe has intended_screen; INTENT clips show the intended "
                "position as a cross, so record it (Keyframe.intended_screen) or leave INTENT out"
            )
        targets = _distinct_targets(shot)
        if not targets:
            raise SurveyError(f"shot {row.shot_id!r}: no keyframe has a target; items show target stills")
        folder = out / item
        meta = item_meta(str(row.shot_id), participant, str(row.baseline), reference)
        _prepare_item_folder(folder, meta, overwrite)
        # clips of an earlier run are reused only when they were rendered with these settings
        settings = {"fps": float(fps), "resolution": list(resolution), "target_resolution": list(still_resolution),
                    "shadows": bool(shadows), "antialias": antialias}
        settings_path = folder / "render.json"
        try:
            same_settings = json.loads(settings_path.read_text(encoding="utf-8")) == settings
        except (OSError, ValueError):
            same_settings = False
        stale = overwrite or not same_settings

        for q in questionnaires:
            overlays = [intended_cross()] if q == "INTENT" else []
            for method, traj in trajectories.items():
                path = out / clip_path(item, method, q)
                key = (str(row.shot_id), participant, method, q)
                if key in rendered:
                    if rendered[key] != path and (stale or not path.is_file()):
                        _reuse(rendered[key], path)
                else:
                    if stale or not path.is_file():
                        render_video(scene, traj, path, fps=fps, resolution=resolution, overlays=overlays,
                                     shadows=shadows, antialias=antialias, workers=workers, progress=False)
                    rendered[key] = path
                    bar.update(1)
                manifest.append({"item": item, "questionnaire": q, "kind": "clip", "method": method, "path": str(path)})
        for j, (kf, target) in enumerate(targets):
            path = out / target_path(item, j)
            if stale or not path.is_file():
                image = render_frame(scene, kf.position, kf.yaw, kf.pitch, shot.fov_y, still_resolution,
                                     shadows=shadows, antialias=antialias, overlays=[target_box(target)])
                save_png(image, path)
            manifest.append({"item": item, "questionnaire": "", "kind": "target", "method": "", "path": str(path)})
        atomic_write_text(folder / ITEM_META, json.dumps(meta, indent=2) + "\n", make_dirs=False, error=SurveyError)
        atomic_write_text(settings_path, json.dumps(settings, indent=2) + "\n", make_dirs=False, error=SurveyError)
    bar.close()
    return pd.DataFrame(manifest, columns=["item", "questionnaire", "kind", "method", "path"])
