"""Benchmarks (``make bench``): one module per area, each with ``main(argv=None)`` that prints
its table and writes ``reports/bench/<area>.csv``. They measure; they are not tests."""

from __future__ import annotations

import os
from pathlib import Path

from studykit._atomic import atomic_path

__all__ = ["available", "write_csv", "reports_dir"]


def reports_dir() -> Path:
    """``reports/bench`` of the working copy (or ``$STUDYKIT_BENCH_DIR``), created if missing."""
    path = Path(os.environ.get("STUDYKIT_BENCH_DIR", Path.cwd() / "reports" / "bench"))
    path.mkdir(parents=True, exist_ok=True)
    return path


def write_csv(frame, name: str) -> Path:
    """Write a pandas DataFrame atomically to ``reports/bench/<name>.csv``; returns the path."""
    target = reports_dir() / f"{name}.csv"
    with atomic_path(target) as tmp:
        frame.to_csv(tmp, index=False)
    return target


def available() -> list[str]:
    """Names of the benchmark modules in this package, in a stable order."""
    here = Path(__file__).parent
    return sorted(p.stem for p in here.glob("*.py") if not p.stem.startswith("_"))
