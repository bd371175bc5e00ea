"""A full disk at start-up is one clear line, never a traceback, and the database is left
intact: with room for SQLite's own files but none for the backup the server starts
(saying so once); with no room at all ``seamteach serve`` exits with
one line naming the full disk, and starts once there is room again. On a real, small
tmpfs filled to the last byte (needs root to mount it)."""

from __future__ import annotations

import os
import subprocess
import sys

import httpx
import pytest

from tests.backend.conftest import free_port, wait_healthy
from tests.needs import missing
from tests.support.serve import stop_server

pytestmark = pytest.mark.sqlite_only  # (the full disk is the SQLite file's)


@pytest.fixture
def small_disk(tmp_path):
    mount = tmp_path / "disk"
    mount.mkdir()
    if os.geteuid() != 0:
        missing("root, to mount a small tmpfs")
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=8m", "tmpfs", str(mount)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        missing(f"mount -t tmpfs: {r.stderr.strip()}")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=False)


def _serve(data, port: int) -> subprocess.Popen:
    env = {**os.environ, "SEAMTEACH_PREVIEW": "false", "SEAMTEACH_WARM_SENSOR": "false",
           "SEAMTEACH_VISER_ENABLED": "false"}
    env.pop("SEAMTEACH_DATABASE_URL", None)
    return subprocess.Popen([sys.executable, "-m", "backend.cli", "serve", "--port",
                             str(port), "--data", str(data)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)


def test_a_full_disk_at_start_up_is_one_line_not_a_traceback(small_disk):
    data = small_disk / "data"
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    doc = {"format": "seamteach-path/1", "points": [
        {"p": [0.0, float(y), 0.0], "n": [0.0, 0.0, 1.0]} for y in range(5)]}
    proc = _serve(data, port)  # a first start: the database and its backup
    try:
        assert wait_healthy(url, proc), stop_server(proc)
        assert httpx.post(f"{url}/api/paths", json={"name": "kept", "document": doc},
                          timeout=30).status_code == 201
    finally:
        stop_server(proc)
    (data / "seamteach.db.bak").unlink()  # the next start must write a backup again
    with open(small_disk / "filler", "wb", buffering=0) as f:  # the disk to its last byte
        try:
            while True:
                f.write(b"\0" * 65536)
        except OSError:
            pass
        try:
            while True:
                f.write(b"\0")
        except OSError:
            pass
    proc = _serve(data, port)  # no room at all: one line, exit 1
    log = stop_server(proc) if proc.wait(60) is not None else ""
    assert proc.returncode == 1, log
    assert "Traceback" not in log, log[-3000:]
    lines = [line for line in log.splitlines() if line.strip()]
    assert len(lines) == 1 and "the disk holding it is full" in lines[0], log
    (small_disk / "filler").unlink()  # room again: it starts, nothing was lost
    proc = _serve(data, port)
    try:
        assert wait_healthy(url, proc), stop_server(proc)
        paths = httpx.get(f"{url}/api/paths", timeout=30).json()
        assert [p["name"] for p in paths["items"]] == ["kept"]
    finally:
        stop_server(proc)


def test_no_room_for_the_backup_still_starts_and_says_so(small_disk, monkeypatch, caplog):
    """Room for SQLite's files, none for the backup: simulated by a backup that fails as
    a full disk does (the rest runs for real)."""
    import errno

    from fastapi.testclient import TestClient

    import backend.db.engine
    from backend.app import create_app
    from tests.backend.conftest import make_settings

    def full(*_args: object) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(backend.db.engine, "_backup", full)
    caplog.set_level("WARNING", logger="seamteach.db")
    with TestClient(create_app(make_settings(small_disk))) as client:
        assert client.get("/api/paths").status_code == 200
    assert any("no backup made, the disk is full" in r.getMessage() for r in caplog.records)
