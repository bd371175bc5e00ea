"""The recordings folder as another installation (or an attacker) could leave it: a FIFO
among the recordings never holds a request, and a recording path the file system cannot
take is a 4xx naming the field."""

from __future__ import annotations

import os
import shutil

import pytest

from core.sim.record import record
from core.sim.workpieces import make_workpiece

pytestmark = pytest.mark.timeout(120)


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    root = tmp_path_factory.mktemp("good")
    record(make_workpiece("flat", seed=4), root / "rec", frames=12, seed=4)
    return root / "rec"


def _copy(good, where):
    shutil.copytree(good, where)
    return where


def test_listing_recordings_never_waits_on_a_fifo(good, tmp_path):
    """41 anonymous listings with a FIFO among the recordings used to hold a worker thread
    each for good; now each answers, and so does every other route."""
    import concurrent.futures

    import httpx

    from tests.backend.conftest import LiveServer, make_settings

    data = tmp_path / "data"
    _copy(good, data / "recordings" / "ok")
    fifo = _copy(good, data / "recordings" / "fifo")
    (fifo / "frames.jsonl").unlink()
    os.mkfifo(fifo / "frames.jsonl")
    os.mkfifo(data / "recordings" / "stray-fifo")
    with LiveServer(make_settings(data)) as srv, httpx.Client(base_url=srv.url,
                                                              timeout=20) as api:
        with concurrent.futures.ThreadPoolExecutor(8) as pool:
            answers = list(pool.map(lambda _: api.get("/api/recordings"), range(45)))
        assert all(r.status_code == 200 for r in answers)
        assert [r["path"] for r in answers[0].json()] == ["recordings/ok"]
        for route in ("/api/paths", "/api/cell", "/api/calibration", "/api/status"):
            assert api.get(route).status_code == 200, route


def test_a_recording_name_the_file_system_cannot_hold_is_a_4xx(tmp_path):
    from fastapi.testclient import TestClient

    from backend.app import create_app
    from tests.backend.conftest import make_settings

    with TestClient(create_app(make_settings(tmp_path))) as client:
        import json

        for path in ("recordings/" + "\u00e4" * 200, "\u6f22" * 100, "rec/\udcff"):
            body = json.dumps({"source": {"kind": "recording", "path": path}})  # \u escapes
            r = client.post("/api/teach/start", content=body,
                            headers={"Content-Type": "application/json"})
            assert 400 <= r.status_code < 500, (path, r.status_code, r.text)
            assert "path" in r.text
