"""Planner options: one frozen, validated dataclass."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from ..errors import PlannerArgumentError
from ..framing import composition

__all__ = ["PlannerOptions", "SOLVERS", "STRUCTURAL_FIELDS"]

SOLVERS = ("ipopt", "fatrop")

#: Fields that change the built CasADi problem (and so the solver cache key). All others are
#: numbers passed as parameters or bounds at solve time: changing them never rebuilds.
STRUCTURAL_FIELDS = (
    "N", "solver", "max_iter", "tol", "constr_viol_tol", "mu_init", "mu_strategy", "ipopt_linear_solver", "midpoint_limits",
    "warm_mu_init", "warm_tol", "warm_objective_change",
)


@dataclasses.dataclass(frozen=True)
class PlannerOptions:
    """How :func:`studykit.planner.plan` sets up and solves the problem.

    Weights default to the paper's Table 2 (``w_f = w_v = w_p = 1``, ``w_j = w_T = 0.1``);
    each multiplies a *normalised* term (see ``docs/design.md``, section "planner"):
    position error in m², jerk in (m/s³)² and (rad/s³)², end time in s, framing error divided
    by ``framing_scale_rad²``, visibility by ``visibility_scale²``, angle tracking (ANG) by
    ``angle_scale_rad²``.
    """

    N: int = 100
    rule: str = "thirds"
    solver: str = "ipopt"
    fallback_to_ipopt: bool = True
    max_iter: int = 300
    tol: float = 1e-6
    constr_viol_tol: float = 1e-8
    mu_init: float = 0.1
    mu_strategy: str = "adaptive"  # IPOPT's barrier update: "adaptive" or "monotone"
    ipopt_linear_solver: str = "mumps"
    # warm starts (IPOPT): barrier parameter to start from and the overall tolerance to stop
    # at (constraint violation stays at constr_viol_tol); see problem.BuiltProblem.solve. A
    # warm solve also stops once the objective changes by less than warm_objective_change
    # (relative) in an iteration with the constraints within 10 × constr_viol_tol (on 16
    # benchmark re-plans: 8 instead of 10 iterations, the same objective gap to a cold solve).
    # warm_mu_init 1e-6 (was 1e-5, with the yaw split held, problem.BuiltProblem.warm_bounds):
    # objective gaps to a cold solve 10x smaller (benchmark set at most 3.7e-6 -> 1.7e-6, 59
    # -> 60 of the example study's 60 within 1e-5) at the same median time
    warm_mu_init: float = 1e-6
    warm_tol: float = 1e-4
    warm_objective_change: float = 1e-5

    # cost weights (Table 2) and the progress-input weight of Eq. 16
    w_framing: float = 1.0
    w_visibility: float = 1.0
    w_contour: float = 1.0
    w_lag: float = 1.0
    w_jerk: float = 0.1
    w_angular_jerk: float = 0.1
    w_end_time: float = 0.1
    w_progress: float = 0.01
    w_angle: float = 1.0  # ANG: keyframe yaw/pitch tracking
    w_lookat: float = 1.0  # LOOK-AT: forward axis towards the look-at point

    framing_scale_rad: float = 0.02
    visibility_scale: float = 0.004
    angle_scale_rad: float = 0.02
    safe_frame_margin: float = 0.05

    # progress dynamics (Eq. 15): θ̈ = v, |v| <= max_progress_acceleration, 0 <= θ̇ <= progress_rate_max
    max_progress_acceleration: float = 10.0  # m/s²
    progress_rate_max: float | None = None  # m/s; None: 1.5 × the shot's max_speed

    # horizon: end time bounds (s) and the initial guess's cruise speed
    min_end_time: float = 1.0
    max_end_time: float = 600.0
    cruise_speed: float = 8.0  # m/s, for the initial guess T0 = path length / cruise speed
    max_angle_change: float = math.pi  # Eq. 13: |Δ camera yaw|, |Δ pitch| per stage (rad)

    end_at_rest: bool = True
    fix_initial_orientation: bool = False
    lookat_default_distance: float = 50.0  # m along a centre ray that hits nothing
    ours_init: str = "guess"  # "guess" (hover along the spline) or "ang" (solve ANG first)
    max_violation: float = 1e-6  # scaled bound/dynamics violation a returned trajectory may have
    # the stage-wise speed, acceleration and rate limits are tightened by this fraction, so
    # that the model's motion *between* stages (sampled densely by the metrics) stays within
    # the vehicle's limits too
    limit_margin: float = 0.01
    # position, framing and visibility costs: "time" integrates them over the flight's time
    # (scaled so that at the cold guess's T_ref they equal the stage sum); "stage" sums them
    # per stage as Eq. 12 literally does, which lets the optimiser wait at a cheap spot and
    # cross an expensive stretch in a few long stages (see docs/design.md, "Planner")
    running_cost: str = "time"
    # where a keyframe's target cannot fit the safe frame from the keyframe at all, the
    # visibility term asks for the largest similar cylinder that fits there (and plan warns)
    fit_unframeable_targets: bool = True
    # after the solve the motion between stages is sampled this densely; a limit exceeded by
    # more than dense_tolerance (relative) is re-solved once with the limits also imposed at
    # each stage's midpoint (midpoint_limits) and tightened by the excess, else raises
    midpoint_limits: bool = False
    dense_samples_per_stage: int = 4
    dense_tolerance: float = 0.02

    # scene-aware planning, plan(..., scene=...) (see studykit.planner.scene_terms): the camera
    # keeps clearance_m from every triangle (checked exactly between the stages); the methods
    # in occlusion_methods also pay w_occlusion for geometry within occlusion_distance_m of
    # the line of sight; the scene's distance grid has scene_resolution_m spacing; keyframes
    # closer than the clearance raise a ShotError unless push_out_keyframes moves them (warns)
    clearance_m: float = 4.0
    occlusion_methods: tuple = ("ours",)
    w_occlusion: float = 1.0
    occlusion_distance_m: float = 2.0
    scene_resolution_m: float = 2.0
    push_out_keyframes: bool = False

    def __post_init__(self) -> None:
        def fail(name: str, expected: str) -> None:
            raise PlannerArgumentError(f"PlannerOptions.{name} must be {expected}, got {getattr(self, name)!r}")

        if not isinstance(self.N, int) or isinstance(self.N, bool) or self.N < 5:
            fail("N", "an integer >= 5")
        if self.rule not in composition.rule_names():
            fail("rule", f"one of {composition.rule_names()}")
        if self.solver not in SOLVERS:
            fail("solver", f"one of {SOLVERS}")
        if self.mu_strategy not in ("adaptive", "monotone"):
            fail("mu_strategy", "'adaptive' or 'monotone'")
        if self.running_cost not in ("time", "stage"):
            fail("running_cost", "'time' or 'stage'")
        if not isinstance(self.dense_samples_per_stage, int) or isinstance(self.dense_samples_per_stage, bool) or self.dense_samples_per_stage < 1:
            fail("dense_samples_per_stage", "an integer >= 1")
        if self.dense_tolerance < 0:
            fail("dense_tolerance", ">= 0")
        if self.ours_init not in ("guess", "ang"):
            fail("ours_init", "'guess' or 'ang'")
        if not isinstance(self.max_iter, int) or self.max_iter < 1:
            fail("max_iter", "an integer >= 1")
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.type in ("float", "float | None") and v is not None:
                if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                    fail(f.name, "a finite number")
        positive = [
            "tol", "constr_viol_tol", "mu_init", "warm_mu_init", "warm_tol", "warm_objective_change", "framing_scale_rad", "visibility_scale", "angle_scale_rad",
            "max_progress_acceleration", "min_end_time", "cruise_speed", "max_angle_change", "lookat_default_distance",
            "max_violation",
        ]
        for name in positive:
            if getattr(self, name) <= 0:
                fail(name, "> 0")
        if self.clearance_m < 0:
            fail("clearance_m", ">= 0 m")
        if self.scene_resolution_m <= 0 or self.occlusion_distance_m <= 0:
            fail("scene_resolution_m" if self.scene_resolution_m <= 0 else "occlusion_distance_m", "> 0 m")
        if not isinstance(self.occlusion_methods, tuple) or not all(isinstance(m, str) for m in self.occlusion_methods):
            fail("occlusion_methods", "a tuple of method names")
        weights = [f.name for f in dataclasses.fields(self) if f.name.startswith("w_")]
        for name in weights:
            if getattr(self, name) < 0:
                fail(name, ">= 0")
        if self.w_end_time <= 0:
            fail("w_end_time", "> 0 (without it the end time is unbounded below the limits)")
        if not 0.0 <= self.limit_margin < 0.5:
            fail("limit_margin", "in [0, 0.5)")
        if not 0.0 <= self.safe_frame_margin < 0.5:
            fail("safe_frame_margin", "in [0, 0.5) screen units")
        if self.progress_rate_max is not None and self.progress_rate_max <= 0:
            fail("progress_rate_max", "> 0 or None")
        if not self.max_end_time > self.min_end_time:
            fail("max_end_time", f"> min_end_time = {self.min_end_time}")

    def replace(self, **changes: Any) -> "PlannerOptions":
        return dataclasses.replace(self, **changes)

    def structure_key(self) -> tuple:
        return tuple(getattr(self, name) for name in STRUCTURAL_FIELDS)
