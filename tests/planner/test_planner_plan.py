"""Each method solves a small shot (N = 30) and the result satisfies dynamics and bounds."""

import numpy as np
import pytest

from studykit import Keyframe, Shot, Target, metrics, model
from studykit.errors import PlannerArgumentError, PlanningError, ShotError
from studykit.framing import reference
from studykit.planner import PlannerOptions, build_count, plan
from studykit.datasets.planner_shots import scene_of
from studykit.shot import METHODS


def _dynamics_residual(traj):
    """Largest |x_{k+1} - step(x_k, u_k, dt)|, scaled by max(1, |x_{k+1}|)."""
    worst = 0.0
    for k in range(traj.n_stages):
        nxt = model.step(traj.states[k], traj.inputs[k], traj.dt[k])
        worst = max(worst, float(np.max(np.abs(nxt - traj.states[k + 1]) / np.maximum(1.0, np.abs(traj.states[k + 1])))))
    return worst


@pytest.fixture(scope="module")
def planned(two_target_shot, options):
    return {m: plan(two_target_shot, m, options) for m in METHODS}


@pytest.mark.parametrize("method", METHODS)
def test_each_method_satisfies_dynamics_bounds_and_boundary_conditions(planned, two_target_shot, method):
    traj = planned[method]
    shot = two_target_shot
    assert traj.method == method and traj.shot is shot and traj.n_stages == 30
    assert traj.stats["success"] and traj.stats["max_violation"] <= 1e-6
    assert _dynamics_residual(traj) <= 1e-6
    # bounds at the stages (where the problem imposes them), within the solver tolerance
    stage = metrics.feasibility(traj, samples_per_stage=1)
    assert stage["worst_violation"] <= 1e-6, stage
    # the optimiser leaves a 1 % margin so that the motion between stages stays feasible too
    assert metrics.feasibility(traj)["worst_violation"] <= 1e-6
    np.testing.assert_allclose(traj.position[0], shot.keyframes[0].position, atol=1e-9)
    np.testing.assert_allclose(traj.velocity[0], 0.0, atol=1e-9)
    np.testing.assert_allclose(traj.thrust[0], [0, model.GRAVITY, 0], atol=1e-9)
    assert traj.theta[0] == pytest.approx(0.0, abs=1e-9)
    assert traj.theta[-1] == pytest.approx(reference.total_length(shot), abs=1e-6)
    np.testing.assert_allclose(traj.velocity[-1], 0.0, atol=1e-6)  # ends at rest
    assert np.all(traj.theta_rate >= -1e-9)
    # the flight ends near the last keyframe (contour and lag error keep it on the path)
    assert np.linalg.norm(traj.position[-1] - shot.keyframes[-1].position) < 3.0
    assert traj.stats["cost_end_time"] > 0 and "cost_orientation" in traj.stats


def test_ours_frames_better_than_the_baselines(planned):
    fe = {m: metrics.framing_error(planned[m]) for m in METHODS}
    assert fe["ours"].p95_deg < 3.0
    assert fe["ours"].median_deg < 0.5 * fe["ang"].median_deg
    assert fe["ours"].median_deg < 0.5 * fe["lookat"].median_deg
    assert metrics.visibility(planned["ours"]).share == 1.0


def test_visibility_term_fixes_a_close_approach(bench_shots, options):
    shot = next(s for s in bench_shots if s.shot_id == "bench-04-flyby")
    ang = plan(shot, "ang", options)
    ours = plan(shot, "ours", options)
    assert metrics.visibility(ang).share < 0.95  # the baseline crops the target
    assert metrics.visibility(ours).share == 1.0


def test_built_problem_is_reused_across_shots_and_weights(two_target_shot, bench_shots, options):
    plan(two_target_shot, "ang", options)
    before = build_count()
    other = bench_shots[1]
    traj = plan(other, "ang", options)
    plan(other, "ang", options.replace(w_jerk=0.3, w_end_time=0.2, safe_frame_margin=0.02))
    assert build_count() == before
    assert traj.stats["build_time_s"] == 0.0
    # lookat shares the framing problem of ours-cf
    plan(two_target_shot, "ours-cf", options)
    n = build_count()
    plan(other, "lookat", options, ray_cast=scene_of(other).ray_cast)
    assert build_count() == n
    # a new horizon is a new problem (an N no other test plans with: the cache lives per process)
    plan(other, "ang", options.replace(N=options.N + 7))
    assert build_count() == n + 1


def test_warm_start_after_moving_a_keyframe(two_target_shot, planned, options):
    kf = two_target_shot.keyframes[1]
    moved = two_target_shot.with_keyframe(1, position=kf.position + [2.0, 0.0, 0.0])
    warm = plan(moved, "ours", options, warm_start=planned["ours"])
    cold = plan(moved, "ours", options)
    assert warm.stats["warm_started"] and not cold.stats["warm_started"]
    assert warm.stats["replan_solver"] and not cold.stats["replan_solver"]
    assert warm.stats["objective"] == pytest.approx(cold.stats["objective"], rel=1e-3)
    assert warm.stats["iterations"] < cold.stats["iterations"]
    # a warm start from another method keeps its path and replaces the orientation
    from_ang = plan(moved, "ours", options, warm_start=planned["ang"])
    assert from_ang.stats["objective"] == pytest.approx(cold.stats["objective"], rel=1e-3)
    assert not from_ang.stats["replan_solver"]  # another method only seeds the cold solver


