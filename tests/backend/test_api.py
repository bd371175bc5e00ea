"""The REST API with TestClient: the teaching cycle, persistence, auth, bad input."""

from __future__ import annotations

import json
import shutil
import time

import numpy as np
import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from core.export import FORMATS
from core.formats.pathfile import path_from_document
from tests.backend.conftest import make_settings, wait_state


def _teach(client, **body) -> dict:
    req = {"source": {"kind": "simulated", "workpiece": "flat", "realtime": False}}
    req.update(body)
    r = client.post("/api/teach/start", json=req)
    assert r.status_code == 202, r.text
    return wait_state(client, ("done", "error"))


def test_teach_save_list_export_compare_delete(client):
    assert client.get("/api/status").json()["state"] == "idle"
    done = _teach(client)
    assert done["state"] == "done" and done["path_points"] > 100
    current = client.get("/api/teach/current").json()
    assert current["format"] == "seamteach-path/1" and len(current["points"]) > 100
    r = client.post("/api/paths", json={"name": "flat", "notes": "first"})
    assert r.status_code == 201, r.text
    first = r.json()
    assert first["points"] == done["path_points"]
    # a second, posted document: the first shifted by 0.2 mm in z
    doc = json.loads(json.dumps(current))
    for p in doc["points"]:
        p["p"][2] += 0.2
    second = client.post("/api/paths", json={"name": "shifted", "document": doc}).json()
    page = client.get("/api/paths", params={"limit": 1}).json()
    newest = [entry["id"] for entry in page["items"]]
    older = client.get("/api/paths", params={"offset": 1}).json()["items"]
    assert page["total"] == 2 and newest == [second["id"]]
    assert older[0]["id"] == first["id"]
    for fmt in FORMATS:
        r = client.get(f"/api/paths/{first['id']}/export", params={"format": fmt,
                                                                  "name": "../evil name"})
        assert r.status_code == 200, (fmt, r.text)
        cd = r.headers["content-disposition"]
        assert cd.startswith("attachment; filename=") and "/" not in cd and ".." not in cd
        assert len(r.content) > 100
    detail = client.get(f"/api/paths/{first['id']}").json()
    assert [e["format"] for e in detail["exports"]] == list(FORMATS)
    cmp_ = client.post("/api/paths/compare", json={"reference": first["id"],
                                                  "other": second["id"]}).json()
    assert cmp_["rms_mm"] == pytest.approx(0.2, abs=1e-3)
    assert np.allclose(cmp_["mean_offset_mm"], [0, 0, 0.2], atol=1e-3)
    assert cmp_["rotation_deg"] < 0.01
    r = client.patch(f"/api/paths/{first['id']}", json={"notes": "checked"})
    assert r.json()["notes"] == "checked" and r.json()["name"] == "flat"
    assert client.delete(f"/api/paths/{second['id']}").status_code == 204
    assert client.get(f"/api/paths/{second['id']}").status_code == 404
    assert client.get("/api/paths").json()["total"] == 1


def test_paths_survive_a_restart(tmp_path):
    settings = make_settings(tmp_path)
    with TestClient(create_app(settings)) as c:
        doc = _posted_document()
        saved = c.post("/api/paths", json={"name": "kept", "document": doc}).json()
    with TestClient(create_app(make_settings(tmp_path))) as c:
        back = c.get(f"/api/paths/{saved['id']}").json()
        assert back["name"] == "kept"
        assert path_from_document(back["document"]).p.tolist() == \
            path_from_document(doc).p.tolist()


def _posted_document() -> dict:
    y = np.arange(0.0, 50.0, 1.0)
    return {"format": "seamteach-path/1", "units": "mm", "frame": "workpiece",
            "points": [{"p": [0.0, float(v), 0.0], "n": [0.0, 0.0, 1.0], "t": v / 38,
                        "frame": int(v)} for v in y], "detections": []}


def test_a_second_start_is_a_conflict_and_stop_keeps_the_path(client):
    r = client.post("/api/teach/start", json={"source": {"kind": "simulated",
                                                         "workpiece": "flat"}})
    assert r.status_code == 202
    assert client.post("/api/teach/start", json={}).status_code == 409
    deadline = time.monotonic() + 60
    while client.get("/api/status").json()["raw_points"] == 0:
        assert time.monotonic() < deadline
        time.sleep(0.05)
    s = client.post("/api/teach/stop").json()
    assert s["state"] == "done" and s["reason"] == "stopped" and s["path_points"] > 0


