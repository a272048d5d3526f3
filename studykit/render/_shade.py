"""Shading of ray hits: sun with shadow rays, sky gradient, haze, facades, water, textures.

A frame is three steps: the primary rays go to open3d in one ``cast_rays`` call; one compiled
pass gathers a shadow ray for every hit whose surface faces the sun (only those: a surface
turned away is dark anyway) and they go to open3d in one ``test_occlusions`` call; one
compiled, multi-threaded pass shades every pixel (texture or colour, facade pattern, sun,
sky light, water, metal, haze) and writes its 8-bit sRGB code (:mod:`._kernels`). Colours
are linear light inside, sRGB-encoded albedos and images outside.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import weakref

import numpy as np

from .. import geometry
from ..scene import MATERIALS, Scene
from . import _kernels as K
from ._atlas import Atlas

__all__ = ["Look", "Trace", "trace", "shade_rays", "shade_ray_buffer", "sky_color"]

_MAT = {name: i for i, name in enumerate(MATERIALS)}


@dataclasses.dataclass(frozen=True)
class Look:
    """The scene's lighting and atmosphere.

    ``sun_heading_deg`` compass heading towards the sun (0 north, 90 east) and
    ``sun_elevation_deg`` above the horizon; ``haze_m`` distance at which haze covers 63 %
    of a surface; ``floor_m`` / ``window_m`` the facade pattern's storey height and window
    pitch; colours are RGB in [0, 1]. With ``virtual_ground`` rays that miss the mesh below
    the horizon meet an endless plane of ``ground_color`` at the scene's lowest point (so an
    imported tile does not float in fog); it has no object id and casts no shadows.
    """

    sun_heading_deg: float = 215.0
    sun_elevation_deg: float = 40.0
    sun_color: tuple[float, float, float] = (1.0, 0.96, 0.88)
    sun_intensity: float = 1.0
    sky_zenith: tuple[float, float, float] = (0.33, 0.53, 0.82)
    sky_horizon: tuple[float, float, float] = (0.78, 0.85, 0.92)
    below_horizon: tuple[float, float, float] = (0.62, 0.66, 0.66)
    ambient: float = 0.42
    haze_m: float = 1400.0
    floor_m: float = 3.2
    window_m: float = 2.9
    window_color: tuple[float, float, float] = (0.16, 0.20, 0.26)
    shadow_bias_m: float = 0.05
    ground_color: tuple[float, float, float] = (0.40, 0.46, 0.32)
    virtual_ground: bool = True

    @property
    def sun_direction(self) -> np.ndarray:
        """Unit world vector towards the sun (3,)."""
        return geometry.forward(math.radians(self.sun_heading_deg), math.radians(self.sun_elevation_deg))


class _Tables:
    """Per-scene lookup tables the shader needs (cached per Scene); the last row of every
    per-triangle table is the "no hit" entry, indexed by open3d's invalid id read as -1."""

    def __init__(self, scene: Scene) -> None:
        n_obj = max(o.id for o in scene.objects) + 1
        mat = np.zeros(n_obj, np.uint8)
        for o in scene.objects:
            mat[o.id] = _MAT[o.material]
        self.color = np.ascontiguousarray(
            np.concatenate([K.srgb_to_linear(scene.triangle_color), np.zeros((1, 3), np.float32)]))
        self.material = np.concatenate([mat[scene.triangle_object], [_MAT["plain"]]]).astype(np.uint8)
        self.object = np.concatenate([scene.triangle_object, [-1]]).astype(np.int32)
        self.atlas = Atlas(scene)
        self.n_triangles = scene.n_triangles
        self.ground_y = float(scene.bounds[0][1])
        self.height_m = float(scene.bounds[1][1] - scene.bounds[0][1])


_TABLES: "weakref.WeakKeyDictionary[Scene, _Tables]" = weakref.WeakKeyDictionary()


def _tables(scene: Scene) -> _Tables:
    t = _TABLES.get(scene)
    if t is None:
        t = _Tables(scene)
        _TABLES[scene] = t
    return t


