"""Starting answers at once: the slow part (building the twin, opening the sensor) runs in
the session's worker thread behind a "starting" state, and a sensor process spawned ahead
of use is taken by the next simulated session (issue 16, item 1)."""

from __future__ import annotations

import threading
import time

from fastapi.testclient import TestClient

from backend.app import create_app
from core.sim.source import SimulatedSource
from core.sim.workpieces import make_workpiece
from core.teach.session import TeachingSession
from tests.backend.conftest import make_settings


class _Short(SimulatedSource):
    """The simulated sensor over its first ``frames`` frames only."""

    def __init__(self, *args, frames: int = 6, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.left = frames

    def read(self):
        self.left -= 1
        return super().read() if self.left >= 0 else None


def _wait(predicate, timeout: float = 60.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.02)
    return False


def test_a_session_with_an_opener_is_starting_until_its_source_is_open() -> None:
    release = threading.Event()
    opened = []

    def opener():
        release.wait(30)
        src = _Short(make_workpiece("flat"), frames=6)
        opened.append(src)
        return src

    session = TeachingSession(opener=opener, name="simulated flat")
    session.start()
    st = session.snapshot()
    assert st.state == "starting" and st.source == "simulated flat" and not st.finished
    release.set()
    assert session.join(60)
    st = session.snapshot()
    assert st.state == "done" and st.source == opened[0].name and st.led_frames == 3


def test_a_stop_while_starting_ends_the_session_and_closes_the_source() -> None:
    release = threading.Event()
    closed = []

    class Source(_Short):
        def close(self) -> None:
            closed.append(True)
            super().close()

    def opener():
        release.wait(30)
        return Source(make_workpiece("flat"))

    session = TeachingSession(opener=opener, name="simulated flat")
    session.start()
    session._stop.set()  # the stop arrives while the source is opening
    release.set()
    assert session.join(60)
    st = session.snapshot()
    assert st.state == "done" and st.reason == "stopped before the source opened"
    assert closed == [True] and st.frames == 0


def test_a_source_that_cannot_be_opened_is_an_error_state_with_the_reason() -> None:
    def opener():
        raise OSError("no such sensor")

    ended = []
    session = TeachingSession(opener=opener, name="camera 0")
    session.on_end = lambda: ended.append(True)
    session.start()
    assert session.join(10)
    st = session.snapshot()
    assert st.state == "error" and "no such sensor" in st.reason and ended == [True]


def test_start_answers_starting_and_a_spare_sensor_process_serves_each_session(tmp_path):
    settings = make_settings(tmp_path, warm_sensor=True, workpiece="corner")
    with TestClient(create_app(settings)) as client:
        service = client.app.state.service
        spare = service.spare.process
        assert spare is not None and spare.proc.is_alive()  # spawned at startup
        # ... with the console's first twin (the idle sensor's part) built in it
        assert spare.wait_ready(60.0)
        assert service.kernels.wait(600)  # (a start is refused while they are prepared)
        body = {"source": {"kind": "simulated", "workpiece": "flat", "realtime": False},
                "speed_mm_min": 2300}
        r = client.post("/api/teach/start", json=body)
        assert r.status_code == 202, r.text
        assert r.json()["state"] in ("starting", "running")  # never waits for the twin
        assert service.spare.process is None or service.spare.process is not spare  # taken
        assert _wait(lambda: client.get("/api/status").json()["state"] == "running")
        assert service.session.source.prepared is False  # (another part was built ahead)
        # the next session's sensor process is spawned while this one runs
        assert _wait(lambda: service.spare.process is not None
                     and service.spare.process.proc.is_alive(), 30)
        assert client.get("/api/status").json()["state"] == "running"
        second = service.spare.process
        client.post("/api/teach/stop")
        assert _wait(lambda: client.get("/api/status").json()["state"] == "done")
        assert second.wait_ready(60.0)  # built ahead: the twin the last session asked for
        assert client.post("/api/teach/start", json=body).status_code == 202
        assert _wait(lambda: client.get("/api/status").json()["state"] == "running")
        assert service.session.source.prepared is True  # taken by the same request
        client.post("/api/teach/stop")
        assert _wait(lambda: client.get("/api/status").json()["state"] == "done")
        assert _wait(lambda: service.spare.process is not None, 30)
        third = service.spare.process
    assert not third.proc.is_alive()  # the server's shutdown ends the spare


def test_a_prepared_start_is_built_ahead_and_the_same_start_takes_it(tmp_path):
    """``POST /api/teach/prepare`` (what the console sends as its fields change): the
    operator's next start is built in the spare process, the start with that body takes
    it; authorised and validated as the start is, and it starts nothing."""
    settings = make_settings(tmp_path, warm_sensor=True, api_token="s3cret")
    auth = {"Authorization": "Bearer s3cret"}
    body = {"source": {"kind": "simulated", "workpiece": "narrowing", "realtime": False},
            "speed_mm_min": 900}
    with TestClient(create_app(settings)) as client:
        service = client.app.state.service
        assert client.post("/api/teach/prepare", json=body).status_code == 401
        r = client.post("/api/teach/prepare", json={**body, "speed_mm_min": -1}, headers=auth)
        assert r.status_code == 422 and "speed_mm_min" in str(r.json()["detail"])
        r = client.post("/api/teach/prepare", headers=auth, json={
            "source": {"kind": "recording", "path": "recordings/x"}})
        assert r.status_code == 202 and r.json() == {"prepared": False}
        r = client.post("/api/teach/prepare", json=body, headers=auth)
        assert r.status_code == 202 and r.json() == {"prepared": True}
        assert client.get("/api/status").json()["state"] == "idle"  # nothing started
        assert service.spare.process.wait_ready(60.0)
        assert service.kernels.wait(600)
        assert client.post("/api/teach/start", json=body, headers=auth).status_code == 202
        assert _wait(lambda: client.get("/api/status").json()["state"] == "running")
        assert service.session.source.prepared is True
        client.post("/api/teach/stop", headers=auth)
        assert _wait(lambda: client.get("/api/status").json()["state"] == "done")
