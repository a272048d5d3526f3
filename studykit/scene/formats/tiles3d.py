"""3D Tiles 1.0/1.1 ``tileset.json``: every content file (GLB, glTF, b3dm) becomes one object.

Axes: glTF content is y-up -> the tile frame z-up by the 3D Tiles rule (x, y, z) ->
(x, -z, y); tile frame (x east, y north, z up) -> world (y, z, x). Textures of the content
come along as in :mod:`.gltf`; images missing from any content file are counted in one
warning for the whole tileset.
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import FormatError
from .._scene import Scene
from ._common import GLTF_TO_TILE, ZUP_TO_WORLD, Part, assemble, read_json, warn_missing_textures
from .gltf import gltf_image_report, scene_parts, trimesh_scene

__all__ = ["loaders", "parse_tileset"]


def _b3dm_glb(path: Path, data: bytes) -> bytes:
    """The GLB inside a Batched 3D Model (.b3dm) tile (3D Tiles 1.0 header layout)."""
    if len(data) < 28 or data[:4] != b"b3dm":
        raise FormatError(f"{path}: not a b3dm tile (expected the magic bytes 'b3dm')")
    ft_json, ft_bin, bt_json, bt_bin = struct.unpack_from("<4I", data, 12)
    return data[28 + ft_json + ft_bin + bt_json + bt_bin :]


def parse_tileset(path: Path, data: Any = None, **_: Any) -> Scene:
    """3D Tiles ``tileset.json``: every content file (GLB, glTF, b3dm) becomes one object."""
    d = read_json(path) if data is None else data
    if not isinstance(d, dict) or "root" not in d or "asset" not in d:
        raise FormatError(f"{path}: not a 3D Tiles tileset (expected a JSON object with 'asset' and 'root')")
    parts: list[Part] = []
    images = [0, {}]  # referenced, missing over all content files
    _walk_tiles(path, d["root"], np.eye(4), parts, depth=0, refine="ADD", images=images)
    scene = assemble(path, parts, {"format": "3dtiles", "tileset_version": d["asset"].get("version")}, recenter="far")
    warn_missing_textures(path, images[1], images[0], "their material's base colour")
    return scene


def _walk_tiles(path: Path, tile: Any, parent: np.ndarray, parts: list[Part], depth: int, refine: str,
                images: list) -> None:
    """Collect the contents of ``tile`` and its children.

    With ``REPLACE`` refinement a tile's children are a finer version of its own content, so
    only the finest level (tiles without children) is loaded; ``ADD`` loads every level.
    """
    if not isinstance(tile, dict):
        raise FormatError(f"{path}: a tile must be a JSON object, got {type(tile).__name__}")
    if depth > 64:
        raise FormatError(f"{path}: tiles nested deeper than 64 levels (a cycle of external tilesets?)")
    refine = str(tile.get("refine", refine)).upper()
    if refine not in ("ADD", "REPLACE"):
        raise FormatError(f"{path}: tile 'refine' must be ADD or REPLACE, got {tile.get('refine')!r}")
    children = tile.get("children") or []
    m = parent
    if "transform" in tile:
        t = np.asarray(tile["transform"], dtype=float)
        if t.shape != (16,):
            raise FormatError(f"{path}: tile 'transform' must be 16 numbers (column-major 4x4)")
        m = parent @ t.reshape(4, 4).T
    contents = list(tile.get("contents") or []) + ([tile["content"]] if tile.get("content") else [])
    if refine == "REPLACE" and children:
        contents = [c for c in contents if isinstance(c, dict) and str(c.get("uri", c.get("url", ""))).endswith(".json")]
    for content in contents:
        uri = content.get("uri") or content.get("url") if isinstance(content, dict) else None
        if not uri:
            raise FormatError(f"{path}: a tile content has no 'uri'")
        file = (path.parent / uri).resolve()
        if not file.is_file():
            raise FormatError(f"{path}: tile content {uri!r} not found at {file}")
        suffix = file.suffix.lower()
        if suffix == ".json":
            sub = read_json(file)
            if not isinstance(sub, dict) or "root" not in sub:
                raise FormatError(f"{file}: external tileset without 'root'")
            _walk_tiles(file, sub["root"], m, parts, depth + 1, refine, images)
            continue
        raw = file.read_bytes()
        if suffix == ".b3dm":
            raw, ftype = _b3dm_glb(file, raw), "glb"
        elif suffix in (".glb", ".gltf"):
            ftype = suffix.lstrip(".")
        else:
            raise FormatError(f"{path}: tile content {uri!r} has unsupported type {suffix!r} (need .glb, .gltf, .b3dm, .json)")
        referenced, missing = gltf_image_report(file, raw if ftype == "glb" else None)
        images[0] += referenced
        images[1].update({f"{uri}: {name}": why for name, why in missing.items()})
        tm = trimesh_scene(file, raw, ftype) if ftype == "glb" else trimesh_scene(file)
        to_world = np.eye(4)
        to_world[:3, :3] = ZUP_TO_WORLD
        parts.extend(scene_parts(tm, file, to_world @ m @ GLTF_TO_TILE, Path(uri).stem))
    for child in children:
        _walk_tiles(path, child, m, parts, depth + 1, refine, images)


#: format name -> (suffixes, parse function(path, **options) -> Scene)
loaders = {"3dtiles": (("tileset.json",), parse_tileset)}
