"""Benchmark shot sets on disk: one ``<shot_id>.json`` per shot (``Shot.to_dict``), written
atomically and read back with errors that name the file. Shared by the generators."""

from __future__ import annotations

import json
from pathlib import Path

from .._atomic import atomic_write_text
from ..errors import FormatError
from ..shot import Shot

__all__ = ["write_shots", "load_shots"]


def write_shots(shots: list[Shot], directory: Path | str) -> list[Path]:
    """Write each shot as ``<directory>/<shot_id>.json``; returns the paths."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for shot in shots:
        path = directory / f"{shot.shot_id}.json"
        atomic_write_text(path, json.dumps(shot.to_dict(), indent=1) + "\n")
        paths.append(path)
    return paths


def load_shots(directory: Path | str, pattern: str, generator: str) -> list[Shot]:
    """The shots of the files ``pattern`` matches in ``directory``, sorted by file name;
    ``generator`` (a ``python -m`` module) is named when there are none."""
    directory = Path(directory)
    paths = sorted(directory.glob(pattern))
    if not paths:
        raise FormatError(f"{directory}: no benchmark shots ({pattern}); run python -m {generator}")
    shots = []
    for p in paths:
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise FormatError(f"{p}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
        try:
            shots.append(Shot.from_dict(data))
        except ValueError as exc:
            raise FormatError(f"{p}: {exc}") from None
    return shots
