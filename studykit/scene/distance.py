"""Exact distances to a scene's triangles, distance grids (ESDF) and line-of-sight samples.

* :func:`distance`, :func:`signed_distance`, :func:`nearest` — exact queries on the whole mesh
  (open3d ``RaycastingScene.compute_distance`` / ``compute_closest_points``, float32 like the
  ray casts). The *sign* is ours, not open3d's ``compute_signed_distance``: that one counts ray
  crossings, which the example scenes break (buildings have no floor, towers are several
  overlapping closed parts, the ground is one open sheet). A point is inside when it lies
  below the terrain (:meth:`Scene.ground_height`) or when most of five rays (up and four
  horizontal) first meet the *back* of a non-terrain triangle — the meshes are wound outwards
  (checked on the example scenes: 99.7 % of hits from outside meet a front face).
* :class:`DistanceGrid` / :func:`distance_grid` — the signed distance sampled on a regular
  grid over a region (a shot's corridor plus a margin), cached per (scene fingerprint,
  region, resolution) in memory and optionally on disk; evaluated as a cubic B-spline that
  interpolates the samples, in NumPy (:meth:`DistanceGrid.__call__`) and as a CasADi
  function with exact derivatives (:meth:`DistanceGrid.casadi`), both the same spline.
  CasADi 3.8's ``interpolant(..., "bspline")`` fits its coefficients with a dense solve (0.7 s
  for 12³ samples) and, with parametric values, refits them at every evaluation (1.3 s each),
  so the coefficients are computed here (SciPy's ``spline_filter``) and baked into a
  ``Function.bspline`` called through a ``never_inline`` wrapper (an SX call node), named by
  its :attr:`DistanceGrid.digest`. (The planner no longer puts a grid in its problem — that
  made every shot a new build — but searches its collision-free route on one; the scene
  enters the problem as per-stage linear data, :mod:`studykit.scene.corridor`.)
* :func:`sight_points` — samples on the camera-to-target segment that stop short of the
  target's own cylinder (Bonatti et al., JFR 2020: distance-field samples along the line of
  sight), and :func:`sight_clearance` — the exact clearance of that segment.

Points are (K, 3) m in the scene's world frame (x north, y up, z east).
"""

from __future__ import annotations

import collections
import dataclasses
import hashlib
import math
import threading
import weakref
from functools import cached_property
from pathlib import Path

import numpy as np

from ..errors import SceneError
from ._scene import _INVALID_ID, TERRAIN_KINDS, Scene

__all__ = [
    "Nearest",
    "distance",
    "signed_distance",
    "inside",
    "nearest",
    "DistanceGrid",
    "distance_grid",
    "grid_region",
    "clear_grid_cache",
    "sight_points",
    "sight_clearance",
]

# Directions of the inside vote: up and the four horizontal axes (never down: buildings
# have no floor, and the terrain has its own test).
_VOTE_DIRS = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])
_solids: "weakref.WeakKeyDictionary[Scene, object]" = weakref.WeakKeyDictionary()
_solids_lock = threading.Lock()


