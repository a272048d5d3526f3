"""``plan``: one shot, one method -> a Trajectory (or a PlanningError that says why not).

Around the solve: the keyframes whose target cannot be framed whole are found first (a
:class:`~studykit.errors.StudykitWarning`, and the visibility term asks there only for what
fits); after it, the motion between the stages is checked against the limits (re-solved
once with tighter limits, else a PlanningError) and the target's visibility recorded.
"""

from __future__ import annotations

import math
import time
import warnings

import numpy as np

from ..errors import PlannerArgumentError, PlanningError, StudykitWarning
from ..framing import reference
from ..shot import Shot, Trajectory
from . import checks, registry, scene_checks, scene_terms
from .guess import cold_guess, guess_from_trajectory
from .instance import ProblemInstance
from .layout import U, X
from .options import PlannerOptions
from .problem import build_count

__all__ = ["plan", "unframeable_keyframes", "solver_stats"]

# A target that does not fit is shrunk a little below the largest size that fits, so that the
# framing term keeps some room to place it.
_FIT_SLACK = 0.95


def _violation(w, lbx, ubx, g, lbg, ubg) -> float:
    """Worst bound or constraint violation, each scaled by max(1, |bound|)."""
    def worst(x, lo, hi):
        with np.errstate(invalid="ignore"):
            v_lo = np.where(np.isfinite(lo), (lo - x) / np.maximum(1.0, np.abs(lo)), 0.0)
            v_hi = np.where(np.isfinite(hi), (x - hi) / np.maximum(1.0, np.abs(hi)), 0.0)
        return float(max(0.0, np.max(v_lo), np.max(v_hi)))

    return max(worst(w, lbx, ubx), worst(g, lbg, ubg))


def plan(
    shot: Shot,
    method: str = "ours",
    options: PlannerOptions | None = None,
    *,
    ray_cast=None,
    warm_start: Trajectory | None = None,
    scene=None,
) -> Trajectory:
    """Plan ``shot`` with ``method`` (one of :func:`studykit.planner.methods`: ``ours``,
    ``ours-cf``, ``ang``, ``lookat`` and any registered since).

    ``ray_cast(origins (K, 3), directions (K, 3)) -> points (K, 3)`` (NaN rows for misses)
    gives LOOK-AT its look-at points; without it, a ``scene``
    (:class:`studykit.scene.Scene`) gives them by its ``center_ray_cast``. ``warm_start`` is a
    previous trajectory (of any method) to start from. Returns a
    :class:`~studykit.shot.Trajectory` with ``method``, ``shot`` and solver ``stats``; raises
    :class:`~studykit.errors.PlannerArgumentError` (a ``ValueError``) for bad arguments and
    :class:`~studykit.errors.PlanningError` naming the shot, method and solver status when no
    feasible trajectory was found.
    """
    if not isinstance(shot, Shot):
        raise PlannerArgumentError(f"plan: shot must be a studykit Shot, got {type(shot).__name__}")
    chosen = registry.get(method)
    options = options if options is not None else PlannerOptions()
    if not isinstance(options, PlannerOptions):
        raise PlannerArgumentError(f"plan: options must be PlannerOptions or None, got {type(options).__name__}")
    if warm_start is not None and not isinstance(warm_start, Trajectory):
        raise PlannerArgumentError(f"plan: warm_start must be a Trajectory or None, got {type(warm_start).__name__}")
    if ray_cast is not None and not callable(ray_cast):
        raise PlannerArgumentError(f"plan: ray_cast must be a callable (origins, directions) -> points or None, got {type(ray_cast).__name__}")
    if scene is not None and ray_cast is None:
        caster = getattr(scene, "center_ray_cast", None)
        if not callable(caster):
            raise PlannerArgumentError(f"plan: scene must be a studykit.scene.Scene or None, got {type(scene).__name__}")
        ray_cast = caster
    extensions, via = (), None
    if scene is not None:
        shot, extensions, via = scene_terms.prepare(shot, chosen, options, scene)

    unframeable, scales = _unframeable_scales(shot, options) if chosen.fits_targets else ([], None)
    inst = ProblemInstance(shot, chosen, options, ray_cast=ray_cast, target_scales=scales, extensions=extensions, via=via)
    if chosen.name == "ours" and options.ours_init == "ang" and warm_start is None:
        t0 = time.perf_counter()
        ang = plan(shot, "ang", options, ray_cast=ray_cast, scene=scene)
        ang_time = time.perf_counter() - t0
        if scene is not None:  # the scene's corridors and sight planes around the plan that seeds the solve
            inst = scene_terms.linearised_at(inst, ang)
        traj = _plan_checked(inst, ang, unframeable)
        if scene is not None:
            traj = scene_checks.ensure_clear(inst, traj, scene, lambda i, w: _plan_checked(i, w, unframeable, replan=False))
        stats = dict(traj.stats)
        stats["init_solve_time_s"] = ang_time
        stats["solve_time_s"] = stats["solve_time_s"] + ang_time
        stats["solve_cpu_s"] = stats["solve_cpu_s"] + ang.stats["solve_cpu_s"]
        return traj.replace(stats=stats)
    traj = _plan_checked(inst, warm_start, unframeable)
    if scene is not None:
        traj = scene_checks.ensure_clear(inst, traj, scene, lambda i, w: _plan_checked(i, w, unframeable, replan=False))
    return traj


