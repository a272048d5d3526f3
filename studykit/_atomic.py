"""Atomic file writes, shared by every writer in studykit.

A reader never sees a half-written file and a failed write leaves the previous version in
place: data goes to a temporary file in the target's folder, which is moved onto the target
(``os.replace``, atomic on POSIX) only when writing succeeded. Standard library only, so that
``studykit.analysis`` can use it without the rest of the toolkit.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from .errors import StudykitError

__all__ = ["atomic_path", "atomic_open", "atomic_write_text", "atomic_write_bytes", "new_file_mode"]


def new_file_mode() -> int:
    """The mode ``open()`` would give a new file: 0666 less the process umask.

    ``mkstemp`` creates 0600 files, which a web server or a colleague cannot read; every
    file studykit writes gets the ordinary mode instead. The umask is read from
    ``/proc/self/status`` where it can be (no process-wide ``os.umask`` toggle, which
    races with other threads creating files), else with the toggle.
    """
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return 0o666 & ~int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


@contextlib.contextmanager
def atomic_path(
    path: str | os.PathLike[str],
    *,
    suffix: str = ".tmp",
    make_dirs: bool = True,
    error: type[StudykitError] = StudykitError,
) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; move it onto ``path`` if the block succeeds.

    ``suffix`` lets writers that choose a format by file name (ffmpeg, matplotlib, imageio)
    see the right extension. With ``make_dirs=False`` a missing folder raises ``error``
    instead of being created.
    """
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        if not make_dirs:
            raise error(f"{target}: folder {folder} does not exist; create it before writing there")
        folder.mkdir(parents=True, exist_ok=True)
    handle, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix, dir=folder)
    os.close(handle)
    tmp = Path(tmp_name)
    try:
        yield tmp
        os.chmod(tmp, new_file_mode())
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike[str], mode: str = "w", **kwargs) -> Iterator:
    """Open a temporary file beside ``path`` (text: UTF-8, no newline translation) and move it
    onto ``path`` when the block succeeds; ``kwargs`` go to :func:`atomic_path`."""
    binary = "b" in mode
    with atomic_path(path, **kwargs) as tmp:
        with open(tmp, mode, **({} if binary else {"encoding": "utf-8", "newline": ""})) as fh:
            yield fh


def atomic_write_text(path: str | os.PathLike[str], text: str, **kwargs) -> Path:
    """Write ``text`` as UTF-8 to ``path`` atomically; returns the path."""
    with atomic_path(path, **kwargs) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes, **kwargs) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    with atomic_path(path, **kwargs) as tmp:
        tmp.write_bytes(data)
    return Path(path)
