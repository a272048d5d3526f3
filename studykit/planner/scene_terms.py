r"""The scene in the problem: clearance rows, an occlusion cost and a collision-free reference.

With ``plan(shot, method, options, scene=...)``:

* **clearance** (every method) — one path row ``clearance``::

      d(r_k) ≥ c + pad      in the NLP (pad: the grid's interpolation error, see below)
      d(r(t)) ≥ c           on the dense samples between the stages (the table's check)

  with ``d`` the scene's signed distance grid around the shot's corridor
  (:func:`studykit.scene.distance.distance_grid`, a cubic B-spline with exact derivatives) and
  ``c = PlannerOptions.clearance_m``. After the solve :func:`exact_clearance` measures the
  motion between the stages again with open3d's exact distances; when it falls short the plan
  is re-solved once with the pad raised by the shortfall, else a ``PlanningError`` names the
  time, the object and the distance.
* **occlusion** (the methods in ``PlannerOptions.occlusion_methods``, ``ours`` by default) —
  Bonatti et al. (JFR 2020): geometry near the line of sight from the camera to the target
  costs, at ``n`` samples of the segment that stop short of the target's own cylinder
  (:func:`studykit.scene.distance.sight_points`)::

      c_occ = 1/n Σ_i max(0, δ − d(s_i))² / δ²,    weight w_occlusion / σ_occ²,  σ_occ = 0.05

  (δ = ``occlusion_distance_m``; with σ_occ = 0.05 a sample 1 m inside the δ band of 2 m
  costs as much per stage as 10 m of path deviation). The term is left out of shots whose
  reference path always sees the target (no point of it with more than 20 % of the target's
  samples hidden, lines of sight ≥ 3 m from the scene): there it could only cost solve time.
* **reference** — via-points from :func:`studykit.framing.route.collision_free_via` where the
  chord-length spline would pass closer than the clearance; the keyframes stay knots.

The grid is baked into the built problem (CasADi 3.8 cannot take a grid's values as a cheap
parameter, see :mod:`studykit.scene.distance`), so the extension's cache key holds its digest:
plans of one shot share a build, another shot builds again (reported as ``build_time_s``).
"""

from __future__ import annotations

import numpy as np

from ..errors import PlanningError
from ..framing import reference
from ..framing.route import check_keyframes, collision_free_via, push_out
from ..framing.sampling import dense_samples
from ..scene import distance as sd
from ..shot import Shot, Trajectory
from .costs import CostTerm
from .instance import Extension
from .rows import PathRow

__all__ = ["SceneExtension", "prepare", "exact_clearance", "require_clear", "with_pad", "corridor_grid", "OCCLUSION_SCALE"]

#: Normalisation of the occlusion penalty (see the module docstring).
OCCLUSION_SCALE = 0.05
# Margin (m) of the grid around the corridor and the targets: the optimiser's detours and
# the route search stay inside it.
_GRID_MARGIN_M = 20.0
# The grid spline's interpolation error near the clearance distance was ≤ 0.4 m at 2 m
# spacing on the example scenes (p95 0.1 m): the NLP asks for this much more per m of spacing.
_PAD_PER_SPACING = 0.25
_SIGHT_SAMPLES = 4
# The occlusion term is left out when the reference path sees the target with no more than
# this share hidden anywhere and its lines of sight stay this far (m) from the scene.
_OCCLUDED_SHARE = 0.2
_SIGHT_FREE_MARGIN_M = 3.0
# Tolerance (m) of the exact check (open3d works in float32).
_EXACT_TOL_M = 0.02


class SceneExtension(Extension):
    """Rows and terms of one scene grid: ``clearance_m`` row (with ``pad_m`` in the NLP) and,
    when ``occlusion``, the occlusion term on ``n_sight`` line-of-sight samples."""

    def __init__(self, grid: "sd.DistanceGrid", clearance_m: float, pad_m: float, occlusion: bool, delta_m: float, n_sight: int = _SIGHT_SAMPLES):
        self.grid = grid
        self.clearance_m = float(clearance_m)
        self.pad_m = float(pad_m)
        self.occlusion = bool(occlusion)
        self.delta_m = float(delta_m)
        self.n_sight = int(n_sight)
        self.key = ("scene", grid.digest, round(self.clearance_m, 6), round(self.pad_m, 6), self.occlusion, round(self.delta_m, 6), self.n_sight)

    def rows(self):
        fn = self.grid.casadi()
        c, pad = self.clearance_m, self.pad_m

        def lower(ctx):
            # the NLP (margin > 0) keeps the pad; the check between stages (margin 0) does not
            return c + (pad if ctx.margin > 0 else 0.0)

        return (
            # midpoint: a re-solve after a violation between the stages asks it at the stage
            # midpoints too (not hull: the distance is not convex, control points prove nothing)
            PathRow("clearance", lambda st: fn(st.position), lower=lower, unit="m", quantity="clearance to the scene",
                    midpoint=True, scale=lambda ctx: max(c, 1.0)),
        )

    def terms(self):
        if not self.occlusion:
            return ()
        fn, n, delta = self.grid.casadi(), self.n_sight, self.delta_m

        def occlusion(st):
            import casadi as ca

            target = st.ref("px", "py", "pz")
            radius = st.ref("radius") if st.has_ref("radius") else 0.0
            seg = target - st.position
            horiz = ca.sqrt(seg[0] ** 2 + seg[2] ** 2 + 1e-6)
            reach = ca.fmin(ca.fmax(1.0 - (radius + delta) / horiz, 0.0), 1.0)
            total = 0
            for i in range(n):
                d = fn(st.position + reach * ((i + 0.5) / n) * seg)
                total = total + ca.fmax(0.0, delta - d) ** 2
            return total / (n * delta**2)

        return (CostTerm("occlusion", occlusion, weight=lambda o: o.w_occlusion / OCCLUSION_SCALE**2, running=True),)


