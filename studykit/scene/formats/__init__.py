"""Real scene files: one module per format, assembled by :mod:`.registry`.

=========  ==========================  ================================================
format     suffixes                    axes mapped to the world frame (x north, y up, z east)
=========  ==========================  ================================================
cityjson   .city.json, .json (sniffed)  file (x east, y north, z up) -> (y, z, x); the
                                        horizontal bounds' centre is removed (RD New
                                        coordinates are ~1e5 m, beyond float32) and kept
                                        in ``metadata["offset_m"]``; heights stay (NAP)
3dtiles    tileset.json (sniffed)       glTF content is y-up -> the tile frame z-up by
                                        the 3D Tiles rule (x, y, z) -> (x, -z, y); tile
                                        frame (x east, y north, z up) -> (y, z, x)
gltf       .glb, .gltf                  glTF (x, y up, z) with -z north: (x, y, z) ->
                                        (-z, y, x), the same as glTF content in 3D Tiles
obj, ply   .obj, .ply                   like glTF (y up) by default; ``up="z"`` reads
                                        (x east, y north, z up) like CityJSON
=========  ==========================  ================================================

Modules: :mod:`.cityjson`, :mod:`.gltf` (also the trimesh reading the others share),
:mod:`.tiles3d`, :mod:`.obj_ply`; :mod:`._common` holds what they share (axis maps, the
per-object ``Part``, scene assembly, the missing-texture warning); :mod:`.registry` merges
their ``loaders`` into :data:`FORMATS`. Textures (glTF ``baseColorTexture``, CityJSON
``appearance`` textures, OBJ ``map_Kd``, 3D Tiles content) are kept with per-corner texture
coordinates in :attr:`Scene.textures <studykit.scene.Scene>`.

Glossary of objects: CityJSON top-level city objects (their parts merged in), one per mesh
node of a glTF file, one per content file of a tileset, one per ``o``/``g`` group of an OBJ,
one for a PLY. Every problem with a file raises :class:`~studykit.errors.FormatError`
naming the file and what is wrong.
"""

from __future__ import annotations

from .registry import FORMATS, load_scene

__all__ = ["FORMATS", "load_scene"]
