r"""The scene in the problem as per-stage linear data: safe corridors, linearised lines of sight
and a collision-free reference — built once per shape, every shot reuses the build.

With ``plan(shot, method, options, scene=...)``:

* **clearance** (every method) — one hull row ``clearance`` on per-stage parameters
  ``Q_k = {(n_j, β_j)}, j < M = N_PLANES``::

      n_j·r_k − β_j ≥ 0,    β_j = n_j·q_j + c + pad      (c = PlannerOptions.clearance_m)

  the half-planes of a convex *safe corridor* around the stage's guessed segment
  ``[r̂_k, r̂_{k+1}]`` (greedy safe flight corridor on 1 m surface samples of the scene,
  :func:`studykit.scene.corridor.safe_corridors`; ``pad`` = 1 m: the sample gap and the
  terrain cover; a guessed segment only ``c`` to ``c + pad`` clear — a keyframe there — gets
  its plane through its closest point, so a fixed keyframe stays feasible). Linear in the position, so a ``hull`` row: the between-stage re-solve
  imposes it at the stage's Bézier control points, which makes it exact on the whole stage,
  and the table's dense check evaluates it between the stages with each sample's own stage
  corridor. After the solve :func:`studykit.planner.scene_checks.exact_clearance` measures the motion between the stages
  with open3d's exact distances; where it falls short the corridors are rebuilt around the
  plan and it is re-solved (at most ``_MAX_CLEARANCE_RESOLVES`` times), else a
  ``PlanningError`` names the time, the object and the distance.
* **occlusion** (the methods in ``PlannerOptions.occlusion_methods``, ``ours`` by default) —
  Bonatti et al. (JFR 2020) on linearised distances: ``L = N_LINES`` lines of sight from the
  camera to the target (its centre, near its top, the bottom ring the metric samples and the
  left and right rims there), ``n = SIGHT_SAMPLES`` samples on each at fractions ``f_li`` (per
  stage: where the exact distance along the guessed line is smallest, so a wall between
  fixed samples is never missed) of the part that stops 1 m short of the target's radius::

      s_li = r_k + reach(r_k) · f_li · (e_l(r_k) − r_k)
      d(s_li) ≈ m_li·s_li − γ_li        (tangent plane at the exact nearest point, per stage)
      c_occ = w_k / (L n δ²) Σ max(0, δ − d(s_li))²,    weight w_occlusion / σ_occ²,  σ_occ = 0.05

  (δ = ``occlusion_distance_m``; geometry of the target's own cylinder has no plane). After the
  solve the target's hidden share is measured at every stage with ray casts as the metric
  counts it; when stages are occluded the planes are re-linearised at the plan with the stage
  weight ``w_k`` ×3 on and around those stages and it is re-solved once (kept only when fewer
  stages are occluded). The term is left out of shots whose reference path always sees the
  target (no point of it with more than 20 % of the target's samples hidden, lines of sight
  ≥ 3 m from the scene): there it could only cost solve time.
* **reference** — via-points from :func:`studykit.framing.route.collision_free_via` (a route
  search on a distance grid, computed only when the plain reference comes closer than the
  clearance; cached per scene fingerprint, region and resolution) where the chord-length
  spline would pass too close; the keyframes stay knots. With the occlusion term on, also
  via-points from :func:`studykit.framing.sightline.sight_via` where the reference stays in an
  occluder's shadow (one shift per run of hidden samples, up or across the line of sight),
  since the linearised term finds no way out of a long shadow from inside it.
* **where the term asks** — per stage, 1 between keyframes that see their target (the metric's
  test from the keyframe), falling linearly to 0 towards a keyframe whose own view is hidden,
  and off when none sees it (:meth:`SceneExtension.stage_sight`): the user framed that view,
  and fighting it cost 90–265 iterations for a few per cent fewer occluded frames.

The data are linearised around the cold guess (the reference at the guess's progress), around
the ``ang`` plan that seeds ``ours`` (:func:`linearised_at`), and around the previous plan in a
re-solve. Only the shapes (M, L, n, whether the occlusion term is on) are in the extension's
key: the problem is built once per method, horizon and keyframe capacity, not per shot.
"""
from __future__ import annotations

import numpy as np

