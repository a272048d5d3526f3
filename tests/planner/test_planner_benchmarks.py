"""The benchmark shots: reproducible from their seed, valid, and their analytic scene."""

import json

import numpy as np
import pytest

from studykit import Target
from studykit.errors import FormatError
from studykit.datasets import planner_shots as benchmarks
from studykit.shot import Shot


def test_stored_shots_are_what_the_seeded_generator_makes(bench_shots):
    by_id = {s.shot_id: s for s in bench_shots}
    for index in (0, 1, 2, 3):  # one of each kind
        fresh = benchmarks._one(index, 2021)
        assert fresh == by_id[fresh.shot_id]


def test_benchmark_set_covers_the_issue(bench_shots):
    assert len(bench_shots) >= 24
    assert {s.metadata["kind"] for s in bench_shots} == set(benchmarks.KINDS)
    for s in bench_shots:
        targets = {t.name for t in s.targets}
        assert len(targets) >= 2, s.shot_id  # several targets per shot
        assert s.has_targets and 3 <= len(s.keyframes) <= 5
    crops = [s for s in bench_shots if s.metadata["ang_reference_crops"]]
    assert len(crops) >= len(bench_shots) // 2


def test_cylinder_scene_ray_cast_is_exact():
    scene = benchmarks.CylinderScene((Target(center=[50.0, 10.0, 0.0], radius=5.0, height=20.0),))
    o = np.array([[0.0, 10.0, 0.0], [0.0, 10.0, 0.0], [0.0, 10.0, 0.0], [50.0, 40.0, 0.0]])
    d = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, -1.0, 0.0], [0.0, -1.0, 0.0]])
    hits = scene.ray_cast(o, d)
    np.testing.assert_allclose(hits[0], [45.0, 10.0, 0.0])  # the side facing the camera
    assert np.all(np.isnan(hits[1]))  # straight up: nothing
    np.testing.assert_allclose(hits[2], [10.0, 0.0, 0.0])  # the ground, 10 m ahead
    np.testing.assert_allclose(hits[3], [50.0, 20.0, 0.0])  # the roof (top cap)


def test_scene_of_a_benchmark_shot(bench_shots):
    scene = benchmarks.scene_of(bench_shots[0])
    names = {c.name for c in scene.cylinders}
    assert {"A", "B"} <= names and len(scene.cylinders) >= 4


def test_load_reports_the_bad_file(tmp_path):
    with pytest.raises(FormatError, match="no benchmark shots"):
        benchmarks.load(tmp_path)
    (tmp_path / "bad.json").write_text('{"keyframes": [\n  oops\n]}')
    with pytest.raises(FormatError, match=r"bad.json: not valid JSON \(line 2"):
        benchmarks.load(tmp_path)


def test_write_then_load_round_trip(tmp_path, bench_shots):
    paths = benchmarks.write(bench_shots[:2], tmp_path)
    assert [p.name for p in paths] == [f"{s.shot_id}.json" for s in bench_shots[:2]]
    again = benchmarks.load(tmp_path)
    assert again == bench_shots[:2]
    assert Shot.from_dict(json.loads(paths[0].read_text())) == bench_shots[0]


def test_planner_scene_summary_counts_what_it_says():
    # two shots, ours only: one planned in both modes, one refused scene-aware (a keyframe
    # too close) that plans once its keyframe is pushed out
    import pandas as pd

    from benchmarks.planner_scene import summarise

    base = dict(method="ours", kind="example-study", keyframes_unoccluded=True, error="", iterations=10, build_time_s=0.0,
                plan_wall_s=1.0, prep_s=0.1, scene_resolves=0, framing_kf_median_deg=0.5, visible_share=1.0,
                visible_unoccluded_share=1.0)
    rows = [
        dict(base, shot_id="a", mode="free", success=True, planned_after_push_out=True, solve_time_s=1.0, solve_cpu_s=1.0,
             min_clearance_m=1.0, occluded_share=0.5, occluded_share_same_target=0.2, occluded_share_switch=0.9,
             planned_visible_share=1.0, visible_where_fits_share=1.0, end_time_s=10.0),
        dict(base, shot_id="a", mode="scene", success=True, planned_after_push_out=True, solve_time_s=3.0, solve_cpu_s=1.5,
             min_clearance_m=4.5, occluded_share=0.1, occluded_share_same_target=0.0, occluded_share_switch=0.4,
             planned_visible_share=0.9, visible_where_fits_share=0.8, end_time_s=14.0),
        dict(base, shot_id="b", mode="free", success=True, planned_after_push_out=True, solve_time_s=1.0, solve_cpu_s=1.0,
             min_clearance_m=2.0, occluded_share=0.0, occluded_share_same_target=0.0, occluded_share_switch=float("nan"),
             planned_visible_share=1.0),
        dict(base, shot_id="b", mode="scene", success=False, planned_after_push_out=True, error="ShotError: ..."),
    ]
    t = summarise(pd.DataFrame(rows)).set_index(["set", "mode"]).loc["all"]
    assert t.loc["scene", "success_rate"] == 0.5 and t.loc["scene", "success_rate_with_push_out"] == 1.0
    assert t.loc["free", "shots_below_clearance"] == 2 and t.loc["scene", "shots_below_clearance"] == 0
    assert t.loc["free", "occluded_pct_unoccluded_keyframes"] == pytest.approx(25.0)
    assert t.loc["scene", "occluded_pct_unoccluded_keyframes_same_target"] == pytest.approx(0.0)
    assert t.loc["scene", "occluded_pct_unoccluded_keyframes_switch"] == pytest.approx(40.0)
    assert t.loc["free", "fully_in_frame_where_fits_pct"] == 100.0 and t.loc["scene", "fully_in_frame_where_fits_pct"] == 0.0
    # the per-sample measure is over the plans that have it (only shot a)
    assert t.loc["scene", "visible_where_fits_pct"] == pytest.approx(80.0)
    assert t.loc["free", "plans_fully_visible_where_fits_pct"] == 100.0 and t.loc["scene", "plans_fully_visible_where_fits_pct"] == 0.0
    # per-shot ratios on the shots both modes planned: only "a" (3 s / 1 s wall, 1.5 s / 1 s CPU)
    assert t.loc["scene", "scene_free_solve_ratio_median"] == pytest.approx(3.0)
    assert t.loc["scene", "scene_free_cpu_ratio_median"] == pytest.approx(1.5)
    assert t.loc["scene", "end_time_ratio_median"] == pytest.approx(1.4) and t.loc["scene", "shots_end_time_30pct_longer"] == 1
