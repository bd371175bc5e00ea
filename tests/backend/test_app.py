"""The service on the simulated sensor, through its REST API and its console port."""

import socket
import time
import urllib.request

import cv2
import numpy as np
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.settings import Settings
from tests.backend.conftest import database_url


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait(client: TestClient, frames: int, timeout: float = 30.0) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        status = client.get("/api/live").json()
        if status["frames"] >= frames:
            return status
        time.sleep(0.05)
    raise AssertionError(f"fewer than {frames} frames in {timeout} s: {status}")


def test_live_simulated_sensor_over_rest_and_console(tmp_path) -> None:
    port = _free_port()
    settings = Settings(workpiece="flat", viser_port=port, host="127.0.0.1", data_dir=tmp_path,
                        database_url=database_url(tmp_path),
                        allowed_hosts=["testserver"])  # (TestClient's host)
    with TestClient(create_app(settings)) as client:
        assert client.get("/api/health").json()["status"] == "ok"
        assert client.get("/api/version").json()["version"]
        first = _wait(client, 3)
        assert first["workpiece"] == "flat" and first["error"] is None
        for light in ("led", "laser"):
            r = client.get(f"/api/live/{light}.png")
            assert r.status_code == 200 and r.headers["content-type"] == "image/png"
            img = cv2.imdecode(np.frombuffer(r.content, np.uint8), cv2.IMREAD_UNCHANGED)
            assert img.shape == (1200, 1600)
            assert (np.median(img) > 150) == (light == "led")
        later = _wait(client, first["frames"] + 2)
        assert later["frame"]["index"] > first["frame"]["index"]
        assert client.get("/api/live/infrared.png").status_code == 404
        # the viser console answers on its port
        page = urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10).read()
        assert b"<html" in page.lower()
