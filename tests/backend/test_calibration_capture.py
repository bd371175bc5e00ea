"""Guided capture of the intrinsics over REST: on the simulated sensor the twin presents
the board at guided poses; the coverage names the empty regions until they are filled;
the solve recovers the twin's true intrinsics within their predicted 3σ, stores a new
version (not activated, its change against the one in use computed here) that activating
makes the calibration in use; an uploaded frame from any camera works the same; bad
input names the field."""

from __future__ import annotations

import base64

import cv2
import numpy as np
import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from core.sim.board import BoardSpec
from core.sim.calibset import TwinViews
from core.sim.rig import default_rig
from tests.backend.conftest import make_settings


def test_a_guided_capture_on_the_twin_calibrates_within_its_uncertainty(client):
    r = client.post("/api/calibration/captures", json={"board": "9x6", "square_mm": 1.0})
    assert r.status_code == 201, r.text
    cid = r.json()["id"]
    first = client.post(f"/api/calibration/captures/{cid}/views", json={}).json()
    assert first["views"][0]["found"] and first["views"][0]["corners"] == 54
    # one view at the centre: the corners and edges are named as missing
    assert "top-left corner" in first["coverage"]["missing"]
    assert first["coverage"]["hint"].startswith("add views near the")
    for _ in range(14):
        status = client.post(f"/api/calibration/captures/{cid}/views", json={}).json()
    assert status["coverage"]["missing"] == [] and len(status["views"]) == 15
    assert max(status["tilts_deg"]) > 20
    r = client.post(f"/api/calibration/captures/{cid}/solve", params={"author": "op"})
    assert r.status_code == 200, r.text
    res = r.json()
    truth = default_rig().camera
    for k in ("fx", "fy"):
        assert abs(res["intrinsics"][k] - getattr(truth, k)) <= 3 * res["std"][k], k
    assert res["rms_px"] < 0.1 and res["projection_px"]["centre"] < 0.1
    v = client.get(f"/api/calibration/versions/{res['version']}").json()
    assert not v["active"] and v["author"] == "op" and "guided capture" in v["note"]
    assert v["document"]["intrinsics_std"]["fx"] == pytest.approx(res["std"]["fx"])
    assert v["quality"]["intrinsics_view_names"] == [f"view {k}" for k in range(1, 16)]
    # the change against the one in use (the simulator's own calibration, taken in)
    assert res["change"] is None or res["change"]["focal_pct"] == pytest.approx(
        100 * max(abs(res["intrinsics"]["fx"] / truth.fx - 1),
                  abs(res["intrinsics"]["fy"] / truth.fy - 1)), rel=1e-6)
    r = client.post(f"/api/calibration/versions/{res['version']}/activate")
    assert r.status_code == 200
    assert client.get("/api/calibration").json()["camera_matrix"][0][0] == \
        pytest.approx(res["intrinsics"]["fx"])


def _png(image: np.ndarray) -> str:
    ok, data = cv2.imencode(".png", image)
    assert ok
    return base64.b64encode(data.tobytes()).decode()


def test_uploaded_frames_from_any_camera(client):
    twin, rng = TwinViews(default_rig(), BoardSpec()), np.random.default_rng(5)
    rig = twin.rig
    cid = client.post("/api/calibration/captures", json={"source": "upload"}).json()["id"]
    r = client.post(f"/api/calibration/captures/{cid}/views", json={})
    assert r.status_code == 422 and "image_png_base64" in r.text  # nothing to render
    blank = np.full((rig.camera.height, rig.camera.width), 90, np.uint8)
    r = client.post(f"/api/calibration/captures/{cid}/views", json={"image_png_base64":
                                                                  _png(blank)})
    assert r.status_code == 200 and not r.json()["views"][0]["found"]
    assert r.json()["views"][0]["reason"]
    for k in range(10):
        r = client.post(f"/api/calibration/captures/{cid}/views",
                        json={"image_png_base64": _png(twin.board_view(k, rng)[0])})
        assert r.status_code == 200
    res = client.post(f"/api/calibration/captures/{cid}/solve").json()
    assert abs(res["intrinsics"]["fx"] - rig.camera.fx) <= 3 * res["std"]["fx"]
    assert "view 1" in res["rejected"]  # the blank frame, with its reason


@pytest.mark.parametrize(("body", "field"), [
    ({"image_png_base64": "not base64!"}, "base64"),
    ({"image_png_base64": base64.b64encode(b"GIF89a....").decode()}, "PNG"),
    ({"image_png_base64": "", "extra": 1}, "extra"),
])
def test_bad_views_name_the_field(client, body, field):
    cid = client.post("/api/calibration/captures", json={"source": "upload"}).json()["id"]
    r = client.post(f"/api/calibration/captures/{cid}/views", json=body)
    assert r.status_code == 422 and field in r.text, r.text


def test_bad_captures_and_the_token(tmp_path, client):
    assert client.post("/api/calibration/captures", json={"board": "nine"}).status_code == 422
    assert client.post("/api/calibration/captures", json={"board": "2x2"}).status_code == 422
    assert client.get("/api/calibration/captures/77").status_code == 404
    cid = client.post("/api/calibration/captures", json={}).json()["id"]
    r = client.post(f"/api/calibration/captures/{cid}/solve")
    assert r.status_code == 422 and "views" in r.text
    assert client.delete(f"/api/calibration/captures/{cid}").status_code == 204
    with TestClient(create_app(make_settings(tmp_path / "t", api_token="s3cret"))) as c:
        assert c.post("/api/calibration/captures", json={}).status_code == 401
        assert c.post("/api/calibration/versions/1/activate").status_code == 401


def test_an_upload_of_the_wrong_size_is_refused_from_its_header(monkeypatch):
    """A PNG declaring 4000×4000 (within the general limits, not the camera's size) is
    refused before it is decompressed: decoding it is never tried."""
    from backend.errors import Invalid
    from backend.services import captures

    big = cv2.imencode(".png", np.zeros((4000, 4000), np.uint8))[1].tobytes()
    good = cv2.imencode(".png", np.zeros((1200, 1600), np.uint8))[1].tobytes()
    calibration = default_rig().calibration()
    assert tuple(calibration.camera.image_size) == (1600, 1200)
    decoded: list[int] = []
    real = cv2.imdecode
    monkeypatch.setattr(cv2, "imdecode",
                        lambda *a: decoded.append(1) or real(*a))
    with pytest.raises(Invalid, match="4000×4000"):
        captures.decode_png(base64.b64encode(big).decode(), calibration)
    assert decoded == []
    assert captures.decode_png(base64.b64encode(good).decode(), calibration).shape \
        == (1200, 1600)
    assert decoded == [1]