def corridor_grid(shot: Shot, scene, options, via=None) -> "sd.DistanceGrid":
    """The distance grid over the shot's reference corridor (with ``via``) and its targets,
    grown by a margin, at ``options.scene_resolution_m``."""
    r = reference.route(shot, via)
    spline = reference.path_spline(shot, r)
    pts = [spline(np.linspace(0.0, r.length, 200))]
    pts += [np.stack([kf.target.center for kf in shot.keyframes if kf.target is not None])] if shot.has_targets else []
    lo, hi = sd.grid_region(np.concatenate(pts), _GRID_MARGIN_M + options.clearance_m)
    ground = np.nanmin(np.asarray(scene.ground_height(np.array([lo[0], hi[0]]), np.array([lo[2], hi[2]])), float))
    if np.isfinite(ground):
        lo[1] = max(lo[1], ground - 2.0 * options.scene_resolution_m)  # nothing to fly around below the ground
    return sd.distance_grid(scene, lo, hi, options.scene_resolution_m)


def prepare(shot: Shot, method, options, scene) -> tuple[Shot, tuple, dict]:
    """``(shot, extensions, via)`` for planning ``shot`` with ``method`` in ``scene``: keyframes
    checked (``ShotError``) or pushed out (warning), the via-points of a collision-free
    reference and the scene extension on the grid around it."""
    if options.push_out_keyframes:
        shot = push_out(shot, scene, options.clearance_m)
    else:
        check_keyframes(shot, scene, options.clearance_m)
    grid = corridor_grid(shot, scene, options)
    pad = _PAD_PER_SPACING * grid.spacing_m
    via = collision_free_via(shot, scene, grid, options.clearance_m, pad)
    if via:
        # the routed corridor may reach outside the first grid
        grid2 = corridor_grid(shot, scene, options, via)
        if grid2.digest != grid.digest:
            grid = grid2
    name = getattr(method, "name", method)
    occlusion = name in options.occlusion_methods and name != "ang" and options.w_occlusion > 0 and shot.has_targets
    if occlusion and not _reference_occluded(shot, scene, via):
        occlusion = False  # the reference path always sees the target: the term could only cost time
    ext = SceneExtension(grid, options.clearance_m, pad, occlusion, options.occlusion_distance_m)
    return shot, (ext,), via


def _reference_occluded(shot: Shot, scene, via, n: int = 24) -> bool:
    """Does another object hide the target (as :func:`studykit.metrics.scene.occlusion`
    counts it) from any of ``n`` points of the reference path, or do its lines of sight come
    within occlusion range of the scene? (Exact ray casts on the scene.)"""
    from ..scene.distance import sight_clearance

    r = reference.route(shot, via)
    theta = np.linspace(0.0, r.length, n)
    cams = reference.path_spline(shot, r)(theta)
    tgt = reference.target_spline(shot, knots=r.keyframe_knots)(theta)
    hidden = _hidden_fraction(scene, cams, tgt)
    if np.any(hidden > _OCCLUDED_SHARE):
        return True
    return bool(np.min(sight_clearance(scene, cams, tgt[:, 0:3], tgt[:, 3], n=16)) < _SIGHT_FREE_MARGIN_M)


def _hidden_fraction(scene, cams: np.ndarray, tgt: np.ndarray) -> np.ndarray:
    """Share of each target cylinder's surface samples hidden behind another object (the
    same test as the metric, on fewer samples: 12 around × 3 heights)."""
    from ..geometry import cylinder_surface_points

    out = np.zeros(len(cams))
    for i in range(len(cams)):
        c, rad, h = tgt[i, 0:3], tgt[i, 3], tgt[i, 4]
        lift = min(0.1 * h + 0.5, h / 2)  # as the metric: not the foot, where the ground meets it
        pts = cylinder_surface_points(c + [0.0, lift / 2, 0.0], rad, h - lift, n_around=12, n_height=3, n_rings=1)
        ray = pts - cams[i]
        length = np.linalg.norm(ray, axis=1)
        hits = scene.cast(np.broadcast_to(cams[i], pts.shape), ray)
        q = np.where(hits.hit[:, None], hits.point, c)
        own = (np.hypot(q[:, 0] - c[0], q[:, 2] - c[2]) <= rad + 0.5) & (np.abs(q[:, 1] - c[1]) <= h / 2 + 0.5)
        out[i] = float(np.mean((hits.distance < length - 0.5) & ~own))
    return out


