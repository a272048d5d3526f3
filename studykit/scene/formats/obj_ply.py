"""Wavefront OBJ (one object per ``o``/``g`` group) and PLY (one object).

Axes like glTF (y up) by default; ``up="z"`` reads (x east, y north, z up) like CityJSON.
An OBJ's ``map_Kd`` texture comes along as in :mod:`.gltf`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ...errors import FormatError
from .._scene import Scene
from ._common import GLTF_TO_WORLD, ZUP_TO_WORLD, assemble
from .gltf import scene_parts

__all__ = ["loaders", "parse_mesh"]


def parse_mesh(path: Path, up: str = "y", **_: Any) -> Scene:
    """Wavefront OBJ (one object per ``o``/``g`` group) or PLY (one object)."""
    if up not in ("y", "z"):
        raise FormatError(f"{path}: up must be 'y' or 'z', got {up!r}")
    suffix = path.suffix.lower().lstrip(".")
    if suffix == "ply":
        head = path.read_bytes()[:3]
        if head != b"ply":
            raise FormatError(f"{path}: not a PLY file (expected the first line 'ply', got {head!r})")
    import trimesh

    try:
        if suffix == "obj":
            loaded = trimesh.load(str(path), file_type="obj", force="scene", split_objects=True, split_groups=True, group_material=False)
        else:
            loaded = trimesh.load(str(path), file_type=suffix, force="scene")
    except Exception as exc:  # trimesh raises many unrelated types for a broken file
        raise FormatError(f"{path}: cannot read as {suffix}: {type(exc).__name__}: {exc}") from None
    to_world = np.eye(4)
    to_world[:3, :3] = GLTF_TO_WORLD if up == "y" else ZUP_TO_WORLD
    parts = scene_parts(loaded, path, to_world, path.stem if suffix == "ply" else None)
    return assemble(path, parts, {"format": suffix, "up": up}, recenter="far")


#: format name -> (suffixes, parse function(path, **options) -> Scene)
loaders = {"obj": ((".obj",), parse_mesh), "ply": ((".ply",), parse_mesh)}
