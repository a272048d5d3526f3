"""The target identification pipeline (paper §5, Fig. 5): boxes → rays → clusters →
cylinders → one target per keyframe.

Steps 1–2 (saliency box, user refinement) produce each keyframe's ``target_box``
(:mod:`~studykit.identify.saliency`, :func:`~studykit.identify.boxes.refine`, the widget).
:func:`identify` does steps 3–5 for a whole shot:

3. cast rays through every keyframe's box (:func:`~studykit.identify.raycast.cast_boxes`),
   drop ground hits and cluster the rest with DBSCAN (:mod:`~studykit.identify.cluster`),
   by default then regrouping the clusters by the scene's object ids where it has them
   (``object_ids``: DBSCAN alone merges objects that touch, such as a tree on a hill, and
   splits one object whose visible surfaces do not touch);
4. fit a vertical cylinder to every cluster (:func:`~studykit.identify.cylinder.fit_cylinder`);
5. give each keyframe the cluster its box shows (or the cylinder nearest to its centre ray);
6. give every assigned cluster the cylinder of its whole object (``extent``,
   :mod:`~studykit.identify.extent`): with object ids all the object's vertices, without
   them the cluster completed from more views — the box hits alone see only the faces turned
   to the camera (a head-on face: IoU < 0.5; ``extent="hits"`` keeps the paper's cylinder).

Assignment rules (``assign``):

- ``box`` (default): the cluster that dominates the keyframe's box. Each hit of the box
  votes for its cluster with weight ``exp(−½ (du² + dv²) / 0.5²)``, ``du``, ``dv`` its screen
  offset from the box centre in units of the box's half width and half height, so that what
  fills the middle of the box wins over what shows at its edges; most votes wins;
- ``paper`` (§5 step 5): the cylinder nearest to the keyframe's centre forward ray, every
  cylinder a candidate. The distance between a ray and a cylinder is the distance between
  the ray (t ≥ 0) and the cylinder's axis segment, minus the radius, clipped at 0.
  Cylinders whose nearest point lies behind the camera are no candidates; ties at distance
  0 (the ray pierces several cylinders) go to the cluster with the most hits from this
  keyframe, then to the nearer one.

Why ``box`` is the default: with boxes around the visible pixels on rule-of-thirds framings
the paper's rule gets only about 64 % of keyframes right in ``benchmarks.identify``, the box
rule 100 % — the centre ray of an off-centre framing passes whatever lies behind the image
centre.

For either rule the chosen cylinder must lie within ``max_angle`` (default half the vertical
field of view) of the rule's ray (centre ray or box-centre ray); otherwise the keyframe has
no target near its ray: :class:`IdentifyError`, or with ``on_missing="warn"`` a
:class:`StudykitWarning` and no target — never a silently wrong one.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Sequence

import numpy as np

from ..errors import IdentifyError, StudykitWarning
from ..geometry import forward, project_world, unproject, view_rotation
from ..shot import Keyframe, Shot, Target
from .boxes import center_box, check_box
from .cluster import cluster_hits, dbscan_parameters, ground_mask, object_kinds, group_by_object
from .cylinder import fit_cylinder
from .extent import EXTENTS, complete_cylinder, object_cylinder
from .raycast import BoxHits, cast_boxes

__all__ = ["ASSIGN_RULES", "Candidate", "Identification", "identify", "identify_rules", "identify_targets", "ray_cylinder_distance"]

ASSIGN_RULES = ("box", "paper")


@dataclasses.dataclass(frozen=True)
class Candidate:
    """One cluster and its cylinder. ``keyframe_points`` (K,) counts the cluster's hits per
    keyframe; ``object_id`` is the scene object most of its hits lie on (−1 if unknown) and
    ``object_share`` that object's share of the hits. ``target`` is the cylinder of the
    ``extent`` used (:mod:`~studykit.identify.extent`); ``hits_target`` the one of the hits
    alone (the paper's, the same when ``extent == "hits"``)."""

    label: int
    target: Target
    n_points: int
    keyframe_points: np.ndarray
    object_id: int
    object_share: float
    hits_target: Target | None = None
    extent: str = "hits"


@dataclasses.dataclass(frozen=True)
class Identification:
    """Everything :func:`identify` computed: the ``shot`` with targets set, the ``hits``
    (all box hits, ``ground`` marks the dropped ones), DBSCAN ``labels`` for the non-ground
    hits (−1 noise), ``eps``/``min_points`` used, the ``candidates`` and, per keyframe, the
    index into ``candidates`` it got (−1: none) with its ray distance (m) and angle (rad)."""

    shot: Shot
    hits: BoxHits
    ground: np.ndarray
    labels: np.ndarray
    eps: float
    min_points: int
    candidates: tuple[Candidate, ...]
    assigned: np.ndarray
    distance: np.ndarray
    angle: np.ndarray
    boxes: tuple

    def report(self):
        """One row per keyframe (pandas DataFrame): box, rays, hits, ground hits, assigned
        cluster, its points, distance/angle to the ray and the fitted cylinder."""
        import pandas as pd

        rows = []
        for i, kf in enumerate(self.shot.keyframes):
            mine = self.hits.keyframe == i
            row = {
                "keyframe": i,
                "box": tuple(round(x, 4) for x in self.boxes[i]),
                "rays": int(self.hits.rays[i]),
                "hits": int(self.hits.hits[i]),
                "ground_hits": int(np.sum(self.ground & mine)),
                "spacing_m": float(self.hits.spacing[i]),
                "cluster": -1,
                "cluster_points": 0,
                "own_points": 0,
                "ray_distance_m": float(self.distance[i]),
                "ray_angle_deg": math.degrees(float(self.angle[i])),
                "object_id": -1,
                "object_share": math.nan,
                "center_x_m": math.nan,
                "center_y_m": math.nan,
                "center_z_m": math.nan,
                "radius_m": math.nan,
                "height_m": math.nan,
            }
            j = int(self.assigned[i])
            if j >= 0:
                c = self.candidates[j]
                row.update(
                    cluster=c.label,
                    cluster_points=c.n_points,
                    own_points=int(c.keyframe_points[i]),
                    object_id=c.object_id,
                    object_share=c.object_share,
                    center_x_m=float(c.target.center[0]),
                    center_y_m=float(c.target.center[1]),
                    center_z_m=float(c.target.center[2]),
                    radius_m=c.target.radius,
                    height_m=c.target.height,
                )
            rows.append(row)
        return pd.DataFrame(rows)


def ray_cylinder_distance(origin, direction, target: Target) -> tuple[float, float]:
    """``(distance m, t m)``: distance between the ray ``origin + t·direction`` (t ≥ 0,
    ``direction`` unit) and the cylinder (axis-segment distance minus radius, ≥ 0), and the
    ray parameter of the nearest point."""
    o = np.asarray(origin, float)
    d = np.asarray(direction, float)
    a0, a1 = target.bottom, target.top
    # Closest points between the ray and the axis segment: minimise |o + t d − (a0 + s e)|²
    # with t >= 0, s in [0, 1]; a 2×2 problem, solved on the interior then on the borders.
    e = a1 - a0
    w0 = o - a0
    A, B, C = d @ d, d @ e, e @ e
    D, E = d @ w0, e @ w0
    cands = []
    den = A * C - B * B
    if den > 1e-12:
        t = (B * E - C * D) / den
        s = (A * E - B * D) / den
        if t >= 0 and 0 <= s <= 1:
            cands.append((t, s))
    for s in (0.0, 1.0):
        t = max(0.0, -(D - B * s) / A)
        cands.append((t, s))
    cands.append((0.0, float(np.clip(E / C, 0.0, 1.0))))
    best = min(cands, key=lambda ts: float(np.linalg.norm(o + ts[0] * d - (a0 + ts[1] * e))))
    t, s = best
    dist = float(np.linalg.norm(o + t * d - (a0 + s * e)))
    return max(dist - target.radius, 0.0), float(t)


def _resolve_boxes(shot: Shot, boxes, names: list[str]) -> list:
    if isinstance(boxes, str):
        if boxes != "center":
            raise IdentifyError(f"identify: boxes must be None, 'center' or one box per keyframe, got {boxes!r}")
        return [center_box()] * len(shot.keyframes)
    if boxes is None:
        out = []
        for i, kf in enumerate(shot.keyframes):
            if kf.target_box is None:
                raise IdentifyError(
                    f"{names[i]} has no target_box; set one (studykit.identify.refine or the widget), "
                    "propose one from its image (studykit.identify.propose_box) or pass boxes="
                )
            out.append(kf.target_box)
        return out
    boxes = list(boxes)
    if len(boxes) != len(shot.keyframes):
        raise IdentifyError(f"identify: got {len(boxes)} boxes for {len(shot.keyframes)} keyframes of shot {shot.shot_id!r}")
    return [check_box(b, names[i]) for i, b in enumerate(boxes)]


def _candidates(hits: BoxHits, keep: np.ndarray, labels: np.ndarray, n_kf: int, min_size: float, fit_method: str):
    out = []
    pts = hits.points[keep]
    kfi = hits.keyframe[keep]
    oid = hits.object_id[keep]
    for lab in np.unique(labels[labels >= 0]):
        m = labels == lab
        ids, counts = np.unique(oid[m], return_counts=True)
        top = int(np.argmax(counts))
        obj = int(ids[top])
        target = fit_cylinder(
            pts[m], method=fit_method, min_size=min_size, object_id=obj if obj >= 0 else None, name=f"cluster {int(lab)}"
        )
        out.append(
            Candidate(
                label=int(lab),
                target=target,
                n_points=int(m.sum()),
                keyframe_points=np.bincount(kfi[m], minlength=n_kf),
                object_id=obj,
                object_share=float(counts[top] / m.sum()),
                hits_target=target,
            )
        )
    return out


def _nearest_to_ray(origin, direction, candidates, own_index: int):
    """The paper's rule: (key, candidate index, distance, t) of the cylinder nearest the ray."""
    best = None
    for j, c in enumerate(candidates):
        own = int(c.keyframe_points[own_index])
        dist, t = ray_cylinder_distance(origin, direction, c.target)
        if t <= 0 and dist > 0:
            continue  # nearest point behind the camera
        key = (dist, -own, t)
        if best is None or key < best[0]:
            best = (key, j, dist, t)
    return best


_VOTE_SIGMA = 0.5


def _box_vote(kf: Keyframe, box, points, labels, candidates, fov_y: float, aspect: float):
    """The box rule: index of the candidate with the most centre-weighted votes among the
    keyframe's own hits ``points`` (n, 3) with cluster ``labels`` (n,); None if none."""
    ok = labels >= 0
    if not np.any(ok):
        return None
    u, v, _ = project_world(points[ok], kf.position, kf.yaw, kf.pitch, fov_y, aspect)
    u0, v0, u1, v1 = box
    du = (u - (u0 + u1) / 2) / ((u1 - u0) / 2)
    dv = (v - (v0 + v1) / 2) / ((v1 - v0) / 2)
    w = np.exp(-0.5 * (du**2 + dv**2) / _VOTE_SIGMA**2)
    index = {c.label: j for j, c in enumerate(candidates)}
    votes = np.zeros(len(candidates))
    np.add.at(votes, [index[int(lab)] for lab in labels[ok]], w)
    return int(np.argmax(votes))


def identify(
    shot: Shot,
    scene,
    boxes=None,
    *,
    assign: str = "box",
    spacing: float | None = None,
    max_rays: int = 20000,
    min_rays: int = 1000,
    eps: float | None = None,
    eps_factor: float = 3.0,
    min_points: int = 8,
    max_angle: float | None = None,
    fit_method: str = "appendix-f",
    object_ids: bool = True,
    extent: str = "auto",
    on_missing: str = "raise",
) -> Identification:
    """Identify each keyframe's target in ``scene`` (steps 3–5; see the module docstring).

    ``boxes``: ``None`` (each keyframe's ``target_box``), ``"center"`` (the paper's
    centre-box baseline, :func:`~studykit.identify.boxes.center_box`) or one screen box per
    keyframe. ``spacing``/``max_rays``/``min_rays``: ray grid (:mod:`~studykit.identify.raycast`);
    ``eps``/``eps_factor``/``min_points``: DBSCAN (:mod:`~studykit.identify.cluster`);
    ``object_ids``: regroup DBSCAN's clusters by the scene's object ids
    (:func:`~studykit.identify.cluster.group_by_object`; ``False`` = the paper's purely
    geometric segmentation); ``extent``: how far each target reaches — ``auto`` (default:
    the whole object where the scene has object ids, else completed from more views),
    ``object``, ``views`` or ``hits`` (the paper's cylinder of the box hits; see
    :mod:`~studykit.identify.extent`); ``max_angle`` (rad): how far off the ray a target may be;
    ``on_missing``: ``raise`` or ``warn`` for a keyframe without a target near its ray.
    """
    return identify_rules(
        shot, scene, boxes, assign_rules=(assign,), spacing=spacing, max_rays=max_rays, min_rays=min_rays, eps=eps,
        eps_factor=eps_factor, min_points=min_points, max_angle=max_angle, fit_method=fit_method, object_ids=object_ids,
        extent=extent, on_missing=on_missing,
    )[assign]


def identify_rules(
    shot: Shot,
    scene,
    boxes=None,
    *,
    assign_rules: Sequence[str] = ASSIGN_RULES,
    spacing: float | None = None,
    max_rays: int = 20000,
    min_rays: int = 1000,
    eps: float | None = None,
    eps_factor: float = 3.0,
    min_points: int = 8,
    max_angle: float | None = None,
    fit_method: str = "appendix-f",
    object_ids: bool = True,
    extent: str = "auto",
    on_missing: str = "raise",
) -> dict[str, Identification]:
    """:func:`identify` with each assignment rule of ``assign_rules``: ``{rule: Identification}``,
    each the same as ``identify(..., assign=rule)`` with the other options. The rays, the
    clusters and their cylinders do not depend on the rule, so they are computed once for
    all rules (what costs most: the casts and DBSCAN)."""
    if not isinstance(shot, Shot):
        raise IdentifyError(f"identify: shot must be a studykit.shot.Shot, got {type(shot).__name__}")
    rules = tuple(assign_rules)
    bad = [r for r in rules if r not in ASSIGN_RULES]
    if bad or not rules:
        raise IdentifyError(f"identify: assign must be one of {ASSIGN_RULES}, got {bad[0] if bad else 'no rule'!r}")
    if extent not in EXTENTS:
        raise IdentifyError(f"identify: extent must be one of {EXTENTS}, got {extent!r}")
    if on_missing not in ("raise", "warn"):
        raise IdentifyError(f"identify: on_missing must be 'raise' or 'warn', got {on_missing!r}")
    names = [f"shot {shot.shot_id!r} keyframe {i}" for i in range(len(shot.keyframes))]
    box_list = _resolve_boxes(shot, boxes, names)
    hits = cast_boxes(scene, shot.keyframes, box_list, shot.fov_y, shot.resolution, spacing=spacing, max_rays=max_rays, min_rays=min_rays, names=names)
    ground = ground_mask(hits, object_kinds(scene))
    keep = ~ground
    n_kf = len(shot.keyframes)
    for i in range(n_kf):
        if hits.hits[i] > 0 and not np.any(keep & (hits.keyframe == i)):
            warnings.warn(
                f"{names[i]}: all {int(hits.hits[i])} hits of its box are ground; it contributes no target points",
                StudykitWarning,
                stacklevel=2,
            )
    if eps is None:
        eps, min_points = dbscan_parameters(hits, eps_factor, min_points)
    labels = cluster_hits(hits.points[keep], eps, min_points)
    if object_ids:
        labels = group_by_object(labels, hits.object_id[keep], min_points)
    candidates = _candidates(hits, keep, labels, n_kf, min_size=float(np.min(hits.spacing)), fit_method=fit_method)
    if not candidates:
        raise IdentifyError(
            f"shot {shot.shot_id!r}: no cluster of at least {min_points} non-ground hits (eps {eps:.2f} m) in any "
            "keyframe box; the boxes frame only ground or sky, or the rays are too sparse (lower spacing=)"
        )
    front = (hits, ground, keep, labels, candidates, float(eps), int(min_points), box_list, names)
    return {rule: _assign_rule(shot, scene, front, rule, max_angle, fit_method, extent, on_missing) for rule in rules}


def _assign_rule(shot, scene, front, assign, max_angle, fit_method, extent, on_missing) -> Identification:
    """Steps 5-6 of :func:`identify` for one rule on the shared rays and clusters ``front``."""
    hits, ground, keep, labels, candidates, eps, min_points, box_list, names = front
    n_kf = len(shot.keyframes)
    limit = max_angle if max_angle is not None else shot.fov_y / 2.0
    assigned = np.full(n_kf, -1, dtype=int)
    dist = np.full(n_kf, math.nan)
    ang = np.full(n_kf, math.nan)
    kfs = list(shot.keyframes)
    w, h = shot.resolution
    kept_points = hits.points[keep]
    kept_keyframe = hits.keyframe[keep]
    for i, kf in enumerate(kfs):
        if assign == "paper":
            direction = forward(kf.yaw, kf.pitch)
            best = _nearest_to_ray(kf.position, direction, candidates, i)
        else:
            u0, v0, u1, v1 = box_list[i]
            direction = unproject((u0 + u1) / 2, (v0 + v1) / 2, shot.fov_y, w / h) @ view_rotation(kf.yaw, kf.pitch)
            mine = kept_keyframe == i
            j = _box_vote(kf, box_list[i], kept_points[mine], labels[mine], candidates, shot.fov_y, w / h)
            best = None if j is None else (None, j, *ray_cylinder_distance(kf.position, direction, candidates[j].target))
        if best is not None:
            _, j, d_m, t = best
            a = math.atan2(d_m, max(t, 1e-9))
            dist[i], ang[i] = d_m, a
            if a <= limit:
                assigned[i] = j
                continue
        if best is None and assign == "box":
            why = "no target cluster in its box (its hits are all ground or too few to form a cluster)"
        else:
            why = f"no target cluster near its {'centre' if assign == 'paper' else 'box'} ray" + (
                f" (nearest cylinder {math.degrees(ang[i]):.1f}° off, limit {math.degrees(limit):.1f}°)" if best else ""
            )
        msg = f"{names[i]}: {why}; draw its box tighter around the target or pass max_angle="
        if on_missing == "raise":
            raise IdentifyError(msg)
        warnings.warn(msg + "; it keeps no target", StudykitWarning, stacklevel=2)
        kfs[i] = kf.replace(target=None, target_box=box_list[i])
    candidates = _extend(
        candidates, extent, scene, shot, box_list, assigned, kept_points, hits.normals[keep], labels, hits, float(eps), min_points, fit_method
    )
    for i in np.flatnonzero(assigned >= 0):
        kfs[i] = kfs[i].replace(target=candidates[assigned[i]].target, target_box=box_list[i])
    return Identification(
        shot=shot.replace(keyframes=tuple(kfs)),
        hits=hits,
        ground=ground,
        labels=labels,
        eps=float(eps),
        min_points=int(min_points),
        candidates=candidates,
        assigned=assigned,
        distance=dist,
        angle=ang,
        boxes=tuple(tuple(b) for b in box_list),
    )


def _extend(candidates, extent, scene, shot, boxes, assigned, points, normals, labels, hits, eps, min_points, fit_method):
    """The candidates assigned to a keyframe with the cylinder of ``extent`` (the others
    keep the cylinder of their hits: nobody asked for them, and completing is not free)."""
    if extent == "hits":
        return candidates
    out = list(candidates)
    has_ids = getattr(scene, "object_vertices", None) is not None
    spacing = float(np.min(hits.spacing))
    aspect = shot.resolution[0] / shot.resolution[1]
    for j in np.unique(assigned[assigned >= 0]):
        c = candidates[j]
        mode = extent
        if mode == "auto":
            mode = "object" if has_ids and c.object_id >= 0 else "views"
        name = f"cluster {c.label}"
        if mode == "object":
            if c.object_id < 0:
                raise IdentifyError(f"identify: extent='object' but {name} has no object id (the scene has none); use extent='views'")
            target = object_cylinder(scene, c.object_id, method=fit_method, min_size=spacing, name=name)
        else:
            mine = np.flatnonzero(assigned == j)
            views = [(shot.keyframes[i], boxes[i], shot.fov_y, aspect) for i in mine]
            member = labels == c.label
            target, _ = complete_cylinder(
                scene, points[member], views, spacing=float(np.min(hits.spacing[mine])), seed_normals=normals[member],
                max_eps=eps, min_points=min_points, method=fit_method, name=name,
            )
            if c.object_id >= 0:
                target = dataclasses.replace(target, object_id=c.object_id)
        out[j] = dataclasses.replace(c, target=target, extent=mode)
    return tuple(out)


def identify_targets(shot: Shot, scene, boxes: Sequence | str | None = None, **options) -> Shot:
    """The shot with every keyframe's ``target`` set by :func:`identify` (same options);
    use :func:`identify` for the report table."""
    return identify(shot, scene, boxes, **options).shot
