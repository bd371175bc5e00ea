"""Atomic writes are durable: the data is fsynced before the rename and the folder after
it; a backup copy is whole or not made."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from core.formats import atomic


def _record_fsyncs(monkeypatch) -> list[tuple[str, bool]]:
    """(what was fsynced: 'dir' or 'file', whether the target existed then)."""
    seen: list[tuple[str, bool]] = []
    real = os.fsync

    def fsync(fd: int) -> None:
        kind = "dir" if stat.S_ISDIR(os.fstat(fd).st_mode) else "file"
        seen.append((kind, _target.exists()))
        real(fd)

    monkeypatch.setattr(atomic.os, "fsync", fsync)
    return seen


_target = Path()


def test_write_fsyncs_the_file_then_the_folder_after_the_rename(tmp_path, monkeypatch):
    global _target
    _target = tmp_path / "a.json"
    seen = _record_fsyncs(monkeypatch)
    atomic.atomic_write_text(_target, "{}")
    assert _target.read_text() == "{}"
    # the file's data before it is renamed into place, the folder once it is there
    assert seen == [("file", False), ("dir", True)]


def test_directory_is_fsynced_after_it_is_renamed_into_place(tmp_path, monkeypatch):
    global _target
    _target = tmp_path / "rec"
    seen = _record_fsyncs(monkeypatch)
    with atomic.atomic_directory(_target) as tmp:
        (tmp / "x").write_text("1")
    assert (_target / "x").read_text() == "1" and seen == [("dir", True)]


def test_backup_copy_is_whole_or_the_old_one_stays(tmp_path, monkeypatch):
    src, bak = tmp_path / "calibration.json", tmp_path / "calibration.previous.json"
    src.write_text("new")
    os.utime(src, ns=(1_000_000_000, 2_000_000_000))
    bak.write_text("old")
    atomic.atomic_copy(src, bak)
    assert bak.read_text() == "new" and bak.stat().st_mtime_ns == 2_000_000_000
    src.write_text("newer")

    def fail(*_a, **_k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic.os, "replace", fail)
    with pytest.raises(OSError):
        atomic.atomic_copy(src, bak)
    assert bak.read_text() == "new"  # untouched, and no partial file left beside it
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([bak.name, src.name])
