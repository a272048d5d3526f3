"""Per-stage parameter blocks (``ProblemSpec.stage_params``): stage k's rows read row k of the
block, one build serves different values, the dense check hands each sample its stage's block,
and a problem without them is built as before (N = 20)."""

import math

import numpy as np
import pytest

from studykit import model
from studykit.errors import PlanningError
from studykit.planner import Extension, PathRow, PlannerOptions, ProblemInstance, plan, solver_stats
from studykit.planner.guess import cold_guess
from studykit.planner.layout import NX, X
from studykit.planner.problem import build_count

N = 20


@pytest.fixture(scope="module")
def small():
    return PlannerOptions(N=N)


class _StageFloor(Extension):
    """A floor under the camera that differs per stage: ``y_k ≥ floor_k``."""

    key = ("stage-floor",)

    def __init__(self, floors):
        self.floors = np.asarray(floors, float)

    def rows(self):
        return (PathRow("stage_floor", lambda st: st.position[1] - st.param("floor")[0], 0.0, math.inf, unit="m"),)

    def stage_params(self):
        return (("floor", 1),)

    def stage_param_values(self, instance):
        return {"floor": self.floors[:, None]}


def _solve(inst):
    lbx, ubx, lbg, ubg = inst.bounds()
    x0 = np.clip(inst.problem.join(*cold_guess(inst)), lbx, ubx)
    res, st, _ = inst.problem.solve(x0, inst.params, lbx, ubx, lbg, ubg)
    assert solver_stats(st)[2], st.get("return_status")
    return inst.problem.split(res["x"])[0]


def test_each_stage_reads_its_own_block_and_one_build_serves_other_values(two_target_shot, small):
    # keyframes at 25 m and 30 m: a floor of 33 m on stages 8..12 only lifts the middle of the flight
    floors = np.zeros(N + 1)
    floors[8:13] = 33.0
    inst = ProblemInstance(two_target_shot, "ang", small, extensions=(_StageFloor(floors),))
    assert inst.problem.n_p == inst.problem.n_global + (N + 1) * 1
    xs = _solve(inst)
    alt = xs[:, model.STATE.altitude]
    assert alt[8:13].min() >= 33.0 - 1e-6
    free = _solve(ProblemInstance(two_target_shot, "ang", small))
    assert free[8:13, model.STATE.altitude].min() < 33.0 - 1.0  # the floor changed the plan where it applies
    # other values, same shape: the same built problem
    builds = build_count()
    other = floors.copy()
    other[8:13], other[2:5] = 0.0, 33.0
    inst2 = ProblemInstance(two_target_shot, "ang", small, extensions=(_StageFloor(other),))
    assert inst2.problem is inst.problem and build_count() == builds
    alt2 = _solve(inst2)[:, model.STATE.altitude]
    assert alt2[2:5].min() >= 33.0 - 1e-6 and alt2[8:13].min() < 33.0 - 1.0


def test_the_dense_check_gives_each_sample_its_stages_block(two_target_shot, small):
    floors = np.full(N + 1, -5.0)
    inst = ProblemInstance(two_target_shot, "ang", small, extensions=(_StageFloor(floors),))
    traj = plan(two_target_shot, "ang", small)
    # a floor just above the flight in stage 7 only: the check must find it there, not elsewhere
    alt = traj.states[:, model.STATE.altitude]
    floors[7] = alt[7] + 0.5
    inst = ProblemInstance(two_target_shot, "ang", small, extensions=(_StageFloor(floors),))
    dense = inst.dense_check(traj)
    viol, at, _, _ = dense["rows"]["stage_floor"]
    assert viol > 0 and traj.t[7] - 1e-9 <= at < traj.t[8]
    # the values themselves: position minus the sample's stage floor
    prob = inst.problem
    Xd = np.zeros((2, NX))
    Xd[:, X.state] = traj.states[[7, 9]]
    vals = prob.dense_values(Xd, inst.params, np.array([7, 9]))
    col = sum(n for row, n in prob.dense_layout[: [r.name for r, _ in prob.dense_layout].index("stage_floor")])
    np.testing.assert_allclose(vals[:, col], [alt[7] - floors[7], alt[9] - floors[9]], atol=1e-9)
    with pytest.raises(PlanningError, match="stage"):
        prob.dense_values(Xd, inst.params)


def test_wrong_shapes_and_clashing_names_are_named(two_target_shot, small):
    inst = ProblemInstance(two_target_shot, "ang", small, extensions=(_StageFloor(np.zeros(N)),))
    with pytest.raises(PlanningError, match=r"per-stage parameter block 'floor' must be \(21, 1\)"):
        inst.params

    class Clash(_StageFloor):
        def params(self):
            return (("floor", 1),)

    with pytest.raises(PlanningError, match="distinct names; \\['floor'\\]"):
        ProblemInstance(two_target_shot, "ang", small, extensions=(Clash(np.zeros(N + 1)),)).spec


def test_scene_free_problems_have_no_stage_input(two_target_shot, small):
    prob = ProblemInstance(two_target_shot, "ang", small).problem
    assert prob.n_q == 0 and prob.n_p == prob.n_global
    assert prob.path.n_in() == 3 and prob.dense_fn.n_in() == 2  # (X, U, P) and (X, P), as before