def exact_clearance(traj: Trajectory, scene, samples_per_stage: int = 4) -> dict:
    """The smallest exact clearance of ``traj``'s motion sampled ``samples_per_stage`` times
    per stage: ``{"min_m", "time_s", "point", "object"}``."""
    times, states, _ = dense_samples(traj, samples_per_stage)
    pos = states[:, 0:3]
    d = sd.signed_distance(scene, pos)
    k = int(np.argmin(d))
    near = sd.nearest(scene, pos[k])
    return {"min_m": float(d[k]), "time_s": float(times[k]), "point": pos[k], "object": near.object_names(scene)[0]}


def require_clear(traj: Trajectory, scene, options, method: str, remedy: str | None = None) -> dict:
    """:func:`exact_clearance`; raises ``PlanningError`` (time, object, distance) when the
    plan comes closer than ``options.clearance_m``."""
    ex = exact_clearance(traj, scene, options.dense_samples_per_stage)
    if ex["min_m"] < options.clearance_m - _EXACT_TOL_M:
        tried = f" (also after {remedy})" if remedy else ""
        raise PlanningError(
            f"shot {traj.shot.shot_id!r}, method {method!r}: the plan passes {ex['min_m']:.2f} m from scene object "
            f"{ex['object']!r} at t = {ex['time_s']:.1f} s, position {np.round(ex['point'], 1).tolist()}, closer than "
            f"PlannerOptions.clearance_m = {options.clearance_m:g} m{tried}; raise PlannerOptions.N or "
            f"lower scene_resolution_m (now {options.scene_resolution_m:g} m)"
        )
    return ex


def with_pad(extensions: tuple, extra_m: float) -> tuple:
    """The extensions with every scene extension's pad raised by ``extra_m``."""
    out = []
    for e in extensions:
        if isinstance(e, SceneExtension):
            e = SceneExtension(e.grid, e.clearance_m, e.pad_m + extra_m, e.occlusion, e.delta_m, e.n_sight)
        out.append(e)
    return tuple(out)


def ensure_clear(inst, traj: Trajectory, scene, resolve) -> Trajectory:
    """Check ``traj`` (planned from ``inst``) exactly against ``scene``; re-solve once through
    ``resolve(instance, warm_start) -> Trajectory`` with the clearance pad raised by the
    shortfall (plus a quarter of the grid spacing), then :func:`require_clear`. Adds
    ``scene_min_clearance_m``, ``scene_min_clearance_time_s``, ``scene_nearest_object``,
    ``scene_via_points`` (per segment), ``scene_remedy``, and ``scene_name`` /
    ``scene_clearance_m`` (what the flight pre-flight check holds the plan to) to the stats."""
    from .instance import ProblemInstance

    o = inst.options
    first = exact_clearance(traj, scene, o.dense_samples_per_stage)
    remedy = None
    if first["min_m"] < o.clearance_m - _EXACT_TOL_M:
        ext = next((e for e in inst.extensions if isinstance(e, SceneExtension)), None)
        extra = o.clearance_m - first["min_m"] + (_PAD_PER_SPACING * ext.grid.spacing_m if ext is not None else 0.5)
        retry_inst = ProblemInstance(inst.shot, inst.method, o, ray_cast=inst.ray_cast, target_scales=inst.target_scales,
                                     extensions=with_pad(inst.extensions, extra), via=inst.via)
        try:
            retry = resolve(retry_inst, traj)
        except PlanningError as exc:
            remedy = f"re-solving with the clearance padded by {extra:.2f} m failed ({exc})"
        else:
            both = dict(retry.stats)
            for key in ("solve_time_s", "solve_cpu_s", "iterations", "setup_time_s", "build_time_s"):
                if key in traj.stats and key in retry.stats:
                    both[key] = traj.stats[key] + retry.stats[key]
            traj = retry.replace(stats=both)
            remedy = (f"re-solved with the clearance padded by {extra:.2f} m after the exact check found "
                      f"{first['min_m']:.2f} m to {first['object']!r}")
    ex = require_clear(traj, scene, o, inst.method.name, remedy)
    stats = dict(traj.stats)
    stats.update(
        scene_name=scene.name,
        scene_clearance_m=o.clearance_m,
        scene_min_clearance_m=ex["min_m"],
        scene_min_clearance_time_s=ex["time_s"],
        scene_nearest_object=ex["object"],
        scene_via_points={int(j): int(len(v)) for j, v in (inst.via or {}).items()},
        scene_remedy=remedy,
    )
    return traj.replace(stats=stats)