from .. import model
from ..errors import PlanningError
from ..framing import reference
from ..framing.route import check_keyframes, collision_free_via, path_samples, push_out
from ..framing.sightline import sight_via
from ..scene import corridor as sd_corridor
from ..scene import distance as sd
from ..scene.sight import hidden_fraction
from ..shot import Shot, Trajectory
from .costs import CostTerm
from .instance import Extension
from .rows import PathRow

__all__ = ["SceneExtension", "prepare", "linearised_at", "keyframe_hidden", "corridor_grid", "OCCLUSION_SCALE", "N_PLANES", "N_LINES", "SIGHT_SAMPLES"]

#: Normalisation of the occlusion penalty (see the module docstring).
OCCLUSION_SCALE = 0.05
# Margin (m) of the grid around the corridor and the targets: the optimiser's detours and
# the route search stay inside it.
_GRID_MARGIN_M = 20.0
# The grid spline's interpolation error near the clearance distance was ≤ 0.4 m at 2 m
# spacing on the example scenes (p95 0.1 m): the route search keeps this much more per m.
_PAD_PER_SPACING = 0.25
#: Half-planes of each stage's safe corridor.
N_PLANES = 3
#: Lines of sight per stage (centre, top, bottom, left and right rim) and samples on each.
N_LINES = 5
SIGHT_SAMPLES = 4
# Points scanned per line of sight to place its samples (see _sight_samples); the lines stop
# this far (m) beyond the target's radius, the metric's own margin around the target.
_SIGHT_SCAN = 24
_SIGHT_STOP_M = 1.0
_OWN_MARGIN_M = 0.5
# Surface samples every _SAMPLE_SPACING_M: a surface point is within spacing/√3 of one; a
# plane covers the samples up to _COVER_M in front of it (sloping terrain: one plane); the
# corridor planes sit _SAMPLE_PAD_M further out for both. Terrain is sampled this far around the grid.
_SAMPLE_SPACING_M = 1.0
_COVER_M = 0.4
_SAMPLE_PAD_M = 1.0
_TERRAIN_MARGIN_M = 60.0
# Samples farther than this (m, beyond the clearance) from a stage's guessed segment make no plane.
_CORRIDOR_REACH_M = 30.0
# The occlusion term is left out when the reference path sees the target with no more than
# this share hidden anywhere and its lines of sight stay this far (m) from the scene.
_OCCLUDED_SHARE = 0.2
_SIGHT_FREE_MARGIN_M = 3.0


