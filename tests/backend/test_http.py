"""The API under a real uvicorn server: the full cycle over HTTP, persistence across a
restart, concurrent clients while teaching, and schema-driven fuzzing (no 500s)."""

from __future__ import annotations

import itertools
import threading
import time

import httpx
import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from hypothesis.errors import Unsatisfiable
from schemathesis import GenerationMode

from core.export import FORMATS
from tests.backend.conftest import LiveServer, make_settings, wait_state


def test_full_cycle_over_http_and_restart(tmp_path):
    with LiveServer(make_settings(tmp_path)) as srv, httpx.Client(base_url=srv.url,
                                                                   timeout=30) as c:
        r = c.post("/api/teach/start", json={"source": {"kind": "simulated",
                                                        "workpiece": "corner"}})
        assert r.status_code == 202
        deadline = time.monotonic() + 60
        while c.get("/api/status").json()["raw_points"] < 50:  # wait for points
            assert time.monotonic() < deadline
            time.sleep(0.05)
        stopped = c.post("/api/teach/stop").json()
        assert stopped["state"] == "done" and stopped["path_points"] > 0
        saved = c.post("/api/paths", json={"name": "corner, part 1"}).json()
        assert c.get("/api/paths").json()["total"] == 1
        for fmt in FORMATS:
            r = c.get(f"/api/paths/{saved['id']}/export", params={"format": fmt})
            assert r.status_code == 200 and r.content
        again = c.post("/api/paths", json={"name": "copy", "document":
                                           c.get(f"/api/paths/{saved['id']}").json()[
                                               "document"]}).json()
        cmp_ = c.post("/api/paths/compare", json={"reference": saved["id"],
                                                 "other": again["id"]}).json()
        assert cmp_["max_mm"] < 1e-6
        assert c.delete(f"/api/paths/{again['id']}").status_code == 204
    # the same SQLite file after a restart
    with LiveServer(make_settings(tmp_path)) as srv, httpx.Client(base_url=srv.url) as c:
        names = [entry["name"] for entry in c.get("/api/paths").json()["items"]]
        assert names == ["corner, part 1"]
        assert c.get(f"/api/paths/{saved['id']}").json()["points"] == saved["points"]


def test_twenty_clients_while_teaching(tmp_path):
    with LiveServer(make_settings(tmp_path)) as srv:
        with httpx.Client(base_url=srv.url) as c:
            c.post("/api/paths", json={"name": "p", "document": {
                "format": "seamteach-path/1", "points": [
                    {"p": [0, y, 0], "n": [0, 0, 1]} for y in range(10)]}})
            c.post("/api/teach/start", json={"source": {"kind": "simulated",
                                                        "workpiece": "flat"}})
        errors: list[str] = []
        counts = [0] * 20
        stop = threading.Event()

        def poll(k: int) -> None:
            with httpx.Client(base_url=srv.url, timeout=10) as c:
                while not stop.is_set():
                    for url in ("/api/status", "/api/paths"):
                        r = c.get(url)
                        if r.status_code != 200:
                            errors.append(f"{url}: {r.status_code}")
                    counts[k] += 1
                    stop.wait(0.2)  # each client polls 5 times a second

        threads = [threading.Thread(target=poll, args=(k,)) for k in range(20)]
        for t in threads:
            t.start()
        with httpx.Client(base_url=srv.url) as c:
            final = wait_state(c, ("done", "error"))
        stop.set()
        for t in threads:
            t.join(10)
        assert not errors and min(counts) > 0
        assert final["state"] == "done" and final["dropped"] == 0
        # (the worker's frame rate under load is measured by bench/api_load.py)
        print(f"worker {final['fps']:.1f} frames/s with 20 clients, "
              f"{sum(counts) * 2} requests served")


@pytest.fixture(scope="module")
def fuzz_server(tmp_path_factory):
    with LiveServer(make_settings(tmp_path_factory.mktemp("fuzz"))) as srv:
        yield srv


@pytest.mark.slow
def test_no_request_produces_a_server_error(fuzz_server):
    schema = schemathesis.openapi.from_url(f"{fuzz_server.url}/openapi.json")
    failures = []
    checked = 0
    operations = [r.ok() for r in schema.get_all_operations()]
    for op, mode in itertools.product(operations, GenerationMode):
        if op.path.endswith("/events"):  # an endless stream
            continue

        @settings(max_examples=20, deadline=None, database=None, derandomize=True,
                  suppress_health_check=list(HealthCheck))
        @given(case=op.as_strategy(mode))
        def run(case) -> None:
            r = case.call(base_url=fuzz_server.url, timeout=30)
            if r.status_code >= 500:
                failures.append(f"{case.method} {case.formatted_path} → {r.status_code}: "
                                f"{r.text[:200]}")

        try:
            run()
        except Unsatisfiable:  # an operation without inputs has no invalid request
            assert mode == GenerationMode.NEGATIVE
            continue
        checked += 1
        with httpx.Client(base_url=fuzz_server.url) as c:  # no session left running
            c.post("/api/teach/stop")
    assert checked >= 25  # every operation with valid requests, most with invalid ones
    assert not failures, "\n".join(failures[:10])
