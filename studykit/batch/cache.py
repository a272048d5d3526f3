"""The on-disk result cache (atomic pickles keyed by input hash)."""

from __future__ import annotations

import os
import pickle
import threading
import warnings
from pathlib import Path
from typing import Any

from .._atomic import atomic_open
from ..errors import BatchError, StudykitWarning

# Bump when the layout of cache entries changes, so old entries are never misread.
_CACHE_FORMAT = 1



def default_cache_dir() -> Path:
    """``$STUDYKIT_CACHE_DIR``, else ``$XDG_CACHE_HOME/studykit/batch`` (``~/.cache/...``)."""
    env = os.environ.get("STUDYKIT_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "studykit" / "batch"


class Cache:
    """Results on disk, one pickle per key under ``directory/<key[:2]>/<key>.pkl``.

    Writes are atomic (temporary file in the same folder, then ``os.replace``), so a crash or
    two concurrent writers never leave a half-written entry. Counters ``hits``, ``misses`` and
    ``writes`` say what a batch did.
    """

    def __init__(self, directory: str | os.PathLike) -> None:
        self.directory = Path(directory)
        self.hits = 0
        self.misses = 0
        self.writes = 0
        self._lock = threading.Lock()

    def __repr__(self) -> str:
        return f"Cache({str(self.directory)!r}, hits={self.hits}, misses={self.misses}, writes={self.writes})"

    def path(self, key: str) -> Path:
        if len(key) < 8 or not all(c in "0123456789abcdef" for c in key):
            raise BatchError(f"Cache: key {key!r} is not a hex digest")
        return self.directory / key[:2] / f"{key}.pkl"

    def get(self, key: str) -> tuple[bool, Any]:
        """``(True, value)`` on a hit, ``(False, None)`` on a miss.

        An unreadable entry (written by an incompatible version) counts as a miss, with a
        warning naming the file; it is overwritten by the next :meth:`put`.
        """
        path = self.path(key)
        try:
            with open(path, "rb") as fh:
                entry = pickle.load(fh)
        except FileNotFoundError:
            with self._lock:
                self.misses += 1
            return False, None
        except Exception as exc:  # a damaged entry must not stop the batch; recompute it
            warnings.warn(f"batch cache entry {path} is unreadable ({type(exc).__name__}: {exc}); recomputing it", StudykitWarning, stacklevel=2)
            with self._lock:
                self.misses += 1
            return False, None
        if not (isinstance(entry, dict) and entry.get("format") == _CACHE_FORMAT and entry.get("key") == key):
            warnings.warn(f"batch cache entry {path} has an unknown layout; recomputing it", StudykitWarning, stacklevel=2)
            with self._lock:
                self.misses += 1
            return False, None
        with self._lock:
            self.hits += 1
        return True, entry["value"]

    def put(self, key: str, value: Any, **info: Any) -> Path:
        """Store ``value`` under ``key`` atomically; ``info`` (job name, seconds) is kept beside it."""
        path = self.path(key)
        path.parent.mkdir(parents=True, exist_ok=True)
        entry = {"format": _CACHE_FORMAT, "key": key, "value": value, "info": info}
        with atomic_open(path, "wb") as fh:
            pickle.dump(entry, fh, protocol=pickle.HIGHEST_PROTOCOL)
        with self._lock:
            self.writes += 1
        return path

    def __contains__(self, key: str) -> bool:
        return self.path(key).exists()

    def __len__(self) -> int:
        return sum(1 for _ in self.directory.glob("*/*.pkl")) if self.directory.exists() else 0

    def clear(self) -> int:
        """Delete every entry; returns how many were deleted."""
        n = 0
        if self.directory.exists():
            for path in self.directory.glob("*/*.pkl"):
                path.unlink(missing_ok=True)
                n += 1
        return n


def _resolve_cache(cache: Cache | str | os.PathLike | bool | None) -> Cache | None:
    if cache is None or cache is True:
        return Cache(default_cache_dir())
    if cache is False:
        return None
    if isinstance(cache, Cache):
        return cache
    if isinstance(cache, (str, os.PathLike)):
        return Cache(cache)
    raise BatchError(f"cache must be a Cache, a folder path, True/None (default folder) or False (off), got {type(cache).__name__}")