def _params(look: Look, pixel_angle: float, haze: bool, tab: _Tables) -> np.ndarray:
    """The float32 constant vector of the shading kernel (indices :class:`_kernels.P`)."""
    p = np.zeros(K.P.N, np.float32)
    lin = K.srgb_to_linear
    sun = look.sun_direction
    sun_raw = lin(look.sun_color)
    zen, hor = lin(look.sky_zenith), lin(look.sky_horizon)
    p[K.P.SUN:K.P.SUN + 3] = sun
    p[K.P.SUN_COL:K.P.SUN_COL + 3] = sun_raw * look.sun_intensity
    p[K.P.AMB_COL:K.P.AMB_COL + 3] = (zen * 0.35 + hor * 0.65) * (1.6 * look.ambient)
    p[K.P.HAZE_COL:K.P.HAZE_COL + 3] = hor
    p[K.P.ZENITH:K.P.ZENITH + 3] = zen
    p[K.P.BELOW:K.P.BELOW + 3] = lin(look.below_horizon)
    p[K.P.WINDOW:K.P.WINDOW + 3] = lin(look.window_color)
    p[K.P.GROUND:K.P.GROUND + 3] = lin(look.ground_color)
    p[K.P.SUN_RAW:K.P.SUN_RAW + 3] = sun_raw
    p[K.P.HAZE_K] = -1.0 / look.haze_m if (haze and look.haze_m > 0) else 0.0
    p[K.P.INV_FLOOR] = 1.0 / look.floor_m
    p[K.P.INV_WINDOW] = 1.0 / look.window_m
    p[K.P.PIXEL_ANGLE] = max(pixel_angle, 1e-6)
    p[K.P.GROUND_Y] = tab.ground_y
    p[K.P.VIRTUAL_GROUND] = 1.0 if look.virtual_ground else 0.0
    p[K.P.SUN_UP] = max(float(sun[1]), 0.0)
    return p


# Scratch buffers reused between the frames of one thread: a fresh 20 MB array per frame costs
# its page faults (zeroing) every frame. Larger ray counts (heavy antialiasing) are not kept.
_SCRATCH_MAX_RAYS = 1 << 21  # a 1080p frame


class _Scratch(threading.local):
    def __init__(self) -> None:
        self.arrays: dict[str, np.ndarray] = {}
        self.tags: dict[str, object] = {}


_SCRATCH = _Scratch()


def _scratch(name: str, shape: tuple[int, ...], tag=None, dtype=np.float32) -> tuple[np.ndarray, bool]:
    """A per-thread buffer of ``shape`` with undefined contents, reused while the shape, dtype
    and ``tag`` (what the caller last filled it with) stay the same; returns ``(array,
    fresh)`` where ``fresh`` says the contents must be filled again."""
    arr = _SCRATCH.arrays.get(name)
    if arr is not None and arr.shape == shape and arr.dtype == dtype:
        fresh = _SCRATCH.tags.get(name) != tag
    else:
        arr, fresh = np.empty(shape, dtype), True
        if shape[0] <= _SCRATCH_MAX_RAYS:
            _SCRATCH.arrays[name] = arr
        else:
            _SCRATCH.arrays.pop(name, None)
    _SCRATCH.tags[name] = tag
    return arr, fresh


# Threads open3d casts one call's rays on (0: every core). A frame worker sets 1 (see
# _parallel): a clip's parallelism is across frames, and two workers that each cast on every
# core would run four threads on two cores (measured: more CPU per frame, none gained).
_CAST_THREADS = [0]


def set_cast_threads(n: int) -> None:
    """Threads of this process's ray casts (0: open3d's default, every core)."""
    _CAST_THREADS[0] = max(0, int(n))


def cast(scene: Scene, rays: np.ndarray) -> dict[str, np.ndarray]:
    """:meth:`Scene.cast_raw` of a contiguous (N, 6) float32 ray buffer, on this process's
    cast threads (:func:`set_cast_threads`); the same answers on any number of threads."""
    import open3d as o3d

    t = o3d.core.Tensor.from_numpy(np.ascontiguousarray(rays, np.float32))
    ans = scene.raycaster.cast_rays(t, nthreads=_CAST_THREADS[0])
    return {k: ans[k].numpy() for k in ("t_hit", "primitive_ids", "primitive_normals", "primitive_uvs")}