class SceneExtension(Extension):
    """The scene as linear data per stage (see the module docstring): ``n_planes`` corridor
    half-planes per stage for the clearance row, and with ``occlusion`` the tangent planes of
    ``n_lines × n_sight`` line-of-sight samples per stage for the occlusion term.

    The data are linearised around ``around = (positions (N+1, 3) m, θ (N+1,) m)`` — a
    previous solution — or, without it, around the instance's cold guess (its reference path at
    the guess's progress). ``boost`` (N+1,) multiplies the occlusion weight per stage (raised on
    the stages an exact check found occluded). Only the shapes are in :attr:`key`: every shot
    of a method reuses one build."""

    def __init__(self, scene, samples, clearance_m: float, pad_m: float, occlusion: bool, delta_m: float, *,
                 n_planes: int = N_PLANES, n_lines: int = N_LINES, n_sight: int = SIGHT_SAMPLES, around=None, boost=None,
                 keyframe_sight=None):
        self.scene, self.samples = scene, samples
        self.clearance_m = float(clearance_m)
        self.pad_m = float(pad_m)
        self.occlusion = bool(occlusion)
        self.delta_m = float(delta_m)
        self.n_planes, self.n_lines, self.n_sight = int(n_planes), int(n_lines), int(n_sight)
        self.around = around
        self.boost = boost
        self.keyframe_sight = None if keyframe_sight is None else np.asarray(keyframe_sight, float)
        self.key = ("scene-linear", self.n_planes, self.occlusion, self.n_lines, self.n_sight)

    def replace(self, **changes) -> "SceneExtension":
        kw = dict(n_planes=self.n_planes, n_lines=self.n_lines, n_sight=self.n_sight, around=self.around, boost=self.boost,
                  keyframe_sight=self.keyframe_sight)
        base = dict(scene=self.scene, samples=self.samples, clearance_m=self.clearance_m, pad_m=self.pad_m,
                    occlusion=self.occlusion, delta_m=self.delta_m)
        for k, v in changes.items():
            (base if k in base else kw)[k] = v
        return SceneExtension(**base, **kw)

    # -- the declarations ---------------------------------------------------------------
    def stage_params(self):
        out = [("corridor", 4 * self.n_planes)]
        if self.occlusion:
            out += [("sight_planes", 4 * self.n_lines * self.n_sight), ("sight_fractions", self.n_lines * self.n_sight),
                    ("target_size", 2), ("occlusion_boost", 1)]
        return tuple(out)

    def params(self):
        return (("occlusion_delta", 1),) if self.occlusion else ()

    def param_values(self, instance):
        return {"occlusion_delta": np.array([self.delta_m])} if self.occlusion else {}

    def rows(self):
        M = self.n_planes

        def corridor(st):
            import casadi as ca

            q = st.param("corridor")
            return ca.vertcat(*[ca.dot(q[4 * j : 4 * j + 3], st.position) - q[4 * j + 3] for j in range(M)])

        return (
            # linear in the position: hull=True makes the re-solve after a violation between the
            # stages impose it at each stage's Bézier control points too, exact in between
            PathRow("clearance", corridor, lower=0.0, hull=True, unit="m",
                    quantity="clearance corridor (half-plane distance beyond clearance_m + pad)", scale=lambda ctx: 1.0),
        )

    def terms(self):
        if not self.occlusion:
            return ()
        L, n = self.n_lines, self.n_sight

        def occlusion(st):
            import casadi as ca

            planes = st.param("sight_planes")
            frac = st.param("sight_fractions")
            size = st.param("target_size")
            delta = st.param("occlusion_delta")[0]
            cam = st.position
            ends, reach = _sight_lines(cam, st.ref("px", "py", "pz"), size[0], size[1], delta, L, ca)
            total = 0
            for l in range(L):
                for i in range(n):
                    s = cam + reach * frac[l * n + i] * (ends[l] - cam)
                    j = 4 * (l * n + i)
                    d = ca.dot(planes[j : j + 3], s) - planes[j + 3]
                    total = total + ca.fmax(0.0, delta - d) ** 2
            return st.param("occlusion_boost")[0] * total / (L * n * delta**2)

        return (CostTerm("occlusion", occlusion, weight=lambda o: o.w_occlusion / OCCLUSION_SCALE**2, running=True),)

    # -- the values ----------------------------------------------------------------------
    def stage_sight(self, keyframe_theta, theta) -> np.ndarray:
        """(len(theta),) in [0, 1]: how much the occlusion term asks at progress ``theta`` —
        1 between keyframes that see their target, falling linearly to 0 towards a keyframe
        whose own view of it is hidden (the user framed it so; fighting that view only cost
        iterations: 90–265 on such shots, for a few per cent fewer occluded frames)."""
        if self.keyframe_sight is None:
            return np.ones(len(np.atleast_1d(theta)))
        return np.interp(theta, np.asarray(keyframe_theta, float), self.keyframe_sight)

    def linearisation(self, instance) -> tuple[np.ndarray, np.ndarray]:
        """``(positions (N+1, 3) m, θ (N+1,) m)`` the data are computed around."""
        if self.around is not None:
            return self.around
        theta = np.asarray(instance.profile[1], float)
        return instance.path(theta)[:, 0:3], theta

    def stage_param_values(self, instance):
        pos, theta = self.linearisation(instance)
        N = len(pos) - 1
        planes = sd_corridor.safe_corridors(self.samples, pos[:-1], pos[1:], self.clearance_m + self.pad_m, self.n_planes,
                                            reach_m=_CORRIDOR_REACH_M, cover_m=_COVER_M, min_clearance_m=self.clearance_m)
        planes = np.concatenate([planes, planes[-1:]])  # stage N has no motion: its row is unused
        out = {"corridor": planes.reshape(N + 1, -1)}
        if self.occlusion:
            tgt = reference.target_spline(instance.shot, knots=instance.keyframe_theta)(theta)
            ends, reach = _sight_lines(pos, tgt[:, 0:3], tgt[:, 3], tgt[:, 4], self.delta_m, self.n_lines, np)
            # samples (N+1, L, n) in the order the term reads them
            frac, tp = _sight_samples(self.scene, pos, np.stack(ends, axis=1), reach, tgt, self.n_sight)
            out["sight_planes"] = tp.reshape(N + 1, -1)
            out["sight_fractions"] = frac.reshape(N + 1, -1)
            out["target_size"] = tgt[:, 3:5]
            boost = np.ones(N + 1) if self.boost is None else np.asarray(self.boost, float)
            out["occlusion_boost"] = (boost * self.stage_sight(instance.keyframe_theta, theta)).reshape(N + 1, 1)
        return out


