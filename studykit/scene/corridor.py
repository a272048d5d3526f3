r"""Convex safe corridors: the scene's clearance as linear data per stage.

* :class:`SurfaceSample` / :func:`surface_sample` — points on the scene's surfaces with their
  outward normals and a KD-tree: every non-terrain triangle at ``spacing_m`` (a barycentric
  lattice, kept per scene), the terrain as its height field on a ``spacing_m`` grid over a
  region (kept per scene fingerprint, region and spacing; the example terrains are 73 km²,
  too much to sample whole).
* :func:`safe_corridors` — for each segment ``[a_k, b_k]`` (a stage's guessed motion) up to
  ``M`` half-planes ``n_j·p ≥ β_j`` (greedy safe flight corridor, as Liu et al., RA-L 2017):
  take the sample point ``q`` nearest to the segment, at its closest segment point ``s*``
  the unit normal ``n = (s* − q)/‖s* − q‖`` and ``β = n·q + c``; drop every sample with
  ``n·x ≤ n·q + cover`` (any ``p`` with ``n·p ≥ n·q + c`` is at least ``c − cover`` from
  it); repeat on what is left within ``reach_m``. Because ``s*`` is the closest point of a convex segment,
  ``(x − s*)·(s* − q) ≥ 0`` on all of it: a segment that is ``c`` clear of the samples lies in
  its own corridor. Unused planes are ``n = 0, β = −1`` (always true).

Points are (K, 3) m in the scene's world frame (x north, y up, z east).
"""

from __future__ import annotations

import collections
import dataclasses
import math
import threading

import numpy as np

from ..errors import SceneError
from ._scene import TERRAIN_KINDS, Scene

__all__ = ["SurfaceSample", "surface_sample", "safe_corridors", "clear_sample_cache", "INACTIVE_PLANE"]

#: An unused half-plane: ``0·p ≥ −1`` holds everywhere.
INACTIVE_PLANE = np.array([0.0, 0.0, 0.0, -1.0])
_CACHE_SIZE = 8
_objects: "collections.OrderedDict[tuple, tuple]" = collections.OrderedDict()
_samples: "collections.OrderedDict[tuple, SurfaceSample]" = collections.OrderedDict()
_lock = threading.Lock()


@dataclasses.dataclass(frozen=True, eq=False)
class SurfaceSample:
    """``points`` (K, 3) m on the scene's surfaces, ``normals`` (K, 3) outward unit normals,
    ``spacing_m`` the largest gap between neighbouring samples on a triangle (a point of the
    surface is within ``spacing_m / √3`` of a sample)."""

    points: np.ndarray
    normals: np.ndarray
    spacing_m: float

    @property
    def tree(self):
        t = self.__dict__.get("_tree")
        if t is None:
            from scipy.spatial import cKDTree

            t = cKDTree(self.points)
            object.__setattr__(self, "_tree", t)
        return t


def clear_sample_cache() -> None:
    """Forget the surface samples kept in memory."""
    with _lock:
        _objects.clear()
        _samples.clear()