def unframeable_keyframes(shot: Shot, options: PlannerOptions | None = None) -> list[checks.KeyframeFit]:
    """The keyframes whose target does not fit the safe frame of ``options`` from the
    keyframe's position at any camera orientation (see :mod:`studykit.planner.checks`)."""
    options = options if options is not None else PlannerOptions()
    return [f for f in checks.keyframe_fits(shot, options.safe_frame_margin) if not f.fits]


def _unframeable_scales(shot: Shot, options: PlannerOptions) -> tuple[list[int], np.ndarray | None]:
    """Warn about every keyframe whose target cannot be framed whole; return their indices
    and the target size factors (K,) for the visibility term (None when every target fits or
    fitting is off)."""
    if not shot.has_targets:
        return [], None  # the reference raises the named ShotError
    bad = unframeable_keyframes(shot, options)
    if not bad:
        return [], None
    for f in bad:
        kf = shot.keyframes[f.index]
        name = f.target_name if f.target_name is not None else f"at {np.round(kf.target.center, 1).tolist()}"
        dist = float(np.linalg.norm(kf.position - kf.target.center))
        move = (
            f"move it about {f.back_off_m:.1f} m further from the target (to {dist + f.back_off_m:.1f} m, along the "
            f"line from the target centre through the keyframe)"
            if math.isfinite(f.back_off_m)
            else "no distance along the line from the target centre fits it within the gimbal's pitch range"
        )
        soft = (
            f"the visibility term asks there for the largest part that fits ({_FIT_SLACK * f.scale:.0%} of its size)"
            if options.fit_unframeable_targets
            else "PlannerOptions.fit_unframeable_targets is off, so the planner will bend the path to reduce a penalty it cannot remove"
        )
        warnings.warn(
            f"shot {shot.shot_id!r}: keyframe {f.index}: target {name!r} ({kf.target.height:.1f} m tall, radius "
            f"{kf.target.radius:.1f} m, {dist:.1f} m away) cannot be framed whole — at most {f.scale:.0%} of it "
            f"fits the field of view with the {options.safe_frame_margin:g} safe-frame margin; {move}. Until then "
            f"{soft}.",
            StudykitWarning,
            stacklevel=3,
        )
    indices = [f.index for f in bad]
    if not options.fit_unframeable_targets:
        return indices, None
    scales = np.ones(len(shot.keyframes))
    for f in bad:
        scales[f.index] = _FIT_SLACK * f.scale
    return indices, scales


