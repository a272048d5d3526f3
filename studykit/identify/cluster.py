"""Ground removal and DBSCAN clustering of the box hits (paper §5 step 3, second half).

**Ground.** A hit is ground when the object it hit has kind ``ground`` or ``road`` in the
scene's object table (``scene.objects``, entries with ``id`` and ``kind``). Hits without an
object id (scenes without an object table) fall back to a geometric rule: the surface normal
is within 15° of vertical *and* the point lies within ``ground_tolerance`` m (default 2 ×
the hit spacing) of the lowest hit of the same keyframe. Flat roofs pass the first test but
not the second.

**DBSCAN.** open3d's ``cluster_dbscan`` with

- ``eps = eps_factor × s``, with ``s`` the coarsest per-keyframe hit spacing
  (:attr:`BoxHits.spacing`, itself derived from the scene scale) and ``eps_factor = 3``:
  neighbouring hits on one surface are ``s`` apart (more on oblique walls, up to about 2 s at
  60° incidence), so 3 s keeps a surface connected while a street a few metres wide still
  separates two buildings;
- ``min_points = 8``: a disc of radius eps on a surface sampled every s holds ≈ π·3² ≈ 28
  hits, so 8 keeps the edge of a surface but drops a few stray hits (points in no cluster
  get the label −1 and are ignored).

**Object ids** (optional, :func:`group_by_object`). DBSCAN cannot separate objects that
touch (a tree on a hill, two buildings wall to wall), and it cuts one object into pieces
where its visible surfaces do not touch (a tree's trunk below the overhang of its crown, two
faces of a building seen from opposite sides). When the scene labels its triangles with
object ids, the hits DBSCAN kept (label ≥ 0) are regrouped by the object they lie on, so
DBSCAN only removes stray hits; groups smaller than ``min_points`` become noise. Hits
without an id (−1) keep their DBSCAN clusters, so scenes without ids get plain DBSCAN.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import IdentifyError
from .raycast import GROUND_KINDS, BoxHits

__all__ = ["GROUND_KINDS", "object_kinds", "ground_mask", "dbscan_parameters", "cluster_hits", "group_by_object"]

_GROUND_NORMAL_COS = math.cos(math.radians(15.0))


def object_kinds(scene) -> dict[int, str]:
    """``{object id: kind}`` from ``scene.objects`` (a list or dict of objects with ``id``
    and ``kind``); empty when the scene has no object table."""
    objs = getattr(scene, "objects", None)
    if objs is None:
        return {}
    items = objs.values() if isinstance(objs, dict) else objs
    out = {}
    for o in items:
        oid, kind = getattr(o, "id", None), getattr(o, "kind", None)
        if oid is not None and kind is not None:
            out[int(oid)] = str(kind)
    return out


def ground_mask(hits: BoxHits, kinds: dict[int, str], ground_tolerance: float | None = None) -> np.ndarray:
    """Boolean (M,): which hits are ground (see the module docstring)."""
    ground = np.zeros(len(hits), dtype=bool)
    ids = np.asarray(hits.object_id, dtype=np.int64)
    known = np.isin(ids, np.array(list(kinds), dtype=np.int64))
    if np.any(known):
        ground[known] = np.isin(ids[known], np.array([o for o, k in kinds.items() if k in GROUND_KINDS], dtype=np.int64))
    unknown = ~known
    if np.any(unknown):
        flat = hits.normals[:, 1] >= _GROUND_NORMAL_COS
        for k in np.unique(hits.keyframe[unknown]):
            sel = unknown & (hits.keyframe == k)
            tol = ground_tolerance if ground_tolerance is not None else 2.0 * float(hits.spacing[k])
            low = hits.points[sel, 1].min()
            ground[sel] = flat[sel] & (hits.points[sel, 1] <= low + tol)
    return ground


def dbscan_parameters(hits: BoxHits, eps_factor: float = 3.0, min_points: int = 8) -> tuple[float, int]:
    """``(eps m, min_points)`` for :func:`cluster_hits` from the hits' spacing."""
    if not eps_factor > 0:
        raise IdentifyError(f"dbscan_parameters: eps_factor must be > 0, got {eps_factor}")
    if min_points < 1:
        raise IdentifyError(f"dbscan_parameters: min_points must be >= 1, got {min_points}")
    s = float(np.max(hits.spacing)) if len(hits.spacing) else 0.0
    if not s > 0:
        raise IdentifyError("dbscan_parameters: the hits have no positive spacing; pass eps explicitly")
    return eps_factor * s, int(min_points)


def cluster_hits(points, eps: float, min_points: int) -> np.ndarray:
    """DBSCAN labels (M,) of points (M, 3) (open3d ``cluster_dbscan``; −1 = noise)."""
    import open3d as o3d

    p = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    if len(p) == 0:
        return np.zeros(0, dtype=int)
    if not eps > 0:
        raise IdentifyError(f"cluster_hits: eps must be > 0 m, got {eps}")
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p))
    labels = np.asarray(pc.cluster_dbscan(eps=float(eps), min_points=int(min_points), print_progress=False))
    return labels.astype(int)


def group_by_object(labels, object_id, min_points: int) -> np.ndarray:
    """Labels (M,): DBSCAN's clusters (``labels``, −1 noise) regrouped by ``object_id`` (M,)
    where it is ≥ 0 (see the module docstring). New labels are 0..n−1; groups with fewer
    than ``min_points`` hits get −1."""
    labels = np.asarray(labels, int)
    oid = np.asarray(object_id, int)
    out = np.full(len(labels), -1, dtype=int)
    ok = labels >= 0
    if not np.any(ok):
        return out
    # key: the object id for labelled objects, otherwise (−1 − DBSCAN label) — disjoint sets
    key = np.where(oid >= 0, oid, -1 - labels)[ok]
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    keep = counts >= min_points
    new = np.cumsum(keep) - 1
    out[ok] = np.where(keep[inverse], new[inverse], -1)
    return out
