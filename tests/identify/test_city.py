"""The whole pipeline on a procedural city with known landmarks (studykit.scene.city)."""

import math
import warnings

import numpy as np
import pytest

from benchmarks.identify import IdlessScene, frame_landmark  # noqa: E402
from studykit import scene as scene_mod
from studykit.errors import StudykitWarning  # noqa: E402
from studykit.identify import cylinder_iou, default_spacing, identify, jitter_box  # noqa: E402
from studykit.shot import Shot  # noqa: E402

RES = (160, 90)


@pytest.fixture(scope="module")
def city():
    return scene_mod.city(0)


@pytest.mark.slow
def test_pipeline_finds_the_framed_landmarks(city):
    rng = np.random.default_rng(3)
    names = ["tv_tower", "tv_tower", "church", "water_tower"]
    marks = [city.object_by_name(n).id for n in names]
    kfs, boxes = [], []
    for lm in marks:
        got = frame_landmark(city, lm, rng, RES)
        assert got is not None, f"could not place a keyframe for {city.object(lm).name}"
        kfs.append(got[0])
        # a simulated user's refinement of the landmark's visible box
        boxes.append(jitter_box(got[1], 0.1, rng))
    shot = Shot(keyframes=tuple(kfs), fov_y=math.radians(50), resolution=RES, scene="city-0")
    res = identify(shot, city, boxes)
    for i, lm in enumerate(marks):
        target = res.shot.keyframes[i].target
        assert target.object_id == lm, f"keyframe {i}: got {city.object(target.object_id).name}, wanted {names[i]}"
        # the city has object ids: the target is the whole landmark, not the faces seen
        assert cylinder_iou(target, city.bounding_cylinder(lm)) == pytest.approx(1.0, abs=1e-9)
    # both tower keyframes share one cylinder (one cluster of both keyframes' hits)
    assert res.shot.keyframes[0].target == res.shot.keyframes[1].target
    table = res.report()
    assert list(table["object_id"]) == marks
    assert (table["ground_hits"] >= 0).all() and (table["hits"] > 0).all()
    # the same mesh without ids (a photogrammetry mesh): the cylinders completed from more views
    bare = identify(shot, IdlessScene(city), boxes, spacing=default_spacing(city))
    for i, lm in enumerate(marks):
        assert cylinder_iou(bare.shot.keyframes[i].target, city.bounding_cylinder(lm)) > 0.6, names[i]


@pytest.mark.slow
def test_centre_baseline_runs_on_the_city(city):
    # the paper's baseline: the central third of each image; it must give a target or say why
    rng = np.random.default_rng(5)
    lm = city.object_by_name("church").id
    kfs = [frame_landmark(city, lm, rng, RES)[0] for _ in range(2)]
    shot = Shot(keyframes=tuple(kfs), fov_y=math.radians(50), resolution=RES)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StudykitWarning)  # a missed keyframe warns; checked below
        res = identify(shot, city, "center", on_missing="warn")
    assert len(res.report()) == 2
    for kf, row in zip(res.shot.keyframes, res.report().itertuples()):
        assert (kf.target is None) == (row.cluster == -1)