def _plan_checked(inst: ProblemInstance, warm_start, unframeable, replan: bool | None = None) -> Trajectory:
    """Solve, then check the motion between the stages against the row table: if a row is
    exceeded there, re-solve once with the limits also between the stages (the ``hull`` rows
    at each stage's control points, the ``midpoint`` rows at its midpoint), else raise. Records the dense numbers and the target's visibility in
    ``stats``. ``replan`` as in :func:`_solve`; the re-solve is never one (see there)."""
    shot, options = inst.shot, inst.options
    traj = _plan_once(inst, warm_start, replan)
    dense = inst.dense_check(traj)
    remedy = None
    if dense["worst_violation"] > options.dense_tolerance:
        # the limits hold at the stages but the motion bulges past them in between (long
        # stages): re-solve from this solution with every convex limit also imposed at the
        # Bézier control points of each stage's motion, which keeps it everywhere in between
        first = dense
        mid = inst.with_options(options.replace(midpoint_limits=True))
        wall0, cpu0 = time.perf_counter(), time.process_time()
        try:
            retry = _plan_once(mid, traj, replan=False)
        except PlanningError:
            # a normal start is faster as a rule (17-33 iterations where the re-plan solver took
            # 50-115), but on a few shots it does not settle (SIM-P05-S2: the iteration limit) where
            # the re-plan solver, which keeps the point where it is, does
            lost = (time.perf_counter() - wall0, time.process_time() - cpu0)
            try:
                retry = _plan_once(mid, traj)
            except PlanningError as exc:
                retry, remedy = None, f"re-solving with the limits between stages failed ({exc})"
            else:
                retry = retry.replace(stats={**retry.stats, "solve_time_s": retry.stats["solve_time_s"] + lost[0],
                                             "solve_cpu_s": retry.stats["solve_cpu_s"] + lost[1]})
        if retry is not None:
            dense = inst.dense_check(retry)
            both = dict(retry.stats)
            for key in ("solve_time_s", "solve_cpu_s", "iterations", "setup_time_s"):
                both[key] = traj.stats[key] + retry.stats[key]
            traj = retry.replace(stats=both)
            remedy = (
                f"re-solved with the limits also between stages (Bézier control points) after the "
                f"{first['worst_quantity']} limit was exceeded by {first['worst_violation']:.1%} between stages"
            )
    dense = inst.require_within_limits(traj, remedy, dense)
    stats = dict(traj.stats)
    stats.update(
        dense_violation=dense["worst_violation"],
        dense_worst_quantity=dense["worst_quantity"],
        dense_worst_time_s=dense["worst_time_s"],
        dense_remedy=remedy,
        unframeable_keyframes=[int(i) for i in unframeable],
        fitted_target_scales=None if inst.target_scales is None else [float(x) for x in inst.target_scales],
    )
    if shot.has_targets:
        knots = inst.keyframe_theta
        seen = checks.dense_visibility(traj, reference.target_spline(shot, knots=knots), options.dense_samples_per_stage)
        stats.update(dense_visible_share=seen["share"], stage_visible_share=seen["stage_share"])
        if inst.method.fits_targets:
            planned = seen if inst.target_scales is None else checks.dense_visibility(
                traj, reference.target_spline(shot, inst.target_scales, knots=knots), options.dense_samples_per_stage
            )
            stats["planned_visible_share"] = planned["share"]
            if planned["share"] < 1.0:
                where = "between stages" if planned["stage_share"] == 1.0 else "at stages too"
                warnings.warn(
                    f"shot {shot.shot_id!r}, method {inst.method.name!r}: the target leaves the image {where}, first at "
                    f"t = {planned['first_crop_time_s']:.2f} s ({1 - planned['share']:.1%} of "
                    f"{options.dense_samples_per_stage} samples per stage cropped); raise PlannerOptions.N (now "
                    f"{options.N}) or PlannerOptions.safe_frame_margin (now {options.safe_frame_margin:g})",
                    StudykitWarning,
                    stacklevel=3,
                )
    return traj.replace(stats=stats)


def _plan_once(inst: ProblemInstance, warm_start: Trajectory | None, replan: bool | None = None) -> Trajectory:
    options = inst.options
    try:
        traj = _solve(inst, warm_start, replan)
    except PlanningError as exc:
        if options.solver == "fatrop" and options.fallback_to_ipopt:
            first = str(exc)
            traj = _solve(inst.with_options(options.replace(solver="ipopt")), warm_start, replan)
            stats = dict(traj.stats)
            stats["fallback_from"] = first
            return traj.replace(stats=stats)
        raise
    return traj


def solver_stats(stats: dict) -> tuple[str, int | None, bool]:
    """``(status, iterations, success)`` from CasADi's solver stats: the ``return_status``
    ("unknown" when absent), ``iter_count`` (None when absent; 0 stays 0) and ``success``."""
    status = str(stats.get("return_status", "unknown"))
    count = stats.get("iter_count")
    iterations = None if count is None else int(count)
    return status, iterations, bool(stats.get("success", False))


