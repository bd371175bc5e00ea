"""A calibration document can not poison the server: every integer is bounded when it is
PUT (422 naming the field), and a bad file already in the data folder never stops the
server from starting — it starts, and says what is wrong."""

from __future__ import annotations

import json

import httpx
import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from core.sim.rig import default_rig
from tests.backend.conftest import LiveServer, make_settings


def _document() -> dict:
    return default_rig().calibration().to_dict()


@pytest.mark.parametrize("size", [[10**400, 480], [640, 10**20], [100_000, 100_000],
                                  [0, 480], [640.0, 480]])
def test_unbounded_image_sizes_are_refused(client, size):
    r = client.put("/api/calibration", json={**_document(), "image_size": size})
    assert r.status_code == 422, r.text
    assert "image_size" in r.text
    assert client.get("/api/calibration").json()["image_size"] != size


def test_a_bad_stored_calibration_does_not_stop_the_server(tmp_path):
    doc = {**_document(), "image_size": [10**400, 480]}
    (tmp_path / "calibration.json").write_text(json.dumps(doc))
    with LiveServer(make_settings(tmp_path, viser_enabled=True)) as srv, \
            httpx.Client(base_url=srv.url, timeout=30) as api:
        assert api.get("/api/health").json()["status"] == "ok"
        r = api.get("/api/calibration")
        assert r.status_code == 409 and "image_size" in r.json()["detail"]
        assert api.get("/console/").status_code == 200
        # and a good one put over it is used at once
        assert api.put("/api/calibration", json=_document()).status_code == 200
        assert api.get("/api/calibration").status_code == 200


def test_the_api_answers_the_same_when_the_console_is_off(tmp_path):
    (tmp_path / "calibration.json").write_text("{not json")
    with TestClient(create_app(make_settings(tmp_path))) as c:
        assert c.get("/api/calibration").status_code == 409


@pytest.mark.parametrize("outside", [False, True])
def test_a_bad_stored_calibration_names_no_server_path(tmp_path, outside):
    data = tmp_path / "data"
    data.mkdir()
    cal = (tmp_path / "elsewhere" / "cell-7.json") if outside else data / "calibration.json"
    cal.parent.mkdir(exist_ok=True)
    cal.write_text("{not json")
    extra = {"calibration_path": cal} if outside else {}
    with TestClient(create_app(make_settings(data, **extra))) as c:
        r = c.get("/api/calibration")
    assert r.status_code == 409, r.text
    detail = r.json()["detail"]
    assert cal.name in detail and str(tmp_path) not in detail, detail
    assert "/" + cal.parent.name + "/" not in detail
