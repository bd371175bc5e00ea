"""Heavy requests on a real server: /api/health is answered while they run, and an
export whose client has gone is cancelled (nothing recorded, the worker freed)."""

from __future__ import annotations

import threading
import time

import httpx
import numpy as np
import pytest

from tests.backend.conftest import LiveServer, make_settings
from tests.support.leave import leave_while_busy
from tests.support.wait import wait_until


def _wavy(n: int) -> dict:
    y = np.arange(n) * 0.5
    return {"format": "seamteach-path/1", "points": [
        {"p": [float(5 * np.sin(v / 50)), float(v), 0.0], "n": [0.0, 0.0, 1.0]} for v in y]}


@pytest.fixture(scope="module")
def heavy_server(tmp_path_factory):
    with LiveServer(make_settings(tmp_path_factory.mktemp("heavy"))) as srv, \
            httpx.Client(base_url=srv.url, timeout=120) as api:
        ids = [api.post("/api/paths", json={"name": f"big {k}", "document": _wavy(100_000)}
                        ).json()["id"] for k in range(2)]
        yield srv, ids


def test_health_answers_while_export_compare_and_save_run(heavy_server):
    srv, (a, b) = heavy_server
    # (one heavy request at a time per client: the export, then the comparison)
    work = {
        "export": lambda c: c.get(f"/api/paths/{a}/export", params={"format": "kuka"}),
        "compare": lambda c: c.post("/api/paths/compare", json={"reference": a, "other": b}),
        "save": lambda c: c.post("/api/paths", json={"name": "more",
                                                     "document": _wavy(100_000)}),
    }
    done: dict[str, int] = {}

    def run(*names):
        with httpx.Client(base_url=srv.url, timeout=300) as c:
            for name in names:
                done[name] = work[name](c).status_code

    threads = [threading.Thread(target=run, args=("export", "compare")),
               threading.Thread(target=run, args=("save",))]
    for t in threads:
        t.start()
    answered_while_busy = 0
    with httpx.Client(base_url=srv.url, timeout=30) as c:
        while any(t.is_alive() for t in threads):
            ok = c.get("/api/health").status_code == 200
            if ok and any(t.is_alive() for t in threads):
                answered_while_busy += 1
            time.sleep(0.05)
    for t in threads:
        t.join()
    assert done == {"export": 200, "compare": 200, "save": 201}
    assert answered_while_busy >= 3  # (how fast: bench/api_heavy.py, not a test)


def test_an_export_whose_client_left_is_cancelled(heavy_server):
    srv, (a, _) = heavy_server
    workers = srv.app.state.workers
    with httpx.Client(base_url=srv.url, timeout=60) as c:
        before = len(c.get(f"/api/paths/{a}").json()["exports"])
        full = c.get(f"/api/paths/{a}/export", params={"format": "abb"})
        assert full.status_code == 200
        assert len(c.get(f"/api/paths/{a}").json()["exports"]) == before + 1
    running: list = []

    def busy() -> bool:
        running.extend(workers.busy)
        return bool(running)

    # the client gives up while its export runs (an event: the worker seen busy)
    assert leave_while_busy(srv.url, "GET", f"/api/paths/{a}/export", busy=busy,
                            params={"format": "abb"})
    # the worker that ran it is killed (not left to finish and record it)
    assert wait_until(lambda: not any(w.is_alive() for w in running)
                      and not srv.app.state.heavy.running, 60)
    assert workers.last[3] == "cancelled"
    with httpx.Client(base_url=srv.url, timeout=60) as c:
        assert len(c.get(f"/api/paths/{a}").json()["exports"]) == before + 1  # none added
