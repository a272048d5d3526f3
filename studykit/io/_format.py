"""What a keyframe-file format module exposes: :class:`FormatSpec` entries in a module-level
``FORMATS`` tuple. The format modules only describe themselves; :mod:`studykit.io._registry`
imports them and assembles the registry (one way: no format module imports the registry)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

__all__ = ["FormatSpec"]


@dataclasses.dataclass(frozen=True)
class FormatSpec:
    """One file format of a format module.

    ``load(path, ImportOptions) -> list[Shot]``; ``export(waypoints, path, options) -> None``
    (see :mod:`studykit.io._export`); ``sniff(text) -> bool`` tells this format's files from
    others with the same suffix; ``options``: the format-specific import options it takes.
    """

    name: str
    suffixes: tuple[str, ...]
    description: str
    load: Callable[[Path, object], list] | None = None
    export: Callable | None = None
    sniff: Callable[[str], bool] | None = None
    options: tuple[str, ...] = ()
