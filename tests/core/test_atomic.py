"""Atomic writes keep the ordinary file mode (0666 less the umask), not mkstemp's 0600, and
never leave a half-written file."""

from __future__ import annotations

import os

import pytest

from studykit._atomic import atomic_open, atomic_write_bytes, atomic_write_text, new_file_mode
from studykit.errors import StudykitError


@pytest.fixture
def umask():
    old = os.umask(0o022)
    try:
        yield lambda value: os.umask(value)
    finally:
        os.umask(old)


@pytest.mark.parametrize("mask, mode", [(0o022, 0o644), (0o002, 0o664), (0o077, 0o600)])
def test_written_files_follow_the_umask(tmp_path, umask, mask, mode):
    umask(mask)
    assert new_file_mode() == mode
    atomic_write_text(tmp_path / "a.txt", "x")
    atomic_write_bytes(tmp_path / "b.bin", b"x")
    with atomic_open(tmp_path / "c.csv") as fh:
        fh.write("a,b\n")
    for name in ("a.txt", "b.bin", "c.csv"):
        assert (tmp_path / name).stat().st_mode & 0o777 == mode, name
    # the reference: what plain open() gives a new file under the same umask
    with open(tmp_path / "plain.txt", "w") as fh:
        fh.write("x")
    assert (tmp_path / "plain.txt").stat().st_mode & 0o777 == mode


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "plan.json"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_open(target) as fh:
            fh.write("half")
            raise RuntimeError("disk full")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.json"]


def test_a_missing_folder_is_created_or_named(tmp_path):
    atomic_write_text(tmp_path / "new" / "deep" / "f.txt", "x")
    assert (tmp_path / "new" / "deep" / "f.txt").read_text() == "x"
    with pytest.raises(StudykitError, match="does not exist"):
        atomic_write_text(tmp_path / "absent" / "f.txt", "x", make_dirs=False)
