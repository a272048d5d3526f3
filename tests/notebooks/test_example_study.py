"""The simulated example study: deterministic, what is committed is what the generator makes,
and its keyframes frame their targets the documented way."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from studykit import io
from studykit import scene as scene_mod
from studykit.datasets import example_study as ex
from studykit.geometry import project_world
from studykit.pipeline.demo import locate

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


def assert_same_values(a, b, where: str = "$", unit: str | None = None) -> None:
    """The session-file promise: the same structure, texts and integers, and every number of a
    known unit within ``io.SESSION_TOLERANCE`` (one unit of the last digit kept) — not bit
    for bit, which no two CPUs or BLAS builds promise."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and list(a) == list(b), f"{where}: keys {list(a)} != {list(b)}"
        for key in a:
            assert_same_values(a[key], b[key], f"{where}.{key}", io.session.session_unit(key) or unit)
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), f"{where}: lengths {len(a)} != {len(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same_values(x, y, f"{where}[{i}]", unit)
    elif isinstance(a, float) or isinstance(b, float):
        tol = io.SESSION_TOLERANCE[unit] if unit else 0.0
        assert b == pytest.approx(a, abs=tol, rel=0 if unit else 1e-12), f"{where}: {a!r} != {b!r} (tolerance {tol:g})"
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


def assert_same_study(committed, regenerated, names) -> None:
    for name in names:
        a = json.loads((committed / name).read_text(encoding="utf-8"))
        b = json.loads((regenerated / name).read_text(encoding="utf-8"))
        assert_same_values(a, b, name)


@pytest.mark.slow
def test_committed_study_is_what_the_generator_writes(tmp_path):
    # The first participant (its shots do not depend on how many there are); ~5-20 s with
    # loading both scenes, so slow — the thread-count test below regenerates all of them.
    study = ex.generate(n_participants=1, progress=False)
    paths = ex.write_study(tmp_path, study)
    assert len(paths) == 2
    assert_same_study(COMMITTED, tmp_path, [p.name for p in paths])


def test_session_values_are_rounded_to_their_stated_digits():
    # what the promise rests on: no more digits in the files than SESSION_DECIMALS keeps
    data = json.loads((COMMITTED / "SIM-P01_oldtown.session.json").read_text(encoding="utf-8"))
    kf = data["shots"][0]["keyframes"][0]
    for value, unit in [(x, "m") for x in kf["position_m"]] + [(kf["yaw_deg"], "deg"), (kf["pitch_deg"], "deg")] + [
        (x, "screen") for x in kf["target_box"]
    ]:
        digits = io.SESSION_DECIMALS[unit]
        assert value == round(value, digits), (value, unit)


@pytest.mark.slow
def test_whole_study_regenerates_with_other_thread_counts(tmp_path):
    """Issue 14: regenerated on any machine, the study is the committed one to the stated
    tolerance. Different BLAS/OpenMP thread counts change the order of floating-point sums
    (the differences another machine would show); each run is a fresh interpreter."""
    import os
    import subprocess
    import sys

    committed = sorted(p.name for p in COMMITTED.glob("*.session.json"))
    for threads in ("1", "2", "3"):
        out = tmp_path / f"threads-{threads}"
        env = dict(os.environ, OMP_NUM_THREADS=threads, OPENBLAS_NUM_THREADS=threads, MKL_NUM_THREADS=threads,
                   NUMBA_NUM_THREADS=threads)
        done = subprocess.run(
            [sys.executable, "-m", "studykit.datasets.example_study", "--out", str(out)],
            env=env, capture_output=True, text=True, timeout=600,
        )
        assert done.returncode == 0, done.stderr[-2000:]
        assert sorted(p.name for p in out.glob("*.session.json")) == committed
        assert_same_study(COMMITTED, out, committed)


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


@pytest.mark.slow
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