def _own(tgt: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(…,) bool: scene points ``q`` (…, 3) on the target's own cylinder ``tgt`` (…, 5) grown
    by the metric's own margin (:func:`studykit.metrics.scene.hidden_fraction`): never an occluder."""
    radial = np.hypot(q[..., 0] - tgt[..., 0], q[..., 2] - tgt[..., 2])
    return (radial <= tgt[..., 3] + _OWN_MARGIN_M) & (np.abs(q[..., 1] - tgt[..., 1]) <= tgt[..., 4] / 2 + _OWN_MARGIN_M)


def _sight_samples(scene, cams: np.ndarray, ends: np.ndarray, reach: np.ndarray, tgt: np.ndarray, n: int):
    """Where to linearise the scene's distance on each line of sight ``cams[k]`` →
    ``ends[k, l]``: fractions (S, L, n) of ``reach`` at the ``n`` smallest exact distances of
    ``_SIGHT_SCAN`` evenly spaced points, at least two scan steps apart (so that a wall between
    two fixed samples is never missed), and their tangent planes (S, L, n, 4) — inactive where
    the nearest geometry is the target's own (:func:`_own`)."""
    m = _SIGHT_SCAN
    grid = (np.arange(m) + 0.5) / m
    S, L = ends.shape[:2]
    pts = cams[:, None, None, :] + (reach[:, None, None, None] * grid[None, None, :, None]) * (ends[:, :, None, :] - cams[:, None, None, :])
    near = sd.nearest(scene, pts.reshape(-1, 3))
    d = near.distance.reshape(S, L, m)
    own = _own(np.broadcast_to(tgt[:, None, None, :], (S, L, m, 5)), near.point.reshape(S, L, m, 3))
    work = np.where(own, np.inf, d)
    chosen = np.empty((S, L, n), int)
    idx = np.arange(m)
    for i in range(n):
        j = np.argmin(work, axis=-1)
        chosen[..., i] = j
        work = np.where(np.abs(idx[None, None, :] - j[..., None]) <= 2, np.inf, work)
    chosen = np.sort(chosen, axis=-1)
    take = lambda a: np.take_along_axis(a, chosen if a.ndim == 3 else chosen[..., None], axis=2)  # noqa: E731
    q = take(near.point.reshape(S, L, m, 3))
    s_pts = take(pts)
    away = s_pts - q
    length = np.linalg.norm(away, axis=-1, keepdims=True)
    nrm = np.where(length > 1e-6, away / np.maximum(length, 1e-12), np.array([0.0, 1.0, 0.0]))
    nrm = np.where((take(d) < 0)[..., None], -nrm, nrm)  # inside: the distance grows towards the surface
    planes = np.concatenate([nrm, np.sum(nrm * q, axis=-1, keepdims=True)], axis=-1)
    planes[take(own)] = [0.0, 0.0, 0.0, -1e3]  # the target itself: d = 1000 m, no cost
    return grid[chosen], planes


def _sight_lines(cam, centre, radius, height, delta, n_lines: int, lib):
    """End points of the lines of sight from ``cam`` to the target — its centre, near its top,
    the bottom of the part the metric samples and the left and right rims there as seen from
    the camera (``n_lines`` of them, in that order; low buildings in front hide a target from
    the bottom up) — and the fraction ``reach`` of each line that stays
    ``radius + _SIGHT_STOP_M`` horizontally short of the target's axis (``delta`` unused: the
    target's own geometry is left out by :func:`_sight_samples`). NumPy ((K, 3) arrays) or CasADi
    ((3, 1) columns) by ``lib``."""
    if lib is np:
        cam, centre = np.asarray(cam, float), np.asarray(centre, float)
        radius, height = np.asarray(radius, float), np.asarray(height, float)
        seg = centre - cam
        horiz = np.sqrt(seg[:, 0] ** 2 + seg[:, 2] ** 2 + 1e-6)
        reach = np.clip(1.0 - (radius + _SIGHT_STOP_M) / horiz, 0.0, 1.0)
        up = np.zeros_like(seg)
        up[:, 1] = 1.0
        perp = np.stack([-seg[:, 2], np.zeros(len(seg)), seg[:, 0]], axis=1) / horiz[:, None]
        lift = np.minimum(0.1 * height + 0.5, height / 2)
        top, bottom = (0.45 * height)[:, None], (-0.5 * height + lift + 0.1)[:, None]
        r = radius[:, None]
    else:
        seg = centre - cam
        horiz = lib.sqrt(seg[0] ** 2 + seg[2] ** 2 + 1e-6)
        reach = lib.fmin(lib.fmax(1.0 - (radius + _SIGHT_STOP_M) / horiz, 0.0), 1.0)
        up = lib.DM([0.0, 1.0, 0.0])
        perp = lib.vertcat(-seg[2], 0.0, seg[0]) / horiz
        lift = lib.fmin(0.1 * height + 0.5, height / 2)
        top, bottom = 0.45 * height, -0.5 * height + lift + 0.1
        r = radius
    low = centre + bottom * up
    ends = [centre, centre + top * up, low, low + r * perp, low - r * perp][:n_lines]
    return ends, reach


def _corridor_region(shot: Shot, options, via=None) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)`` (3,) m: the shot's reference corridor (with ``via``) and its targets, grown
    by a margin."""
    r = reference.route(shot, via)
    spline = reference.path_spline(shot, r)
    pts = [spline(np.linspace(0.0, r.length, 200))]
    pts += [np.stack([kf.target.center for kf in shot.keyframes if kf.target is not None])] if shot.has_targets else []
    return sd.grid_region(np.concatenate(pts), _GRID_MARGIN_M + options.clearance_m)


def corridor_grid(shot: Shot, scene, options, via=None) -> "sd.DistanceGrid":
    """The distance grid over the shot's reference corridor (with ``via``) and its targets,
    grown by a margin, at ``options.scene_resolution_m`` (for the route search)."""
    lo, hi = _corridor_region(shot, options, via)
    ground = np.nanmin(np.asarray(scene.ground_height(np.array([lo[0], hi[0]]), np.array([lo[2], hi[2]])), float))
    if np.isfinite(ground):
        lo[1] = max(lo[1], ground - 2.0 * options.scene_resolution_m)  # nothing to fly around below the ground
    return sd.distance_grid(scene, lo, hi, options.scene_resolution_m)


def prepare(shot: Shot, method, options, scene) -> tuple[Shot, tuple, dict]:
    """``(shot, extensions, via)`` for planning ``shot`` with ``method`` in ``scene``: keyframes
    checked (``ShotError``) or pushed out (warning), the via-points of a collision-free
    reference (searched on the distance grid around the corridor) and the scene extension."""
    if options.push_out_keyframes:
        # out beyond the route search's pad as well, or the search sees the keyframe's own
        # neighbourhood of the reference as blocked and cannot leave it
        shot = push_out(shot, scene, options.clearance_m, pad_m=_PAD_PER_SPACING * options.scene_resolution_m)
    else:
        check_keyframes(shot, scene, options.clearance_m)
    lo, hi = _corridor_region(shot, options)
    via = {}
    pts, _, _ = path_samples(shot)
    if float(np.min(sd.signed_distance(scene, pts))) < options.clearance_m + _PAD_PER_SPACING * options.scene_resolution_m:
        # the plain reference comes too close: search a route on the distance grid (only then
        # is one computed; kept per scene fingerprint, region and resolution)
        grid = corridor_grid(shot, scene, options)
        shot, grid, via = _route(shot, scene, options, grid)
    name = getattr(method, "name", method)
    occlusion = name in options.occlusion_methods and name != "ang" and options.w_occlusion > 0 and shot.has_targets
    sight = None
    if occlusion:
        sight = (keyframe_hidden(shot, scene) <= _OCCLUDED_SHARE).astype(float)
        # no keyframe sees its target (the user framed it hidden), or the reference path
        # always sees it: the term could only cost time
        occlusion = bool(sight.any()) and _reference_occluded(shot, scene, via)
    if occlusion:
        # where the reference stays in an occluder's shadow, move it out before the solve
        # (the local term finds no way out of a long shadow)
        free_m = options.clearance_m + _SAMPLE_PAD_M + _PAD_PER_SPACING * options.scene_resolution_m
        via = sight_via(shot, scene, via, free_m, keyframe_weight=sight)
    if via:
        # the routed corridor may reach outside the first grid
        pts = np.concatenate([np.asarray(v, float).reshape(-1, 3) for v in via.values()])
        lo, hi = np.minimum(lo, pts.min(axis=0) - _GRID_MARGIN_M), np.maximum(hi, pts.max(axis=0) + _GRID_MARGIN_M)
    samples = sd_corridor.surface_sample(scene, lo - _TERRAIN_MARGIN_M, hi + _TERRAIN_MARGIN_M, _SAMPLE_SPACING_M)
    ext = SceneExtension(scene, samples, options.clearance_m, _SAMPLE_PAD_M, occlusion, options.occlusion_distance_m,
                         keyframe_sight=sight if occlusion else None)
    return shot, (ext,), via


def _route(shot: Shot, scene, options, grid) -> tuple[Shot, "sd.DistanceGrid", dict]:
    """``(shot, grid, via)`` of :func:`collision_free_via`. A keyframe between ``clearance_m``
    and ``clearance_m + pad`` is allowed, but the route search cannot leave it (its own
    neighbourhood of the reference looks blocked): when the search fails with one there, it is
    pushed out beyond the pad (``push_out_keyframes``, with a warning) and the search runs
    again, or the error says which keyframe to move and how far."""
    pad = _PAD_PER_SPACING * grid.spacing_m
    try:
        return shot, grid, collision_free_via(shot, scene, grid, options.clearance_m, pad)
    except PlanningError as exc:
        margin = options.clearance_m + pad
        inside = [k for k in check_keyframes(shot, scene, options.clearance_m) if k.distance_m < margin]
        if not inside:
            raise
        if not options.push_out_keyframes:
            named = ", ".join(f"keyframe {k.index} ({k.distance_m:.2f} m from {k.object_name!r})" for k in inside)
            raise PlanningError(
                f"{exc}. {named} lies within {margin:g} m of the scene (clearance_m {options.clearance_m:g} m + the route "
                f"search's margin {pad:g} m), where the search cannot leave it: move it at least {margin:g} m away, or "
                f"plan with PlannerOptions(push_out_keyframes=True) to move it out (with a warning)"
            ) from None
    shot = push_out(shot, scene, options.clearance_m, pad_m=pad, below_m=margin)
    grid = corridor_grid(shot, scene, options)
    return shot, grid, collision_free_via(shot, scene, grid, options.clearance_m, pad)


def linearised_at(inst, traj: Trajectory, boost=None):
    """``inst`` with its scene extension's data linearised around ``traj`` (another method's
    plan used as the initial guess, or the previous solve of a re-solve)."""
    from .instance import ProblemInstance

    exts = []
    for e in inst.extensions:
        if isinstance(e, SceneExtension):
            e = e.replace(around=_stage_points(traj, inst.options.N, inst.length), boost=boost if boost is not None else e.boost)
        exts.append(e)
    return ProblemInstance(inst.shot, inst.method, inst.options, ray_cast=inst.ray_cast, target_scales=inst.target_scales,
                           extensions=tuple(exts), via=inst.via)


def _stage_points(traj: Trajectory, N: int, length: float) -> tuple[np.ndarray, np.ndarray]:
    """Positions (N+1, 3) and progress (N+1,) of ``traj`` at N+1 equal steps (its stages when
    it has N), the progress scaled onto a path of ``length``."""
    smp = traj if traj.n_stages == N else traj.sample(np.linspace(traj.t[0], traj.t[-1], N + 1))
    scale = length / max(float(smp.theta[-1]), 1e-9)
    return np.asarray(smp.states[:, model.STATE.position], float), np.clip(np.asarray(smp.theta, float) * scale, 0.0, length)


def keyframe_hidden(shot: Shot, scene) -> np.ndarray:
    """(K,) share of each keyframe's target hidden from the keyframe (the metric's test and
    samples, :func:`studykit.metrics.scene.keyframe_occlusion`)."""
    return hidden_fraction(scene, shot.positions, np.stack([kf.target.vector for kf in shot.keyframes]))


def _hidden_fraction(scene, cams: np.ndarray, tgt: np.ndarray) -> np.ndarray:
    """The metric's hidden share (:func:`studykit.scene.sight.hidden_fraction`) on fewer
    samples (12 around × 3 heights, one cap ring): the planner asks at every stage."""
    return hidden_fraction(scene, cams, tgt, n_around=12, n_height=3, n_rings=1)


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