def _solve(inst: ProblemInstance, warm_start, replan: bool | None = None) -> Trajectory:
    """One solve of ``inst`` from ``warm_start`` (or the cold guess). A previous solution of the
    same method keeps its camera angles and by default (``replan=None``) is solved as a re-plan
    (see BuiltProblem.solve: a warm IPOPT that starts from a tiny barrier parameter and keeps
    the point where it is) — right when only the shot moved a little. A re-solve of the same
    shot on changed constraints (the limits also between stages, re-linearised scene data)
    passes ``replan=False``: its start violates the new rows, and the warm IPOPT took up to ten
    times the iterations of a normal solve from the same point to restore them."""
    t_build = time.perf_counter()
    shot, method, options = inst.shot, inst.method.name, inst.options
    solver, N = options.solver, options.N
    builds_before = build_count()
    prob = inst.problem
    built_now = build_count() > builds_before
    p = inst.params
    lbx, ubx, lbg, ubg = inst.bounds()

    # a previous solution of the same method is close: solve it as a re-plan (see
    # BuiltProblem.solve); another method's trajectory only seeds the path
    same = warm_start is not None and warm_start.method == method
    replan = same if replan is None else bool(replan and same)
    if warm_start is not None:
        X0, U0 = guess_from_trajectory(warm_start, inst, keep_orientation=same)
    else:
        X0, U0 = cold_guess(inst, yaw0=shot.keyframes[0].yaw)
    x0 = np.clip(prob.join(X0, U0), lbx, ubx)
    build_time = time.perf_counter() - t_build

    res, st, wall = prob.solve(x0, p, lbx, ubx, lbg, ubg, warm=replan)
    status, iterations, success = solver_stats(st)
    its = "an unknown number of" if iterations is None else str(iterations)
    if not res:
        raise PlanningError(f"shot {shot.shot_id!r}, method {method!r}: {solver} failed: {status}")
    w = res["x"]
    if not np.all(np.isfinite(w)):
        raise PlanningError(f"shot {shot.shot_id!r}, method {method!r}: {solver} returned NaN (status {status})")
    violation = _violation(w, lbx, ubx, res["g"], lbg, ubg)
    if not success or violation > options.max_violation:
        hint = _failure_hint(status, iterations, options, violation)
        raise PlanningError(
            f"shot {shot.shot_id!r}, method {method!r}: {solver} did not find a feasible trajectory "
            f"(status {status!r}, {its} iterations, worst scaled violation {violation:.2e}); {hint}"
        )
    xs, us = prob.split(w)
    T = float(xs[0, X.end_time])
    stats = {
        "solver": solver,
        "status": status,
        "success": True,
        "iterations": iterations,
        "solve_time_s": wall,
        "solve_cpu_s": float(st.get("cpu_time_s", float("nan"))),
        "build_time_s": prob.build_time_s if built_now else 0.0,
        "setup_time_s": build_time,
        "objective": float(res["f"][0]),
        "max_violation": violation,
        "end_time_s": T,
        "composition_rule": options.rule,
        "N": N,
        "warm_started": warm_start is not None,
        "replan_solver": replan,
        "running_cost": options.running_cost,
        "time_ref_s": inst.time_ref,
        "keyframe_theta": [float(v) for v in inst.keyframe_theta],
        **{f"cost_{k}": v for k, v in prob.stage_terms(xs, us, p).items()},
    }
    return Trajectory(
        t=np.linspace(0.0, T, N + 1),
        states=xs[:, X.state],
        inputs=us[:, U.snap],
        theta=xs[:, X.theta],
        theta_rate=xs[:, X.theta_rate],
        progress_input=us[:, U.progress_acceleration],
        method=method,
        shot=shot,
        stats=stats,
    )


def _failure_hint(status: str, iterations: int | None, options: PlannerOptions, violation: float) -> str:
    s = status.lower()
    if "infeasible" in s or "restoration" in s:
        return (
            "the keyframes cannot be connected within the vehicle limits — space them further apart, "
            "raise Shot.limits, or check that no keyframe lies below limits.min_altitude"
        )
    if "maximum" in s or "max_iter" in s or (iterations is not None and iterations >= options.max_iter):
        return f"the iteration limit was reached — raise PlannerOptions.max_iter (now {options.max_iter})"
    if violation > options.max_violation:
        return "the solver stopped on an infeasible point — try PlannerOptions(solver='ipopt')"
    return "see the solver status"

