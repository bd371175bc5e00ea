"""Basler cameras over REST, on pylon's camera emulation playing a recording
(``SEAMTEACH_CAMERA_EMULATION``): listing, selecting for the idle preview with exposures
and gain, a session that teaches the path ``seamteach replay`` writes, the failures."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from fastapi.testclient import TestClient
from typer.testing import CliRunner

from backend.app import create_app
from backend.cli import app as cli
from tests.backend.conftest import make_settings, wait_state

# cameras and sessions: nothing is stored in or read from the database (the PostgreSQL pass
# of the backend tests leaves these out: they would only repeat the camera's minute)
pytestmark = pytest.mark.database_free


@pytest.fixture
def emulated(pylon, camera_recording, tmp_path):
    settings = make_settings(tmp_path, camera_emulation=camera_recording)
    with TestClient(create_app(settings)) as c:
        yield c


def _points(doc: dict) -> np.ndarray:
    return np.array([p["p"] for p in doc["points"]], float)


def test_the_cameras_are_listed_with_serial_and_model(emulated) -> None:
    r = emulated.get("/api/cameras")
    assert r.status_code == 200
    body = r.json()
    assert body["available"] is True and body["reason"] == "" and body["selected"] is None
    emu = [c for c in body["cameras"] if c["emulated"]]
    assert emu and emu[0]["serial"] == "0815-0000" and emu[0]["model"] == "Emulation"
    assert emu[0]["device_class"] == "BaslerCamEmu"


def test_a_rest_session_on_the_emulated_camera_teaches_the_replays_path(
        emulated, camera_recording, tmp_path) -> None:
    r = emulated.post("/api/teach/start", json={"source": {"kind": "basler",
                                                           "serial": "0815-0000"}})
    assert r.status_code == 202, r.text
    st = wait_state(emulated, ("done", "error"))
    assert st["state"] == "done", st
    assert st["source"] == f"Basler Emulation (0815-0000) playing {camera_recording.name}"
    assert emulated.get("/api/health").json()["sensor"] == "none"
    doc = emulated.get("/api/teach/current").json()
    out = tmp_path / "replayed.json"
    result = CliRunner().invoke(cli, ["replay", str(camera_recording), "--out", str(out)])
    assert result.exit_code == 0, result.output
    replayed = json.loads(out.read_text())
    a, b = _points(doc), _points(replayed)
    assert a.shape == b.shape and len(a) > 20
    assert float(np.linalg.norm(a - b, axis=1).max()) < 0.001
    assert st["dropped"] == 0


def test_an_unknown_serial_and_a_wrong_setting_are_refused_naming_them(emulated) -> None:
    r = emulated.post("/api/teach/start", json={"source": {"kind": "basler",
                                                           "serial": "9999-0000"}})
    assert r.status_code == 409 and r.json()["detail"] == \
        "source: no Basler camera with serial 9999-0000"
    r = emulated.post("/api/teach/start", json={"source": {"kind": "basler",
                                                           "gain_db": 99}})
    assert r.status_code == 422 and "gain_db" in r.text
    r = emulated.put("/api/camera", json={"serial": "../etc"})
    assert r.status_code == 422 and "serial" in r.text
    assert emulated.get("/api/status").json()["state"] == "idle"


def test_a_timeout_ends_the_rest_session_with_its_reason_and_the_server_stays_healthy(
        emulated) -> None:
    r = emulated.post("/api/teach/start", json={"source": {
        "kind": "basler", "trigger": "hardware", "trigger_line": "Line3", "timeout_s": 0.3}})
    assert r.status_code == 202, r.text
    st = wait_state(emulated, ("done", "error"))
    assert st["state"] == "error"
    assert "within 0.3 s (waiting for a trigger on Line3)" in st["reason"]
    health = emulated.get("/api/health").json()
    assert health["status"] == "ok" and "trigger on Line3" in health["session_error"]
    # the camera was closed: a new session opens it again
    r = emulated.post("/api/teach/start", json={"source": {"kind": "basler"}})
    assert r.status_code == 202
    assert wait_state(emulated, ("done", "error"))["state"] == "done"


def test_the_emulation_without_a_recording_is_refused(pylon, tmp_path) -> None:
    with TestClient(create_app(make_settings(tmp_path))) as c:
        r = c.post("/api/teach/start", json={"source": {"kind": "basler"}})
        assert r.status_code == 409
        assert "SEAMTEACH_CAMERA_EMULATION" in r.json()["detail"]


def test_a_selected_camera_is_previewed_with_its_settings_while_idle(
        pylon, camera_recording, tmp_path) -> None:
    settings = make_settings(tmp_path, camera_emulation=camera_recording, preview=True)
    with TestClient(create_app(settings)) as c:
        assert c.get("/api/live").json()["sensor"] == "simulated"
        r = c.put("/api/camera", json={"serial": "0815-0000", "exposure_led_us": 1500,
                                       "gain_db": 3})
        assert r.status_code == 200, r.text
        assert r.json()["selected"]["exposure_led_us"] == 1500
        deadline = time.monotonic() + 20
        live = c.get("/api/live").json()
        while live["frames"] < 4 and time.monotonic() < deadline:
            time.sleep(0.1)
            live = c.get("/api/live").json()
        assert live["sensor"] == "basler" and live["workpiece"] is None
        assert live["frames"] >= 4 and live["error"] is None
        assert c.get("/api/health").json()["sensor"] == "basler"
        camera = c.app.state.live.current._source.grabber.inner.camera
        assert camera.ExposureTime.Value == pytest.approx(1500.0)
        assert camera.Gain.Value == pytest.approx(3.0, abs=0.01)
        assert c.get("/api/live/led.png").status_code == 200
        # a session takes the camera from the preview, and hands it back at the end
        r = c.post("/api/teach/start", json={"source": {"kind": "basler"}})
        assert r.status_code == 202
        assert wait_state(c, ("done", "error"))["state"] == "done"
        r = c.delete("/api/camera")
        assert r.status_code == 200 and r.json()["selected"] is None
        assert c.get("/api/live").json()["sensor"] == "simulated"


def test_camera_settings_are_refused_while_a_session_runs(pylon, camera_recording,
                                                          tmp_path) -> None:
    settings = make_settings(tmp_path, camera_emulation=camera_recording)
    with TestClient(create_app(settings)) as c:
        r = c.post("/api/teach/start", json={"source": {"kind": "basler"}})
        assert r.status_code == 202
        r = c.put("/api/camera", json={"gain_db": 2})
        assert r.status_code == 409 and "while idle" in r.json()["detail"]
        wait_state(c, ("done", "error"))
        assert c.put("/api/camera", json={"gain_db": 2}).status_code == 200


def test_camera_changes_need_the_token(pylon, camera_recording, tmp_path) -> None:
    settings = make_settings(tmp_path, camera_emulation=camera_recording, api_token="s3cret")
    with TestClient(create_app(settings)) as c:
        assert c.put("/api/camera", json={"gain_db": 2}).status_code == 401
        assert c.delete("/api/camera").status_code == 401
        assert c.get("/api/cameras").status_code == 200


def test_without_the_sdk_the_list_says_why_and_a_start_is_refused(monkeypatch, tmp_path):
    import backend.runtime.cameras

    monkeypatch.setattr(backend.runtime.cameras, "sdk_problem",
                        lambda: "pypylon is not installed: pip install 'seamteach[basler]'")
    with TestClient(create_app(make_settings(tmp_path))) as c:
        body = c.get("/api/cameras").json()
        assert body == {"available": False, "cameras": [], "selected": None,
                        "reason": "pypylon is not installed: pip install 'seamteach[basler]'"}
        r = c.post("/api/teach/start", json={"source": {"kind": "basler"}})
        assert r.status_code == 409 and "pip install 'seamteach[basler]'" in r.json()["detail"]
        r = c.put("/api/camera", json={})
        assert r.status_code == 409 and r.json()["detail"].startswith("camera: pypylon")


def test_the_cli_lists_the_cameras(pylon) -> None:
    result = CliRunner().invoke(cli, ["cameras", "--emulation"])
    assert result.exit_code == 0, result.output
    assert "0815-0000" in result.output and "Emulation" in result.output
