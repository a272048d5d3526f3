"""The ``Scene``: one triangle mesh with a per-triangle object id, and ray queries on it.

Ray casting runs on open3d's ``RaycastingScene`` (Embree), built lazily on first use and
kept with the scene. open3d works in float32, so every importer re-centres real-world
coordinates near the origin before it builds a ``Scene`` (the offset goes in ``metadata``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from ..errors import SceneError
from ..shot import Target
from ._texture import SceneTextures

__all__ = ["KINDS", "MATERIALS", "TERRAIN_KINDS", "SceneObject", "Hits", "Scene"]

#: Kinds of scene objects.
KINDS = ("building", "tower", "water_tower", "church", "bridge", "tree", "hill", "ground", "road", "other")
#: Kinds that make up the terrain (``Scene.ground_height`` looks only at these).
TERRAIN_KINDS = ("ground", "hill", "road")
#: Surface materials the renderer knows (how an object's surfaces are shaded).
MATERIALS = ("plain", "facade", "roof", "water", "grass", "asphalt", "foliage", "metal", "stone")

# Kinds that are never a framing target on their own.
_BACKGROUND_KINDS = ("ground", "road")
# open3d's marker for "no hit" in geometry_ids / primitive_ids.
_INVALID_ID = 4294967295


def _color(value, where: str) -> np.ndarray:
    try:
        c = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise SceneError(f"{where} must be 3 numbers in [0, 1], got {value!r}") from None
    if c.shape != (3,) or not np.all(np.isfinite(c)) or np.any(c < 0) or np.any(c > 1):
        raise SceneError(f"{where} must be 3 numbers in [0, 1], got {value!r}")
    c.setflags(write=False)
    return c


@dataclasses.dataclass(frozen=True, eq=False)
class SceneObject:
    """Metadata of one scene object.

    ``id`` is the value in ``Scene.triangle_object``; ``kind`` one of :data:`KINDS`;
    ``color`` (3,) linear RGB in [0, 1]; ``material`` one of :data:`MATERIALS` (how the
    renderer shades it); ``landmark`` marks the distinct objects a shot is designed around.
    """

    id: int
    name: str
    kind: str
    color: np.ndarray
    material: str = "plain"
    landmark: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "id", int(self.id))
        if self.id < 0:
            raise SceneError(f"SceneObject {self.name!r}: id must be >= 0, got {self.id}")
        if self.kind not in KINDS:
            raise SceneError(f"SceneObject {self.name!r}: kind must be one of {KINDS}, got {self.kind!r}")
        if self.material not in MATERIALS:
            raise SceneError(
                f"SceneObject {self.name!r}: material must be one of {MATERIALS}, got {self.material!r}"
            )
        object.__setattr__(self, "color", _color(self.color, f"SceneObject {self.name!r}: color"))
        object.__setattr__(self, "landmark", bool(self.landmark))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SceneObject):
            return NotImplemented
        return (self.id, self.name, self.kind, self.material, self.landmark) == (
            other.id,
            other.name,
            other.kind,
            other.material,
            other.landmark,
        ) and np.array_equal(self.color, other.color)

    def __hash__(self) -> int:
        return hash((self.id, self.name, self.kind))


@dataclasses.dataclass(frozen=True, eq=False)
class Hits:
    """Results of casting K rays.

    ``distance`` (K,) m along the unit ray (inf on a miss); ``point`` (K, 3) m (NaN on a
    miss); ``normal`` (K, 3) unit geometric normal of the hit triangle, turned to face the
    ray's origin (NaN on a miss); ``object_id`` (K,) (-1 on a miss); ``triangle`` (K,)
    triangle index (-1 on a miss).
    """

    distance: np.ndarray
    point: np.ndarray
    normal: np.ndarray
    object_id: np.ndarray
    triangle: np.ndarray

    @property
    def hit(self) -> np.ndarray:
        """(K,) bool: the ray hit something."""
        return self.object_id >= 0

    def __len__(self) -> int:
        return len(self.distance)


def _rays_array(origins, directions, where: str) -> tuple[np.ndarray, np.ndarray]:
    o = np.asarray(origins, dtype=float)
    d = np.asarray(directions, dtype=float)
    if o.ndim == 1:
        o = o[None, :]
    if d.ndim == 1:
        d = d[None, :]
    try:
        o, d = np.broadcast_arrays(o, d)
    except ValueError:
        raise SceneError(f"{where}: origins {o.shape} and directions {d.shape} must both be (K, 3)") from None
    if o.ndim != 2 or o.shape[1] != 3:
        raise SceneError(f"{where}: origins and directions must be (K, 3), got {o.shape}")
    if not (np.all(np.isfinite(o)) and np.all(np.isfinite(d))):
        raise SceneError(f"{where}: origins and directions must be finite")
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    if np.any(norm == 0):
        raise SceneError(f"{where}: directions must be non-zero vectors")
    return o, d / norm


class Scene:
    """A triangle mesh with per-triangle object ids and per-object metadata.

    Primary arrays: ``vertices`` (V, 3) float64 m in the world frame (x north, y up, z east),
    ``triangles`` (F, 3) int32 vertex indices, ``triangle_object`` (F,) int32 object id of
    each triangle; ``objects`` a tuple of :class:`SceneObject`. Optional ``triangle_color``
    (F, 3) float in [0, 1] overrides the object colour per triangle (imported materials,
    roofs). ``textures`` (:class:`SceneTextures`, optional) adds images and per-corner texture
    coordinates (imported models); the colours stay the untextured fallback. ``metadata``
    holds provenance (source file, the offset removed on import, ...).
    The ray-casting structure, bounds and per-object vertex sets are derived lazily.
    """

    def __init__(
        self,
        vertices,
        triangles,
        triangle_object,
        objects: Iterable[SceneObject],
        *,
        name: str = "scene",
        triangle_color=None,
        metadata: Mapping[str, Any] | None = None,
        textures: SceneTextures | None = None,
    ) -> None:
        v = np.array(vertices, dtype=np.float64)
        f = np.array(triangles)
        fo = np.array(triangle_object)
        if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
            raise SceneError(f"scene {name!r}: vertices must be a non-empty (V, 3) array, got shape {v.shape}")
        if not np.all(np.isfinite(v)):
            raise SceneError(f"scene {name!r}: vertices contain NaN or inf")
        if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
            raise SceneError(f"scene {name!r}: triangles must be a non-empty (F, 3) array, got shape {f.shape}")
        if not np.issubdtype(f.dtype, np.integer):
            raise SceneError(f"scene {name!r}: triangles must hold integer vertex indices, got {f.dtype}")
        if f.min() < 0 or f.max() >= len(v):
            raise SceneError(
                f"scene {name!r}: triangle vertex indices must lie in [0, {len(v) - 1}], "
                f"got [{f.min()}, {f.max()}]"
            )
        if fo.shape != (len(f),) or not np.issubdtype(fo.dtype, np.integer):
            raise SceneError(
                f"scene {name!r}: triangle_object must be an integer array of shape ({len(f)},), got {fo.shape}"
            )
        objs = tuple(sorted(objects, key=lambda o: o.id))
        ids = [o.id for o in objs]
        if len(set(ids)) != len(ids):
            raise SceneError(f"scene {name!r}: object ids must be unique, got duplicates in {ids}")
        by_id = {o.id: o for o in objs}
        used = np.unique(fo)
        unknown = [int(i) for i in used if int(i) not in by_id]
        if unknown:
            raise SceneError(f"scene {name!r}: triangle_object refers to unknown object ids {unknown[:10]}")
        self.vertices = v
        self.triangles = f.astype(np.int32)
        self.triangle_object = fo.astype(np.int32)
        self.objects = objs
        self.name = str(name)
        self.metadata = dict(metadata or {})
        self._by_id = by_id
        self._by_name = {o.name: o for o in objs}
        if triangle_color is not None:
            tc = np.array(triangle_color, dtype=np.float32)
            if tc.shape != (len(f), 3) or not np.all(np.isfinite(tc)):
                raise SceneError(f"scene {name!r}: triangle_color must be a finite ({len(f)}, 3) array, got {tc.shape}")
            self._triangle_color = np.clip(tc, 0.0, 1.0)
        else:
            self._triangle_color = None
        if textures is not None:
            if not isinstance(textures, SceneTextures):
                raise SceneError(f"scene {name!r}: textures must be a SceneTextures, got {type(textures).__name__}")
            if len(textures.triangle_texture) != len(f):
                raise SceneError(f"scene {name!r}: textures cover {len(textures.triangle_texture)} triangles, "
                                 f"the mesh has {len(f)}")
        self.textures = textures
        for arr in (self.vertices, self.triangles, self.triangle_object):
            arr.setflags(write=False)
        self._raycaster = None
        self._terrain = None
        self._bounds: tuple[np.ndarray, np.ndarray] | None = None
        self._object_vertices: dict[int, np.ndarray] = {}

    def __getstate__(self) -> dict:
        # open3d's ray-casting structures do not pickle; they are rebuilt on first use (so a
        # Scene can travel to a worker process)
        state = self.__dict__.copy()
        state["_raycaster"] = None
        state["_terrain"] = None
        return state

    def __setstate__(self, state: dict) -> None:
        state.setdefault("textures", None)  # pickled before scenes had textures
        self.__dict__.update(state)

    # --- basic facts -------------------------------------------------------------------

    def __repr__(self) -> str:
        return (
            f"Scene({self.name!r}, {len(self.vertices)} vertices, {len(self.triangles)} triangles, "
            f"{len(self.objects)} objects)"
        )

    @property
    def n_triangles(self) -> int:
        return len(self.triangles)

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds ``(min (3,), max (3,))`` m of all vertices in use."""
        if self._bounds is None:
            used = self.vertices[np.unique(self.triangles)]
            lo, hi = used.min(axis=0), used.max(axis=0)
            lo.setflags(write=False)
            hi.setflags(write=False)
            self._bounds = (lo, hi)
        return self._bounds

    @property
    def triangle_color(self) -> np.ndarray:
        """(F, 3) float32 colour of every triangle (explicit, or its object's colour)."""
        if self._triangle_color is None:
            table = np.zeros((max(self._by_id) + 1, 3), dtype=np.float32)
            for o in self.objects:
                table[o.id] = o.color
            self._triangle_color = table[self.triangle_object]
        return self._triangle_color

    def object(self, object_id: int) -> SceneObject:
        """The object with this id (``SceneError`` naming the valid range if none)."""
        try:
            return self._by_id[int(object_id)]
        except (KeyError, TypeError, ValueError):
            raise SceneError(
                f"scene {self.name!r}: no object with id {object_id!r} "
                f"(ids are {self.objects[0].id}..{self.objects[-1].id})"
            ) from None

    def object_by_name(self, name: str) -> SceneObject:
        try:
            return self._by_name[name]
        except KeyError:
            some = ", ".join(sorted(self._by_name)[:12])
            raise SceneError(f"scene {self.name!r}: no object named {name!r} (some names: {some})") from None

    def object_ids(self, kind: str | Iterable[str] | None = None) -> tuple[int, ...]:
        """Ids of all objects, or of those of ``kind`` (a kind or several)."""
        if kind is None:
            return tuple(o.id for o in self.objects)
        kinds = (kind,) if isinstance(kind, str) else tuple(kind)
        bad = [k for k in kinds if k not in KINDS]
        if bad:
            raise SceneError(f"object_ids: kind must be one of {KINDS}, got {bad}")
        return tuple(o.id for o in self.objects if o.kind in kinds)

    def landmarks(self) -> tuple[int, ...]:
        """Ids of the distinct landmarks (never ground or road).

        Objects flagged ``landmark``; a scene without flags (an imported city) counts every
        non-ground, non-road object as one.
        """
        flagged = tuple(o.id for o in self.objects if o.landmark and o.kind not in _BACKGROUND_KINDS)
        if flagged:
            return flagged
        return tuple(o.id for o in self.objects if o.kind not in _BACKGROUND_KINDS)

    def object_vertices(self, object_id: int) -> np.ndarray:
        """(n, 3) m the vertices used by the object's triangles."""
        oid = self.object(object_id).id
        if oid not in self._object_vertices:
            tris = self.triangles[self.triangle_object == oid]
            if len(tris) == 0:
                raise SceneError(f"scene {self.name!r}: object {oid} ({self._by_id[oid].name!r}) has no triangles")
            self._object_vertices[oid] = self.vertices[np.unique(tris)]
        return self._object_vertices[oid]

    def bounding_box(self, object_id: int) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned box ``(min (3,), max (3,))`` m of one object."""
        pts = self.object_vertices(object_id)
        return pts.min(axis=0), pts.max(axis=0)

    def bounding_cylinder(self, object_id: int) -> Target:
        """Vertical bounding cylinder of one object as a :class:`~studykit.shot.Target`.

        Height spans the object's vertical extent; the radius is half the largest
        horizontal distance between two of its points (docs/design.md correction 5: the paper's
        Appendix F takes the whole spread, a diameter), found on the convex hull; the
        centre is the midpoint of that farthest pair at half height.
        """
        obj = self.object(object_id)
        pts = self.object_vertices(obj.id)
        center_xz, radius = _half_diameter(pts[:, [0, 2]])
        lo, hi = pts[:, 1].min(), pts[:, 1].max()
        height = max(hi - lo, 1e-3)
        radius = max(radius, 1e-3)
        center = np.array([center_xz[0], (lo + hi) / 2.0, center_xz[1]])
        return Target(center=center, radius=radius, height=height, name=obj.name, object_id=obj.id)

    # --- ray casting ---------------------------------------------------------------------

    @property
    def raycaster(self):
        """open3d ``RaycastingScene`` holding the whole mesh (built on first use)."""
        if self._raycaster is None:
            self._raycaster = _build_raycaster(self.vertices, self.triangles)
        return self._raycaster

    def cast_raw(self, rays: np.ndarray) -> dict[str, np.ndarray]:
        """Cast float32 rays (..., 6) ``[origin, unit direction]`` in one open3d call.

        Returns numpy arrays ``t_hit`` (...,), ``primitive_ids`` (...,) uint32,
        ``primitive_normals`` (..., 3) and ``primitive_uvs`` (..., 2) (barycentric weights of
        the triangle's second and third vertex at the hit) as open3d gives them (the
        renderer's fast path).
        """
        import open3d as o3d

        ans = self.raycaster.cast_rays(o3d.core.Tensor.from_numpy(np.ascontiguousarray(rays, dtype=np.float32)))
        return {
            "t_hit": ans["t_hit"].numpy(),
            "primitive_ids": ans["primitive_ids"].numpy(),
            "primitive_normals": ans["primitive_normals"].numpy(),
            "primitive_uvs": ans["primitive_uvs"].numpy(),
        }

    def occluded_raw(self, rays: np.ndarray, tnear: float = 0.0, tfar: float = math.inf) -> np.ndarray:
        """(...,) bool: does each float32 ray (..., 6) hit anything between ``tnear`` and
        ``tfar`` (in units of its direction's length)?"""
        import open3d as o3d

        t = o3d.core.Tensor.from_numpy(np.ascontiguousarray(rays, dtype=np.float32))
        return self.raycaster.test_occlusions(t, tnear=float(tnear), tfar=float(tfar)).numpy().astype(bool)

    def cast(self, origins, directions) -> Hits:
        """Cast K rays (``origins``, ``directions`` (K, 3); directions need not be unit).

        One origin or one direction (3,) is broadcast against the other's K rows.
        """
        o, d = _rays_array(origins, directions, "Scene.cast")
        return self._hits(self.raycaster, self.triangle_object, o, d)

    def _hits(self, caster, tri_object, o: np.ndarray, d: np.ndarray) -> Hits:
        import open3d as o3d

        rays = np.concatenate([o, d], axis=1).astype(np.float32)
        ans = caster.cast_rays(o3d.core.Tensor.from_numpy(rays))
        t = ans["t_hit"].numpy().astype(np.float64)
        prim = ans["primitive_ids"].numpy()
        hit = np.isfinite(t) & (prim != _INVALID_ID)
        tri = np.where(hit, prim, 0).astype(np.int64)
        normal = ans["primitive_normals"].numpy().astype(np.float64)
        flip = np.sum(normal * d, axis=1) > 0
        normal[flip] *= -1.0
        distance = np.where(hit, t, np.inf)
        point = np.where(hit[:, None], o + d * np.where(hit, t, 0.0)[:, None], np.nan)
        normal[~hit] = np.nan
        return Hits(
            distance=distance,
            point=point,
            normal=normal,
            object_id=np.where(hit, tri_object[tri], -1).astype(np.int64),
            triangle=np.where(hit, tri, -1),
        )

    def center_ray_cast(self, origins, directions) -> np.ndarray:
        """First hit points (K, 3) m of K rays, NaN rows where a ray hits nothing.

        This is the ``ray_cast`` callable ``studykit.planner.plan`` takes for the LOOK-AT
        baseline (keyframe centre rays).
        """
        return self.cast(origins, directions).point

    def ground_height(self, x, z):
        """Terrain height y (m) under north ``x`` and east ``z`` (scalars or arrays).

        Looks only at ground, hill and road objects (not roofs or trees); NaN where there is
        no terrain below the point.
        """
        xa, za = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(z, dtype=float))
        terrain = self._terrain_caster()
        if terrain is None:
            out = np.full(xa.shape, np.nan)
        else:
            caster, tri_object = terrain
            lo, hi = self.bounds
            top = hi[1] + 10.0
            o = np.stack([xa.ravel(), np.full(xa.size, top), za.ravel()], axis=1)
            d = np.tile([0.0, -1.0, 0.0], (xa.size, 1))
            out = self._hits(caster, tri_object, o, d).point[:, 1].reshape(xa.shape)
        return float(out) if out.ndim == 0 else out

    def _terrain_caster(self):
        if self._terrain is None:
            ids = self.object_ids(TERRAIN_KINDS)
            mask = np.isin(self.triangle_object, ids)
            if not mask.any():
                self._terrain = (None,)
            else:
                self._terrain = (_build_raycaster(self.vertices, self.triangles[mask]), self.triangle_object[mask])
        return None if self._terrain[0] is None else self._terrain

    # --- composition -----------------------------------------------------------------------

    def with_ground(self, margin_m: float = 50.0, color=(0.42, 0.47, 0.36)) -> "Scene":
        """A copy with a flat ground quad under the scene (for imports that have no terrain).

        The quad spans the scene's horizontal bounds plus ``margin_m`` at its lowest vertex.
        """
        lo, hi = self.bounds
        y = lo[1] - 0.01
        x0, z0, x1, z1 = lo[0] - margin_m, lo[2] - margin_m, hi[0] + margin_m, hi[2] + margin_m
        n = len(self.vertices)
        quad = np.array([[x0, y, z0], [x1, y, z0], [x1, y, z1], [x0, y, z1]])
        tris = np.array([[n, n + 2, n + 1], [n, n + 3, n + 2]])
        new_id = (self.objects[-1].id + 1) if self.objects else 0
        ground = SceneObject(new_id, "ground", "ground", color, material="grass")
        tc = np.concatenate([self.triangle_color, np.tile(np.asarray(color, np.float32), (2, 1))])
        textures = None if self.textures is None else SceneTextures.concatenate([self.textures, None],
                                                                                [self.n_triangles, 2])
        return Scene(
            np.concatenate([self.vertices, quad]),
            np.concatenate([self.triangles, tris]),
            np.concatenate([self.triangle_object, [new_id, new_id]]),
            self.objects + (ground,),
            name=self.name,
            triangle_color=tc,
            metadata={**self.metadata, "added_ground": True},
            textures=textures,
        )

    def fingerprint(self) -> str:
        """SHA-256 over the primary arrays and object metadata (determinism checks)."""
        import hashlib

        h = hashlib.sha256()
        for arr in (self.vertices, self.triangles, self.triangle_object, self.triangle_color):
            h.update(np.ascontiguousarray(arr).tobytes())
        for o in self.objects:
            h.update(repr((o.id, o.name, o.kind, o.material, o.landmark, o.color.tobytes())).encode())
        if self.textures is not None:  # untextured scenes keep the fingerprints they had
            self.textures.digest_into(h)
        return h.hexdigest()


def _build_raycaster(vertices: np.ndarray, triangles: np.ndarray):
    import open3d as o3d

    rc = o3d.t.geometry.RaycastingScene()
    rc.add_triangles(
        o3d.core.Tensor.from_numpy(np.ascontiguousarray(vertices, dtype=np.float32)),
        o3d.core.Tensor.from_numpy(np.ascontiguousarray(triangles, dtype=np.uint32)),
    )
    return rc


def _half_diameter(points_2d: np.ndarray) -> tuple[np.ndarray, float]:
    """Midpoint (2,) and half the length of the farthest pair of 2-D points."""
    pts = np.unique(points_2d, axis=0)
    if len(pts) >= 3:
        from scipy.spatial import ConvexHull, QhullError

        try:
            pts = pts[ConvexHull(pts).vertices]
        except QhullError:
            # collinear (a wall seen edge-on): the farthest pair are the extremes along the line
            axis = pts[-1] - pts[0]
            s = pts @ axis
            pts = pts[[int(np.argmin(s)), int(np.argmax(s))]]
    if len(pts) == 1:
        return pts[0], 0.0
    d2 = np.sum((pts[:, None, :] - pts[None, :, :]) ** 2, axis=-1)
    i, j = np.unravel_index(np.argmax(d2), d2.shape)
    return (pts[i] + pts[j]) / 2.0, float(math.sqrt(d2[i, j]) / 2.0)
