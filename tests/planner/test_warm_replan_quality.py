"""The warm re-plan on a benchmark shot: it keeps an unchanged optimum where it is, and after a
2 m keyframe move it is as good as a cold solve of the moved shot (objective, limits at and
between the stages) in fewer iterations; the benchmark reports those quality numbers."""

import numpy as np
import pandas as pd
import pytest

from benchmarks.planner import _replan_quality
from studykit.datasets.planner_shots import scene_of
from studykit.planner import plan


@pytest.fixture(scope="module")
def transition(bench_shots, options):
    """bench-01 (a transition, 4 keyframes) and its cold N = 30 plan."""
    shot = next(s for s in bench_shots if s.shot_id == "bench-01-transition")
    ray = scene_of(shot).ray_cast
    return shot, ray, plan(shot, "ours", options, ray_cast=ray)


def test_warm_replan_of_an_unchanged_shot_stays_at_its_optimum(transition, options):
    shot, ray, first = transition
    again = plan(shot, "ours", options, ray_cast=ray, warm_start=first)
    assert again.stats["replan_solver"]
    # the warm solver keeps the previous point in place (bound pushes 1e-8, small barrier):
    # measured 1 iteration here; the cold solver (IPOPT's 1 % push, mu_init = 0.1) started
    # from the same optimum took 9, its cold solve from the guess 11
    assert again.stats["iterations"] <= 2
    assert again.stats["objective"] == pytest.approx(first.stats["objective"], rel=1e-6)
    assert np.max(np.linalg.norm(again.position - first.position, axis=1)) < 1e-3


def test_warm_replan_after_a_2m_move_matches_a_cold_solve(transition, options):
    shot, ray, first = transition
    k = len(shot.keyframes) // 2  # an inner keyframe, as the benchmark moves
    kf = shot.keyframes[k]
    moved = shot.with_keyframe(k, position=kf.position + np.array([2.0, 0.0, 0.0]))
    warm = plan(moved, "ours", options, ray_cast=ray, warm_start=first)
    cold = plan(moved, "ours", options, ray_cast=ray)
    assert warm.stats["replan_solver"] and not cold.stats["replan_solver"]
    # measured 7 against 12 iterations and a gap of 6e-8 at N = 30
    assert warm.stats["iterations"] < cold.stats["iterations"]
    assert warm.stats["objective"] == pytest.approx(cold.stats["objective"], rel=1e-5)
    assert warm.stats["max_violation"] <= options.max_violation
    assert warm.stats["dense_violation"] <= options.dense_tolerance
    assert warm.end_time == pytest.approx(cold.end_time, rel=1e-3)


def test_replan_quality_columns():
    good = pd.DataFrame({
        "objective_gap": [2e-6, -4e-3, 3e-5],  # the second found a better optimum: it counts
        "violation_stage": [1e-9, 5e-8, 2e-10],
        "violation_dense": [-0.01, -0.002, 0.004],
        "cold_iterations": [12, 14, 20],
    })
    q = _replan_quality(good)
    assert q["violation_stage_max"] == pytest.approx(5e-8)
    assert q["violation_dense_max"] == pytest.approx(0.004)
    assert q["objective_within_1e-5"] == pytest.approx(2 / 3)
    assert q["cold_iterations_median"] == 14
    empty = _replan_quality(good.iloc[:0])
    assert all(np.isnan(v) for v in empty.values())


def test_the_yaw_split_offset_is_free_so_the_warm_solve_may_hold_it(transition, options):
    """The premise of BuiltProblem.warm_bounds: a constant offset between quadrotor and gimbal
    yaw changes neither the objective nor any constraint (a cost or row on the quadrotor's own
    heading would break it, and then holding the split would cost objective)."""
    from studykit.model import STATE
    from studykit.planner.instance import ProblemInstance

    shot, ray, first = transition
    inst = ProblemInstance(shot, "ours", options, ray_cast=ray)
    prob, p = inst.problem, inst.params
    xs = np.column_stack([first.states, first.theta, first.theta_rate, np.full(len(first.t), first.end_time)])
    us = np.column_stack([first.inputs, first.progress_input])
    shifted = xs.copy()
    shifted[:, STATE.quad_yaw] += 0.1
    shifted[:, STATE.gimbal_yaw] -= 0.1
    f, g = prob.solver.get_function("nlp_f"), prob.solver.get_function("nlp_g")
    w, w2 = prob.join(xs, us), prob.join(shifted, us)
    assert float(f(w2, p)) == pytest.approx(float(f(w, p)), rel=1e-12, abs=1e-9)
    np.testing.assert_allclose(np.asarray(g(w2, p)).ravel(), np.asarray(g(w, p)).ravel(), atol=1e-9)
    # and the warm solve holds stage 0's gimbal yaw where the previous plan had it
    lbx, ubx, _, _ = inst.bounds()
    lo, hi = prob.warm_bounds(w2, lbx, ubx)
    assert lo[STATE.gimbal_yaw] == hi[STATE.gimbal_yaw] == pytest.approx(first.states[0, STATE.gimbal_yaw] - 0.1)
    changed = np.flatnonzero((lo != lbx) | (hi != ubx))
    assert set(changed) <= {STATE.gimbal_yaw}


def test_warm_replan_keeps_the_previous_yaw_split(transition, options):
    from studykit.model import STATE

    shot, ray, first = transition
    kf = shot.keyframes[1]
    moved = shot.with_keyframe(1, position=kf.position + np.array([0.0, 0.0, 2.0]))
    warm = plan(moved, "ours", options, ray_cast=ray, warm_start=first)
    assert warm.states[0, STATE.gimbal_yaw] == pytest.approx(first.states[0, STATE.gimbal_yaw], abs=1e-12)
