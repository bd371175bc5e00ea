"""Anonymous heavy reads are bounded: a large comparison runs in a low-priority process of
its own (the same answer as in the server), one at a time per client (429 beyond), and is
killed when the client goes away — on a real server."""

from __future__ import annotations

import multiprocessing
import threading
import time

import httpx
import numpy as np
import pytest

import backend.api.paths
from backend.offload import Busy, HeavyLimits
from tests.backend.conftest import LiveServer, make_settings

pytestmark = pytest.mark.timeout(300)


def _wavy(n: int, dx: float = 0.0, step: float = 0.5) -> dict:
    y = np.arange(n) * step
    return {"format": "seamteach-path/1", "points": [
        {"p": [float(5 * np.sin(v / 50) + dx), float(v), 0.0], "n": [0.0, 0.0, 1.0]}
        for v in y]}


def _two_paths(api: httpx.Client, n_a: int, n_b: int, dx: float) -> tuple[int, int]:
    """Save path a (``n_a`` points) and b (``n_b``, ``dx`` mm beside it); their ids."""
    a = api.post("/api/paths", json={"name": "a", "document": _wavy(n_a)}).json()["id"]
    b = api.post("/api/paths", json={"name": "b", "document": _wavy(n_b, dx=dx)}).json()
    return a, b["id"]


def _heavy_children() -> list:
    return [p for p in multiprocessing.active_children() if p.name == "seamteach-heavy"]


def test_a_large_comparison_runs_apart_and_answers_the_same(tmp_path, monkeypatch):
    with LiveServer(make_settings(tmp_path)) as srv, \
            httpx.Client(base_url=srv.url, timeout=120) as api:
        a, b = _two_paths(api, 400, 300, 0.25)
        inline = api.post("/api/paths/compare", json={"reference": a, "other": b}).json()
        monkeypatch.setattr(backend.api.paths, "OFFLOAD_POINTS", 0)  # now: apart
        spawned: list[int] = []
        real = backend.api.paths.run_apart
        monkeypatch.setattr(backend.api.paths, "run_apart",
                            lambda *a, **k: spawned.append(1) or real(*a, **k))
        apart = api.post("/api/paths/compare", json={"reference": a, "other": b}).json()
        assert spawned == [1]
        assert apart == inline
        # the truth, independently: b is a beside a, 0.25 mm across in x
        dev = np.array(apart["deviation_mm"])
        slope = np.abs(np.cos(np.arange(300) * 0.5 / 50) * 5 / 50)
        assert np.allclose(dev, 0.25 / np.sqrt(1 + slope**2), atol=2e-3)
        assert api.post("/api/paths/compare", json={"reference": a, "other": 999}
                        ).status_code == 404  # the child's NotFound, as in the server


def test_one_heavy_request_per_client_and_killed_when_it_leaves(tmp_path, monkeypatch):
    with LiveServer(make_settings(tmp_path)) as srv, \
            httpx.Client(base_url=srv.url, timeout=120) as api:
        a, b = _two_paths(api, 60_000, 60_000, 0.2)
        body = {"reference": a, "other": b}
        first: dict = {}

        def leave_early() -> None:  # the client gives up after 1.5 s
            with httpx.Client(base_url=srv.url, timeout=1.5) as c:
                try:
                    c.post("/api/paths/compare", json=body)
                except httpx.TimeoutException:
                    first["left"] = True

        t = threading.Thread(target=leave_early)
        t.start()
        deadline = time.monotonic() + 30
        while not _heavy_children() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert _heavy_children(), "the comparison did not run apart"
        second = api.post("/api/paths/compare", json=body)  # the same client, meanwhile
        assert second.status_code == 429 and "Retry-After" in second.headers
        t.join()
        assert first.get("left")
        deadline = time.monotonic() + 10
        # (the child ends first; the request's slot is released when its handler returns)
        while (_heavy_children() or srv.app.state.heavy.running) and \
                time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _heavy_children(), "still computing after the client left"
        assert srv.app.state.heavy.running == 0
        assert api.get("/api/health").status_code == 200


def test_the_limits_count_per_client_and_overall():
    limits = HeavyLimits(per_client=1, overall=2)
    with limits.admit("a"):
        with pytest.raises(Busy):
            with limits.admit("a"):
                pass
        with limits.admit("b"):
            with pytest.raises(Busy):
                with limits.admit("c"):
                    pass
    with limits.admit("a"), limits.admit("c"):
        assert limits.running == 2
    assert limits.running == 0
