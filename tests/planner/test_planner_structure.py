"""The planner's declarations: the row table, the method registry, extensions, via-points and
the solver-stats parsing (small horizons, N = 20)."""

import math

import numpy as np
import pytest

from studykit import Trajectory, metrics, model
from studykit.errors import PlannerArgumentError, PlanningError
from studykit.framing import reference
from studykit.planner import (
    METHODS,
    CostTerm,
    Extension,
    Method,
    PathRow,
    PlannerOptions,
    ProblemInstance,
    methods,
    plan,
    register,
    solver_stats,
)
from studykit.planner import registry
from studykit.planner.guess import cold_guess
from studykit.planner.layout import NU, NX, U, X
from studykit.planner.rows import base_rows

N = 20


@pytest.fixture(scope="module")
def small():
    return PlannerOptions(N=N)


def test_layouts_name_every_entry_once():
    covered = sorted(i for name in ("q", "rates", "accelerations", "jerks") for i in model.STATE.indices(name))
    assert covered == list(range(model.N_STATE))
    assert X.size == NX and U.size == NU
    assert [X.theta, X.theta_rate, X.end_time] == [24, 25, 26] and U.progress_acceleration == 6
    s = model.hover_state([1.0, 2.0, 3.0])
    assert s[model.STATE.thrust].tolist() == [0.0, model.GRAVITY, 0.0]


def test_rows_give_the_nlp_bounds(two_target_shot, small):
    inst = ProblemInstance(two_target_shot, "ours", small)
    lbx, ubx, lbg, ubg = inst.bounds()
    prob = inst.problem
    lim, k = two_target_shot.limits, 1.0 - small.limit_margin
    LBX, _ = prob.split(lbx)
    XU, UU = prob.split(ubx)
    # simple bounds at an inner stage come from the box rows, tightened by the margin
    assert XU[5, model.STATE.vertical_speed] == pytest.approx(k * lim.max_vertical_speed)
    assert XU[5, model.STATE.jerk_linear].tolist() == [lim.max_jerk] * 3  # jerk: no margin
    assert UU[3, U.progress_acceleration] == small.max_progress_acceleration
    assert LBX[5, model.STATE.altitude] == pytest.approx(lim.min_altitude + 10 * small.limit_margin)
    assert XU[5, X.theta] == pytest.approx(reference.total_length(two_target_shot))
    # the constraint rows of a stage: the table's expression rows, in order
    names = [row.name for row, _ in prob.stage_layout]
    assert names == [r.name for r in base_rows() if not r.is_box]
    per_stage = NX + prob.path_rows
    speed = names.index("speed")
    assert ubg[NX + speed] == pytest.approx((k * lim.max_speed) ** 2)  # squared row
    assert ubg[per_stage + NX + names.index("pitch_step")] == small.max_angle_change
    assert len(ubg) == N * per_stage + len(prob.terminal_layout)


def _overshooting_trajectory(shot):
    # one 16 s stage from rest, thrust 4 m/s² along x, jerk -0.5 m/s³: the speed
    # v(t) = 4t - t²/4 is 0 at both stage ends and peaks at 16 m/s at t = 8 s (analytic)
    s0 = model.hover_state(shot.keyframes[0].position)
    s0[model.STATE.velocity_x + 6] = 4.0  # thrust along x
    s0[model.STATE.jerk_linear.start] = -0.5
    s1 = model.step(s0, np.zeros(6), 16.0)
    return Trajectory(
        t=[0.0, 16.0], states=np.stack([s0, s1]), inputs=np.zeros((1, 6)), theta=[0.0, 1.0],
        theta_rate=[0.0, 0.0], progress_input=[0.0], method="ours", shot=shot,
    )


def test_dense_check_and_message_come_from_the_same_rows(two_target_shot, small):
    traj = _overshooting_trajectory(two_target_shot)
    inst = ProblemInstance(two_target_shot, "ours", small)
    dense = inst.dense_check(traj, samples_per_stage=16)
    violation, at, peak, bound = dense["rows"]["speed"]
    assert dense["worst_quantity"] == "speed"
    assert violation == pytest.approx(16.0 / 12.0 - 1.0) and at == pytest.approx(8.0) and peak == pytest.approx(16.0)
    assert bound == two_target_shot.limits.max_speed  # the check has no margin
    # every dense row of the table is checked, and nothing else
    assert set(dense["rows"]) == {r.name for r in base_rows() if r.dense}
    # the independent yardstick of the metrics agrees
    assert metrics.feasibility(traj, samples_per_stage=16)["max_speed"] == pytest.approx(peak)
    with pytest.raises(PlanningError, match=r"between stages the speed \(16 m/s against 12\) exceeds its limit by 33\.3% at t = 8\.0 s"):
        inst.require_within_limits(traj, dense=dense)


class _Floor(Extension):
    """A test extension: one row keeping the camera above a parametric floor."""

    key = ("floor",)

    def __init__(self, floor_m):
        self.floor_m = floor_m

    def rows(self):
        return (PathRow("floor", lambda st: st.position[1] - st.param("floor_y")[0], 0.0, math.inf, unit="m"),)

    def params(self):
        return (("floor_y", 1),)

    def param_values(self, instance):
        return {"floor_y": np.array([self.floor_m])}


