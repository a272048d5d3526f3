"""Rendering of the selected comparisons (needs studykit.render and studykit.scene)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from studykit.errors import SurveyError

from .test_selection import flown

render = pytest.importorskip("studykit.render", reason="studykit.render (renderer area) is not importable")
scene_mod = pytest.importorskip("studykit.scene", reason="studykit.scene is not importable")

from studykit.shot import Keyframe, Shot, Target  # noqa: E402
from studykit.study import build_survey, load_definition  # noqa: E402
from studykit.study.render import render_items  # noqa: E402

RES = (160, 90)


@pytest.fixture(scope="module")
def scene():
    return scene_mod.city(0, size=340)


def _shot():
    target = Target(center=(0.0, 15.0, 0.0), radius=8.0, height=30.0, name="tower")
    pitch = math.radians(-15.0)
    kfs = (
        Keyframe(position=(-150.0, 60.0, 0.0), yaw=0.0, pitch=pitch, target=target, intended_screen=(0.0, 0.0)),
        Keyframe(position=(-147.0, 60.0, 0.0), yaw=0.0, pitch=pitch, target=target, intended_screen=(0.0, 0.0)),
    )
    return Shot(keyframes=kfs, shot_id="S1", participant="P1", resolution=RES)


@pytest.fixture(scope="module")
def rendered(scene, tmp_path_factory):
    shot = _shot()
    plans = pd.DataFrame([
        {"shot_id": "S1", "participant": "P1", "method": "ours",
         "trajectory": flown((-150.0, 60.0, 0.0)).replace(shot=shot, method="ours")},
        {"shot_id": "S1", "participant": "P1", "method": "ang",
         "trajectory": flown((-150.0, 60.0, 2.0), yaw_rate=0.05, method="ang").replace(shot=shot)},
    ])
    selection = pd.DataFrame([{"shot_id": "S1", "participant": "P1", "baseline": "ang", "discrepancy": 10.0, "rank": 1}])
    media = tmp_path_factory.mktemp("render") / "media"
    manifest = render_items(selection, plans, scene, media, fps=4, resolution=RES, progress=False, shadows=False)
    return selection, plans, media, manifest


def _frames(path):
    _, frames = render.read_video_frames(path)
    return np.stack(list(frames))


def test_every_clip_and_target_still_is_written(rendered):
    _, _, media, manifest = rendered
    names = sorted(p.name for p in (media / "ang-01").iterdir())
    assert names == ["ang-aesthetics.mp4", "ang-intent.mp4", "item.json", "ours-aesthetics.mp4",
                     "ours-intent.mp4", "render.json", "target-0.png"]
    assert len(manifest) == 5 and set(manifest["kind"]) == {"clip", "target"}


def test_intent_clips_show_the_cross_and_aesthetics_clips_do_not(rendered):
    _, _, media, _ = rendered
    intent = _frames(media / "ang-01" / "ours-intent.mp4").astype(int)
    plain = _frames(media / "ang-01" / "ours-aesthetics.mp4").astype(int)
    assert intent.shape == plain.shape and intent.shape[1:] == (RES[1], RES[0], 3)
    diff = np.abs(intent - plain).sum(axis=(0, 3))
    rows, cols = np.nonzero(diff > 40 * len(intent))
    # intended_screen (0, 0) is the image centre: the only changes are a small cross there.
    assert len(rows) > 0
    assert abs(rows.mean() - RES[1] / 2) < 3 and abs(cols.mean() - RES[0] / 2) < 3
    assert rows.max() - rows.min() < 16 and cols.max() - cols.min() < 16


def test_the_media_build_a_survey(rendered, tmp_path):
    selection, _, media, _ = rendered
    out = media.parent / "study.json"
    build_survey(selection, media, out, study_seed=3)
    definition = load_definition(out)
    assert definition.questionnaires[0].items[0].targets == ("media/ang-01/target-0.png",)


def test_a_folder_of_another_shot_is_not_reused(rendered, scene):
    selection, plans, media, _ = rendered
    other = selection.assign(shot_id="S2")
    plans2 = plans.assign(shot_id="S2")
    with pytest.raises(SurveyError, match="holds the media of"):
        render_items(other, plans2, scene, media, fps=4, resolution=RES, progress=False, shadows=False)
    with pytest.raises(SurveyError, match="render the selection again"):
        build_survey(other, media, media.parent / "x.json", study_seed=1)


def test_intent_needs_intended_positions(rendered, scene, tmp_path):
    selection, plans, _, _ = rendered
    bare = _shot()
    bare = bare.replace(keyframes=tuple(k.replace(intended_screen=None) for k in bare.keyframes))
    plans = plans.assign(trajectory=[t.replace(shot=bare) for t in plans["trajectory"]])
    with pytest.raises(SurveyError, match="intended_screen"):
        render_items(selection, plans, scene, tmp_path / "m", fps=4, resolution=RES, progress=False)


def test_a_shot_selected_for_two_baselines_renders_its_reference_clips_once(rendered, scene, tmp_path, monkeypatch):
    _, plans, _, _ = rendered
    plans = pd.concat([plans, plans[plans["method"] == "ang"].assign(
        method="lookat", trajectory=lambda f: [t.replace(method="lookat") for t in f["trajectory"]])], ignore_index=True)
    selection = pd.DataFrame([{"shot_id": "S1", "participant": "P1", "baseline": b, "discrepancy": 10.0, "rank": 1}
                              for b in ("ang", "lookat")])
    import studykit.render as render_mod

    calls = []
    real = render_mod.render_video
    monkeypatch.setattr(render_mod, "render_video", lambda *a, **k: calls.append(k.get("overlays")) or real(*a, **k))
    manifest = render_items(selection, plans, scene, tmp_path / "media", fps=2, resolution=(64, 36), progress=False,
                            shadows=False)
    clips = manifest[manifest["kind"] == "clip"]
    assert len(clips) == 8  # 2 items x 2 questionnaires x 2 methods
    assert len(calls) == 6, "ours once per questionnaire, each baseline once per questionnaire"
    ours = clips[clips["method"] == "ours"]
    for q, group in ours.groupby("questionnaire"):
        a, b = (Path(p) for p in group["path"])
        assert a != b and a.read_bytes() == b.read_bytes(), q


def test_other_render_settings_render_the_clips_again(rendered, scene, tmp_path):
    selection, plans, _, _ = rendered
    media = tmp_path / "media"
    render_items(selection, plans, scene, media, fps=2, resolution=(64, 36), progress=False, shadows=False)
    first = (media / "ang-01" / "ours-intent.mp4").stat().st_mtime_ns
    render_items(selection, plans, scene, media, fps=2, resolution=(64, 36), progress=False, shadows=False)
    assert (media / "ang-01" / "ours-intent.mp4").stat().st_mtime_ns == first, "same settings: the clip is kept"
    render_items(selection, plans, scene, media, fps=2, resolution=(96, 54), progress=False, shadows=False)
    _, frames = render.read_video_frames(media / "ang-01" / "ours-intent.mp4")
    assert next(iter(frames)).shape[:2] == (54, 96), "a new resolution renders the clip again"