def occluded(scene: Scene, rays: np.ndarray, tnear: float, tfar: float) -> np.ndarray:
    """(N,) uint8, nonzero where the ray (N, 6) meets the scene between ``tnear`` and
    ``tfar``: open3d's answer as it is (no bool copy), on this process's cast threads."""
    import open3d as o3d

    t = o3d.core.Tensor.from_numpy(np.ascontiguousarray(rays, np.float32))
    return scene.raycaster.test_occlusions(t, tnear=float(tnear), tfar=float(tfar), nthreads=_CAST_THREADS[0]).numpy()


_NO_U8 = np.zeros((0, 3), np.uint8)
_NO_LIN = np.zeros((0, 3), np.float32)


@dataclasses.dataclass(eq=False)
class Trace:
    """What one batch of N rays saw: ``rgb`` (N, 3) uint8 sRGB, or ``linear`` (N, 3)
    float32 linear light (one of them, the other empty); ``ids`` (N,) int32 object ids (-1
    sky); ``t`` (N,) float32 hit distances (inf on a miss); ``normals`` (N, 3) float32 as
    open3d gives them; ``lit`` (N,) uint8, 1 where the sun reaches the hit point; ``prim``
    (N,) int32 triangle indices (-1 on a miss)."""

    rgb: np.ndarray
    linear: np.ndarray
    ids: np.ndarray
    t: np.ndarray
    normals: np.ndarray
    lit: np.ndarray
    prim: np.ndarray


def trace(scene: Scene, rays: np.ndarray, look: Look, shadows: bool = True, pixel_angle: float = 0.0,
          haze: bool = True, linear: bool = False, scratch: str = "", width: int = 0, centres=None) -> Trace:
    """Cast and shade a ready (N, 6) float32 ray buffer ``[origin, unit direction]``.

    ``pixel_angle`` rad is the angle one pixel subtends (to fade patterns finer than a pixel
    and to pick texture mip levels); ``linear`` returns linear float colours instead of
    sRGB bytes (for supersampling); ``scratch`` names this call's reusable shadow buffers
    (calls whose results must live side by side use different names). ``width`` > 0 says
    the rays are an image of that width: shadow rays are then cast on a checkerboard and
    the pixels between take their neighbours' answer inside uniformly lit or shadowed
    surfaces (:func:`_kernels.shadow_rays_between`), about 40 % fewer shadow rays.
    ``centres`` = ``(trace of the image, edge pixels (M,), samples per pixel, image width)``
    says the rays are sub-samples of those pixels: samples that land on their centre's
    surface away from a shadow edge take its answer (:func:`_kernels.subsample_shadow_rays`).
    """
    tab = _tables(scene)
    ans = cast(scene, rays)
    t = ans["t_hit"]
    # open3d's invalid id 2**32 - 1 reads as -1 in int32, which indexes the tables' last row
    prim = ans["primitive_ids"].view(np.int32)
    normals = ans["primitive_normals"]
    uvs = ans["primitive_uvs"]
    n = len(t)
    sun = look.sun_direction.astype(np.float32)
    lit = np.empty(n, np.uint8)
    if shadows and centres is not None:
        _subsample_shadows(scene, tab, rays, t, prim, normals, sun, look.shadow_bias_m, lit, scratch, centres)
    elif shadows:
        _shadows(scene, tab, rays, t, prim, normals, sun, look.shadow_bias_m, width, lit, scratch)
    else:
        lit.fill(1)
    p = _params(look, pixel_angle, haze, tab)
    a = tab.atlas
    if linear:
        out_u8, out_lin = _NO_U8, np.empty((n, 3), np.float32)
    else:
        out_u8, out_lin = np.empty((n, 3), np.uint8), _NO_LIN
    ids = np.empty(n, np.int32)
    K.shade(rays, t, prim, normals, uvs, lit, p, tab.color, tab.material, tab.object, a.triangle_texture,
            a.triangle_uv, a.density, a.factors, a.texels, a.levels, a.n_levels, out_u8, out_lin, ids)
    return Trace(out_u8, out_lin, ids, t, normals, lit, prim)


