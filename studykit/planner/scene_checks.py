"""After the solve: the scene-aware plan checked exactly against the scene, and re-solved on
data linearised around it where it falls short.

:func:`ensure_clear` measures the motion between the stages with open3d's exact distances
(:func:`exact_clearance`) and the target's hidden share at the stages with the metric's ray
test (:func:`occluded_stages`). Too close: the corridors are rebuilt around the plan and it
is re-solved (at most ``_MAX_CLEARANCE_RESOLVES`` times), else :func:`require_clear` raises the
``PlanningError`` naming the time, the object and the distance. Occluded where the term asks:
the sight planes are re-linearised with the stage weight ×``_OCCLUSION_BOOST`` on and around
those stages and it is re-solved once, kept only when fewer stages are occluded. The problem
data themselves are :mod:`studykit.planner.scene_terms`.
"""
from __future__ import annotations

import numpy as np

from .. import model
from ..errors import PlanningError
from ..framing import reference
from ..framing.sampling import dense_samples
from ..scene import distance as sd
from ..shot import Trajectory
from .scene_terms import _OCCLUDED_SHARE, SceneExtension, _hidden_fraction, linearised_at

__all__ = ["ensure_clear", "exact_clearance", "require_clear", "occluded_stages"]

# Re-solves after the exact checks, and the occlusion weight factor on occluded stages.
_MAX_CLEARANCE_RESOLVES = 3
_MAX_OCCLUSION_RESOLVES = 1
_OCCLUSION_BOOST = 3.0
# Tolerance (m) of the exact check (open3d works in float32).
_EXACT_TOL_M = 0.02


def occluded_stages(traj: Trajectory, scene, ext: "SceneExtension | None" = None) -> np.ndarray:
    """Indices of the stages of ``traj`` whose target another object hides (more than
    :data:`studykit.metrics.scene.OCCLUDED_THRESHOLD`, as the metric counts it) — with ``ext``
    only where its occlusion term asks at least half (:meth:`SceneExtension.stage_sight`)."""
    knots = traj.stats.get("keyframe_theta")
    tgt = reference.target_spline(traj.shot, knots=knots)(traj.theta)
    hidden = _hidden_fraction(scene, traj.states[:, model.STATE.position], tgt)
    asked = np.ones(len(hidden), bool) if ext is None or knots is None else ext.stage_sight(knots, traj.theta) >= 0.5
    return np.flatnonzero((hidden > _OCCLUDED_SHARE) & asked)


def exact_clearance(traj: Trajectory, scene, samples_per_stage: int = 4) -> dict:
    """The smallest exact clearance of ``traj``'s motion sampled ``samples_per_stage`` times
    per stage: ``{"min_m", "time_s", "point", "object"}``."""
    times, states, _ = dense_samples(traj, samples_per_stage)
    pos = states[:, 0:3]
    d = sd.signed_distance(scene, pos)
    k = int(np.argmin(d))
    near = sd.nearest(scene, pos[k])
    return {"min_m": float(d[k]), "time_s": float(times[k]), "point": pos[k], "object": near.object_names(scene)[0]}


def require_clear(traj: Trajectory, scene, options, method: str, remedy: str | None = None, measured: dict | None = None) -> dict:
    """:func:`exact_clearance` (or the ``measured`` result of it); raises ``PlanningError``
    (time, object, distance) when the plan comes closer than ``options.clearance_m``."""
    ex = exact_clearance(traj, scene, options.dense_samples_per_stage) if measured is None else measured
    if ex["min_m"] < options.clearance_m - _EXACT_TOL_M:
        tried = f" (also after {remedy})" if remedy else ""
        raise PlanningError(
            f"shot {traj.shot.shot_id!r}, method {method!r}: the plan passes {ex['min_m']:.2f} m from scene object "
            f"{ex['object']!r} at t = {ex['time_s']:.1f} s, position {np.round(ex['point'], 1).tolist()}, closer than "
            f"PlannerOptions.clearance_m = {options.clearance_m:g} m{tried}; raise PlannerOptions.N, "
            f"move a keyframe away from it, or lower PlannerOptions.clearance_m"
        )
    return ex


def _scene_extension(inst) -> "SceneExtension | None":
    return next((e for e in inst.extensions if isinstance(e, SceneExtension)), None)


