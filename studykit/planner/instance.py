"""One problem instance: a shot, a method and the options, with everything derived from them
computed once per plan — the route and its splines, the keyframes' progress, the safe-frame
normals, the progress profile and time scale, the parameter vector and the bounds.

Extensions (e.g. a scene's clearance and occlusion terms) plug in here: an object with

* ``key`` — hashable shape data that changes the built problem (e.g. a grid's shape);
* ``rows()`` — extra :class:`~studykit.planner.rows.PathRow` s;
* ``terms()`` — extra :class:`~studykit.planner.costs.CostTerm` s (weights from the term);
* ``params()`` — ``(name, size)`` parameter blocks its rows and terms read with
  ``stage.param(name)``, and ``param_values(instance) -> {name: values}``;
* ``stage_params()`` — ``(name, size)`` blocks with one value per stage (read the same way;
  stage ``k`` reads row ``k``), and ``stage_param_values(instance) -> {name: (N+1, size)}``
  (e.g. a safe corridor linearised around a guess; see :mod:`.problem`);

(:class:`Extension` is a base class with empty defaults). Via-points of the reference path
(``via={segment: points (n, 3)}``) go to :func:`studykit.framing.reference.route`.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from functools import cached_property

import numpy as np

from .. import model
from ..errors import PlanningError
from ..framing import reference
from ..model import STATE
from ..shot import Shot
from . import costs, registry, rows, terms
from .guess import limited_profile
from .layout import NU, U, X
from .problem import BuiltProblem, ProblemSpec, get_problem

__all__ = ["Extension", "ProblemInstance"]


class Extension:
    """Base class of a problem extension (see the module docstring): no rows, terms or data."""

    key: tuple = ()

    def rows(self) -> Sequence[rows.PathRow]:
        return ()

    def terms(self) -> Sequence[costs.CostTerm]:
        return ()

    def params(self) -> Sequence[tuple[str, int]]:
        return ()

    def param_values(self, instance: "ProblemInstance") -> dict[str, np.ndarray]:
        return {}

    def stage_params(self) -> Sequence[tuple[str, int]]:
        return ()

    def stage_param_values(self, instance: "ProblemInstance") -> dict[str, np.ndarray]:
        return {}


class ProblemInstance:
    """``shot`` planned with ``method`` (name or :class:`~studykit.planner.registry.Method`)
    under ``options``. ``ray_cast``: LOOK-AT's centre-ray hits; ``target_scales`` (K,): size
    factors of unframeable targets (methods that fit targets); ``extensions``: see the module
    docstring; ``via``: via-points of the reference path by keyframe segment."""

    def __init__(self, shot: Shot, method, options, *, ray_cast=None, target_scales=None, extensions: Sequence = (), via=None):
        self.shot = shot
        self.method = registry.get(method)
        self.options = options
        self.ray_cast = ray_cast
        self.target_scales = target_scales if self.method.fits_targets else None
        self.extensions = tuple(extensions)
        self.via = via

    def with_options(self, options) -> "ProblemInstance":
        """The same instance under other options that keep the references (limit margin,
        midpoint limits, solver): the splines are reused, the rest recomputed."""
        keep = ("rule", "lookat_default_distance")
        if any(getattr(options, k) != getattr(self.options, k) for k in keep):
            return ProblemInstance(self.shot, self.method, options, ray_cast=self.ray_cast, target_scales=self.target_scales,
                                   extensions=self.extensions, via=self.via)
        new = copy.copy(self)
        new.__dict__ = {k: v for k, v in self.__dict__.items() if k in ("route", "path", "reference")}
        new.shot, new.method, new.options, new.ray_cast = self.shot, self.method, options, self.ray_cast
        new.target_scales, new.extensions, new.via = self.target_scales, self.extensions, self.via
        return new

    # -- the shot's references (once per plan) ----------------------------------------------
    @cached_property
    def route(self) -> reference.Route:
        return reference.route(self.shot, self.via)

    @property
    def keyframe_theta(self) -> np.ndarray:
        """Progress θ (K,) m of each keyframe on the route."""
        return self.route.keyframe_knots

    @cached_property
    def path(self) -> reference.PiecewiseCubic:
        return reference.path_spline(self.shot, self.route)

    @property
    def length(self) -> float:
        return float(self.path.breaks[-1])

    @property
    def capacity(self) -> int:
        return reference.capacity_for(len(self.route.points))

    @cached_property
    def reference(self) -> reference.PiecewiseCubic:
        """All reference channels over θ: ``r_d`` then the method's, on the route's knots."""
        own = self.method.reference(self)
        if own.n_channels != len(self.method.channels):
            raise PlanningError(
                f"method {self.method.name!r}: reference has {own.n_channels} channels, its declaration {len(self.method.channels)}"
            )
        return self.path.stack(own.refine(self.path.breaks))

    @cached_property
    def normals(self) -> np.ndarray:
        return terms.safe_frame_normals(self.shot.fov_y, self.shot.aspect, self.options.safe_frame_margin)

    # -- the problem ------------------------------------------------------------------------
    @cached_property
    def spec(self) -> ProblemSpec:
        m = self.method
        ext_rows = [r for e in self.extensions for r in e.rows()]
        ext_terms = [t for e in self.extensions for t in e.terms()]
        ext_params = [p for e in self.extensions for p in e.params()]
        ext_stage = [p for e in self.extensions for p in e.stage_params()]
        return ProblemSpec(
            structure=m.problem_structure,
            channels=("rx", "ry", "rz") + tuple(m.channels),
            terms=costs.base_terms() + tuple(m.terms()) + tuple(ext_terms),
            rows=rows.base_rows() + tuple(ext_rows),
            params=tuple((str(n), int(k)) for n, k in ext_params),
            key=tuple(e.key for e in self.extensions),
            stage_params=tuple((str(n), int(k)) for n, k in ext_stage),
        )

    @cached_property
    def problem(self) -> BuiltProblem:
        return get_problem(self.spec, self.options.N, self.capacity, self.options)

    @cached_property
    def profile(self):
        """``(t, θ, θ̇, θ̈)`` of the near time-optimal guess flight (see :func:`.guess.limited_profile`)."""
        return limited_profile(self.reference, self.shot, self.options.N, self.options)

    @property
    def time_ref(self) -> float:
        """End time (s) of :attr:`profile`: where time-weighted running costs equal the stage sum."""
        return float(self.profile[0][-1])

    def weights(self) -> dict[str, float]:
        o = self.options
        out = {t.name: t.weight_value(o) for t in self.spec.terms}
        out.update(self.method.weights(o))
        out["running_per_stage"] = 1.0 if o.running_cost == "stage" else 0.0
        out["running_per_s"] = 1.0 / self.time_ref if o.running_cost == "time" else 0.0
        return out

    @cached_property
    def params(self) -> np.ndarray:
        blocks: dict[str, np.ndarray] = {}
        stage_blocks: dict[str, np.ndarray] = {}
        for e in self.extensions:
            blocks.update(e.param_values(self))
            stage_blocks.update(e.stage_param_values(self))
        return self.spec.pack(self.capacity, self.reference, self.weights(), self.normals, blocks, stage_blocks, self.options.N)

    def bound_context(self, margin: float | None = None) -> rows.BoundContext:
        m = self.options.limit_margin if margin is None else margin
        return rows.BoundContext(self.shot.limits, self.options, m, self.length)

    def bounds(self):
        """``(lbx, ubx, lbg, ubg)`` of the NLP: the row table at the options' margin, the first
        keyframe at rest with progress 0, the end at θ = L (at rest when ``end_at_rest``)."""
        prob, o, N = self.problem, self.options, self.options.N
        ctx = self.bound_context()
        lx, hx, lu, hu = prob.table.variable_bounds(ctx)
        LBX, UBX = np.tile(lx, (N + 1, 1)), np.tile(hx, (N + 1, 1))
        rest = model.hover_state(self.shot.keyframes[0].position)
        moving = STATE.indices("rates") + STATE.indices("accelerations") + STATE.indices("jerks")
        fixed0 = STATE.indices("position") + moving
        LBX[0, fixed0] = UBX[0, fixed0] = rest[fixed0]
        if o.fix_initial_orientation:
            kf0 = self.shot.keyframes[0]
            LBX[0, STATE.angles] = UBX[0, STATE.angles] = (kf0.yaw, 0.0, kf0.pitch)
        LBX[0, X.theta] = UBX[0, X.theta] = 0.0
        LBX[0, X.theta_rate] = UBX[0, X.theta_rate] = 0.0
        LBX[N, X.theta] = UBX[N, X.theta] = self.length
        LBX[N, X.theta_rate] = UBX[N, X.theta_rate] = 0.0
        if o.end_at_rest:
            LBX[N, moving] = UBX[N, moving] = rest[moving]
        lbx = prob.join(LBX, np.tile(lu, (N, 1)))
        ubx = prob.join(UBX, np.tile(hu, (N, 1)))
        lbg, ubg = prob.g_bounds(ctx)
        return lbx, ubx, lbg, ubg

    def dense_check(self, traj, samples_per_stage: int | None = None) -> dict:
        """Every dense row of the table on the motion between the stages of ``traj``, against
        the vehicle's own limits (no margin); see :meth:`.rows.RowTable.dense_violations`."""
        from ..framing.sampling import dense_samples

        n = self.options.dense_samples_per_stage if samples_per_stage is None else samples_per_stage
        times, states, theta = dense_samples(traj, n)
        Xd = np.zeros((len(times), X.size))
        Xd[:, X.state] = states
        Xd[:, X.theta] = theta
        Xd[:, X.end_time] = traj.end_time
        prob = self.problem
        inputs = np.zeros((traj.n_stages, NU))
        inputs[:, U.snap] = traj.inputs
        inputs[:, U.progress_acceleration] = traj.progress_input
        # each sample reads the per-stage parameters of the stage it lies in: dense_samples
        # gives n per stage in order, then the end (the terminal stage N)
        stage = np.arange(len(times)) // n
        values = prob.dense_values(Xd, self.params, stage)
        return prob.table.dense_violations(self.bound_context(0.0), times, Xd, inputs, traj.t[:-1], values, prob.dense_layout)

    def require_within_limits(self, traj, remedy: str | None = None, dense: dict | None = None) -> dict:
        """:meth:`dense_check` (or the given result); raises
        :class:`~studykit.errors.PlanningError` naming the shot, method, row, its excess and
        when, when a row is exceeded by more than ``PlannerOptions.dense_tolerance``."""
        o = self.options
        if dense is None:
            dense = self.dense_check(traj)
        if dense["worst_violation"] > o.dense_tolerance:
            row = self.problem.table[dense["worst_quantity"]]
            _, at, peak, bound = dense["rows"][row.name]
            tried = f", also after {remedy}" if remedy else ""
            raise PlanningError(
                f"shot {self.shot.shot_id!r}, method {self.method.name!r}: between stages the {self.problem.table.describe(row.name)} "
                f"({peak:.3g} {row.unit} against {bound:.3g}) exceeds its limit by {dense['worst_violation']:.1%} at t = {at:.1f} s "
                f"(stages of {traj.end_time / traj.n_stages:.2f} s; tolerance PlannerOptions.dense_tolerance = {o.dense_tolerance:g}"
                f"{tried}); raise PlannerOptions.N (now {o.N}) for shorter stages, raise PlannerOptions.limit_margin "
                f"(now {o.limit_margin:g}), or space the keyframes differently"
            )
        return dense