def _shadows(scene: Scene, tab: _Tables, rays, t, prim, normals, sun, bias_m: float, width: int, lit,
             scratch: str) -> None:
    """Fill ``lit`` (N,) with 1 where the sun reaches the hit point, else 0."""
    n = len(t)
    buf, _ = _scratch("shadow_rays" + scratch, (n, 6))
    index, _ = _scratch("shadow_index" + scratch, (n,), dtype=np.int32)
    # tnear keeps a shadow ray from hitting its own surface; tfar ends it where it rises
    # above the scene's top (fewer BVH nodes to visit)
    tfar = tab.height_m / float(sun[1]) + 1.0 if sun[1] > 1e-3 else math.inf
    k = K.shadow_rays(rays, t, prim, normals, sun, width, buf, index, lit)
    if k:
        K.apply_occlusion(lit, index[:k], occluded(scene, buf[:k], bias_m, tfar), 3)
    if width > 0:
        k = K.shadow_rays_between(rays, t, prim, tab.object, normals, sun, width, buf, index, lit)
        if k:
            K.apply_occlusion(lit, index[:k], occluded(scene, buf[:k], bias_m, tfar), 3)


def _subsample_shadows(scene: Scene, tab: _Tables, rays, t, prim, normals, sun, bias_m: float, lit, scratch: str,
                       centres) -> None:
    parent, pixels, n_s, width = centres
    n = len(t)
    buf, _ = _scratch("shadow_rays" + scratch, (n, 6))
    index, _ = _scratch("shadow_index" + scratch, (n,), dtype=np.int32)
    tfar = tab.height_m / float(sun[1]) + 1.0 if sun[1] > 1e-3 else math.inf
    k = K.subsample_shadow_rays(rays, t, prim, tab.object, normals, sun, pixels, n_s, parent.t, parent.prim,
                                parent.normals, parent.lit, width, buf, index, lit)
    if k:
        K.apply_occlusion(lit, index[:k], occluded(scene, buf[:k], bias_m, tfar), 0)


def shade_ray_buffer(
    scene: Scene,
    rays: np.ndarray,
    look: Look,
    shadows: bool = True,
    pixel_angle: float = 0.0,
    haze: bool = True,
    origin=None,
    directions=None,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`trace` as ``(rgb (N, 3) uint8, object_id (N,) int32)``; ``origin`` and
    ``directions`` are accepted for callers of the earlier NumPy shader and not needed."""
    tr = trace(scene, np.ascontiguousarray(rays, np.float32), look, shadows, pixel_angle, haze)
    return tr.rgb, tr.ids


def shade_rays(
    scene: Scene,
    origins: np.ndarray,
    directions: np.ndarray,
    look: Look,
    shadows: bool = True,
    pixel_angle: float = 0.0,
    haze: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Colours and object ids of rays.

    ``origins`` (N, 3) or (3,) and unit ``directions`` (N, 3); ``pixel_angle`` rad is the
    angle one pixel subtends (to fade patterns finer than a pixel). Returns
    ``(rgb (N, 3) uint8, object_id (N,) int32 with -1 for sky)``.
    """
    directions = np.asarray(directions, np.float32)
    rays = np.empty((len(directions), 6), np.float32)
    rays[:, :3] = origins
    rays[:, 3:] = directions
    return shade_ray_buffer(scene, rays, look, shadows, pixel_angle, haze)


def sky_color(directions: np.ndarray, look: Look) -> np.ndarray:
    """sRGB uint8 sky colours (N, 3) of unit view directions (N, 3) (no virtual ground)."""
    d = np.asarray(directions, np.float32).reshape(-1, 3)
    rays = np.zeros((len(d), 6), np.float32)
    rays[:, 3:] = d
    p = _params(dataclasses.replace(look, virtual_ground=False), 0.0, False, _SKY_TABLES)
    out = np.empty((len(d), 3), np.uint8)
    n = len(d)
    K.shade(rays, np.full(n, np.inf, np.float32), np.full(n, -1, np.int32), np.zeros((n, 3), np.float32),
            np.zeros((n, 2), np.float32), np.ones(n, np.uint8), p, _SKY_COLOR, np.zeros(1, np.uint8),
            np.full(1, -1, np.int32), np.full(1, -1, np.int32), np.zeros((1, 3, 2), np.float32),
            np.zeros(1, np.float32), np.ones((1, 3), np.float32), np.zeros(3, np.uint8),
            np.zeros((1, 16, 3), np.int64), np.ones(1, np.int64), out, _NO_LIN, np.empty(n, np.int32))
    return out


class _NoScene:
    ground_y = 0.0


_SKY_TABLES = _NoScene()
_SKY_COLOR = np.zeros((1, 3), np.float32)
