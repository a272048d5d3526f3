"""The simulated example study: deterministic, what is committed is what the generator makes,
and its keyframes frame their targets the documented way."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from studykit.datasets import example_study as ex
from studykit.pipeline.demo import locate
from studykit.geometry import project_world

io = pytest.importorskip("studykit.io")
scene_mod = pytest.importorskip("studykit.scene")

COMMITTED = locate("data/example-study")


@settings(max_examples=80, deadline=None)
@given(
    st.lists(st.floats(-200, 200), min_size=3, max_size=3),
    st.lists(st.floats(-200, 200), min_size=3, max_size=3),
    st.floats(-0.9, 0.9), st.floats(-0.9, 0.9),
)
def test_aim_projects_the_point_where_asked(cam, point, u, v):
    cam, point = np.array(cam), np.array(point)
    if np.linalg.norm(point - cam) < 1.0:
        return
    fov_y, aspect = math.radians(50), 16 / 9
    try:
        yaw, pitch = ex.aim(cam, point, (u, v), fov_y, aspect)
    except ex.ShotError:
        return  # no pitch can do it (point nearly straight above/below): refused, not faked
    pu, pv, depth = project_world(point[None], cam, yaw, pitch, fov_y, aspect)
    assert depth[0] > 0
    # 1e-6, not 1e-9: at the steepness limit (|d_y| -> hypot(d_v,x, d_v,y), e.g. a point straight
    # above) the pitch solves sin(p + beta) = 1 - epsilon, whose solution loses half the digits
    # (error ~ sqrt(machine eps) ~ 1.5e-8 rad, amplified by the projection) — inherent, not a bug
    assert pu[0] == pytest.approx(u, abs=1e-6) and pv[0] == pytest.approx(v, abs=1e-6)


def test_committed_study_is_what_the_generator_writes(tmp_path):
    study = ex.generate(progress=False)
    ex.write_study(tmp_path, study)
    committed = sorted(p.name for p in COMMITTED.glob("*.session.json"))
    assert committed == sorted(p.name for p in tmp_path.glob("*.session.json"))
    for name in committed:
        assert (COMMITTED / name).read_bytes() == (tmp_path / name).read_bytes(), name


def test_study_shape_and_labels():
    table = io.load_sessions(COMMITTED, pattern="*.session.json")
    assert len(table) == 60 and table["participant"].nunique() == 15
    assert set(table["scene"]) == set(ex.DEFAULT_SCENES)
    per_person = table.groupby("participant")["expertise"].first().value_counts().to_dict()
    assert per_person == {"professional": 3, "hobby": 6, "none": 6}  # the paper's §8.1 split
    assert (table["n_keyframes"] >= 4).all()
    for path in COMMITTED.glob("*.session.json"):
        data = json.loads(path.read_text())
        assert data["metadata"]["simulated"] is True and data["participant"]["id"].startswith("SIM-")
    assert "SIMULATED" in (COMMITTED / "README.md").read_text()


def test_keyframes_frame_their_true_target_near_the_intent():
    table = io.load_sessions(COMMITTED, pattern="*.session.json")
    scenes = {name: scene_mod.example(name) for name in ex.DEFAULT_SCENES}
    offsets = {level: [] for level in ex.FRAMING_NOISE}
    for row in table.itertuples():
        shot = ex.with_true_targets(row.shot, scenes[row.scene])
        for kf in shot.keyframes:
            t = kf.target
            u, v, depth = project_world(t.center[None], kf.position, kf.yaw, kf.pitch, shot.fov_y, shot.aspect)
            assert depth[0] > 0
            u0, v0, u1, v1 = kf.target_box
            # the drawn box holds the target centre (box noise SD 0.015 is far below box sizes)
            assert u0 - 0.05 <= u[0] <= u1 + 0.05 and v0 - 0.05 <= v[0] <= v1 + 0.05
            offsets[row.expertise].append(np.hypot(u[0] - kf.intended_screen[0], v[0] - kf.intended_screen[1]))
    rms = {k: float(np.sqrt(np.mean(np.square(v)))) for k, v in offsets.items()}
    # 2-D Gaussian noise of SD s has RMS radius s·√2 (clipping to ±0.8 only shrinks it)
    for level, sd in ex.FRAMING_NOISE.items():
        assert rms[level] == pytest.approx(sd * math.sqrt(2), rel=0.35), (level, rms)
    assert rms["professional"] < rms["hobby"] < rms["none"]


def test_same_seed_same_shot_and_other_seed_differs():
    scene = scene_mod.example("riverside")
    person = ex.participants(1)[0]
    a, b = ex.design_shot(scene, person, 1, seed=5), ex.design_shot(scene, person, 1, seed=5)
    assert a == b
    assert ex.design_shot(scene, person, 1, seed=6) != a


def test_true_targets_need_the_truth():
    shot = io.load_sessions(COMMITTED, pattern="*.session.json")["shot"][0]
    bare = shot.replace(metadata={})
    with pytest.raises(ex.ShotError, match="truth_object_ids"):
        ex.with_true_targets(bare, scene_mod.example(shot.scene))
