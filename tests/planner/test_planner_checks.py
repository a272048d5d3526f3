"""Checks around a solve: unframeable keyframes (before), limits and visibility between the
stages (after), and the wait-then-dash degeneracy they guard against.

The regression case is a user-found shot: a 40 m tower that does not fit the 50° field of
view from the second and third keyframes. Before the fix the planner returned success with
the vehicle waiting at the first keyframe for 90 of 100 stages and dashing to the end in 1.3 s
stages, 45 % over the acceleration limit between stages."""

import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from studykit import Keyframe, Shot, Target, Trajectory, geometry, metrics, model
from studykit.model import VehicleLimits
from studykit.errors import PlanningError, StudykitWarning
from studykit.framing import reference
from studykit.planner import PlannerOptions, ProblemInstance, checks, plan
from studykit.planner import unframeable_keyframes

FOV = math.radians(50.0)
ASPECT = 16 / 9
PITCH_RANGE = (math.radians(-90.0), math.radians(30.0))


@pytest.fixture(scope="module")
def tower_shot():
    tower = Target(center=[60.0, 20.0, 0.0], radius=5.0, height=40.0, name="tower")
    return Shot(
        keyframes=(
            Keyframe(position=[0.0, 25.0, -40.0], yaw=math.radians(40), pitch=math.radians(-5), target=tower),
            Keyframe(position=[30.0, 30.0, -25.0], yaw=math.radians(60), pitch=math.radians(-8), target=tower),
            Keyframe(position=[45.0, 35.0, 25.0], yaw=math.radians(-60), pitch=math.radians(-15), target=tower),
        ),
        shot_id="tower",
    )


@pytest.fixture(scope="module")
def tower_plan(tower_shot, options):
    with pytest.warns(StudykitWarning) as record:
        traj = plan(tower_shot, "ours", options)
    return traj, [str(w.message) for w in record]


# -- before the solve: can the keyframe frame its target at all? -------------------------

def test_fit_scale_of_a_level_camera_matches_the_analytic_touch_point():
    # camera level with the target centre, D m away. Analytic: the scaled cylinder's top rim
    # nearest point (D - s r, s h/2) touches the safe top plane y = x tan(fov_y/2)(1 - m), so
    # s = ty D / (h/2 + ty r) with ty = tan(fov_y/2)(1 - m); pitch 0 by symmetry.
    D, r, h, m = 30.0, 2.0, 40.0, 0.05
    ty = math.tan(FOV / 2) * (1 - m)
    s, yaw, pitch = checks.fit_scale([0.0, 20.0, 0.0], [D, 20.0, 0.0, r, h], FOV, ASPECT, m, PITCH_RANGE)
    assert s == pytest.approx(ty * D / (h / 2 + ty * r), rel=1e-6)
    assert yaw == pytest.approx(0.0, abs=1e-12)
    assert pitch == pytest.approx(0.0, abs=1e-4)
    # the same pole from far enough away fits, and the back-off reaches exactly that distance
    need = (h / 2 + ty * r) / ty
    back = checks.back_off_distance([0.0, 20.0, 0.0], [D, 20.0, 0.0, r, h], FOV, ASPECT, m, PITCH_RANGE)
    assert back == pytest.approx(need - D, abs=0.05)
    assert checks.back_off_distance([0.0, 20.0, 0.0], [need + 1, 20.0, 0.0, r, h], FOV, ASPECT, m, PITCH_RANGE) == 0.0


@pytest.mark.slow  # 25 examples of a pitch search against dense sampling: several seconds
@settings(max_examples=25, deadline=None)
@given(
    st.floats(-math.pi, math.pi), st.floats(-0.8, 0.2), st.floats(8.0, 150.0),
    st.floats(0.5, 10.0), st.floats(1.0, 60.0),
)
def test_fit_scale_agrees_with_dense_sampling(heading, elevation, dist, radius, height):
    cam = np.array([0.0, 50.0, 0.0])
    centre = cam + dist * geometry.forward(heading, elevation)
    s, yaw, pitch = checks.fit_scale(cam, [*centre, radius, height], FOV, ASPECT, 0.0, PITCH_RANGE)
    if s <= 0.0:
        return
    # slightly smaller than s: wholly visible at the pose found (dense surface samples)
    assert metrics.cylinder_fully_visible(centre, 0.99 * s * radius, 0.99 * s * height, cam, yaw, pitch, FOV, ASPECT)
    # slightly larger: cropped at every pitch of a fine grid (the search found the best one)
    for p in np.linspace(*PITCH_RANGE, 241):
        assert not metrics.cylinder_fully_visible(centre, 1.02 * s * radius, 1.02 * s * height, cam, yaw, p, FOV, ASPECT)


