"""Canonical input hashing and code versions: what a cache key is made of."""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import importlib
import importlib.util
import json
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import BatchError

#: Modules whose source code determines a plan (their hash enters every plan's cache key).
PLANNER_CODE = ("studykit.planner", "studykit.shot", "studykit.model", "studykit.geometry")




def canonical(obj: Any, where: str = "inputs") -> Any:
    """A JSON-ready, order-independent form of ``obj`` used for hashing.

    Handles ``None``, bools, ints, floats (exact: JSON writes ``repr``; NaN/inf as strings),
    strings, mappings (keys sorted), sequences, NumPy arrays and scalars (dtype, shape and
    values), dataclasses (class name and every field, recursively — so a ``Shot`` hashes by
    its exact radians, not by rounded degrees), ``Path``, and objects with ``to_dict()``.
    Anything else raises :class:`BatchError` naming ``where``: a value that cannot be hashed
    must never silently share a cache entry with another.
    """
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else {"__float__": repr(x)}
    if isinstance(obj, np.ndarray):
        return {
            "__ndarray__": str(obj.dtype),
            "shape": list(obj.shape),
            "data": [canonical(v, where) for v in obj.ravel().tolist()],
        }
    if isinstance(obj, Path):
        return {"__path__": str(obj)}
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        fields = {f.name: canonical(getattr(obj, f.name), f"{where}.{f.name}") for f in dataclasses.fields(obj)}
        return {"__dataclass__": f"{type(obj).__module__}.{type(obj).__qualname__}", "fields": fields}
    if isinstance(obj, Mapping):
        items = {}
        for k, v in obj.items():
            if not isinstance(k, (str, int, float, bool)) and k is not None:
                raise BatchError(f"{where}: mapping key {k!r} of type {type(k).__name__} cannot be hashed; use str keys")
            items[str(k)] = canonical(v, f"{where}[{k!r}]")
        return {"__map__": dict(sorted(items.items()))}
    if isinstance(obj, (list, tuple)):
        return [canonical(v, f"{where}[{i}]") for i, v in enumerate(obj)]
    to_dict = getattr(obj, "to_dict", None)
    if callable(to_dict):
        return {"__object__": f"{type(obj).__module__}.{type(obj).__qualname__}", "dict": canonical(to_dict(), where)}
    raise BatchError(
        f"{where}: a value of type {type(obj).__module__}.{type(obj).__qualname__} cannot be hashed for the "
        "batch cache; pass plain numbers, strings, arrays, dataclasses or objects with to_dict()"
    )


def input_hash(obj: Any) -> str:
    """SHA-256 hex digest of :func:`canonical` ``(obj)``."""
    text = json.dumps(canonical(obj), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


@functools.lru_cache(maxsize=None)
def _source_hash(module: str) -> str:
    spec = importlib.util.find_spec(module)
    if spec is None or spec.origin is None:
        raise BatchError(f"code_version: module {module!r} is not importable, so its code version is unknown")
    origin = Path(spec.origin)
    if spec.submodule_search_locations:  # a package: every .py file below it, in a stable order
        root = origin.parent
        files = sorted(p for p in root.rglob("*.py") if "__pycache__" not in p.parts)
    else:
        root = origin.parent
        files = [origin]
    digest = hashlib.sha256()
    for path in files:
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(b"\0")
        digest.update(path.read_bytes())
        digest.update(b"\0")
    return digest.hexdigest()


def forget_code_versions() -> None:
    """Drop the per-process memo of source hashes (after editing source files in a session)."""
    _source_hash.cache_clear()


def code_version(modules: Iterable[str]) -> dict[str, str]:
    """``{"studykit": __version__, module: sha256-of-its-sources, ...}`` for ``modules``.

    A package's hash covers every ``.py`` file below it, so editing any planner file changes
    the version of every plan. Computed once per process.
    """
    from .. import __version__

    out = {"studykit": __version__}
    for name in sorted(set(modules)):
        out[name] = _source_hash(name)
    return out
