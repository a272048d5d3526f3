"""The one registry of scene formats, assembled from the format modules (one way: a format
module knows nothing of the registry; the registry imports each and merges its ``loaders``,
as trimesh's ``exchange.load`` does).

Adding a format is one new module exposing ``loaders = {name: (suffixes, parse)}`` and one
line here.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from ...errors import FormatError
from .._scene import Scene
from . import cityjson, gltf, obj_ply, tiles3d
from ._common import read_json

__all__ = ["FORMATS", "load_scene"]


def _parse_json(path: Path, **kw: Any) -> Scene:
    """A ``.json`` file: CityJSON or a 3D Tiles tileset, told apart by its content."""
    d = read_json(path)
    if isinstance(d, dict) and d.get("type") == "CityJSON":
        return cityjson.parse_cityjson(path, data=d, **kw)
    if isinstance(d, dict) and "asset" in d and "root" in d:
        return tiles3d.parse_tileset(path, data=d, **kw)
    raise FormatError(
        f"{path}: a JSON file that is neither CityJSON (\"type\": \"CityJSON\") nor a 3D Tiles "
        f"tileset ('asset' and 'root')"
    )


#: format name -> (suffixes, parse function(path, **options) -> Scene); the first format
#: whose suffix ends the file name is used (so the sniffing ".json" comes last)
FORMATS: dict[str, tuple[tuple[str, ...], Callable[..., Scene]]] = {
    **cityjson.loaders,
    **tiles3d.loaders,
    **gltf.loaders,
    **obj_ply.loaders,
    "json": ((".json",), _parse_json),
}


def load_scene(path, format: str | None = None, **options: Any) -> Scene:
    """Load a scene file; ``format`` (a key of :data:`FORMATS`) or guessed from the name.

    ``options`` go to the parser (``up="z"`` for OBJ/PLY). Raises ``FormatError`` naming the
    file and the problem; warns (``StudykitWarning``) naming how many referenced texture
    images are missing and what their surfaces show instead.
    """
    path = Path(path)
    if not path.is_file():
        raise FormatError(f"{path}: no such file")
    if format is None:
        name = path.name.lower()
        for fmt, (suffixes, _) in FORMATS.items():
            if any(name.endswith(s) for s in suffixes):
                format = fmt
                break
        else:
            known = sorted({s for suffixes, _ in FORMATS.values() for s in suffixes})
            raise FormatError(f"{path}: unknown scene format {path.suffix!r}; known suffixes: {known}")
    if format not in FORMATS:
        raise FormatError(f"{path}: format must be one of {sorted(FORMATS)}, got {format!r}")
    return FORMATS[format][1](path, **options)