def test_replay_a_recording_inside_the_data_folder_only(client, tmp_path, sample_dir):
    shutil.copytree(sample_dir, tmp_path / "recordings" / "sample")
    recs = client.get("/api/recordings").json()
    assert recs == [{"path": "recordings/sample", "frames": 16, "fps": 30.0,
                     "image_size": [1600, 1200]}]
    done = _teach(client, source={"kind": "recording", "path": "recordings/sample"})
    assert done["state"] == "done" and done["frames"] == 16
    for bad in ("../outside", "/etc", "recordings/../../x"):
        r = client.post("/api/teach/start", json={"source": {"kind": "recording", "path": bad}})
        assert r.status_code == 400 and "outside the data folder" in r.json()["detail"]
    r = client.post("/api/teach/start", json={"source": {"kind": "recording",
                                                         "path": "recordings/none"}})
    assert r.status_code == 404


def test_a_session_error_leaves_the_server_healthy(client, tmp_path, sample_dir):
    rec = tmp_path / "recordings" / "broken"
    shutil.copytree(sample_dir, rec)
    (rec / "calibration.json").write_text("{}")  # the recording cannot even open
    r = client.post("/api/teach/start", json={"source": {"kind": "recording",
                                                         "path": "recordings/broken"}})
    assert r.status_code == 422 and "calibration" in r.json()["detail"]
    assert client.get("/api/health").json()["status"] == "ok"


@pytest.mark.parametrize("body, field", [
    ({"speed_mm_min": 5}, "speed_mm_min"),
    ({"fps": 0}, "fps"),
    ({"source": {"kind": "simulated", "workpiece": "cube"}}, "workpiece"),
    ({"source": {"kind": "camera", "cti_file": "x.cti"}}, "cti_file"),
    ({"source": {"kind": "basler", "exposure_led_us": 1}}, "exposure_led_us"),
    ({"source": {"kind": "basler", "trigger": "sometimes"}}, "trigger"),
    ({"kp": -1}, "kp"),
])
def test_bad_start_requests_name_the_field(client, body, field):
    r = client.post("/api/teach/start", json=body)
    assert r.status_code == 422
    assert field in json.dumps(r.json()["detail"])


def test_bad_path_documents_and_ids(client):
    r = client.post("/api/paths", json={"name": "x", "document": {"format": "nope/1"}})
    assert r.status_code == 422 and "format" in r.json()["detail"]
    doc = _posted_document()
    doc["points"][3]["n"] = [0, 0, 3]
    r = client.post("/api/paths", json={"name": "x", "document": doc})
    assert r.status_code == 422 and "points[3].n" in r.json()["detail"]
    assert client.post("/api/paths", json={"name": ""}).status_code == 422
    assert client.post("/api/paths", json={"name": "x"}).status_code == 409  # no session
    assert client.get("/api/paths/999").status_code == 404
    assert client.get("/api/paths/abc").status_code == 422
    ok = client.post("/api/paths", json={"name": "x", "document": _posted_document()}).json()
    r = client.get(f"/api/paths/{ok['id']}/export", params={"format": "pdf"})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "format"]
    assert client.post("/api/paths/compare", json={"reference": ok["id"],
                                                  "other": 999}).status_code == 404


def test_calibration_get_put_keeps_the_previous(client, tmp_path):
    cal = client.get("/api/calibration").json()
    assert cal["format"] == "seamteach-calibration/1"
    cal["laser_planes"][0]["d"] += 0.5
    r = client.put("/api/calibration", json=cal)
    assert r.status_code == 200
    cal["laser_planes"][0]["d"] += 0.5
    client.put("/api/calibration", json=cal)
    assert client.get("/api/calibration").json()["laser_planes"][0]["d"] == \
        pytest.approx(cal["laser_planes"][0]["d"])
    previous = json.loads((tmp_path / "calibration.previous.json").read_text())
    assert previous["laser_planes"][0]["d"] == pytest.approx(cal["laser_planes"][0]["d"] - 0.5)
    bad = dict(cal, camera_matrix=[[1, 0], [0, 1]])
    r = client.put("/api/calibration", json=bad)
    assert r.status_code == 422 and "camera_matrix" in r.json()["detail"]