def test_an_extension_adds_a_row_with_its_own_parameters(two_target_shot, small):
    inst = ProblemInstance(two_target_shot, "ang", small, extensions=(_Floor(24.0),))
    assert "floor" in inst.problem.table.names and inst.problem.key != ProblemInstance(two_target_shot, "ang", small).problem.key
    lbx, ubx, lbg, ubg = inst.bounds()
    x0 = np.clip(inst.problem.join(*cold_guess(inst)), lbx, ubx)
    res, st, _ = inst.problem.solve(x0, inst.params, lbx, ubx, lbg, ubg)
    xs, _ = inst.problem.split(res["x"])
    assert solver_stats(st)[2]
    assert xs[:, model.STATE.altitude].min() >= 24.0 - 1e-6  # the first keyframe is at 25 m, the others at 30 m


def test_via_points_route_the_path_and_keep_keyframes_as_knots(two_target_shot, small):
    via = {0: np.array([[20.0, 40.0, 40.0]])}
    r = reference.route(two_target_shot, via)
    assert len(r.points) == 4 and r.keyframe_index.tolist() == [0, 2, 3]
    path = reference.path_spline(two_target_shot, r)
    np.testing.assert_allclose(path(r.keyframe_knots), two_target_shot.positions, atol=1e-9)
    np.testing.assert_allclose(path(r.knots[1:2])[0], via[0][0], atol=1e-9)
    traj = plan(two_target_shot, "ang", small)
    inst = ProblemInstance(two_target_shot, "ours", small, via=via)
    # the other references sit on the keyframes' knots of the route, refined onto its breaks
    targets = reference.target_spline(two_target_shot, knots=r.keyframe_knots)
    np.testing.assert_allclose(inst.reference(r.knots)[:, 3:6], targets(r.knots)[:, 0:3], atol=1e-9)
    with pytest.raises(PlanningError, match=r"segment\(s\) \[5\]"):
        reference.route(two_target_shot, {5: [[0.0, 0.0, 0.0]]})
    assert traj.stats["keyframe_theta"] == pytest.approx(reference.chord_knots(two_target_shot.positions).tolist())


class _Level(Method):
    """A fifth method for the test: keep the camera level and heading along +x."""

    name = "level-test"
    channels = ("yaw", "pitch")
    needs_targets = False

    def reference(self, inst):
        flat = np.zeros((4, len(inst.keyframe_theta) - 1, 2))
        return reference.PiecewiseCubic(inst.keyframe_theta, flat)

    def terms(self):
        def level(st):
            return (st.camera_yaw - st.ref("yaw")) ** 2 + (st.camera_pitch - st.ref("pitch")) ** 2

        return (CostTerm("orientation", level, lambda o: o.w_angle / o.angle_scale_rad**2, running=True),)

    def orientation(self, ref, positions):
        return ref["yaw"], ref["pitch"]


def test_a_fifth_method_is_one_class(two_target_shot, small):
    register(_Level)
    try:
        assert methods()[-1] == "level-test" and "level-test" not in METHODS
        traj = plan(two_target_shot, "level-test", small)
        assert traj.method == "level-test" and traj.stats["success"]
        assert np.abs(traj.camera_pitch).max() < 0.05 and np.abs(traj.camera_yaw).max() < 0.05
        assert traj.stats["cost_orientation"] >= 0.0
    finally:
        registry.unregister("level-test")
    with pytest.raises(PlannerArgumentError, match="method must be one of"):
        plan(two_target_shot, "level-test", small)
    with pytest.raises(PlannerArgumentError, match="expected a Method subclass"):
        register(object)


@pytest.mark.parametrize(
    "raw, expected",
    [
        ({"return_status": "Solve_Succeeded", "iter_count": 0, "success": True}, ("Solve_Succeeded", 0, True)),
        ({"return_status": "Maximum_Iterations_Exceeded", "iter_count": 300, "success": False}, ("Maximum_Iterations_Exceeded", 300, False)),
        ({"success": False}, ("unknown", None, False)),
    ],
)
def test_solver_stats_keep_zero_iterations_and_unknown_status(raw, expected):
    assert solver_stats(raw) == expected


def test_progress_acceleration_bound_is_named_for_what_it_is():
    assert not hasattr(PlannerOptions(), "v_max")
    assert PlannerOptions(max_progress_acceleration=4.0).max_progress_acceleration == 4.0


def test_hull_control_points_bound_the_motion_between_stages():
    # within a stage every state entry is a degree-4 polynomial in τ: its values lie between
    # the smallest and largest of its five Bernstein control points (the stage ends and the
    # three of Stage.hull), and a norm stays below the largest control-point norm
    import casadi as ca

    from studykit.planner.stage import Stage

    x, u = ca.SX.sym("x", NX), ca.SX.sym("u", NU)
    st = Stage(x, u, 10, {}, {}, {}, {}, None)
    controls = ca.Function("c", [x, u], [ca.horzcat(st.s, *[c.s for c in st.hull()], st.next_state)])
    rng = np.random.default_rng(3)
    for _ in range(20):
        xv = rng.normal(size=NX)
        xv[X.end_time] = rng.uniform(1.0, 30.0)  # stages of 0.1-3 s
        uv = rng.normal(scale=50.0, size=NU)
        cps = np.asarray(controls(xv, uv))  # (24, 5)
        dt = xv[X.end_time] / 10
        tau = np.linspace(0.0, dt, 41)
        states = model.interpolate_stage(xv[X.state], uv[U.snap], tau)  # (41, 24)
        assert np.all(states <= cps.max(axis=1) + 1e-9) and np.all(states >= cps.min(axis=1) - 1e-9)
        speed = np.linalg.norm(states[:, model.STATE.velocity], axis=1)
        assert speed.max() <= np.linalg.norm(cps[model.STATE.velocity], axis=0).max() + 1e-9
