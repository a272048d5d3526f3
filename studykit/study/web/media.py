"""Clips and target stills as static files under ``/media/<opaque name>``.

A reverse proxy serves media without touching the application; this does the same inside
the app: :class:`MediaFiles` is Starlette's :class:`~starlette.staticfiles.StaticFiles`
(GET and HEAD, byte ranges, ``ETag``/``Last-Modified`` with 304s, the file sent by the
server's sendfile path) over a fixed table of names, with no participant lookup, no
database and no template per request.

Names are opaque and immutable: ``HMAC-SHA256(study seed, path, size, mtime)`` plus the
file's suffix. They say nothing about the method (blinding: the page decides which clip is
left and which right from the participant's placement seed, the URL does not) and change
whenever a file is re-rendered, so responses carry ``Cache-Control: public, max-age=1 year,
immutable`` and a browser or a caching proxy (nginx ``proxy_cache``, see
``survey/README.md``) never asks twice.
"""

from __future__ import annotations

import hashlib
import hmac
import os
from pathlib import Path

from starlette.staticfiles import StaticFiles

from studykit.errors import SurveyError

from ..definition import StudyDefinition

__all__ = ["MEDIA_CACHE_CONTROL", "MediaFiles", "media_names"]

MEDIA_CACHE_CONTROL = "public, max-age=31536000, immutable"


def media_names(definition: StudyDefinition) -> dict[str, Path]:
    """{opaque file name: absolute path} of every clip and target still of ``definition``."""
    key = hashlib.sha256(f"studykit-media\x1f{definition.study_seed}".encode()).digest()
    names: dict[str, Path] = {}
    seen: dict[Path, str] = {}
    for q in definition.questionnaires:
        for item in q.items:
            for rel in [*item.clips.values(), *item.targets]:
                path = definition.media_file(rel)
                if path in seen:
                    continue
                try:
                    st = path.stat()
                except OSError as exc:
                    raise SurveyError(f"media file {path} of item {item.id!r}: {exc.strerror}") from None
                digest = hmac.new(key, f"{rel}\x1f{st.st_size}\x1f{st.st_mtime_ns}".encode(), "sha256").hexdigest()
                name = digest[:24] + path.suffix.lower()
                seen[path] = name
                names[name] = path
    return names


class MediaFiles(StaticFiles):
    """StaticFiles over ``{name: path}`` (no directory listing, nothing else reachable)."""

    def __init__(self, files: dict[str, Path]):
        super().__init__(directory=None, check_dir=False)
        self._files = {name: str(path) for name, path in files.items()}

    async def check_config(self) -> None:
        """The table was checked when it was built (:func:`media_names`)."""

    def lookup_path(self, path: str) -> tuple[str, os.stat_result | None]:
        full = self._files.get(path)
        if full is None:
            return "", None
        try:
            return full, os.stat(full)
        except OSError:
            return "", None

    def file_response(self, full_path, stat_result, scope, status_code: int = 200):
        response = super().file_response(full_path, stat_result, scope, status_code)
        response.headers["cache-control"] = MEDIA_CACHE_CONTROL
        return response
