"""Scenes: triangle meshes with per-triangle object ids, ray casting, virtual cities and
real city models.

- :class:`Scene` — the mesh, its :class:`SceneObject` metadata and ray queries
  (``cast``, ``center_ray_cast`` for the planner's LOOK-AT baseline, ``ground_height``,
  bounding boxes and cylinders);
- :func:`city` — seeded procedural cities; :func:`example` — the named ones in
  ``data/scenes/``;
- :func:`load_scene` — CityJSON, glTF/GLB, 3D Tiles ``tileset.json``, OBJ and PLY;
- :func:`resolve` — the one scene-reference grammar (example name, ``city:SEED`` or a file)
  that every command, the batch layer and the notebooks accept.

World frame everywhere: x north, y up, z east, metres.
"""

from __future__ import annotations

from ._city import CityParams, city
from ._examples import available_examples, example, example_params, scenes_dir
from .formats import FORMATS, load_scene
from ._scene import KINDS, MATERIALS, TERRAIN_KINDS, Hits, Scene, SceneObject
from .reference import REF_GRAMMAR, SceneRef, parse_ref, ref_inputs, resolve

__all__ = [
    "KINDS",
    "MATERIALS",
    "TERRAIN_KINDS",
    "FORMATS",
    "Scene",
    "SceneObject",
    "Hits",
    "CityParams",
    "city",
    "example",
    "example_params",
    "available_examples",
    "scenes_dir",
    "load_scene",
    "resolve",
    "parse_ref",
    "ref_inputs",
    "SceneRef",
    "REF_GRAMMAR",
]
