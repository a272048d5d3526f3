"""Clip selection (paper §8.1): the k shots of largest discrepancy per baseline."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from studykit import model
from studykit.errors import StudykitWarning, SurveyError
from studykit.geometry import quaternion_angle, quaternion_from_yaw_pitch
from studykit.shot import Trajectory
from studykit.study import select_clips
from studykit.study.selection import SELECTION_COLUMNS

N = 30


def flown(start, velocity_mps=(1.0, 0.0, 0.0), yaw_rate=0.0, method="ours", n=N, dt=0.1) -> Trajectory:
    """A trajectory integrated with the model: hover at ``start`` and one angular-jerk /
    snap input held for the first stage, so that the vehicle really moves."""
    state = model.hover_state(np.asarray(start, float))
    state[6:9] = velocity_mps
    state[9] = yaw_rate
    states = [state]
    inputs = np.zeros((n, model.N_INPUT))
    for i in range(n):
        states.append(model.step(states[-1], inputs[i], dt))
    return Trajectory(
        t=np.arange(n + 1) * dt,
        states=np.array(states),
        inputs=inputs,
        theta=np.zeros(n + 1),
        theta_rate=np.zeros(n + 1),
        progress_input=np.zeros(n),
        method=method,
    )


def reference_metric(a: Trajectory, b: Trajectory) -> float:
    """docs/design.md §4 on identical stage times: Σ ‖p − p'‖ + angle(q, q') in degrees."""
    qa = quaternion_from_yaw_pitch(a.camera_yaw, a.camera_pitch)
    qb = quaternion_from_yaw_pitch(b.camera_yaw, b.camera_pitch)
    return float(np.sum(np.linalg.norm(a.position - b.position, axis=1)) + np.sum(np.degrees(quaternion_angle(qa, qb))))


def plans_with_offsets(offsets: dict[str, dict[tuple[str, str], float]]) -> pd.DataFrame:
    """Plans in which each baseline trajectory is the ours one shifted by ``offset`` metres
    east, so that the discrepancy is exactly ``(N + 1) * offset`` (analytic)."""
    rows = []
    shots = {key for per in offsets.values() for key in per}
    for participant, shot_id in sorted(shots):
        start = (0.0, 10.0, 0.0)
        rows.append({"shot_id": shot_id, "participant": participant, "method": "ours", "trajectory": flown(start)})
        for baseline, per in offsets.items():
            if (participant, shot_id) in per:
                d = per[(participant, shot_id)]
                rows.append({"shot_id": shot_id, "participant": participant, "method": baseline,
                             "trajectory": flown((0.0, 10.0, d), method=baseline)})
    return pd.DataFrame(rows)


def test_picks_the_largest_discrepancies_in_order():
    offsets = {"ang": {(f"P{i}", f"S{i}"): float(i) for i in range(8)}}
    got = select_clips(plans_with_offsets(offsets), "ang", k=3, metric=reference_metric)
    assert list(got.columns) == list(SELECTION_COLUMNS)
    assert list(got["shot_id"]) == ["S7", "S6", "S5"]
    assert list(got["rank"]) == [1, 2, 3]
    # Analytic: a constant 7 m offset over N + 1 = 31 stages and no rotation difference.
    assert got["discrepancy"].iloc[0] == pytest.approx(7.0 * (N + 1))


def test_rotation_counts_in_degrees():
    ours = flown((0, 10, 0))
    turned = flown((0, 10, 0), yaw_rate=math.radians(10.0), method="ang")
    # yaw grows by 10°/s · 0.1 s per stage: Σ_{i=0..N} i° (analytic).
    assert reference_metric(ours, turned) == pytest.approx(sum(range(N + 1)), rel=1e-9)


def test_each_baseline_gets_its_own_k():
    offsets = {
        "ang": {(f"P{i}", f"S{i}"): float(i) for i in range(6)},
        "lookat": {(f"P{i}", f"S{i}"): float(10 - i) for i in range(6)},
    }
    got = select_clips(plans_with_offsets(offsets), ["ang", "lookat"], k=2, metric=reference_metric)
    assert list(got["baseline"]) == ["ang", "ang", "lookat", "lookat"]
    assert list(got["shot_id"]) == ["S5", "S4", "S0", "S1"]


def test_ties_are_broken_by_participant_then_shot_id():
    offsets = {"ang": {("P2", "A"): 3.0, ("P1", "B"): 3.0, ("P1", "A"): 3.0, ("P0", "Z"): 1.0}}
    plans = plans_with_offsets(offsets)
    got = select_clips(plans, "ang", k=3, metric=reference_metric)
    assert list(zip(got["participant"], got["shot_id"])) == [("P1", "A"), ("P1", "B"), ("P2", "A")]
    swapped = select_clips(plans, "ang", k=3, tie_break=("shot_id", "participant"), metric=reference_metric)
    assert list(zip(swapped["participant"], swapped["shot_id"])) == [("P1", "A"), ("P2", "A"), ("P1", "B")]


def test_floating_point_noise_is_a_tie():
    plans = plans_with_offsets({"ang": {("P1", "B"): 1.0, ("P1", "A"): 1.0}})
    noisy = {"B": 5.0 + 1e-12, "A": 5.0}

    def metric(a, b):
        return noisy["A" if a is plans.trajectory.iloc[0] else "B"]

    got = select_clips(plans, "ang", k=1, metric=metric)
    assert got["shot_id"].tolist() == ["A"]  # equal after rounding: the tie-break decides


@settings(max_examples=25, deadline=None)
@given(st.permutations(list(range(14))), st.lists(st.sampled_from([1.0, 2.0, 3.0]), min_size=7, max_size=7))
def test_selection_ignores_row_order(order, values):
    offsets = {"ang": {(f"P{i % 3}", f"S{i}"): v for i, v in enumerate(values)}}
    plans = plans_with_offsets(offsets)
    first = select_clips(plans, "ang", k=4, metric=reference_metric)
    again = select_clips(plans.iloc[order].reset_index(drop=True), "ang", k=4, metric=reference_metric)
    pd.testing.assert_frame_equal(first, again)


def test_shots_without_both_methods_are_left_out_with_a_warning():
    plans = plans_with_offsets({"ang": {("P1", "S1"): 1.0, ("P1", "S2"): 2.0}})
    plans = pd.concat([plans, pd.DataFrame([{"shot_id": "S3", "participant": "P1", "method": "ours",
                                             "trajectory": flown((0, 10, 0))}])], ignore_index=True)
    with pytest.warns(StudykitWarning, match="P1/S3"):
        got = select_clips(plans, "ang", k=2, metric=reference_metric)
    assert sorted(got["shot_id"]) == ["S1", "S2"]


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda p: p.drop(columns=["trajectory"]), "missing columns"),
        (lambda p: pd.concat([p, p.iloc[[0]]], ignore_index=True), "second 'ours'"),
        (lambda p: p.assign(trajectory=["x"] * len(p)), "must be a studykit.shot.Trajectory"),
        (lambda p: p.assign(method=["ours", "warp"]), "unknown method 'warp'"),
    ],
)
def test_bad_plans_are_named(mutate, message):
    plans = plans_with_offsets({"ang": {("P1", "S1"): 1.0}})
    with pytest.raises(SurveyError, match=message):
        select_clips(mutate(plans), "ang", k=1, metric=reference_metric)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"k": 3}, "only 1 shot"),
        ({"k": 0}, "positive integer"),
        ({"baseline": "ours"}, "reference method"),
        ({"baseline": "nope"}, "unknown method"),
        ({"tie_break": ("shot_id",)}, "tie_break"),
    ],
)
def test_bad_arguments_are_named(kwargs, message):
    plans = plans_with_offsets({"ang": {("P1", "S1"): 1.0}})
    args = {"baseline": "ang", "k": 1, **kwargs}
    with pytest.raises(SurveyError, match=message):
        select_clips(plans, metric=reference_metric, **args)


def test_a_negative_metric_is_refused():
    plans = plans_with_offsets({"ang": {("P1", "S1"): 1.0}})
    with pytest.raises(SurveyError, match="finite number >= 0"):
        select_clips(plans, "ang", k=1, metric=lambda a, b: -1.0)


def test_default_metric_is_studykit_metrics():
    metrics = pytest.importorskip("studykit.metrics", reason="studykit.metrics (planner area) not written yet")
    if not hasattr(metrics, "discrepancy"):
        pytest.skip("studykit.metrics.discrepancy not written yet")
    plans = plans_with_offsets({"ang": {(f"P{i}", f"S{i}"): float(i) for i in range(4)}})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = select_clips(plans, "ang", k=2)
    assert list(got["shot_id"]) == ["S3", "S2"]
    assert got["discrepancy"].iloc[0] > got["discrepancy"].iloc[1] > 0
