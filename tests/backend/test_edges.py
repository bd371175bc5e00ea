"""The edge of the server: the documents' schemas in OpenAPI, the status read from the
session state, an honest health report, the console plugged in by its entry point."""

from __future__ import annotations

import numpy as np
import pytest
from fastapi.testclient import TestClient

from backend.app import create_app, installed_console
from backend.schemas import Status
from core.formats.pathfile import RawPoints, path_document, path_from_document
from core.geometry.stage import stage_xyz
from core.teach.path import process
from core.teach.session import SessionState
from tests.backend.conftest import make_settings


def test_openapi_shows_the_path_and_calibration_documents(client) -> None:
    spec = client.get("/openapi.json").json()
    save = spec["paths"]["/api/paths"]["post"]["requestBody"]["content"][
        "application/json"]["schema"]["properties"]["document"]
    doc = next(s for s in save["anyOf"] if s.get("type") == "object")
    point = doc["properties"]["points"]["items"]
    assert {"p", "n"} <= set(point["required"]) and point["properties"]["p"]["maxItems"] == 3
    assert doc["additionalProperties"] is True  # other tools' keys are kept
    put = spec["paths"]["/api/calibration"]["put"]["requestBody"]["content"][
        "application/json"]["schema"]
    assert {"camera_matrix", "T_world_camera", "laser_planes"} <= set(put["properties"])
    got = spec["paths"]["/api/calibration"]["get"]["responses"]["200"]["content"][
        "application/json"]["schema"]
    assert "T_world_camera" in got["properties"]
    # the core's reader stays the validator: its message names the entry and field
    bad = {"format": "seamteach-path/1", "points": [{"p": [0, 0, 0], "n": [0, 0, 2]}]}
    r = client.post("/api/paths", json={"name": "x", "document": bad})
    assert r.status_code == 422 and "points[0].n" in r.text


def test_status_is_the_session_state_read_field_by_field() -> None:
    raw = RawPoints
    chunks = tuple(raw(np.zeros((k, 3)), np.tile([0.0, 0, 1], (k, 1)), np.zeros(k),
                       np.zeros(k, np.int64), np.zeros(k), np.ones(k)) for k in (3, 4))
    st = SessionState(state="running", source="recording r", frames=12, led_frames=6,
                      laser_frames=6, dropped=1, fps=29.97654, tracking_error_mm=float("nan"),
                      timings_ms={"groove": 1.234567}, raw=chunks)
    s = Status.of(7, st)
    assert (s.state, s.source, s.session, s.frames, s.dropped) == ("running", "recording r",
                                                                    7, 12, 1)
    assert s.raw_points == 7 and s.path_points == 0 and s.tracking_error_mm is None
    assert s.fps == 29.977 and s.timings_ms == {"groove": 1.2346}
    assert Status.of(3, None) == Status(state="idle", session=3)


def test_health_names_the_sensor_in_use(tmp_path) -> None:
    with TestClient(create_app(make_settings(tmp_path / "a"))) as c:  # no preview
        assert c.get("/api/health").json()["sensor"] == "none"
    with TestClient(create_app(make_settings(tmp_path / "b", preview=True))) as c:
        assert c.get("/api/health").json()["sensor"] == "simulated"


def test_a_stored_path_reads_back_as_the_processed_path() -> None:
    y = np.linspace(0.0, 30.0, 61)
    p = np.stack([0.2 * np.sin(y / 5.0), y, 0.01 * y], axis=1)
    n = np.tile([0.0, 0.0, 1.0], (len(y), 1))
    raw = RawPoints(p, n, y / 10.0, np.arange(len(y)),
                                            np.full(len(y), 0.08), np.ones(len(y)))
    path = process(raw)
    back = path_from_document(path_document(path, [], None)).processed()
    for key in ("p", "n", "tangent", "t", "frame", "confidence"):
        np.testing.assert_allclose(getattr(back, key), getattr(path, key), atol=1e-5)
    np.testing.assert_allclose(back.width, path.width, atol=1e-5)
    # another tool's file without the extra keys: tangent along the polyline, unit
    foreign = {"format": "seamteach-path/1", "points": [
        {"p": [0, 2 * i, 0], "n": [0, 0, 1]} for i in range(5)]}
    other = path_from_document(foreign).processed()
    np.testing.assert_allclose(other.tangent, np.tile([0.0, 1.0, 0.0], (5, 1)))
    assert np.all(np.isnan(other.width)) and np.all(other.confidence == 1.0)


def test_stage_positions_have_two_or_three_axes() -> None:
    np.testing.assert_array_equal(stage_xyz([1.5, -2.0]), [1.5, -2.0, 0.0])
    np.testing.assert_array_equal(stage_xyz(np.array([1.0, 2.0, 3.0])), [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="2 or 3"):
        stage_xyz([1.0, 2.0, 3.0, 4.0])


def test_the_console_is_plugged_in_by_its_entry_point() -> None:
    from frontend.console import Console  # (the test may import both sides)

    assert installed_console() is Console
    with pytest.raises(RuntimeError, match="no console 'qt'"):
        installed_console("qt")
