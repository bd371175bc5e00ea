"""The calibration's history over REST: every calibration a version (who, when), the one
in use marked, a new one's difference to the one in use (computed here from the two
documents), rollback to any version (the file sessions read is that version's), no
activation while a session runs (409), a calibration file found in the data folder
taken in, and the version a path was taught with recorded on the path and in its
program's header."""

from __future__ import annotations

import json

import numpy as np
import pytest

from core.sim.rig import default_rig
from tests.backend.conftest import wait_state


def _document(fx_scale: float = 1.0, plane_d: float = 0.0) -> dict:
    doc = default_rig().calibration().to_dict()
    doc["camera_matrix"][0][0] *= fx_scale
    doc["laser_planes"][0]["d"] += plane_d
    return doc


def test_versions_are_stored_compared_and_rolled_back(client, tmp_path):
    a, b = _document(), _document(1.002)
    r = client.put("/api/calibration", json=a, params={"author": "A. Smith", "note": "first"})
    assert r.status_code == 200, r.text
    assert client.put("/api/calibration", json=b, params={"author": "B. Jones"}
                      ).status_code == 200
    versions = client.get("/api/calibration/versions").json()
    assert [(v["author"], v["active"]) for v in versions] == [("B. Jones", True),
                                                               ("A. Smith", False)]
    v_a, v_b = versions[1]["version"], versions[0]["version"]
    assert versions[1]["note"] == "first"
    # a third one stored without activating: its change against B, computed here
    c = _document(0.999, plane_d=0.01)
    r = client.post("/api/calibration/versions", json=c, params={"author": "C"})
    assert r.status_code == 201, r.text
    new = r.json()
    assert not new["active"] and new["change"]["against_version"] == v_b
    fx_b, fx_c = b["camera_matrix"][0][0], c["camera_matrix"][0][0]
    assert new["change"]["focal_pct"] == pytest.approx(100 * abs(fx_c / fx_b - 1), rel=1e-9)
    assert new["change"]["plane_mm"] == pytest.approx(0.01, abs=1e-9)
    assert new["change"]["hand_eye_mm"] == 0.0
    assert client.get("/api/calibration").json()["camera_matrix"] == b["camera_matrix"]
    # rollback to A: the file sessions read is A's
    r = client.post(f"/api/calibration/versions/{v_a}/activate")
    assert r.status_code == 200 and r.json()["active"], r.text
    assert client.get("/api/calibration").json()["camera_matrix"] == a["camera_matrix"]
    on_disk = json.loads((tmp_path / "calibration.json").read_text())
    assert on_disk["camera_matrix"] == a["camera_matrix"]
    detail = client.get(f"/api/calibration/versions/{v_b}").json()
    assert detail["document"]["camera_matrix"] == b["camera_matrix"]
    assert detail["change"]["against_version"] == v_a
    assert client.get("/api/calibration/versions/999").status_code == 404
    assert client.post("/api/calibration/versions/999/activate").status_code == 404


def test_a_file_found_in_the_data_folder_is_taken_in(client, tmp_path):
    a = _document(1.001)
    (tmp_path / "calibration.json").write_text(json.dumps(a))
    (found,) = client.get("/api/calibration/versions").json()
    assert found["active"] and "found in the data folder" in found["note"]
    assert client.put("/api/calibration", json=_document()).status_code == 200
    assert [v["active"] for v in client.get("/api/calibration/versions").json()] == \
        [True, False]


def test_no_calibration_is_activated_while_a_session_runs(client):
    assert client.put("/api/calibration", json=_document()).status_code == 200
    (v,) = client.get("/api/calibration/versions").json()
    r = client.post("/api/teach/start", json={"source": {"kind": "simulated",
                                                         "workpiece": "flat"},
                                             "fps": 5.0})
    assert r.status_code == 202, r.text
    try:
        r = client.put("/api/calibration", json=_document(1.01))
        assert r.status_code == 409 and "session is running" in r.json()["detail"]
        r = client.post(f"/api/calibration/versions/{v['version']}/activate")
        assert r.status_code == 409
        assert len(client.get("/api/calibration/versions").json()) == 1  # nothing stored
        # storing without activating is allowed (to compare it meanwhile)
        assert client.post("/api/calibration/versions", json=_document(1.01)
                           ).status_code == 201
    finally:
        client.post("/api/teach/stop")
    wait_state(client, ("done", "stopped", "failed"))
    assert client.put("/api/calibration", json=_document(1.01)).status_code == 200


def test_a_path_records_the_calibration_it_was_taught_with(client):
    doc = _document()
    assert client.put("/api/calibration", json=doc).status_code == 200
    (v,) = client.get("/api/calibration/versions").json()
    path = {"format": "seamteach-path/1", "calibration": doc, "points": [
        {"p": [0.0, float(y), 0.0], "n": [0.0, 0.0, 1.0]} for y in range(20)]}
    r = client.post("/api/paths", json={"name": "taught", "document": path})
    assert r.status_code == 201 and r.json()["calibration_version"] == v["version"]
    stored = client.get(f"/api/paths/{r.json()['id']}").json()["document"]
    assert stored["calibration_version"] == v["version"]  # the document records it too
    program = client.get(f"/api/paths/{r.json()['id']}/export", params={"format": "abb"})
    assert program.status_code == 200
    text = program.content.decode()
    assert f"taught with calibration version {v['version']} (sha256:" in text
    other = {**path, "calibration": _document(1.05)}  # a calibration never stored
    r = client.post("/api/paths", json={"name": "elsewhere", "document": other})
    assert r.json()["calibration_version"] is None
    assert np.isfinite(r.json()["length_mm"])


def test_the_calibration_file_is_a_version_from_the_start(tmp_path):
    """A calibration.json written by the command line before the server starts is in
    the history, active, before any request asks for it (a path taught first records
    its version)."""
    from fastapi.testclient import TestClient

    from backend.app import create_app
    from backend.db import repository
    from core.formats.calibfile import save_calibration
    from tests.backend.conftest import make_settings

    settings = make_settings(tmp_path)
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    save_calibration(default_rig().calibration(), settings.calibration_file)
    with TestClient(create_app(settings)) as c, c.app.state.sessions() as db:
        (row,) = repository.calibration_history(db, 10)
        assert repository.active_calibration(db).id == row.id
        assert "found in the data folder" in row.note