def test_unframeable_keyframes_of_the_tower_shot(tower_shot):
    bad = unframeable_keyframes(tower_shot, PlannerOptions(N=30))
    assert [f.index for f in bad] == [1, 2]
    for f in bad:
        assert 0.0 < f.scale < 1.0 and 0.0 < f.back_off_m < 50.0
        kf = tower_shot.keyframes[f.index]
        away = (kf.position - kf.target.center) / np.linalg.norm(kf.position - kf.target.center)
        moved = kf.position + (f.back_off_m + 0.1) * away
        assert checks.fit_scale(moved, kf.target.vector, FOV, ASPECT, 0.05, PITCH_RANGE)[0] >= 1.0


def test_tower_shot_warns_with_shot_keyframe_target_and_distance(tower_plan):
    _, messages = tower_plan
    fit = [m for m in messages if "cannot be framed whole" in m]
    assert len(fit) == 2
    assert fit[1].startswith("shot 'tower': keyframe 2: target 'tower' (40.0 m tall")
    assert "move it about" in fit[1] and "m further from the target" in fit[1]
    # the visibility term was softened there, so it leaves no residual the trajectory fights
    assert not [m for m in messages if "leaves the image" in m]


def test_tower_shot_flies_without_waiting_and_within_the_limits(tower_plan, tower_shot, options):
    traj, _ = tower_plan
    L = reference.total_length(tower_shot)
    # no wait at the first keyframe: a third of the way through the time, progress is well
    # under way (the old result had theta = 0 for 90 % of the time), and no dash either
    third = traj.sample([traj.end_time / 3]).theta[0]
    assert third > 0.15 * L
    assert traj.end_time < 2.0 * traj.stats["time_ref_s"]
    feas = metrics.feasibility(traj)
    assert feas["worst_violation"] <= options.dense_tolerance
    assert traj.stats["dense_violation"] == pytest.approx(feas["worst_violation"])
    assert traj.stats["unframeable_keyframes"] == [1, 2]
    scales = traj.stats["fitted_target_scales"]
    assert scales[0] == 1.0 and 0.0 < scales[2] < scales[1] < 1.0  # the nearer keyframe fits less
    assert traj.stats["planned_visible_share"] == 1.0  # all of the shrunk target, between stages too
    # the keyframes are flown through (the soft visibility no longer drags the path away)
    for k, knot in enumerate(reference.chord_knots(tower_shot.positions)):
        i = int(np.argmin(np.abs(traj.theta - knot)))
        assert np.linalg.norm(traj.position[i] - tower_shot.keyframes[k].position) < 5.0


@pytest.mark.slow  # two plans of the tower shot, one of them the slow literal stage sum
def test_paper_stage_sum_shows_the_degeneracy_the_default_removes(tower_shot, options):
    # Eq. 12 literally (running costs summed per stage) with the impossible visibility kept:
    # waiting at the first keyframe is (nearly) free, so the optimiser parks there and
    # crosses the expensive stretch in a few long stages
    legacy = options.replace(running_cost="stage", fit_unframeable_targets=False, dense_tolerance=10.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StudykitWarning)
        traj = plan(tower_shot, "ours", legacy)
    L = reference.total_length(tower_shot)
    assert traj.stats["unframeable_keyframes"] == [1, 2] and traj.stats["fitted_target_scales"] is None
    # 70 % of the (long) time has gone by and less than 15 % of the path
    assert traj.sample([0.7 * traj.end_time]).theta[0] < 0.15 * L
    assert traj.end_time > 3.0 * traj.stats["time_ref_s"]


def test_between_stage_violation_is_remedied(tower_shot, options):
    # coarse stages and no limit margin: the first solve overshoots between stages (by ~40 %
    # at N = 8); the planner re-solves with the limits also at the control points of every stage
    coarse = options.replace(N=8, limit_margin=0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StudykitWarning)
        traj = plan(tower_shot, "ours", coarse)
    assert traj.stats["dense_remedy"] is not None and "re-solved with the limits also between stages" in traj.stats["dense_remedy"]
    assert metrics.feasibility(traj)["worst_violation"] <= coarse.dense_tolerance
    assert traj.stats["dense_violation"] <= coarse.dense_tolerance
    # the re-solve starts IPOPT normally from the first solution, not as a re-plan
    assert traj.stats["replan_solver"] is False


def test_between_stage_resolve_falls_back_to_the_replan_solver(tower_shot, options, monkeypatch):
    # when the normal start of the re-solve does not settle, the re-plan solver (which keeps the
    # point where it is) gets the same problem, and the lost attempt's time is counted
    from studykit.errors import PlanningError
    from studykit.planner import core

    coarse = options.replace(N=8, limit_margin=0.0)
    real = core._plan_once
    calls = []

    def failing_normal_start(inst, warm_start, replan=None):
        calls.append((inst.options.midpoint_limits, replan))
        if inst.options.midpoint_limits and replan is False:
            raise PlanningError("stand-in: the iteration limit")
        return real(inst, warm_start, replan)

    monkeypatch.setattr(core, "_plan_once", failing_normal_start)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StudykitWarning)
        traj = plan(tower_shot, "ours", coarse)
    assert calls == [(False, None), (True, False), (True, None)]
    assert traj.stats["replan_solver"] is True and "re-solved with the limits also between stages" in traj.stats["dense_remedy"]
    assert traj.stats["dense_violation"] <= coarse.dense_tolerance