def _points(points, where: str) -> np.ndarray:
    p = np.asarray(points, dtype=float)
    if p.ndim == 1:
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != 3:
        raise SceneError(f"{where}: points must be (K, 3) m, got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise SceneError(f"{where}: points must be finite")
    return p


def _check_scene(scene, where: str) -> Scene:
    if not isinstance(scene, Scene):
        raise SceneError(f"{where}: scene must be a studykit.scene.Scene, got {type(scene).__name__}")
    return scene


def _tensor(p: np.ndarray):
    import open3d as o3d

    return o3d.core.Tensor.from_numpy(np.ascontiguousarray(p, dtype=np.float32))


def distance(scene: Scene, points) -> np.ndarray:
    """Unsigned distance (K,) m from each point to the nearest triangle of the scene."""
    _check_scene(scene, "distance")
    p = _points(points, "distance")
    return scene.raycaster.compute_distance(_tensor(p)).numpy().astype(np.float64)


@dataclasses.dataclass(frozen=True)
class Nearest:
    """Nearest scene geometry of K points: ``distance`` (K,) m (signed: negative inside),
    ``point`` (K, 3) m the closest point on the mesh, ``object_id`` (K,) its object."""

    distance: np.ndarray
    point: np.ndarray
    object_id: np.ndarray

    def object_names(self, scene: Scene) -> list[str]:
        return [scene.object(int(i)).name for i in self.object_id]


def _solid_caster(scene: Scene):
    """open3d scene of the non-terrain triangles (None when there are none), kept per scene."""
    with _solids_lock:
        if scene in _solids:
            return _solids[scene]
    import open3d as o3d

    mask = ~np.isin(scene.triangle_object, scene.object_ids(TERRAIN_KINDS))
    caster = None
    if mask.any():
        caster = o3d.t.geometry.RaycastingScene()
        caster.add_triangles(_tensor(scene.vertices), o3d.core.Tensor.from_numpy(np.ascontiguousarray(scene.triangles[mask], dtype=np.uint32)))
    with _solids_lock:
        _solids[scene] = caster
    return caster


def inside(scene: Scene, points) -> np.ndarray:
    """(K,) bool: the point lies below the terrain or inside a (closed, outward-wound) object."""
    _check_scene(scene, "inside")
    p = _points(points, "inside")
    ground = np.asarray(scene.ground_height(p[:, 0], p[:, 2]), dtype=float).reshape(-1)
    below = np.isfinite(ground) & (p[:, 1] < ground)
    caster = _solid_caster(scene)
    if caster is None:
        return below
    rays = np.concatenate([np.repeat(p, len(_VOTE_DIRS), axis=0), np.tile(_VOTE_DIRS, (len(p), 1))], axis=1)
    ans = caster.cast_rays(_tensor(rays))
    hit = np.isfinite(ans["t_hit"].numpy()) & (ans["primitive_ids"].numpy() != _INVALID_ID)
    back = hit & (np.sum(ans["primitive_normals"].numpy() * rays[:, 3:], axis=1) > 0)
    votes = back.reshape(len(p), len(_VOTE_DIRS)).sum(axis=1)
    return below | (votes > len(_VOTE_DIRS) // 2)


def signed_distance(scene: Scene, points) -> np.ndarray:
    """Distance (K,) m to the nearest triangle, negative for points :func:`inside` geometry."""
    d = distance(scene, points)
    return np.where(inside(scene, points), -d, d)


def nearest(scene: Scene, points) -> Nearest:
    """The closest scene point and object of each point, with the signed distance."""
    _check_scene(scene, "nearest")
    p = _points(points, "nearest")
    ans = scene.raycaster.compute_closest_points(_tensor(p))
    q = ans["points"].numpy().astype(np.float64)
    prim = ans["primitive_ids"].numpy().astype(np.int64)
    d = np.linalg.norm(p - q, axis=1)
    d = np.where(inside(scene, p), -d, d)
    return Nearest(distance=d, point=q, object_id=scene.triangle_object[prim].astype(np.int64))


# --- distance grids ------------------------------------------------------------------------


def grid_region(points, margin_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned box ``(lo (3,), hi (3,))`` m around ``points`` (K, 3), grown by ``margin_m``."""
    p = _points(points, "grid_region")
    if not (math.isfinite(margin_m) and margin_m >= 0):
        raise SceneError(f"grid_region: margin_m must be a finite number >= 0, got {margin_m!r}")
    return p.min(axis=0) - margin_m, p.max(axis=0) + margin_m


@dataclasses.dataclass(frozen=True, eq=False)
class DistanceGrid:
    """The signed distance (m) sampled at ``origin + spacing_m · (i, j, k)``.

    ``values`` (nx, ny, nz) m; ``fingerprint`` of the scene it was computed on. Between the
    samples the field is the cubic B-spline through them; it is valid (and evaluated) inside
    :attr:`lo`..:attr:`hi`, one cell in from the outer samples."""

    origin: np.ndarray
    spacing_m: float
    values: np.ndarray
    fingerprint: str

    def __post_init__(self) -> None:
        v = np.asarray(self.values, dtype=float)
        if v.ndim != 3 or min(v.shape) < 4:
            raise SceneError(f"DistanceGrid: values must be (nx, ny, nz) with every size >= 4, got {v.shape}")
        object.__setattr__(self, "values", v)
        object.__setattr__(self, "origin", np.asarray(self.origin, dtype=float).reshape(3))
        if not (self.spacing_m > 0 and math.isfinite(self.spacing_m)):
            raise SceneError(f"DistanceGrid: spacing_m must be > 0, got {self.spacing_m!r}")

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(int(n) for n in self.values.shape)

    @property
    def lo(self) -> np.ndarray:
        """(3,) m lower corner of the valid region."""
        return self.origin + self.spacing_m

    @property
    def hi(self) -> np.ndarray:
        """(3,) m upper corner of the valid region."""
        return self.origin + self.spacing_m * (np.array(self.shape) - 2)

    @cached_property
    def digest(self) -> str:
        """SHA-256 (hex, 16 digits) of the samples, origin and spacing: names the grid in a
        problem cache key."""
        h = hashlib.sha256(np.ascontiguousarray(self.values).tobytes())
        h.update(np.ascontiguousarray(self.origin).tobytes())
        h.update(repr(float(self.spacing_m)).encode())
        return h.hexdigest()[:16]

    @cached_property
    def coefficients(self) -> np.ndarray:
        """Cubic B-spline coefficients (nx, ny, nz) that interpolate :attr:`values`."""
        from scipy import ndimage

        return ndimage.spline_filter(self.values, order=3, mode="mirror")

    def index(self, points) -> np.ndarray:
        """Grid coordinates (K, 3) of points (K, 3) m, clamped into the valid region."""
        g = (_points(points, "DistanceGrid") - self.origin) / self.spacing_m
        return np.clip(g, 1.0, np.array(self.shape, float) - 2.0)

    def contains(self, points) -> np.ndarray:
        """(K,) bool: the points lie in the valid region."""
        p = _points(points, "DistanceGrid.contains")
        return np.all((p >= self.lo) & (p <= self.hi), axis=1)

    def __call__(self, points) -> np.ndarray:
        """The interpolated signed distance (K,) m (points outside the valid region are
        clamped onto its border, as in :meth:`casadi`)."""
        from scipy import ndimage

        return ndimage.map_coordinates(self.coefficients, self.index(points).T, order=3, mode="mirror", prefilter=False)

    def casadi(self):
        """CasADi ``Function`` ``d(p (3,)) -> m``: the same spline (exact first and second
        derivatives), callable on SX and MX; points clamped into the valid region."""
        with _fn_lock:
            fn = _casadi_fns.get(self.digest)
            if fn is None:
                fn = self._build_casadi()
                _casadi_fns[self.digest] = fn
                while len(_casadi_fns) > _GRID_CACHE_SIZE:
                    _casadi_fns.popitem(last=False)
            return fn

    def _build_casadi(self):
        import casadi as ca

        # cubic B-spline basis i centred on sample i: knots -2 .. n+1 (valid on [1, n-2])
        knots = [list(np.arange(-2.0, n + 2.0)) for n in self.shape]
        spline = ca.Function.bspline(f"esdf_{self.digest}", knots, self.coefficients.ravel(order="F").tolist(), [3, 3, 3], 1, {})
        p = ca.MX.sym("p", 3)
        lo_idx = ca.DM([1.0, 1.0, 1.0])
        hi_idx = ca.DM([float(n - 2) for n in self.shape])
        g = ca.fmin(ca.fmax((p - ca.DM(self.origin)) / self.spacing_m, lo_idx), hi_idx)
        return ca.Function(f"distance_{self.digest}", [p], [spline(g)], ["p"], ["d"], {"never_inline": True})


_GRID_CACHE_SIZE = 16
_grids: "collections.OrderedDict[tuple, DistanceGrid]" = collections.OrderedDict()
_grid_lock = threading.Lock()
_casadi_fns: "collections.OrderedDict[str, object]" = collections.OrderedDict()
_fn_lock = threading.Lock()


def clear_grid_cache() -> None:
    """Forget the grids (and their CasADi functions) kept in memory."""
    with _grid_lock:
        _grids.clear()
    with _fn_lock:
        _casadi_fns.clear()


def distance_grid(scene: Scene, lo, hi, resolution_m: float = 2.0, *, cache_dir: str | Path | None = None) -> DistanceGrid:
    """The signed distance grid of ``scene`` over the box ``lo``..``hi`` (3,) m at
    ``resolution_m``, with one extra sample beyond the box on every side (the spline's valid
    region covers the box). Cached in memory per (scene fingerprint, region, resolution);
    with ``cache_dir`` also as ``esdf-<key>.npz`` there."""
    _check_scene(scene, "distance_grid")
    lo = np.asarray(lo, dtype=float).reshape(3)
    hi = np.asarray(hi, dtype=float).reshape(3)
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi > lo)):
        raise SceneError(f"distance_grid: region must have finite lo < hi, got lo={lo.tolist()}, hi={hi.tolist()}")
    if not (isinstance(resolution_m, (int, float)) and math.isfinite(resolution_m) and resolution_m > 0):
        raise SceneError(f"distance_grid: resolution_m must be a number > 0, got {resolution_m!r}")
    res = float(resolution_m)
    # snap the region outwards to the resolution, so nearby regions share grids
    origin = np.floor(lo / res) * res - res
    shape = np.maximum(np.ceil((hi - origin) / res).astype(int) + 2, 4)
    if int(np.prod(shape)) > 20_000_000:
        raise SceneError(f"distance_grid: {shape.tolist()} samples over {lo.round(1).tolist()}..{hi.round(1).tolist()} at {res} m is too many; raise resolution_m")
    fp = scene.fingerprint()
    key = (fp, tuple(np.round(origin, 6)), tuple(int(n) for n in shape), res)
    with _grid_lock:
        grid = _grids.get(key)
        if grid is not None:
            _grids.move_to_end(key)
            return grid
    path = None
    if cache_dir is not None:
        name = hashlib.sha256(repr(key).encode()).hexdigest()[:20]
        path = Path(cache_dir) / f"esdf-{name}.npz"
    grid = _load(path, fp) if path is not None and path.is_file() else None
    if grid is None:
        values = _grid_values(scene, origin, res, tuple(int(n) for n in shape))
        grid = DistanceGrid(origin=origin, spacing_m=res, values=values, fingerprint=fp)
        if path is not None:
            _save(path, grid)
    with _grid_lock:
        _grids[key] = grid
        while len(_grids) > _GRID_CACHE_SIZE:
            _grids.popitem(last=False)
    return grid


def _deepest_inside_m(scene: Scene) -> float:
    """An upper bound (m) of how far inside a non-terrain object a point can be from its
    surface: half the smallest side of the largest object's bounding box, plus 1 m."""
    ids = [o.id for o in scene.objects if o.kind not in TERRAIN_KINDS and np.any(scene.triangle_object == o.id)]
    if not ids:
        return 0.0
    return 1.0 + max(float(np.min(np.subtract(*scene.bounding_box(i)[::-1]))) / 2.0 for i in ids)


def _grid_values(scene: Scene, origin: np.ndarray, res: float, shape: tuple[int, int, int]) -> np.ndarray:
    """Signed distances on the grid. The same sign test as :func:`inside`, done cheaply: the
    terrain height once per grid column, the ray vote only where a point is near enough to a
    surface to be inside an object at all."""
    axes = [origin[i] + res * np.arange(shape[i]) for i in range(3)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    d = distance(scene, pts).reshape(shape)
    gx, gz = np.meshgrid(axes[0], axes[2], indexing="ij")
    ground = np.asarray(scene.ground_height(gx, gz), dtype=float).reshape(shape[0], 1, shape[2])
    inside_ = np.isfinite(ground) & (axes[1][None, :, None] < ground)
    near = (d < _deepest_inside_m(scene)) & ~inside_
    if near.any():
        inside_[near] = inside(scene, pts.reshape(shape + (3,))[near])
    return np.where(inside_, -d, d)


def _save(path: Path, grid: DistanceGrid) -> None:
    from .._atomic import atomic_path

    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, origin=grid.origin, spacing_m=grid.spacing_m, values=grid.values, fingerprint=grid.fingerprint)


def _load(path: Path, fingerprint: str) -> DistanceGrid | None:
    try:
        with np.load(path, allow_pickle=False) as data:
            if str(data["fingerprint"]) != fingerprint:
                return None
            return DistanceGrid(origin=data["origin"], spacing_m=float(data["spacing_m"]), values=data["values"], fingerprint=fingerprint)
    except (OSError, KeyError, ValueError):
        return None  # a damaged cache file is recomputed (and overwritten)


# --- line of sight ---------------------------------------------------------------------------


def sight_points(camera, target_center, target_radius, n: int = 8, stop_m: float = 1.5) -> np.ndarray:
    """``n`` samples (…, n, 3) m on the segment from ``camera`` (…, 3) to the target centre,
    spread evenly over the part that is more than ``target_radius + stop_m`` horizontally
    from the target's axis (the target's own object lies within its radius, so samples there
    would "see" the target as its own occluder). With the camera already that close, all
    samples sit at the camera."""
    cam = np.asarray(camera, dtype=float)
    c = np.asarray(target_center, dtype=float)
    seg = c - cam
    horiz = np.hypot(seg[..., 0], seg[..., 2])
    reach = np.clip(1.0 - (np.asarray(target_radius, float) + stop_m) / np.maximum(horiz, 1e-9), 0.0, 1.0)
    frac = (np.arange(n) + 0.5) / n
    return cam[..., None, :] + (reach[..., None] * frac)[..., :, None] * seg[..., None, :]


def sight_clearance(scene: Scene, camera, target_center, target_radius, n: int = 16, stop_m: float = 1.5) -> np.ndarray:
    """Smallest exact signed distance (…,) m of the :func:`sight_points` of each line of sight."""
    pts = sight_points(camera, target_center, target_radius, n, stop_m)
    flat = pts.reshape(-1, 3)
    return signed_distance(scene, flat).reshape(pts.shape[:-1]).min(axis=-1)
