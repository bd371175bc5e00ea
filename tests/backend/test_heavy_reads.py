"""Heavy requests are bounded: each runs in a low-priority heavy-work process (the right
answer, the library's refusals as in the server), one at a time per client (429 beyond),
killed when the client goes away or past the memory and time limits — on a real server."""

from __future__ import annotations

import time

import httpx
import numpy as np
import pytest

from backend.runtime.offload import Busy, HeavyLimits, TooHeavy, Workers
from tests.backend.conftest import LiveServer, make_settings
from tests.support.leave import leave_while_busy
from tests.support.wait import wait_until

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


def test_one_heavy_request_per_client_and_killed_when_it_leaves(tmp_path):
    with LiveServer(make_settings(tmp_path)) as srv, \
            httpx.Client(base_url=srv.url, timeout=120) as api:
        a, b = _two_paths(api, 60_000, 60_000, 0.2)
        body = {"reference": a, "other": b}
        second: dict = {}

        def meanwhile() -> bool:  # the same client asks again while its first one runs
            if not _busy(srv):
                return False
            second["r"] = api.post("/api/paths/compare", json=body)
            return True

        worker: list = []

        def busy() -> bool:
            worker.extend(_busy(srv))
            return meanwhile()

        left = leave_while_busy(srv.url, "POST", "/api/paths/compare", body=body, busy=busy)
        assert left, "the comparison did not run apart (or answered at once)"
        assert second["r"].status_code == 429 and "Retry-After" in second["r"].headers
        # (the worker is killed first; the request's slot is released when it returns)
        assert wait_until(lambda: not any(w.is_alive() for w in worker)
                          and not srv.app.state.heavy.running), \
            "still computing after the client left"
        assert srv.app.state.workers.last[3] == "cancelled"
        assert api.get("/api/health").status_code == 200


KR16_CELL = {"work_object": {"pose": {"position_mm": [900.0, -300.0, 400.0]}},
             "tool": {"tcp": {"position_mm": [0.0, 0.0, 150.0]}},
             "robot": {"model": "kr16_2"}}


def test_an_export_with_a_robot_check_is_admitted_and_stopped_as_every_heavy_request(
        tmp_path):
    """The red-team probe: a KUKA export of a 3000-point path with a kr16_2 in the cell
    runs the whole program check: admitted (the same client's every other heavy request
    meanwhile is a 429), stopped when its client leaves (the worker killed)."""
    with LiveServer(make_settings(tmp_path)) as srv, \
            httpx.Client(base_url=srv.url, timeout=120) as api:
        assert api.put("/api/cell", json=KR16_CELL).status_code == 200
        pid = api.post("/api/paths", json={"name": "long", "document": _wavy(3000)}
                       ).json()["id"]
        url = f"/api/paths/{pid}/export"
        for path in (url, f"{url}/check", f"{url}/preview"):
            _leave_while_others_are_refused(srv, api, path, pid, url)


def _leave_while_others_are_refused(srv, api: httpx.Client, path: str, pid: int,
                                    url: str) -> None:
    """``path`` from a client that leaves once it runs; meanwhile every other heavy
    request of the same client is a 429; the worker is killed."""
    refused: list[int] = []
    worker: list = []

    def meanwhile() -> bool:
        if not _busy(srv):
            return False
        worker.extend(_busy(srv))
        for other in (url, f"{url}/check", f"{url}/preview", "/api/paths/compare"):
            r = api.post(other, json={"reference": pid, "other": pid}) \
                if other.endswith("compare") else api.get(other, params={"format": "kuka"})
            refused.append(r.status_code)
        return True

    assert leave_while_busy(srv.url, "GET", path, params={"format": "kuka"}, busy=meanwhile), \
        f"{path}: not run as heavy work"
    assert refused == [429] * 4, (path, refused)
    assert wait_until(lambda: not any(w.is_alive() for w in worker)
                      and not srv.app.state.heavy.running), \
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