def test_uploads_over_the_limit_are_refused(tmp_path):
    with TestClient(create_app(make_settings(tmp_path, max_upload_bytes=1000))) as c:
        r = c.post("/api/paths", json={"name": "x", "document": _posted_document()})
        assert r.status_code == 413


def test_auth_when_a_token_is_configured(tmp_path):
    with TestClient(create_app(make_settings(tmp_path, api_token="s3cret"))) as c:
        doc = {"name": "x", "document": _posted_document()}
        assert c.post("/api/paths", json=doc).status_code == 401
        r = c.post("/api/paths", json=doc, headers={"Authorization": "Bearer wrong"})
        assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer"
        r = c.post("/api/paths", json=doc, headers={"Authorization": "Bearer s3cret"})
        assert r.status_code == 201
        assert c.get("/api/paths").status_code == 200  # reading needs no token
        assert c.delete(f"/api/paths/{r.json()['id']}").status_code == 401
        assert c.put("/api/calibration", json={}).status_code == 401
        assert c.post("/api/teach/start", json={}).status_code == 401


def test_server_sent_events_report_states_and_points(client):
    _teach(client)
    with client.stream("GET", "/api/teach/events", params={"interval_s": 0.05}) as r:
        assert r.headers["content-type"].startswith("text/event-stream")
        events, data = [], []
        for line in r.iter_lines():
            if line.startswith("event:"):
                events.append(line.split(":", 1)[1].strip())
            elif line.startswith("data:"):
                data.append(json.loads(line.split(":", 1)[1]))
            if {"points", "state"} <= set(events) and len(data) == len(events):
                break
    state = data[events.index("state")]
    points = data[events.index("points")]
    assert state["state"] == "done"
    assert len(points["p"]) == state["raw_points"]


def test_chunked_uploads_over_the_limit_are_refused(tmp_path):
    with TestClient(create_app(make_settings(tmp_path, max_upload_bytes=1000))) as c:
        def chunks():
            for _ in range(10):
                yield b" " * 500
        r = c.post("/api/paths", content=chunks(), headers={"content-type": "application/json"})
        assert r.status_code == 413


def test_a_session_that_fails_at_run_time_leaves_the_server_healthy(client, tmp_path,
                                                                   sample_dir, monkeypatch):
    import core.teach.session

    shutil.copytree(sample_dir, tmp_path / "recordings" / "sample")

    def broken(image, params=None):
        raise MemoryError("the vision code fell over")

    monkeypatch.setattr(core.teach.session, "detect_groove", broken)
    s = _teach(client, source={"kind": "recording", "path": "recordings/sample"})
    assert s["state"] == "error" and "MemoryError: the vision code fell over" in s["reason"]
    health = client.get("/api/health").json()
    assert health["status"] == "ok" and "MemoryError" in health["session_error"]
    monkeypatch.undo()
    again = _teach(client, source={"kind": "recording", "path": "recordings/sample"})
    assert again["state"] == "done"


def test_a_genicam_camera_without_a_producer_is_unavailable(client):
    r = client.post("/api/teach/start", json={"source": {"kind": "camera"}})
    assert r.status_code == 409 and "SEAMTEACH_GENTL_PRODUCER" in r.json()["detail"]
    from dataclasses import replace

    service = client.app.state.service
    service.place = replace(service.place, gentl_producer=service.data_dir / "x.cti")
    r = client.post("/api/teach/start", json={"source": {"kind": "camera"}})
    assert r.status_code == 409 and "calibration" in r.json()["detail"]
    client.put("/api/calibration", json=client.get("/api/calibration").json())
    r = client.post("/api/teach/start", json={"source": {"kind": "camera"}})
    assert r.status_code == 409 and r.json()["detail"].startswith("source: camera:")
    # a client never names a library for the server to load
    r = client.post("/api/teach/start", json={"source": {"kind": "camera",
                                                         "cti_file": "/tmp/evil.cti"}})
    assert r.status_code == 422 and "cti_file" in r.text
    assert client.get("/api/status").json()["state"] == "idle"


