"""What every scene-format module shares: the world-frame axis maps, default kinds and
colours, the per-object :class:`Part` and :func:`assemble` (re-centring and building the
:class:`~studykit.scene.Scene`), JSON reading, and the texture-loss warning."""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import FormatError, SceneError, StudykitWarning
from .._scene import Scene, SceneObject
from .._texture import SceneTextures

__all__ = ["Part", "assemble", "read_json", "kind_from_name", "warn_missing_textures", "RECENTER_BEYOND_M",
           "KIND_COLORS", "KIND_MATERIAL", "GLTF_TO_WORLD", "ZUP_TO_WORLD", "GLTF_TO_TILE"]

# Imports farther than this from the origin are re-centred (float32 keeps ~1 cm here).
RECENTER_BEYOND_M = 10_000.0

KIND_COLORS = {
    "building": (0.78, 0.74, 0.68),
    "bridge": (0.62, 0.58, 0.52),
    "road": (0.30, 0.30, 0.32),
    "ground": (0.40, 0.48, 0.30),
    "tree": (0.22, 0.38, 0.16),
    "other": (0.65, 0.63, 0.60),
}
_NAME_KINDS = (
    ("water_tower", "water_tower"),
    ("watertower", "water_tower"),
    ("church", "church"),
    ("tower", "tower"),
    ("bridge", "bridge"),
    ("tree", "tree"),
    ("hill", "hill"),
    ("terrain", "ground"),
    ("ground", "ground"),
    ("road", "road"),
    ("street", "road"),
    ("house", "building"),
    ("building", "building"),
)
KIND_MATERIAL = {
    "building": "facade",
    "tree": "foliage",
    "ground": "grass",
    "hill": "grass",
    "road": "asphalt",
    "bridge": "stone",
    "church": "stone",
    "tower": "stone",
    "water_tower": "metal",
}

# glTF (x, y up, z) -> world (x north = -z, y up = y, z east = x)
GLTF_TO_WORLD = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
# z-up (x east, y north, z up) -> world (x north = y, y up = z, z east = x)
ZUP_TO_WORLD = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
# glTF y-up content into a 3D Tiles z-up tile frame (3D Tiles spec, "glTF transforms")
GLTF_TO_TILE = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])


class Part:
    """Triangles of one object before the scene is assembled (``textures`` covers exactly
    these triangles, or is ``None``)."""

    def __init__(self, name: str, kind: str, material: str, color, vertices, triangles, colors=None,
                 textures: SceneTextures | None = None) -> None:
        self.name, self.kind, self.material = name, kind, material
        self.color = np.clip(np.asarray(color, float), 0, 1)
        self.vertices = np.asarray(vertices, float)
        self.triangles = np.asarray(triangles, np.int64).reshape(-1, 3)
        self.colors = None if colors is None else np.asarray(colors, np.float32).reshape(-1, 3)
        self.textures = textures


def assemble(path: Path, parts: list[Part], metadata: dict[str, Any], recenter: str) -> Scene:
    """One Scene from parts; ``recenter`` is 'always' (horizontal) or 'far'."""
    parts = [p for p in parts if len(p.triangles)]
    if not parts:
        raise FormatError(f"{path}: the file holds no triangles (empty mesh)")
    verts = np.concatenate([p.vertices for p in parts])
    if not np.all(np.isfinite(verts)):
        raise FormatError(f"{path}: vertex coordinates contain NaN or inf")
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    center = (lo + hi) / 2.0
    offset = np.zeros(3)
    if recenter == "always" or np.linalg.norm(center) > RECENTER_BEYOND_M:
        offset = np.array([center[0], 0.0, center[2]])
        if recenter != "always" and abs(center[1]) > RECENTER_BEYOND_M:
            offset[1] = center[1]
    tris, tri_obj, colors, objects = [], [], [], []
    base = 0
    for oid, p in enumerate(parts):
        tris.append(p.triangles + base)
        tri_obj.append(np.full(len(p.triangles), oid, np.int32))
        colors.append(p.colors if p.colors is not None else np.tile(p.color.astype(np.float32), (len(p.triangles), 1)))
        objects.append(SceneObject(oid, p.name, p.kind, p.color, material=p.material))
        base += len(p.vertices)
    textures = SceneTextures.concatenate([p.textures for p in parts], [len(p.triangles) for p in parts])
    if textures is not None and textures.n_textured == 0:
        textures = None
    metadata = {**metadata, "source": str(path), "offset_m": offset.tolist()}
    if textures is not None:
        metadata["textured_triangles"] = textures.n_textured
    try:
        return Scene(
            verts - offset,
            np.concatenate(tris),
            np.concatenate(tri_obj),
            objects,
            name=path.name,
            triangle_color=np.concatenate(colors),
            metadata=metadata,
            textures=textures,
        )
    except SceneError as exc:
        raise FormatError(f"{path}: {exc}") from None


def read_json(path: Path) -> Any:
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise FormatError(f"{path}: not a JSON text file (not UTF-8)") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise FormatError(f"{path}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from None


def kind_from_name(name: str) -> str:
    low = name.lower()
    for word, kind in _NAME_KINDS:
        if word in low:
            return kind
    return "other"


def warn_missing_textures(path: Path, missing: dict[str, str], referenced: int, instead: str) -> None:
    """Say how many of the ``referenced`` texture images could not be used (``missing``:
    image name -> why) and what the surfaces show ``instead``."""
    if not missing:
        return
    names = sorted(missing)
    listed = "; ".join(f"{n} ({missing[n]})" for n in names[:5]) + (f"; and {len(names) - 5} more" if len(names) > 5 else "")
    warnings.warn(
        f"{path}: {len(missing)} of {referenced} referenced texture images are missing or unreadable: {listed}. "
        f"Their surfaces use {instead} instead.",
        StudykitWarning,
        stacklevel=4,
    )