def ensure_clear(inst, traj: Trajectory, scene, resolve) -> Trajectory:
    """Check ``traj`` (planned from ``inst``) exactly against ``scene`` — clearance on the
    motion between the stages (open3d), occlusion at the stages (ray casts as the metric) —
    and where it falls short re-linearise the scene's data around it (corridors, tangent
    planes; the occlusion weight ×3 on the occluded stages and their neighbours) and re-solve
    from it through ``resolve(instance, seed) -> Trajectory`` (a normal solve from the plan, not a
    re-plan: see ``core._solve``), at most
    ``_MAX_CLEARANCE_RESOLVES`` times for clearance and ``_MAX_OCCLUSION_RESOLVES`` for
    occlusion; then :func:`require_clear`. Solve times and iterations add up over the
    re-solves. Adds ``scene_min_clearance_m``, ``scene_min_clearance_time_s``,
    ``scene_nearest_object``, ``scene_via_points`` (per segment), ``scene_remedy``,
    ``scene_resolves``, ``scene_occluded_stages`` and ``scene_name`` / ``scene_clearance_m``
    (what the flight pre-flight check holds the plan to) to the stats."""
    o = inst.options
    ext = _scene_extension(inst)
    remedy, remedies = None, []
    n_clear = n_occ = 0
    ex = exact_clearance(traj, scene, o.dense_samples_per_stage)
    occluded = occluded_stages(traj, scene, ext) if ext is not None and ext.occlusion else np.array([], int)
    while ext is not None:
        short = ex["min_m"] < o.clearance_m - _EXACT_TOL_M
        if short and n_clear >= _MAX_CLEARANCE_RESOLVES:
            break
        if not short and (len(occluded) == 0 or n_occ >= _MAX_OCCLUSION_RESOLVES):
            break
        boost = ext.boost
        why = f"the exact check found {ex['min_m']:.2f} m to {ex['object']!r} at t = {ex['time_s']:.1f} s" if short else \
            f"the target was occluded at {len(occluded)} of {traj.n_stages + 1} stages"
        if len(occluded):
            boost = np.ones(o.N + 1) if boost is None else np.asarray(boost, float).copy()
            near = np.unique(np.clip(occluded[:, None] + np.arange(-2, 3)[None, :], 0, o.N))
            boost[near] *= _OCCLUSION_BOOST
        retry_inst = linearised_at(inst, traj, boost)
        try:
            retry = resolve(retry_inst, traj)
        except PlanningError as exc:
            remedies.append(f"a re-solve after {why} failed ({exc})")
            break
        both = dict(retry.stats)
        for key in ("solve_time_s", "solve_cpu_s", "iterations", "setup_time_s", "build_time_s"):
            if key in traj.stats and key in retry.stats and traj.stats[key] is not None and retry.stats[key] is not None:
                both[key] = traj.stats[key] + retry.stats[key]
        n_clear, n_occ = n_clear + short, n_occ + (not short)
        ex2 = exact_clearance(retry, scene, o.dense_samples_per_stage)
        occ2 = occluded_stages(retry, scene, ext) if ext.occlusion else np.array([], int)
        if not short and (ex2["min_m"] < o.clearance_m - _EXACT_TOL_M or len(occ2) >= len(occluded)):
            # an occlusion re-solve that is no better (or not clear): keep the plan, pay the time
            traj = traj.replace(stats={**traj.stats, **{k: both[k] for k in ("solve_time_s", "solve_cpu_s", "iterations") if k in both}})
            remedies.append(f"a re-solve after {why} was no better ({len(occ2)} occluded stages) and was dropped")
            continue
        remedies.append(f"re-linearised around the plan and re-solved after {why}")
        traj, inst, ext = retry.replace(stats=both), retry_inst, _scene_extension(retry_inst)
        ex, occluded = ex2, occ2
    remedy = "; ".join(remedies) or None
    ex = require_clear(traj, scene, o, inst.method.name, remedy, ex)
    stats = dict(traj.stats)
    stats.update(
        scene_name=scene.name,
        scene_clearance_m=o.clearance_m,
        scene_min_clearance_m=ex["min_m"],
        scene_min_clearance_time_s=ex["time_s"],
        scene_nearest_object=ex["object"],
        scene_via_points={int(j): int(len(v)) for j, v in (inst.via or {}).items()},
        scene_remedy=remedy,
        scene_resolves=n_clear + n_occ,
        scene_occluded_stages=int(len(occluded)),
    )
    return traj.replace(stats=stats)