def test_between_stage_violation_raises_with_quantity_time_and_hint(tower_shot):
    # one 16 s stage from rest, thrust 4 m/s² along x, jerk -0.5 m/s³: analytic speed
    # v(t) = 4t - t²/4 is 0 at both stage ends and 16 m/s (limit 12) at t = 8 s
    s0 = model.hover_state(tower_shot.keyframes[0].position)
    s0[12], s0[18] = 4.0, -0.5
    s1 = model.step(s0, np.zeros(6), 16.0)
    traj = Trajectory(
        t=[0.0, 16.0], states=np.stack([s0, s1]), inputs=np.zeros((1, 6)), theta=[0.0, 1.0],
        theta_rate=[0.0, 0.0], progress_input=[0.0], method="ours", shot=tower_shot,
    )
    opts = PlannerOptions(N=30)
    inst = ProblemInstance(tower_shot, "ours", opts)
    with pytest.raises(
        PlanningError,
        match=r"shot 'tower', method 'ours': between stages the speed \(16 m/s against 12\) exceeds its limit by 33\.3% at "
        r"t = 8\.0 s \(stages of 16\.00 s; .*also after re-solving.*\); raise PlannerOptions.N \(now 30\)",
    ):
        inst.require_within_limits(traj, remedy="re-solving with limit_margin 0.3 failed")
    relaxed = tower_shot.replace(limits=VehicleLimits(max_speed=17.0))
    ok = ProblemInstance(relaxed, "ours", opts).require_within_limits(traj.replace(shot=relaxed))
    assert ok["worst_quantity"] == "speed" and ok["worst_violation"] == pytest.approx(16 / 17 - 1)


def test_framable_shot_plans_without_warnings(two_target_shot, options):
    with warnings.catch_warnings():
        warnings.simplefilter("error", StudykitWarning)
        traj = plan(two_target_shot, "ours", options)
    assert traj.stats["unframeable_keyframes"] == []
    assert traj.stats["dense_visible_share"] == 1.0 == traj.stats["planned_visible_share"]
    assert traj.stats["dense_remedy"] is None


def test_dense_visibility_matches_metrics_visibility(bench_shots, options):
    shot = next(s for s in bench_shots if s.shot_id == "bench-04-flyby")
    traj = plan(shot, "ang", options)  # ANG crops the target here (see test_planner_plan)
    dense = checks.dense_visibility(traj, reference.target_spline(shot), samples_per_stage=8)
    vis = metrics.visibility(traj, fps=8 * options.N / traj.end_time)
    assert 0.0 < dense["share"] < 1.0
    assert dense["share"] == pytest.approx(vis.share, abs=0.02)
    assert math.isfinite(dense["first_crop_time_s"])


def _random_shot(draw_values):
    heights, dists, headings, alts = draw_values
    kfs = []
    base = np.array([0.0, 0.0, 0.0])
    for i, (h, d, a, alt) in enumerate(zip(heights, dists, headings, alts)):
        pos = base + np.array([25.0 * i, alt, 15.0 * (i % 2)])
        centre = pos + np.array([d * math.cos(a), 0.0, d * math.sin(a)])
        centre[1] = h / 2
        t = Target(center=centre, radius=3.0, height=h, name=f"t{i}")
        yaw, pitch = geometry.yaw_pitch_from_direction(centre - pos)
        kfs.append(Keyframe(position=pos, yaw=float(yaw), pitch=float(np.clip(pitch, -1.5, 0.5)), target=t))
    return Shot(keyframes=tuple(kfs), shot_id="random")


@pytest.mark.slow  # four random shots planned with OURS
@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    st.tuples(
        st.lists(st.floats(4.0, 60.0), min_size=3, max_size=3),
        st.lists(st.floats(20.0, 80.0), min_size=3, max_size=3),
        st.lists(st.floats(-math.pi, math.pi), min_size=3, max_size=3),
        st.lists(st.floats(10.0, 40.0), min_size=3, max_size=3),
    )
)
def test_any_returned_trajectory_keeps_the_limits_between_stages(options, values):
    shot = _random_shot(values)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StudykitWarning)
        try:
            traj = plan(shot, "ours", options)
        except PlanningError as exc:  # allowed, as long as it says why
            assert "shot 'random', method 'ours'" in str(exc)
            return
    assert metrics.feasibility(traj)["worst_violation"] <= options.dense_tolerance
