"""No 500 on any input, nothing stored that cannot be read back, confinement to the data
folder, and a server that answers while heavy work runs (issue: security and
reliability). Each case is one an attacker or a tired operator produced."""

from __future__ import annotations

import copy
import errno
import json
import re
import threading

import numpy as np
import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from tests.backend.conftest import make_settings


def _doc(n: int = 5) -> dict:
    return {"format": "seamteach-path/1", "points": [
        {"p": [0.0, float(y), 0.0], "n": [0.0, 0.0, 1.0]} for y in range(n)]}


def _nested(depth: int) -> list:
    v: list = []
    for _ in range(depth):
        v = [v]
    return v


def _with(change) -> dict:
    d = _doc()
    change(d)
    return d


POISON = [
    ("p", lambda d: d["points"][1]["p"].__setitem__(0, 10 ** 400)),
    ("frame", lambda d: d["points"][1].__setitem__("frame", 10 ** 30)),
    ("t", lambda d: d["points"][1].__setitem__("t", 10 ** 400)),
    ("n", lambda d: d["points"][2].__setitem__("n", [0, 0, True])),
    ("detections", lambda d: d.__setitem__("detections", 5)),
    ("seam_px", lambda d: d.__setitem__("detections", [{"frame": 1, "seam_px": [1, 2, 3]}])),
    ("seam_px", lambda d: d.__setitem__("detections", [{"frame": 1, "seam_px": "abc"}])),
    ("seam_px", lambda d: d.__setitem__("detections", [{"frame": 1,
                                                         "seam_px": [[1, 2], [3]]}])),
    ("seam_px", lambda d: d.__setitem__("detections", [{"frame": 1,
                                                         "seam_px": [[1, 10 ** 400]]}])),
    ("frame", lambda d: d.__setitem__("detections", [{"frame": 10 ** 30}])),
    ("depth|recursion", lambda d: d.__setitem__("extra", _nested(900))),
    ("depth", lambda d: d.__setitem__("extra", _nested(40))),
    ("text", lambda d: d.__setitem__("source", "a\u0000b")),
]


@pytest.mark.parametrize("field, change", POISON)
def test_bad_path_documents_are_422_naming_the_field_and_nothing_is_stored(client, field,
                                                                           change):
    r = client.post("/api/paths", json={"name": "poison", "document": _with(change)})
    assert r.status_code == 422, r.text
    assert re.search(field, json.dumps(r.json()["detail"]))
    assert len(r.content) < 2000  # the error does not echo the document
    assert client.get("/api/paths").json()["total"] == 0


@pytest.mark.parametrize("name", ["\ud800", "a\u0000b"])
def test_names_that_cannot_be_stored_are_422(client, name):
    body = json.dumps({"name": name, "document": _doc()}, ensure_ascii=True)
    r = client.post("/api/paths", content=body, headers={"content-type": "application/json"})
    assert r.status_code == 422 and "name" in r.text
    assert client.get("/api/paths").json()["total"] == 0


def test_every_stored_path_reads_back(client):
    doc = _doc()
    doc["extra"] = _nested(20)  # deep but allowed
    r = client.post("/api/paths", json={"name": "ok", "document": doc})
    assert r.status_code == 201
    got = client.get(f"/api/paths/{r.json()['id']}")
    assert got.status_code == 200 and got.json()["document"]["extra"] == doc["extra"]


@pytest.mark.parametrize("path, status", [("rec\u0000x", 400), ("x" * 300, 400),
                                          ("../outside", 400), ("/etc", 400)])
def test_recording_paths_are_refused_not_500(client, path, status):
    r = client.post("/api/teach/start", json={"source": {"kind": "recording", "path": path}})
    assert r.status_code == status, r.text
    assert "source.path" in r.text and "/work" not in r.text and str(client.app.state
                                                                   .settings.data_dir) \
        not in r.text


def _calibration(client) -> dict:
    return client.get("/api/calibration").json()


