"""glTF 2.0 (``.glb``, ``.gltf``), and the trimesh-scene reading that 3D Tiles content and
OBJ/PLY share.

Each mesh node is an object. Axes: glTF (x, y up, z) with -z north: (x, y, z) -> (-z, y, x).
Materials: ``baseColorFactor`` (linear) times ``baseColorTexture`` when the primitive has
texture coordinates; the texture is kept as an image with per-corner UVs
(:class:`~studykit.scene.SceneTextures`) and the triangle colour becomes its mean (the
untextured fallback). Referenced images that are missing or unreadable are counted in one
warning; their surfaces show the material's base colour instead.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import FormatError
from .._scene import Scene
from .._texture import SceneTextures, mean_srgb, opaque_rgb
from ._common import GLTF_TO_WORLD, KIND_MATERIAL, Part, assemble, kind_from_name, warn_missing_textures

__all__ = ["loaders", "parse_gltf", "trimesh_scene", "scene_parts", "gltf_image_report"]


def trimesh_scene(path: Path, data: bytes | None = None, file_type: str | None = None, **kwargs: Any):
    """A trimesh Scene of a file (or of its bytes ``data``); ``FormatError`` if unreadable."""
    import trimesh

    try:
        if data is not None:
            import io

            return trimesh.load(io.BytesIO(data), file_type=file_type, force="scene", **kwargs)
        return trimesh.load(str(path), force="scene", file_type=file_type, **kwargs)
    except Exception as exc:  # trimesh raises many unrelated types for a broken file
        raise FormatError(f"{path}: cannot read as {file_type or path.suffix.lstrip('.')}: {type(exc).__name__}: {exc}") from None


class _Images:
    """RGB copies of the PIL images of one load, one per image object (shared materials
    share the array)."""

    def __init__(self) -> None:
        self.arrays: dict[int, tuple[Any, np.ndarray | None]] = {}

    def get(self, image) -> np.ndarray | None:
        key = id(image)
        if key not in self.arrays:
            try:
                arr = opaque_rgb(image)
            except (AttributeError, ValueError, OSError):
                arr = None
            self.arrays[key] = (image, arr)  # keeps the PIL object alive: its id stays unique
        return self.arrays[key][1]


def _mesh_look(mesh, images: _Images) -> tuple[np.ndarray, SceneTextures | None]:
    """(F, 3) face colours of a trimesh mesh and its texture (or ``None``)."""
    n = len(mesh.faces)
    visual = mesh.visual
    kind = getattr(visual, "kind", None)
    if kind == "face" or kind == "vertex":
        try:
            return np.asarray(visual.face_colors, float)[:, :3] / 255.0, None
        except (AttributeError, ValueError):
            pass
    material = getattr(visual, "material", None)
    color = np.array([0.7, 0.7, 0.7])
    textures = None
    if material is not None:
        base = getattr(material, "baseColorFactor", None)
        pbr = base is not None
        if base is None:
            base = getattr(material, "diffuse", None)
        if base is not None:
            color = np.asarray(base, float)[:3] / 255.0
        tex = getattr(material, "baseColorTexture", None) or getattr(material, "image", None)
        rgb = images.get(tex) if tex is not None else None
        if rgb is not None:
            mean = mean_srgb(rgb)
            uv = getattr(visual, "uv", None)
            uv = None if uv is None else np.asarray(uv, np.float64)
            if uv is not None and uv.shape == (len(mesh.vertices), 2) and np.all(np.isfinite(uv)):
                # glTF's factor is linear and multiplies the texture; an OBJ's Kd is usually a
                # placeholder next to its map_Kd, so only PBR factors are kept
                factor = color if pbr else np.ones(3)
                textures = SceneTextures((rgb,), factor[None, :], np.zeros(n, np.int32),
                                         uv[np.asarray(mesh.faces)].astype(np.float32))
            color = color * mean if pbr else mean
    return np.tile(color, (n, 1)), textures


def scene_parts(tm_scene, path: Path, to_world: np.ndarray, one_object: str | None) -> list[Part]:
    """Parts of a trimesh Scene: one per glTF mesh node, or all merged into ``one_object``.

    trimesh splits a glTF mesh with several primitives into child nodes of the glTF node
    (under random names); those are grouped back under their glTF node.
    """
    parents = getattr(tm_scene.graph.transforms, "parents", {})
    images = _Images()
    groups: dict[str, list[tuple[np.ndarray, np.ndarray, np.ndarray, SceneTextures | None]]] = {}
    for node in tm_scene.graph.nodes_geometry:
        transform, geom_name = tm_scene.graph[node]
        mesh = tm_scene.geometry.get(geom_name)
        if mesh is None or not hasattr(mesh, "faces") or len(mesh.faces) == 0:
            continue
        key = str(node)
        if getattr(mesh, "metadata", {}).get("from_gltf_primitive") and parents.get(node) not in (None, tm_scene.graph.base_frame):
            key = str(parents[node])
        v = np.asarray(mesh.vertices, float)
        v = v @ transform[:3, :3].T + transform[:3, 3]
        v = v @ to_world[:3, :3].T + to_world[:3, 3]
        colors, textures = _mesh_look(mesh, images)
        groups.setdefault(key, []).append((v, np.asarray(mesh.faces, np.int64), colors, textures))
    if one_object is not None and groups:
        groups = {one_object: [item for items in groups.values() for item in items]}
    parts = []
    for name, items in groups.items():
        base = np.cumsum([0] + [len(v) for v, *_ in items[:-1]])
        colors = np.concatenate([c for _, _, c, _ in items])
        kind = kind_from_name(name)
        textures = SceneTextures.concatenate([t for *_, t in items], [len(f) for _, f, _, _ in items])
        part = Part(
            name,
            kind,
            KIND_MATERIAL.get(kind, "plain"),
            colors.mean(axis=0),
            np.concatenate([v for v, *_ in items]),
            np.concatenate([f + b for (_, f, _, _), b in zip(items, base)]),
            colors,
            textures,
        )
        if kind == "tree" and textures is None:
            # an untextured tree's mean material colours come out grey-green: keep the trunk
            # (the lowest fifth of the height) brown and the rest leafy
            part.colors = _tree_colors(part)
            part.color = part.colors.mean(axis=0)
        parts.append(part)
    return parts


def _tree_colors(part: Part) -> np.ndarray:
    y = part.vertices[part.triangles].mean(axis=1)[:, 1]
    lo, hi = part.vertices[:, 1].min(), part.vertices[:, 1].max()
    colors = np.tile(np.array([0.22, 0.38, 0.16], np.float32), (len(part.triangles), 1))
    colors[y < lo + 0.2 * (hi - lo)] = (0.30, 0.22, 0.15)
    return colors


def _gltf_json(path: Path, data: bytes | None) -> dict | None:
    """The JSON part of a .gltf or .glb (``None`` if it cannot be read; trimesh reports that)."""
    raw = path.read_bytes() if data is None else data
    try:
        if raw[:4] == b"glTF":
            length, kind = struct.unpack_from("<2I", raw, 12)
            if kind != 0x4E4F534A:  # "JSON"
                return None
            return json.loads(raw[20 : 20 + length])
        return json.loads(raw)
    except (struct.error, ValueError, UnicodeDecodeError):
        return None


def gltf_image_report(path: Path, data: bytes | None = None) -> tuple[int, dict[str, str]]:
    """``(referenced, missing)``: how many images the materials' ``baseColorTexture`` use,
    and those that are external files not found beside ``path`` (name -> why)."""
    d = _gltf_json(path, data)
    if not isinstance(d, dict):
        return 0, {}
    textures, images = d.get("textures") or [], d.get("images") or []
    used: set[int] = set()
    for m in d.get("materials") or []:
        ref = ((m or {}).get("pbrMetallicRoughness") or {}).get("baseColorTexture") if isinstance(m, dict) else None
        if isinstance(ref, dict) and isinstance(ref.get("index"), int) and 0 <= ref["index"] < len(textures):
            src = (textures[ref["index"]] or {}).get("source")
            if isinstance(src, int):
                used.add(src)
    missing = {}
    for i in sorted(used):
        img = images[i] if 0 <= i < len(images) and isinstance(images[i], dict) else None
        if img is None:
            missing[f"image #{i}"] = f"the file has {len(images)} images"
            continue
        uri = img.get("uri")
        if isinstance(uri, str) and not uri.startswith("data:"):
            from urllib.parse import unquote

            file = path.parent / unquote(uri)
            if not file.is_file():
                missing[uri] = f"no file {file}"
    return len(used), missing


def parse_gltf(path: Path, **_: Any) -> Scene:
    """glTF 2.0 (.gltf or .glb): each mesh node is an object."""
    if path.suffix.lower() == ".glb":
        head = path.read_bytes()[:4]
        if head != b"glTF":
            raise FormatError(f"{path}: not a GLB file (expected the magic bytes 'glTF', got {head!r})")
    referenced, missing = gltf_image_report(path)
    tm = trimesh_scene(path)
    to_world = np.eye(4)
    to_world[:3, :3] = GLTF_TO_WORLD
    scene = assemble(path, scene_parts(tm, path, to_world, None), {"format": "gltf"}, recenter="far")
    warn_missing_textures(path, missing, referenced, "their material's base colour")
    return scene


#: format name -> (suffixes, parse function(path, **options) -> Scene)
loaders = {"gltf": ((".glb", ".gltf"), parse_gltf)}
