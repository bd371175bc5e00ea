"""Heavy requests are bounded: each runs in a low-priority heavy-work process (the right
answer, the library's refusals as in the server), one at a time per client (429 beyond),
killed when the client goes away or past the memory and time limits — on a real server."""

from __future__ import annotations

import threading
import time

import httpx
import numpy as np
import pytest

from backend.offload import Busy, HeavyLimits, TooHeavy, Workers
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


def _busy(srv) -> list:
    return srv.app.state.workers.busy


def test_a_large_comparison_runs_apart_and_answers_right(tmp_path):
    with LiveServer(make_settings(tmp_path)) as srv, \
            httpx.Client(base_url=srv.url, timeout=120) as api:
        a, b = _two_paths(api, 400, 300, 0.25)
        r = api.post("/api/paths/compare", json={"reference": a, "other": b})
        assert r.status_code == 200, r.text
        apart = r.json()
        name, _, _, outcome = srv.app.state.workers.last
        assert name == "in_session" and outcome == "ok"  # (ran in a heavy-work process)
        # the truth, independently: b is a beside a, 0.25 mm across in x
        dev = np.array(apart["deviation_mm"])
        slope = np.abs(np.cos(np.arange(300) * 0.5 / 50) * 5 / 50)
        assert np.allclose(dev, 0.25 / np.sqrt(1 + slope**2), atol=2e-3)
        assert api.post("/api/paths/compare", json={"reference": a, "other": 999}
                        ).status_code == 404  # the child's NotFound, as in the server


def _leave_after(url: str, method: str, path: str, seconds: float, out: dict, **kw) -> None:
    with httpx.Client(base_url=url, timeout=seconds) as c:
        try:
            out["status"] = c.request(method, path, **kw).status_code
        except httpx.TimeoutException:
            out["left"] = time.monotonic()


def _wait(condition, seconds: float = 30.0) -> bool:
    deadline = time.monotonic() + seconds
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.02)
    return True


def test_one_heavy_request_per_client_and_killed_when_it_leaves(tmp_path):
    with LiveServer(make_settings(tmp_path)) as srv, \
            httpx.Client(base_url=srv.url, timeout=120) as api:
        a, b = _two_paths(api, 60_000, 60_000, 0.2)
        body = {"reference": a, "other": b}
        first: dict = {}
        t = threading.Thread(target=_leave_after, args=(srv.url, "POST", "/api/paths/compare",
                                                         1.5, first), kwargs={"json": body})
        t.start()
        assert _wait(lambda: _busy(srv)), "the comparison did not run apart"
        killed = _busy(srv)[0]
        second = api.post("/api/paths/compare", json=body)  # the same client, meanwhile
        assert second.status_code == 429 and "Retry-After" in second.headers
        t.join()
        assert first.get("left"), first
        # (the worker is killed first; the request's slot is released when it returns)
        assert _wait(lambda: not killed.is_alive() and not srv.app.state.heavy.running), \
            "still computing after the client left"
        assert srv.app.state.workers.last[3] == "cancelled"
        assert api.get("/api/health").status_code == 200


KR16_CELL = {"work_object": {"pose": {"position_mm": [900.0, -300.0, 400.0]}},
             "tool": {"tcp": {"position_mm": [0.0, 0.0, 150.0]}},
             "robot": {"model": "kr16_2"}}


def test_an_export_with_a_robot_check_is_admitted_and_stopped_as_every_heavy_request(
        tmp_path):
    """The red-team probe: a KUKA export of a 3000-point path with a kr16_2 in the cell
    runs the whole program check: admitted (the same client's second one is a 429),
    stopped when its client leaves (the worker killed), never a pile of them at once."""
    with LiveServer(make_settings(tmp_path)) as srv, \
            httpx.Client(base_url=srv.url, timeout=120) as api:
        assert api.put("/api/cell", json=KR16_CELL).status_code == 200
        pid = api.post("/api/paths", json={"name": "long", "document": _wavy(3000)}
                       ).json()["id"]
        url = f"/api/paths/{pid}/export"
        for path in (url, f"{url}/check", f"{url}/preview"):
            first: dict = {}
            t = threading.Thread(target=_leave_after, args=(
                srv.url, "GET", path, 2.0, first), kwargs={"params": {"format": "kuka"}})
            t.start()
            assert _wait(lambda: _busy(srv)), f"{path}: not run as heavy work"
            worker = _busy(srv)[0]
            for other in (url, f"{url}/check", f"{url}/preview", "/api/paths/compare"):
                r = api.post(other, json={"reference": pid, "other": pid}) \
                    if other.endswith("compare") else api.get(other, params={"format": "kuka"})
                assert r.status_code == 429, (other, r.status_code, r.text[:200])
            t.join()
            assert first.get("left"), (path, first)  # (the check takes longer than 2 s)
            assert _wait(lambda w=worker: not w.is_alive() and not srv.app.state.heavy.running), \
                f"{path}: still checking after the client left"
            assert srv.app.state.workers.last[3] == "cancelled"


def test_compare_needs_the_token(tmp_path):
    with LiveServer(make_settings(tmp_path, api_token="s3cret-token-of-the-cell")) as srv, \
            httpx.Client(base_url=srv.url, timeout=60) as api:
        auth = {"Authorization": "Bearer s3cret-token-of-the-cell"}
        a, b = (api.post("/api/paths", json={"name": n, "document": _wavy(50)},
                         headers=auth).json()["id"] for n in "ab")
        body = {"reference": a, "other": b}
        assert api.post("/api/paths/compare", json=body).status_code == 401
        assert api.post("/api/paths/compare", json=body, headers=auth).status_code == 200


def _allocate(mb: int) -> int:
    blocks = [bytearray(2**20) for _ in range(mb)]  # touched: resident
    time.sleep(60)
    return len(blocks)


def _sleep(seconds: float) -> float:
    time.sleep(seconds)
    return seconds


def _fail(message: str) -> None:
    raise ValueError(message)


def test_a_worker_past_its_memory_or_time_limit_is_killed_and_replaced():
    workers = Workers(memory_limit_mb=300, time_limit_s=1.0, preload=())
    try:
        assert workers.run(_sleep, 0.01, cancel=lambda: False) == 0.01
        first = workers.processes[0]
        with pytest.raises(TooHeavy, match="300 MiB"):
            workers.run(_allocate, 600, cancel=lambda: False)
        assert not first.is_alive()  # the same worker, killed
        assert workers.last[3] == "memory" and workers.last[2] > 300
        with pytest.raises(TooHeavy, match="1 s"):
            workers.run(_sleep, 60, cancel=lambda: False)
        assert workers.last[3] == "time"
        with pytest.raises(ValueError, match="as it is"):  # the job's own error, raised here
            workers.run(_fail, "as it is", cancel=lambda: False)
        assert workers.run(_sleep, 0.02, cancel=lambda: False) == 0.02  # (and still works)
    finally:
        workers.close()
    assert not any(p.is_alive() for p in workers.processes)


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
