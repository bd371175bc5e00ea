"""The server's memory stays bounded under a mixed concurrent load: glibc may not give each
of the worker threads an arena of its own (the growth of the soak: bench/soak.py). Read
from the real server process's memory map, independently of backend/runtime/memory.py."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from tests.backend.conftest import database_env, free_port, wait_healthy
from tests.needs import missing

ROOT = Path(__file__).resolve().parents[2]
# (the allocator is the question, not the database: once, on SQLite)
pytestmark = [pytest.mark.timeout(300), pytest.mark.sqlite_only]


def malloc_arenas(pid: int) -> int:
    """glibc's thread arenas in process ``pid``: anonymous mappings that exactly fill a
    64 MiB-aligned 64 MiB region (how glibc reserves each non-main heap), read from
    /proc/PID/maps."""
    size = 64 << 20
    regions: dict[int, list[tuple[int, int, str]]] = {}
    for line in Path(f"/proc/{pid}/maps").read_text().splitlines():
        fields = line.split()
        if len(fields) > 5:  # a file, the stack, [heap] (the main arena): not one
            continue
        start, end = (int(x, 16) for x in fields[0].split("-"))
        base = start - start % size
        if end <= base + size:
            regions.setdefault(base, []).append((start, end, fields[1]))
    count = 0
    for base, parts in regions.items():
        parts.sort()
        if parts[0][0] == base and parts[-1][1] == base + size and parts[0][2][:2] == "rw" \
                and sum(e - s for s, e, _ in parts) == size:
            count += 1
    return count


def _load(url: str, seed: int, errors: list[str]) -> None:
    sys.path.insert(0, str(ROOT / "bench"))
    import soak  # the soak's mixed requests: save, read, export, compare, delete, bad input

    soak._requests(url, 60, seed, errors)


def test_worker_threads_share_a_bounded_number_of_arenas(tmp_path):
    if not Path("/proc/self/maps").exists():
        missing("/proc (Linux), to read the server's memory map")
    port = free_port()
    env = {**os.environ, "SEAMTEACH_PREVIEW": "true", **database_env(tmp_path)}
    proc = subprocess.Popen([sys.executable, "-m", "backend.cli", "serve", "--port",
                             str(port), "--data", str(tmp_path)], env=env, cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}"
    try:
        assert wait_healthy(url, proc), "the server did not start"
        errors: list[str] = []
        for round_ in range(2):  # 6 clients at once: many worker threads allocate
            clients = [threading.Thread(target=_load, args=(url, 100 * round_ + k, errors))
                       for k in range(6)]
            for c in clients:
                c.start()
            for c in clients:
                c.join()
        assert not errors, errors[:5]
        arenas = malloc_arenas(proc.pid)
        # (today's code without the cap: 11 after this load on 2 cores)
        assert arenas <= 2, f"{arenas} malloc arenas"
    finally:
        proc.terminate()
        proc.wait(30)