def _lattice(v: np.ndarray, tris: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Barycentric lattice points of every triangle with edge steps ≤ ``spacing``, and the
    triangles' unit normals (winding order)."""
    a, b, c = v[tris[:, 0]], v[tris[:, 1]], v[tris[:, 2]]
    nrm = np.cross(b - a, c - a)
    length = np.linalg.norm(nrm, axis=1)
    ok = length > 1e-12
    a, b, c, nrm = a[ok], b[ok], c[ok], nrm[ok] / length[ok, None]
    edge = np.max(np.stack([np.linalg.norm(b - a, axis=1), np.linalg.norm(c - b, axis=1), np.linalg.norm(a - c, axis=1)]), axis=0)
    k = np.maximum(np.ceil(edge / spacing).astype(int), 1)
    pts, nrms = [], []
    for kk in np.unique(k):
        sel = k == kk
        i, j = np.meshgrid(np.arange(kk + 1), np.arange(kk + 1), indexing="ij")
        keep = i + j <= kk
        u, w = (i[keep] / kk)[None, :, None], (j[keep] / kk)[None, :, None]
        p = a[sel][:, None] + u * (b[sel] - a[sel])[:, None] + w * (c[sel] - a[sel])[:, None]
        pts.append(p.reshape(-1, 3))
        nrms.append(np.repeat(nrm[sel], p.shape[1], axis=0))
    if not pts:
        return np.zeros((0, 3)), np.zeros((0, 3))
    return np.concatenate(pts), np.concatenate(nrms)


def _object_points(scene: Scene, spacing: float, fp: str) -> SurfaceSample:
    key = (fp, spacing)
    with _lock:
        hit = _objects.get(key)
        if hit is not None:
            return hit
    mask = ~np.isin(scene.triangle_object, scene.object_ids(TERRAIN_KINDS))
    out = SurfaceSample(*_lattice(np.asarray(scene.vertices, float), np.asarray(scene.triangles)[mask], spacing), spacing_m=spacing)
    with _lock:
        _objects[key] = out
        while len(_objects) > _CACHE_SIZE:
            _objects.popitem(last=False)
    return out


def _terrain_points(scene: Scene, lo: np.ndarray, hi: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    xs = np.arange(lo[0], hi[0] + spacing / 2, spacing)
    zs = np.arange(lo[2], hi[2] + spacing / 2, spacing)
    gx, gz = np.meshgrid(xs, zs, indexing="ij")
    y = np.asarray(scene.ground_height(gx, gz), float)
    dy_dx, dy_dz = np.gradient(np.where(np.isfinite(y), y, np.nanmin(y) if np.isfinite(y).any() else 0.0), spacing, spacing)
    n = np.stack([-dy_dx, np.ones_like(y), -dy_dz], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    ok = np.isfinite(y)
    return np.stack([gx, y, gz], axis=-1)[ok], n[ok]


def surface_sample(scene: Scene, lo, hi, spacing_m: float = 1.0) -> tuple[SurfaceSample, SurfaceSample]:
    """Samples every ``spacing_m`` of ``scene``'s non-terrain surfaces (all of them, kept per
    scene) and of its terrain over the box ``lo``..``hi`` (3,) m (x and z used; snapped
    outwards to 50 m; kept per region): ``(objects, terrain)``."""
    if not isinstance(scene, Scene):
        raise SceneError(f"surface_sample: scene must be a studykit.scene.Scene, got {type(scene).__name__}")
    if not (isinstance(spacing_m, (int, float)) and math.isfinite(spacing_m) and spacing_m > 0):
        raise SceneError(f"surface_sample: spacing_m must be a number > 0, got {spacing_m!r}")
    lo = np.floor(np.asarray(lo, float).reshape(3) / 50.0) * 50.0
    hi = np.ceil(np.asarray(hi, float).reshape(3) / 50.0) * 50.0
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi >= lo)):
        raise SceneError(f"surface_sample: region must have finite lo <= hi, got {lo.tolist()}..{hi.tolist()}")
    fp = scene.fingerprint()
    key = (fp, tuple(lo[[0, 2]]), tuple(hi[[0, 2]]), float(spacing_m))
    objects = _object_points(scene, float(spacing_m), fp)
    with _lock:
        terrain = _samples.get(key)
        if terrain is not None:
            _samples.move_to_end(key)
            return objects, terrain
    terrain = SurfaceSample(*_terrain_points(scene, lo, hi, float(spacing_m)), spacing_m=float(spacing_m))
    with _lock:
        _samples[key] = terrain
        while len(_samples) > _CACHE_SIZE:
            _samples.popitem(last=False)
    return objects, terrain


def _closest_on_segments(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Closest point (K, 3) of segment ``a``-``b`` (3,) to each ``x`` (K, 3)."""
    ab = b - a
    L2 = float(ab @ ab)
    t = np.zeros(len(x)) if L2 < 1e-12 else np.clip((x - a) @ ab / L2, 0.0, 1.0)
    return a + t[:, None] * ab


def safe_corridors(samples, a, b, clearance_m: float, n_planes: int, reach_m: float = 15.0, cover_m: float = 0.0,
                   min_clearance_m: float | None = None) -> np.ndarray:
    """Half-planes (S, n_planes, 4) ``[n (3), β]`` of the corridor of each segment
    ``a[k]``–``b[k]`` (S, 3) (see the module docstring) among the points of ``samples`` (one
    :class:`SurfaceSample` or several): every point ``p`` with ``n_j·p ≥ β_j`` for all j is at
    least ``clearance_m − cover_m`` from every sample within ``reach_m`` of the segment that
    the planes cover. ``cover_m``: a plane also covers the samples up to that far in front of
    it (so that gently sloping terrain takes one plane, not all of them).
    ``min_clearance_m`` (≤ ``clearance_m``): a segment closer than ``clearance_m`` but at
    least this clear gets its plane through its closest point instead (``β = n·s*``), so that
    it stays inside its own corridor (a fixed keyframe between the two distances keeps its
    problem feasible)."""
    samples = (samples,) if isinstance(samples, SurfaceSample) else tuple(samples)
    a = np.asarray(a, float).reshape(-1, 3)
    b = np.asarray(b, float).reshape(-1, 3)
    out = np.tile(INACTIVE_PLANE, (len(a), n_planes, 1))
    floor = clearance_m if min_clearance_m is None else min(float(min_clearance_m), clearance_m)
    for k in range(len(a)):
        mid = (a[k] + b[k]) / 2
        radius = reach_m + clearance_m + np.linalg.norm(b[k] - a[k]) / 2
        parts = [(smp, np.asarray(smp.tree.query_ball_point(mid, radius), int)) for smp in samples]
        x = np.concatenate([smp.points[i] for smp, i in parts] + [np.zeros((0, 3))])
        nx = np.concatenate([smp.normals[i] for smp, i in parts] + [np.zeros((0, 3))])
        if x.shape[0] == 0:
            continue
        s = _closest_on_segments(x, a[k], b[k])
        d2 = np.sum((s - x) ** 2, axis=1)
        for j in range(n_planes):
            if x.shape[0] == 0:
                break
            i = int(np.argmin(d2))
            q, away = x[i], s[i] - x[i]
            dist = math.sqrt(d2[i])
            if dist > reach_m + clearance_m:
                break  # nothing near enough to matter
            n = away / dist if dist > 1e-6 else nx[i]
            if float(n @ nx[i]) < -0.2 and dist < clearance_m:
                n = nx[i]  # the segment is behind the face (inside geometry): out along the face's normal
            out[k, j, :3] = n
            out[k, j, 3] = float(n @ q) + min(clearance_m, max(floor, dist))
            keep = x @ n > float(n @ q) + cover_m + 1e-9
            x, nx, s, d2 = x[keep], nx[keep], s[keep], d2[keep]
    return out
