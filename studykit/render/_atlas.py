"""The shading kernel's view of a scene's textures: every image's mip pyramid packed into one
flat sRGB uint8 array, and per triangle the texel density that picks the mip level.

Mip levels are 2 x 2 box averages taken in linear light (averaging sRGB codes would darken
every reduced level); odd sizes drop their last row or column. The level a pixel reads is
log2 of the texels its footprint covers: ``log2(distance * pixel angle / cos(incidence))``
plus the triangle's ``log2(texels per metre)``, computed here once per scene.
"""

from __future__ import annotations

import numpy as np

from ..scene import Scene
from ._kernels import SRGB_DECODE_U8, SRGB_ENCODE

__all__ = ["Atlas", "mip_levels"]

_MAX_LEVELS = 16


def _encode(lin: np.ndarray) -> np.ndarray:
    idx = np.clip(lin * np.float32(65535.0) + np.float32(0.5), 0, 65535).astype(np.int64)
    return SRGB_ENCODE[idx]


def mip_levels(image: np.ndarray) -> list[np.ndarray]:
    """The mip pyramid of an (h, w, 3) sRGB uint8 image, down to 1 x 1 (level 0 first)."""
    levels = [np.ascontiguousarray(image, np.uint8)]
    lin = SRGB_DECODE_U8[levels[0]]
    while (lin.shape[0] > 1 or lin.shape[1] > 1) and len(levels) < _MAX_LEVELS:
        h, w = lin.shape[0], lin.shape[1]
        if h > 1:
            lin = lin[: h // 2 * 2]
            lin = 0.5 * (lin[0::2] + lin[1::2])
        if w > 1:
            lin = lin[:, : w // 2 * 2]
            lin = 0.5 * (lin[:, 0::2] + lin[:, 1::2])
        levels.append(np.ascontiguousarray(_encode(lin)))
    return levels


class Atlas:
    """Packed textures of one scene (or an empty atlas for an untextured one).

    ``texels`` flat uint8; ``levels`` (T, 16, 3) int64 ``(offset, width, height)`` of each
    texture's levels; ``n_levels`` (T,); ``factors`` (T, 3) float32; per triangle (F + 1
    rows, the last one for "no hit"): ``triangle_texture`` int32, ``triangle_uv`` (., 3, 2)
    float32 and ``density`` float32 log2 texels per metre.
    """

    def __init__(self, scene: Scene) -> None:
        tex = scene.textures
        n_f = scene.n_triangles
        if tex is None or tex.n_textured == 0:
            self.texels = np.zeros(3, np.uint8)
            self.levels = np.zeros((1, _MAX_LEVELS, 3), np.int64)
            self.n_levels = np.ones(1, np.int64)
            self.factors = np.ones((1, 3), np.float32)
            self.triangle_texture = np.full(n_f + 1, -1, np.int32)
            self.triangle_uv = np.zeros((1, 3, 2), np.float32)
            self.density = np.zeros(1, np.float32)
            self.n_textures = 0
            return
        n_t = len(tex.images)
        chunks, offset = [], 0
        packed: dict[int, tuple[list, int]] = {}  # id(image) -> its levels, so shared images pack once
        self.levels = np.zeros((n_t, _MAX_LEVELS, 3), np.int64)
        self.n_levels = np.zeros(n_t, np.int64)
        for k, image in enumerate(tex.images):
            key = id(image)
            if key not in packed:
                lv = mip_levels(image)
                offs = []
                for level in lv:
                    offs.append(offset)
                    chunks.append(level.reshape(-1))
                    offset += level.size
                packed[key] = (lv, offs)
            lv, offs = packed[key]
            self.n_levels[k] = len(lv)
            for j, (level, o) in enumerate(zip(lv, offs)):
                self.levels[k, j] = (o, level.shape[1], level.shape[0])
        self.texels = np.concatenate(chunks)
        self.factors = np.ascontiguousarray(tex.factors, np.float32)
        self.triangle_texture = np.concatenate([tex.triangle_texture, [-1]]).astype(np.int32)
        self.triangle_uv = np.concatenate([tex.triangle_uv, np.zeros((1, 3, 2), np.float32)]).astype(np.float32)
        self.density = np.concatenate([_log2_density(scene, tex), [0.0]]).astype(np.float32)
        self.n_textures = n_t


def _log2_density(scene: Scene, tex) -> np.ndarray:
    """(F,) log2 of level-0 texels per metre on each triangle (0 where undefined)."""
    v = scene.vertices[scene.triangles]
    world = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
    uv = tex.triangle_uv.astype(np.float64)
    e1, e2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    uv_area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    size = np.zeros(len(world))
    ok = tex.triangle_texture >= 0
    dims = np.array([im.shape[0] * im.shape[1] for im in tex.images], float) if tex.images else np.zeros(0)
    size[ok] = dims[tex.triangle_texture[ok]]
    with np.errstate(divide="ignore", invalid="ignore"):
        out = 0.5 * np.log2(uv_area * size / world)
    return np.where(np.isfinite(out), out, 0.0)