def test_ours_initialised_from_ang(two_target_shot, options):
    traj = plan(two_target_shot, "ours", options.replace(ours_init="ang"))
    assert traj.stats["init_solve_time_s"] > 0
    assert metrics.framing_error(traj).p95_deg < 3.0


def test_fatrop_solves_a_small_shot(two_target_shot, options):
    traj = plan(two_target_shot, "ang", options.replace(solver="fatrop", fallback_to_ipopt=False))
    assert traj.stats["solver"] == "fatrop"
    assert _dynamics_residual(traj) <= 1e-6
    assert metrics.feasibility(traj, samples_per_stage=1)["worst_violation"] <= 1e-6


def test_lookat_uses_the_ray_cast(bench_shots, options):
    shot = bench_shots[0]
    with_scene = plan(shot, "lookat", options, ray_cast=scene_of(shot).ray_cast)
    without = plan(shot, "lookat", options)
    assert metrics.discrepancy(with_scene, without, n=31) > 1.0


def test_ang_needs_no_targets(options):
    kfs = (Keyframe([0, 20, 0], 0.0, -0.2), Keyframe([60, 25, 30], 0.5, -0.3))
    traj = plan(Shot(keyframes=kfs, shot_id="no-targets"), "ang", options)
    assert traj.stats["success"]
    with pytest.raises(ShotError, match="needs a target on every keyframe"):
        plan(Shot(keyframes=kfs), "ours", options)


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda shot: plan(shot, "orbit"), r"method must be one of \['ours', 'ours-cf', 'ang', 'lookat'.*got 'orbit'"),
        (lambda shot: plan(shot, 3), "method must be a string"),
        (lambda shot: PlannerOptions(N=2), "PlannerOptions.N must be an integer >= 5"),
        (lambda shot: PlannerOptions(rule="fifths"), "PlannerOptions.rule must be one of"),
        (lambda shot: PlannerOptions(solver="snopt"), "PlannerOptions.solver"),
        (lambda shot: PlannerOptions(w_jerk=-1.0), "PlannerOptions.w_jerk must be >= 0"),
        (lambda shot: PlannerOptions(max_progress_acceleration=0.0), "PlannerOptions.max_progress_acceleration must be > 0"),
        (lambda shot: plan({"keyframes": []}), "shot must be a studykit Shot"),
        (lambda shot: plan(shot, "ang", {"N": 30}), "options must be PlannerOptions"),
        (lambda shot: plan(shot, "ang", PlannerOptions(N=30), warm_start="previous"), "warm_start must be a Trajectory"),
        (lambda shot: plan(shot, "lookat", PlannerOptions(N=30), ray_cast="scene"), "ray_cast must be a callable"),
        (lambda shot: plan(shot, "lookat", PlannerOptions(N=30), scene="riverside"), "scene must be a studykit.scene.Scene"),
    ],
)
def test_bad_arguments_are_value_errors_naming_the_argument(two_target_shot, call, message):
    with pytest.raises(PlannerArgumentError, match=message) as info:
        call(two_target_shot)
    assert isinstance(info.value, ValueError) and not isinstance(info.value, PlanningError)


def test_infeasible_shot_names_shot_method_and_status():
    t = Target(center=[100, 5, 40], radius=2, height=10)
    kfs = (Keyframe([0, 20, 0], 0.5, -0.1, target=t), Keyframe([200, 20, 0], 0.5, -0.1, target=t))
    shot = Shot(keyframes=kfs, shot_id="too-far")
    opts = PlannerOptions(N=30, max_end_time=3.0, max_iter=80)  # 200 m in 3 s at 12 m/s: impossible
    with pytest.raises(PlanningError, match=r"shot 'too-far', method 'ang': ipopt did not find a feasible trajectory \(status"):
        plan(shot, "ang", opts)


def test_initial_orientation_can_be_fixed(two_target_shot, options):
    kf = two_target_shot.keyframes[0]
    traj = plan(two_target_shot, "ours", options.replace(fix_initial_orientation=True))
    assert traj.camera_yaw[0] == pytest.approx(kf.yaw, abs=1e-9)
    assert traj.camera_pitch[0] == pytest.approx(kf.pitch, abs=1e-9)


def test_rule_keep_reproduces_the_keyframe_framing(two_target_shot, options):
    traj = plan(two_target_shot, "ours", options.replace(rule="keep", fix_initial_orientation=True))
    fe = metrics.framing_error(traj, rule="keep")
    assert fe.angle_deg[0] < 0.5
    assert traj.stats["composition_rule"] == "keep"