def test_a_blank_name_is_refused(client) -> None:
    doc = {"format": "seamteach-path/1",
           "points": [{"p": [0, y, 0], "n": [0, 0, 1]} for y in range(5)]}
    r = client.post("/api/paths", json={"name": "   ", "document": doc})
    assert r.status_code == 422 and "name" in r.text
    r = client.post("/api/paths", json={"name": "  kept  ", "document": doc})
    assert r.status_code == 201 and r.json()["name"] == "kept"
    assert client.patch(f"/api/paths/{r.json()['id']}", json={"name": " "}).status_code == 422


def test_a_name_already_used_is_refused_with_a_free_one_proposed_or_replaced(client):
    first = client.post("/api/paths", json={"name": "seam", "document": _posted_document()})
    assert first.status_code == 201
    pid = first.json()["id"]
    client.get(f"/api/paths/{pid}/export", params={"format": "csv"})  # an export to keep
    r = client.post("/api/paths", json={"name": " seam ", "document": _posted_document()})
    assert r.status_code == 409
    assert "name: 'seam' is already used by path #" + str(pid) in r.json()["detail"]
    assert "'seam 2'" in r.json()["detail"]
    assert [p["name"] for p in client.get("/api/paths").json()["items"]] == ["seam"]
    assert client.post("/api/paths", json={"name": "seam 2",
                                           "document": _posted_document()}).status_code == 201
    r = client.post("/api/paths", json={"name": "seam", "document": _posted_document()})
    assert "'seam 3'" in r.json()["detail"]  # the next free one

    moved = _posted_document()
    for p in moved["points"]:
        p["p"][0] = 1.0
    r = client.post("/api/paths", json={"name": "seam", "document": moved, "replace": True})
    assert r.status_code == 201 and r.json()["id"] == pid  # the same path, new content
    detail = client.get(f"/api/paths/{pid}").json()
    assert detail["document"]["points"][0]["p"][0] == 1.0
    assert [e["format"] for e in detail["exports"]] == ["csv"]  # its history kept
    assert client.get("/api/paths").json()["total"] == 2

    # renaming onto a used name is refused too; onto its own name is no change
    other = next(p["id"] for p in client.get("/api/paths").json()["items"]
                 if p["name"] == "seam 2")
    r = client.patch(f"/api/paths/{other}", json={"name": "seam"})
    assert r.status_code == 409 and "already used" in r.json()["detail"]
    assert client.patch(f"/api/paths/{other}", json={"name": "seam 2"}).status_code == 200
    assert client.patch(f"/api/paths/{other}", json={"name": "weld"}).json()["name"] == "weld"


def test_ids_beyond_the_databases_integer_are_refused_naming_them(client):
    """Row ids are the database's INTEGER (32-bit on PostgreSQL): a larger id is a 422,
    never a query the database refuses (found by the fuzzer on PostgreSQL)."""
    assert client.get("/api/paths/2147483647").status_code == 404
    r = client.get("/api/paths/2147483648")
    assert r.status_code == 422 and "path_id" in r.text
    r = client.patch("/api/paths/4611686018427387904", json={"notes": "x"})
    assert r.status_code == 422
    r = client.post("/api/paths/compare", json={"reference": 1, "other": 2**31})
    assert r.status_code == 422 and "other" in r.text


def test_the_saved_and_the_streamed_current_path_are_the_session_document_built_whole(client):
    """``/api/teach/current`` and a saved session stream the detections from the session's
    log: the same document as the one built whole in memory, one detection per LED frame."""
    done = _teach(client)
    service = client.app.state.service
    whole = json.loads(json.dumps(service.current_document()))  # built whole, as before
    assert len(whole["detections"]) == done["led_frames"] > 50
    r = client.get("/api/teach/current")
    assert r.status_code == 200 and r.headers["content-type"] == "application/json"
    assert r.json() == whole
    saved = client.post("/api/paths", json={"name": "streamed"}).json()
    stored = client.get(f"/api/paths/{saved['id']}").json()["document"]
    version = stored.pop("calibration_version", None)
    assert stored == whole and version == saved.get("calibration_version", version)
    assert saved["points"] == len(whole["points"])
