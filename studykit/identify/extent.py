"""How far a target reaches: from the box hits of one cluster to the whole object's cylinder.

The hits of a user's box lie on the surfaces the keyframes *see*: one or two faces of a
building, the near half of a tree. A cylinder fitted to them (the paper's Appendix F,
``extent="hits"``) is too thin and sits in front of the object: a face-on square tower gets
half its radius, off-centre by half a side (IoU < 0.5). Two ways to the whole object:

- ``extent="object"`` — the mesh has object ids: the cylinder of every vertex of the object
  the cluster lies on (:func:`object_cylinder`, ``Scene.object_vertices``);
- ``extent="views"`` — no ids (photogrammetry): :func:`complete_cylinder` looks at the
  cluster from more sides. Parallel rays from ``n_azimuth`` directions at each of the
  ``elevations`` and from straight above are cast at a sphere around the cluster (1.5 × its
  radius, at least 1.2 × its horizontal extent: the back of a face seen head-on); the new hits are kept where every keyframe assigned to the target
  sees them inside its box (widened by ``box_margin`` = 15 % of its size each side: a box
  drawn 10 % too tight still holds the object, whose far side projects inside its near
  side's outline), in front of it and not more than
  ``depth_factor`` × the box's width behind the cluster's front — the union of views bounded
  by the intersection of the users' frusta. The seed cluster is cut the same way (DBSCAN
  joins a tree to the hill behind it). Ground hits (normal within 15° of
  vertical, within eps of the lowest hit) go, from the new hits and the seed; DBSCAN (eps 3 ×
  the grid step, as for the box hits) on the seed cluster plus the new hits keeps the components that hold at least ``seed_share`` of the
  seed points: the faces the keyframes did not see join the faces they did where the
  surfaces touch, and a neighbour across a street does not. Then the bottom is extended to
  the ground found below the footprint (rays cast down around it) when the gap is less than
  ``ground_gap`` = 1.5 × the cylinder's height: objects stand on the ground, and hits rarely
  reach their foot (occluded by what stands in front, or a tree's trunk apart from its crown
  and as long as it); a larger gap is taken as real (something on a roof, a deck over a
  valley).
- ``extent="auto"`` (default of :func:`~studykit.identify.identify`): ``object`` for a
  cluster with an object id on a scene with ``object_vertices``, otherwise ``views``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from ..errors import IdentifyError
from ..geometry import forward, project_world
from ..shot import Keyframe, Target
from .cluster import cluster_hits
from .cylinder import fit_cylinder

__all__ = ["EXTENTS", "complete_cylinder", "object_cylinder"]

#: Cylinder extents: ``auto``, ``hits`` (the paper's: the box hits only), ``object`` (the
#: whole object, needs object ids), ``views`` (completed from more views, no ids needed).
EXTENTS = ("auto", "hits", "object", "views")

_GROUND_COS = math.cos(math.radians(15.0))
_UP = np.array([0.0, 1.0, 0.0])


def object_cylinder(scene, object_id: int, *, method: str = "appendix-f", min_size: float = 1e-3, name=None) -> Target:
    """The cylinder (``fit_cylinder`` with ``method``) of every vertex of scene object
    ``object_id`` — the whole object, not only what the boxes saw."""
    vertices = getattr(scene, "object_vertices", None)
    if vertices is None:
        raise IdentifyError("extent='object' needs a scene with object ids (Scene.object_vertices); use extent='views'")
    bounding = getattr(scene, "bounding_cylinder", None)
    if method == "appendix-f" and bounding is not None:
        # the scene's own cylinder of the object is the same rule (and breaks ties between
        # equally distant vertex pairs of a rectangular plan the scene's way)
        return dataclasses.replace(bounding(int(object_id)), name=name, object_id=int(object_id))
    return fit_cylinder(vertices(int(object_id)), method=method, min_size=min_size, name=name, object_id=int(object_id))


def _plane_basis(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors perpendicular to unit ``d`` (and to each other)."""
    helper = _UP if abs(d[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    a = np.cross(d, helper)
    a /= np.linalg.norm(a)
    return a, np.cross(d, a)


def _view_directions(n_azimuth: int, elevations: Sequence[float]) -> np.ndarray:
    """Unit directions (n, 3) *from* the cluster *to* the virtual viewpoints (+ straight up)."""
    out = [_UP.copy()]
    for el in elevations:
        for k in range(n_azimuth):
            out.append(-forward(2.0 * math.pi * k / n_azimuth, -float(el)))
    return np.asarray(out, float)


def _cast(scene, origins: np.ndarray, directions: np.ndarray):
    hits = scene.cast(np.ascontiguousarray(origins, float), np.ascontiguousarray(directions, float))
    dist = np.asarray(hits.distance, float)
    ok = np.isfinite(dist)
    return np.asarray(hits.point, float)[ok], np.asarray(hits.normal, float)[ok]


def _in_views(points: np.ndarray, seed: np.ndarray, views, margin: float, depth_factor: float) -> np.ndarray:
    """Which points (n, 3) every view ``(keyframe, box, fov_y, aspect)`` sees inside its box
    widened by ``margin`` × its size on each side, in front of the camera and at most
    ``depth_factor`` × the box's width (m, at the seed's median depth) behind the nearest
    seed point: an object is about as deep as it is wide, the hill behind a tree is not."""
    keep = np.ones(len(points), dtype=bool)
    for kf, box, fov_y, aspect in views:
        u, v, depth = project_world(points, kf.position, kf.yaw, kf.pitch, fov_y, aspect)
        u0, v0, u1, v1 = box
        mu, mv = margin * (u1 - u0), margin * (v1 - v0)
        keep &= (depth > 0) & (u >= u0 - mu) & (u <= u1 + mu) & (v >= v0 - mv) & (v <= v1 + mv)
        su, sv, sd = project_world(seed, kf.position, kf.yaw, kf.pitch, fov_y, aspect)
        mine = (sd > 0) & (su >= u0) & (su <= u1) & (sv >= v0) & (sv <= v1)
        if np.any(mine):
            near, middle = np.percentile(sd[mine], [2.0, 50.0])
            ty = math.tan(fov_y / 2.0)
            width = max((u1 - u0) * aspect * ty, (v1 - v0) * ty) * middle
            keep &= depth <= near + depth_factor * width
    return keep


def _ground_below(scene, target: Target, spacing: float) -> float | None:
    """Height (m) of the lowest surface below a ring around the cylinder's foot (1.3 × its
    radius, 8 rays cast down from above its top); None when the rays hit nothing."""
    angles = np.linspace(0.0, 2.0 * math.pi, 8, endpoint=False)
    r = 1.3 * target.radius + spacing
    origins = np.stack(
        [target.center[0] + r * np.cos(angles), np.full(8, target.top[1] + 1.0), target.center[2] + r * np.sin(angles)], axis=1
    )
    points, _ = _cast(scene, origins, np.broadcast_to(-_UP, origins.shape))
    return float(points[:, 1].min()) if len(points) else None


def complete_cylinder(
    scene,
    seed_points,
    views: Sequence[tuple[Keyframe, tuple, float, float]],
    *,
    spacing: float,
    seed_normals=None,
    max_eps: float | None = None,
    min_points: int = 8,
    method: str = "appendix-f",
    n_azimuth: int = 8,
    elevations: Sequence[float] = (math.radians(15.0), math.radians(45.0)),
    box_margin: float = 0.15,
    depth_factor: float = 1.5,
    seed_share: float = 0.1,
    max_rays: int = 60000,
    to_ground: bool = True,
    ground_gap: float = 1.5,
    name: str | None = None,
) -> tuple[Target, np.ndarray]:
    """The cylinder of the object a cluster ``seed_points`` (n, 3) lies on, completed from
    more views (module docstring); ``views``: ``(keyframe, screen box, fov_y rad, aspect)``
    of the keyframes assigned to it; ``spacing`` (m) wanted between new hits (the grid is
    coarser when ``max_rays`` would not cover the sphere); ``seed_normals`` (n, 3) the hits'
    normals (for the ground rule; without them the seed keeps its flat low hits);
    ``min_points``: DBSCAN's, whose eps is 3 × the grid step (as for the box hits,
    :mod:`~studykit.identify.cluster`) but at most ``max_eps`` (the box hits' eps: a coarse
    grid over a big object must not join it to its neighbours). Returns the Target and the points (m, 3) it was
    fitted to."""
    seed = np.asarray(seed_points, float).reshape(-1, 3)
    if len(seed) == 0:
        raise IdentifyError("complete_cylinder: the cluster has no points")
    if not spacing > 0:
        raise IdentifyError(f"complete_cylinder: spacing must be > 0 m, got {spacing}")
    seed_n = None if seed_normals is None else np.asarray(seed_normals, float).reshape(-1, 3)
    centre = 0.5 * (seed.min(axis=0) + seed.max(axis=0))
    # far enough to see the back of a face seen head-on (its width behind its centre)
    size = float(np.max(np.linalg.norm(seed - centre, axis=1)))
    width = float(np.hypot(*(seed.max(axis=0) - seed.min(axis=0))[[0, 2]]))
    reach = max(1.5 * size, 1.2 * width, 10.0 * spacing)
    dirs = _view_directions(n_azimuth, elevations)
    per_view = max_rays // len(dirs)
    n_side = int(np.clip(math.ceil(2.0 * reach / spacing), 8, max(8, int(math.sqrt(per_view)))))
    step = 2.0 * reach / (n_side - 1)
    eps = 3.0 * step if max_eps is None else min(3.0 * step, float(max_eps))
    grid = np.linspace(-reach, reach, n_side)
    ga, gb = (g.ravel() for g in np.meshgrid(grid, grid))
    inside = ga**2 + gb**2 <= reach**2
    ga, gb = ga[inside], gb[inside]
    origins, directions = [], []
    for d in dirs:
        a, b = _plane_basis(d)
        # parallel rays from a plane 4 reaches out, aimed back through the sphere
        origins.append(centre + 4.0 * reach * d + ga[:, None] * a + gb[:, None] * b)
        directions.append(np.broadcast_to(-d, (len(ga), 3)))
    points, normals = _cast(scene, np.concatenate(origins), np.concatenate(directions))
    near = np.linalg.norm(points - centre, axis=1) <= reach
    points, normals = points[near], normals[near]
    if len(points):
        keep = _in_views(points, seed, views, box_margin, depth_factor)
        points, normals = points[keep], normals[keep]
    # the seed too: DBSCAN joins what touches, a box holds what lies behind its target
    seed_kept = _in_views(seed, seed, views, box_margin, depth_factor)
    low = float(min(points[:, 1].min() if len(points) else math.inf, seed[:, 1].min()))
    if seed_n is not None:
        # flat hits near the lowest are ground: pavements, a courtyard joined to the target
        seed_kept &= ~((np.abs(seed_n[:, 1]) >= _GROUND_COS) & (seed[:, 1] <= low + eps))
    if np.count_nonzero(seed_kept) >= min_points:
        seed = seed[seed_kept]
    if len(points):
        ground = (np.abs(normals[:, 1]) >= _GROUND_COS) & (points[:, 1] <= low + eps)
        points = points[~ground]
    cloud = np.concatenate([seed, points])
    labels = cluster_hits(cloud, eps, min_points)
    seed_labels = labels[: len(seed)]
    found, counts = np.unique(seed_labels[seed_labels >= 0], return_counts=True)
    chosen = found[counts >= seed_share * len(seed)]
    members = np.isin(labels, chosen) if len(chosen) else np.zeros(len(cloud), dtype=bool)
    members[: len(seed)] = True  # the cluster itself always belongs to its object
    fitted = cloud[members]
    target = fit_cylinder(fitted, method=method, min_size=min(spacing, 1.0), name=name)
    if to_ground:
        ground = _ground_below(scene, target, spacing)
        bottom, top = float(target.bottom[1]), float(target.top[1])
        if ground is not None and 0.0 < bottom - ground < ground_gap * (top - bottom):
            height = top - ground
            centre_t = np.array([target.center[0], ground + height / 2.0, target.center[2]])
            target = Target(center=centre_t, radius=target.radius, height=height, name=name)
    return target, fitted
