"""Surface textures of a scene: images and the texture coordinates of every triangle corner.

Kept apart from the geometry: a :class:`~studykit.scene.Scene` without textures carries
``None`` and renders with its per-triangle colours; with textures, the renderer looks the
albedo up in the image at the hit point's texture coordinates (the triangle colours stay the
fallback every other consumer uses, e.g. identification and maps).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import SceneError

__all__ = ["SceneTextures", "opaque_rgb", "mean_srgb"]


def opaque_rgb(image) -> np.ndarray:
    """(h, w, 3) uint8 of an image array (h, w[, 1|3|4]) or PIL image.

    Texels with alpha below one half take the mean colour of the opaque ones: ray casting
    cannot see through a leaf quad's cut-out, so it shows the foliage's colour, not the
    colour a paint program left behind the transparent area.
    """
    if hasattr(image, "convert"):  # PIL
        mode = image.mode
        image = np.asarray(image.convert("RGBA" if ("A" in mode or mode == "P") else "RGB"))
    arr = np.asarray(image)
    if arr.ndim == 2:
        arr = arr[:, :, None]
    if arr.ndim != 3 or arr.shape[2] not in (1, 3, 4) or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise SceneError(f"texture image must be (h, w), (h, w, 3) or (h, w, 4), got shape {arr.shape}")
    if arr.dtype != np.uint8:
        arr = np.clip(np.asarray(arr, float) * (255.0 if arr.dtype.kind == "f" else 1.0), 0, 255).astype(np.uint8)
    if arr.shape[2] == 1:
        return np.ascontiguousarray(np.repeat(arr, 3, axis=2))
    rgb = np.array(arr[:, :, :3])
    if arr.shape[2] == 4:
        clear = arr[:, :, 3] < 128
        if clear.all():
            return rgb
        if clear.any():
            rgb[clear] = np.round(rgb[~clear].reshape(-1, 3).mean(axis=0)).astype(np.uint8)
    return np.ascontiguousarray(rgb)


def mean_srgb(image: np.ndarray) -> np.ndarray:
    """(3,) mean colour of an sRGB uint8 image, averaged in linear light, sRGB in [0, 1]
    (the untextured stand-in colour of its surfaces)."""
    c = np.asarray(image, np.float64).reshape(-1, 3) / 255.0
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).mean(axis=0)
    return np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * lin ** (1 / 2.4) - 0.055)


@dataclasses.dataclass(frozen=True, eq=False)
class SceneTextures:
    """Textures of a scene with F triangles.

    ``images``: T images (h, w, 3) uint8, sRGB, row 0 at the top (one entry per textured
    material; materials sharing an image may share the array); ``factors`` (T, 3) float32
    linear multipliers of each (glTF ``baseColorFactor``); ``triangle_texture`` (F,) int32
    index into ``images`` or -1 for an untextured triangle; ``triangle_uv`` (F, 3, 2) float32
    texture coordinates (s right, t up, origin at the image's bottom-left corner, repeating
    outside [0, 1]) of each triangle's three corners.
    """

    images: tuple
    factors: np.ndarray
    triangle_texture: np.ndarray
    triangle_uv: np.ndarray

    def __post_init__(self) -> None:
        images = tuple(self.images)
        for k, im in enumerate(images):
            if not (isinstance(im, np.ndarray) and im.dtype == np.uint8 and im.ndim == 3 and im.shape[2] == 3):
                raise SceneError(f"SceneTextures.images[{k}] must be an (h, w, 3) uint8 array, got "
                                 f"{getattr(im, 'shape', type(im).__name__)}")
        factors = np.asarray(self.factors, np.float32).reshape(-1, 3) if len(images) else np.zeros((0, 3), np.float32)
        if len(factors) != len(images) or not np.all(np.isfinite(factors)) or np.any(factors < 0):
            raise SceneError(f"SceneTextures.factors must be ({len(images)}, 3) non-negative numbers, got {factors.shape}")
        tex = np.asarray(self.triangle_texture)
        if tex.ndim != 1 or not np.issubdtype(tex.dtype, np.integer):
            raise SceneError(f"SceneTextures.triangle_texture must be an (F,) integer array, got {tex.shape} {tex.dtype}")
        tex = tex.astype(np.int32)
        if len(tex) and (tex.min() < -1 or tex.max() >= len(images)):
            raise SceneError(f"SceneTextures.triangle_texture must lie in -1..{len(images) - 1}, "
                             f"got {tex.min()}..{tex.max()}")
        uv = np.asarray(self.triangle_uv, np.float32)
        if uv.shape != (len(tex), 3, 2) or not np.all(np.isfinite(uv)):
            raise SceneError(f"SceneTextures.triangle_uv must be a finite ({len(tex)}, 3, 2) array, got {uv.shape}")
        for arr in (factors, tex, uv):
            arr.setflags(write=False)
        object.__setattr__(self, "images", images)
        object.__setattr__(self, "factors", factors)
        object.__setattr__(self, "triangle_texture", tex)
        object.__setattr__(self, "triangle_uv", uv)

    @property
    def n_textured(self) -> int:
        """Number of triangles with a texture."""
        return int(np.count_nonzero(self.triangle_texture >= 0))

    @classmethod
    def concatenate(cls, parts: list["SceneTextures | None"], counts: list[int]) -> "SceneTextures | None":
        """The textures of meshes appended in order; ``counts`` their triangle numbers (a
        ``None`` part is untextured). ``None`` when no part has a texture."""
        if all(p is None for p in parts):
            return None
        images, factors, tex, uv = [], [], [], []
        for p, n in zip(parts, counts):
            if p is None:
                tex.append(np.full(n, -1, np.int32))
                uv.append(np.zeros((n, 3, 2), np.float32))
                continue
            shift = len(images)
            images.extend(p.images)
            factors.append(p.factors)
            tex.append(np.where(p.triangle_texture >= 0, p.triangle_texture + shift, -1).astype(np.int32))
            uv.append(p.triangle_uv)
        return cls(tuple(images), np.concatenate(factors) if factors else np.zeros((0, 3)), np.concatenate(tex),
                   np.concatenate(uv))

    def subset(self, mask: np.ndarray) -> "SceneTextures":
        """The textures of the triangles selected by ``mask`` (F,) bool or index array."""
        return SceneTextures(self.images, self.factors, self.triangle_texture[mask], self.triangle_uv[mask])

    def digest_into(self, h) -> None:
        """Feed everything into a hashlib object (the scene's fingerprint)."""
        for im in self.images:
            h.update(repr(im.shape).encode())
            h.update(np.ascontiguousarray(im).tobytes())
        for arr in (self.factors, self.triangle_texture, self.triangle_uv):
            h.update(np.ascontiguousarray(arr).tobytes())