def test_calibration_put_with_huge_numbers_or_depth_is_422_and_changes_nothing(client):
    good = _calibration(client)
    assert client.put("/api/calibration", json=good).status_code == 200
    for change in (lambda c: c["camera_matrix"][0].__setitem__(0, 10 ** 400),
                   lambda c: c.__setitem__("notes", _nested(900)),
                   lambda c: c["laser_planes"][0].__setitem__("d", 10 ** 400)):
        bad = copy.deepcopy(good)
        change(bad)
        r = client.put("/api/calibration", json=bad)
        assert r.status_code == 422, r.text
        got = client.get("/api/calibration")
        assert got.status_code == 200 and got.json() == good


def test_calibration_put_does_not_follow_a_symlink_out_of_the_data_folder(client, tmp_path):
    data = client.app.state.settings.data_dir
    good = _calibration(client)
    assert client.put("/api/calibration", json=good).status_code == 200
    outside = tmp_path.parent / f"{tmp_path.name}-outside.txt"
    outside.write_text("precious")
    (data / "calibration.previous.json").symlink_to(outside)
    assert client.put("/api/calibration", json=good).status_code == 200
    assert outside.read_text() == "precious"
    assert not (data / "calibration.previous.json").is_symlink()


def test_disk_full_is_507_with_the_reason(client, monkeypatch):
    import backend.services.calibrations as store_module

    def full(*_a, **_k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(store_module, "save_calibration", full)
    before = client.get("/api/calibration").json()
    r = client.put("/api/calibration", json=_calibration(client))
    assert r.status_code == 507 and "space" in r.json()["detail"]
    # nothing in use changed: the calibration served is the one before, none activated
    assert client.get("/api/calibration").json() == before
    assert not any(v["active"] for v in client.get("/api/calibration/versions").json())


@pytest.mark.parametrize("header", ["Bearer s3cr\u00e9t", "Bearer \u2603", "Basic xyz"])
def test_any_authorization_header_is_401_never_500(tmp_path, header):
    with TestClient(create_app(make_settings(tmp_path, api_token="s3cret"))) as c:
        r = c.post("/api/teach/stop", headers={"Authorization": header.encode()})
        assert r.status_code == 401


def test_a_non_ascii_token_works(tmp_path):
    token = "gr\u00fc\u00dfe-\u2603"
    with TestClient(create_app(make_settings(tmp_path, api_token=token))) as c:
        raw = f"Bearer {token}".encode()  # HTTP headers carry bytes (UTF-8 here)
        assert c.put("/api/cell", json={}, headers={"Authorization": raw}).status_code == 200
        assert c.put("/api/cell", json={}, headers={"Authorization": "Bearer x"}
                     ).status_code == 401


def test_an_empty_token_is_a_configuration_error(tmp_path):
    with pytest.raises(ValueError, match="api_token"):
        make_settings(tmp_path, api_token="")


def test_recording_names_are_confined_to_the_recording(client, tmp_path):
    from core.errors import FormatError
    from core.formats.recording import Recording

    data = client.app.state.settings.data_dir
    outside = tmp_path.parent / f"{tmp_path.name}-cal.json"
    outside.write_text(json.dumps(_calibration(client)))
    rec = data / "recordings" / "evil"
    rec.mkdir(parents=True)
    for key, value in (("calibration", str(outside)), ("calibration", "../../../x.json"),
                       ("frames", "/etc/hostname")):
        meta = {"format": "seamteach-recording/1", "image_size": [1600, 1200], "fps": 30,
                key: value}
        (rec / "recording.json").write_text(json.dumps(meta))
        with pytest.raises(FormatError, match=key) as info:
            Recording.open(rec)
        assert "/etc/hostname" not in str(info.value) or key != "frames"
        r = client.post("/api/teach/start", json={"source": {"kind": "recording",
                                                             "path": "recordings/evil"}})
        assert r.status_code in (400, 422) and str(data) not in r.text


def test_compare_of_large_paths_is_fast_and_exact(client):
    n = 20000
    y = np.linspace(0, 2000, n)
    a = {"format": "seamteach-path/1", "points": [
        {"p": [0.0, float(v), 0.0], "n": [0.0, 0.0, 1.0]} for v in y]}
    b = copy.deepcopy(a)
    for e in b["points"]:
        e["p"][0] += 0.25
    ia = client.post("/api/paths", json={"name": "a", "document": a}).json()["id"]
    ib = client.post("/api/paths", json={"name": "b", "document": b}).json()["id"]
    r = client.post("/api/paths/compare", json={"reference": ia, "other": ib})
    assert r.status_code == 200
    c = r.json()
    assert abs(c["max_mm"] - 0.25) < 1e-6 and abs(c["rms_mm"] - 0.25) < 1e-6


def test_health_answers_while_heavy_requests_run(client):
    """The heavy routes run off the event loop: /api/health is answered while they are
    still working (no timing threshold: the order of completion proves it)."""
    n = 60000
    doc = {"format": "seamteach-path/1", "points": [
        {"p": [float(np.sin(v / 30)), float(v) * 0.1, 0.0], "n": [0.0, 0.0, 1.0]}
        for v in range(n)]}
    done: list[str] = []
    heavy = threading.Thread(target=lambda: (client.post("/api/paths", json={
        "name": "big", "document": doc}), done.append("save")))
    heavy.start()
    answered = 0
    while heavy.is_alive() and answered < 3:
        if client.get("/api/health").status_code == 200 and heavy.is_alive():
            answered += 1
    heavy.join()
    assert done == ["save"]
    assert answered >= 1, "the health check waited for the save"


def test_documents_over_the_point_limit_are_413_or_422(client):
    from backend.schemas import MAX_PATH_POINTS

    doc = {"format": "seamteach-path/1",
           "points": [{"p": [0, 0, 0], "n": [0, 0, 1]}] * (MAX_PATH_POINTS + 1)}
    r = client.post("/api/paths", json={"name": "huge", "document": doc})
    assert r.status_code in (413, 422) and "points" in r.text


def test_export_history_is_bounded_and_anonymous_downloads_are_not_recorded(tmp_path):
    from backend.db.repository import MAX_EXPORT_HISTORY

    auth = {"Authorization": "Bearer s3cret"}
    with TestClient(create_app(make_settings(tmp_path, api_token="s3cret"))) as c:
        pid = c.post("/api/paths", json={"name": "p", "document": _doc()},
                     headers=auth).json()["id"]
        for _ in range(3):
            assert c.get(f"/api/paths/{pid}/export", params={"format": "csv"}
                         ).status_code == 200
        assert c.get(f"/api/paths/{pid}").json()["exports"] == []
        for _ in range(MAX_EXPORT_HISTORY + 3):  # (exports run in a heavy-work process)
            assert c.get(f"/api/paths/{pid}/export", params={"format": "csv"},
                         headers=auth).status_code == 200
        assert len(c.get(f"/api/paths/{pid}").json()["exports"]) == MAX_EXPORT_HISTORY


def test_export_racing_a_delete_is_404_and_a_full_database_507(client, monkeypatch):
    from sqlalchemy.exc import IntegrityError, OperationalError

    from backend.db import repository
    from backend.errors import NotFound
    from backend.schemas import ExportRequest
    from backend.services import library

    pid = client.post("/api/paths", json={"name": "p", "document": _doc()}).json()["id"]

    def deleted_meanwhile(*_a, **_k):
        raise IntegrityError("INSERT INTO exports", {}, Exception("FOREIGN KEY constraint"))

    # (the export runs in a heavy-work process: the race is staged in the library itself;
    # its NotFound is the route's 404 as every refusal from there: test_heavy_reads.py)
    monkeypatch.setattr(repository, "record_export", deleted_meanwhile)
    with client.app.state.sessions() as db, pytest.raises(NotFound, match="no path"):
        library.export(db, pid, ExportRequest(format="csv"))

    def full(*_a, **_k):
        raise OperationalError("INSERT", {}, Exception("database or disk is full"))

    monkeypatch.setattr(repository, "save", full)
    r = client.post("/api/paths", json={"name": "q", "document": _doc()})
    assert r.status_code == 507 and "full" in r.json()["detail"]
