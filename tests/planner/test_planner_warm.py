"""The warm re-plan reaches the cold plan's optimum; OURS' initial guess turns the camera where
the framing orientation crops the target."""

import math

import numpy as np
import pytest

from studykit import Keyframe, Shot, Target
from studykit.planner import PlannerOptions, plan, terms
from studykit.planner.guess import cold_guess, orientation_reference
from studykit.planner.instance import ProblemInstance
from studykit.planner.layout import X
from studykit.model import STATE


def test_warm_replan_reaches_the_cold_optimum_of_the_moved_shot(two_target_shot, options):
    first = plan(two_target_shot, "ours", options)
    for k, step in ((1, [2.0, 0.0, 0.0]), (2, [-1.5, 0.0, 1.5])):
        kf = two_target_shot.keyframes[k]
        moved = two_target_shot.with_keyframe(k, position=kf.position + np.array(step))
        warm = plan(moved, "ours", options, warm_start=first)
        cold = plan(moved, "ours", options)
        assert warm.stats["replan_solver"]
        # the warm solve stops at a looser overall tolerance (PlannerOptions.warm_tol,
        # warm_objective_change) but on the same optimum: objective, flight time and path
        assert warm.stats["objective"] == pytest.approx(cold.stats["objective"], rel=1e-4)
        assert warm.end_time == pytest.approx(cold.end_time, rel=1e-3)
        assert np.max(np.linalg.norm(warm.position - cold.position, axis=1)) < 0.05
        assert warm.stats["max_violation"] <= options.max_violation
        assert warm.stats["iterations"] < cold.stats["iterations"]


@pytest.fixture(scope="module")
def big_target_shot():
    """A 40 m building framed on a third from 45-65 m: at the keyframes' framing orientation
    its top leaves the safe frame along part of the path."""
    tower = Target(center=[60.0, 20.0, 0.0], radius=6.0, height=40.0, name="tower")
    return Shot(
        keyframes=(
            Keyframe(position=[0.0, 25.0, -30.0], yaw=math.radians(30), pitch=math.radians(-5), target=tower),
            Keyframe(position=[20.0, 28.0, 30.0], yaw=math.radians(-40), pitch=math.radians(-8), target=tower),
        ),
        shot_id="big-target",
    )


def _stage_cost(inst, xs):
    """Weighted framing + visibility (N+1,) at the stages of a guess."""
    r = inst.reference(xs[:, X.theta])
    ch = {n: r[:, i] for i, n in enumerate(inst.spec.channels)}
    yaw = xs[:, STATE.quad_yaw] + xs[:, STATE.gimbal_yaw]
    pitch = xs[:, STATE.gimbal_pitch]
    target = np.stack([ch["px"], ch["py"], ch["pz"]], axis=1)
    pv = np.array([terms.target_in_view(t, p, y, q) for t, p, y, q in zip(target, xs[:, STATE.position], yaw, pitch)])
    view = np.stack([ch["vx"], ch["vy"], ch["vz"]], axis=1)
    o = inst.options
    cf = terms.framing_cost(pv, view)
    cv = terms.visibility_cost(pv, ch["radius"], ch["height"], pitch, inst.normals)
    return o.w_framing / o.framing_scale_rad**2 * cf + o.w_visibility / o.visibility_scale**2 * cv, cv


def test_ours_guess_turns_where_the_framing_orientation_crops(big_target_shot):
    options = PlannerOptions(N=20)
    inst = ProblemInstance(big_target_shot, "ours", options)
    xs, _ = cold_guess(inst)
    cost, crop = _stage_cost(inst, xs)
    # the same positions with the orientation that puts the target's centre on its point
    plain = xs.copy()
    r = inst.reference(xs[:, X.theta])
    ch = {n: r[:, i] for i, n in enumerate(inst.spec.channels)}
    yaw0, pitch0 = inst.method.orientation(ch, xs[:, STATE.position])
    plain[:, STATE.gimbal_pitch] = pitch0
    plain[:, STATE.quad_yaw] = yaw0 + 2 * np.pi * np.round((xs[:, STATE.quad_yaw] - yaw0) / (2 * np.pi))
    cost0, crop0 = _stage_cost(inst, plain)
    cropped = crop0 > 0
    assert cropped.sum() >= 3  # the shot is built so: its top leaves the safe frame
    turned = np.abs(xs[:, STATE.gimbal_pitch] - plain[:, STATE.gimbal_pitch]) + np.abs(xs[:, STATE.quad_yaw] - plain[:, STATE.quad_yaw]) > 1e-9
    assert turned.any() and not np.any(turned & ~cropped)
    # a turn is kept where it removes most of the stage's cost (there the target fits)...
    assert np.all(cost[turned] <= 0.1 * cost0[turned])
    # ...elsewhere the guess frames the target as the method's orientation does
    np.testing.assert_allclose(cost[~turned], cost0[~turned], rtol=1e-9, atol=1e-12)


def test_ours_guess_orientation_is_the_methods_own_without_a_crop(two_target_shot):
    options = PlannerOptions(N=20)
    inst = ProblemInstance(two_target_shot, "ours", options)
    th = np.linspace(0.0, inst.length, 21)
    pos = inst.path(th)[:, :3]
    r = inst.reference(th)
    ch = {n: r[:, i] for i, n in enumerate(inst.spec.channels)}
    yaw_a, pitch_a = orientation_reference(inst, th, pos)
    yaw_b, pitch_b = inst.method.orientation(ch, pos)
    cv = []
    for y, p, i in zip(yaw_b, pitch_b, range(len(th))):
        pv = terms.target_in_view(np.array([ch["px"][i], ch["py"][i], ch["pz"][i]]), pos[i], y, p)
        cv.append(float(terms.visibility_cost(pv, ch["radius"][i], ch["height"][i], p, inst.normals)))
    fits = np.array(cv) == 0.0
    assert fits.any()
    np.testing.assert_allclose(yaw_a[fits], yaw_b[fits], atol=1e-12)
    np.testing.assert_allclose(pitch_a[fits], pitch_b[fits], atol=1e-12)
