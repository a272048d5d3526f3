"""One grammar for naming a scene, used by every command, the batch layer and the notebooks.

A scene reference is a string:

- an example name (``riverside``, ``oldtown``: the generator parameters in ``data/scenes/``);
- ``city:SEED`` — the procedural city of that integer seed with default parameters;
- a path to a mesh file any registered scene format reads (CityJSON, glTF/GLB, 3D Tiles
  ``tileset.json``, OBJ, PLY).

A name that is an example wins over a file of the same name in the working folder, so that
``riverside`` means the same everywhere. References travel between processes (open3d scenes do
not pickle); :func:`resolve` builds each scene once per process.
"""

from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from ..errors import SceneError
from ._examples import available_examples, example, scenes_dir

__all__ = ["SceneRef", "parse_ref", "resolve", "ref_inputs", "REF_GRAMMAR"]

REF_GRAMMAR = "an example name, city:SEED or a scene file"


@dataclass(frozen=True)
class SceneRef:
    """A parsed reference: ``kind`` is ``example``, ``city`` or ``file``."""

    text: str
    kind: Literal["example", "city", "file"]
    name: str | None = None
    seed: int | None = None
    path: Path | None = None


def parse_ref(ref: str, *, where: str = "scene") -> SceneRef:
    """Parse ``ref``; ``where`` names the argument or flag in the error (e.g. ``--scene``).

    Raises :class:`~studykit.errors.SceneError` listing the known examples when ``ref`` is
    none of the three forms.
    """
    if not isinstance(ref, str) or not ref.strip():
        raise SceneError(f"{where}: expected {REF_GRAMMAR}, got {ref!r}")
    ref = ref.strip()
    if ref.startswith("city:"):
        seed_text = ref.split(":", 1)[1]
        try:
            seed = int(seed_text)
        except ValueError:
            raise SceneError(f"{where} {ref!r}: expected city:SEED with an integer seed, e.g. city:7") from None
        return SceneRef(ref, "city", seed=seed)
    examples = available_examples()
    if ref in examples:
        return SceneRef(ref, "example", name=ref)
    path = Path(ref).expanduser()
    if path.is_file():
        return SceneRef(ref, "file", path=path)
    known = ", ".join(examples) if examples else f"none found in {scenes_dir()}"
    hint = " (a folder: name its tileset.json or mesh file)" if path.is_dir() else ""
    raise SceneError(
        f"{where} {ref!r}: not an example scene (known: {known}), not city:SEED, "
        f"and no such file{hint}"
    )


@functools.lru_cache(maxsize=8)
def _build(ref: SceneRef):
    from . import city, load_scene

    if ref.kind == "example":
        return example(ref.name)
    if ref.kind == "city":
        return city(ref.seed)
    return load_scene(ref.path)


def resolve(ref, *, where: str = "scene"):
    """The :class:`~studykit.scene.Scene` that ``ref`` names (a Scene passes through).

    Built once per process and reference: callers share the returned object, so treat it as
    read-only.
    """
    from ._scene import Scene

    if isinstance(ref, Scene):
        return ref
    if isinstance(ref, SceneRef):
        return _build(ref)
    return _build(parse_ref(ref, where=where))


def ref_inputs(ref: str | None, *, where: str = "scene") -> dict | None:
    """What identifies a referenced scene for a cache key: the reference plus the SHA-256 of
    its definition (example parameters, mesh file; the seed for ``city:SEED``), so that editing
    a scene invalidates what was computed in it."""
    if ref is None:
        return None
    parsed = parse_ref(ref, where=where)
    if parsed.kind == "city":
        return {"ref": parsed.text, "kind": "city", "seed": parsed.seed}
    path = scenes_dir() / f"{parsed.name}.json" if parsed.kind == "example" else parsed.path
    return {"ref": parsed.text, "kind": parsed.kind, "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}
