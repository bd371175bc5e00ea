"""The laser-plane and hand-eye steps of the guided capture over REST: on the twin each
solve recovers the simulator's true planes / hand-eye within the command line's bars
(0.05° and 0.01 mm for a plane, 0.05° and 0.05 mm for a hand-eye), with residuals per
view and the views rejected and why; frames uploaded from any camera (with their stage
positions, a robot's pose file) work the same; what a step still needs is said, and bad
input names the field."""

from __future__ import annotations

import base64

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from core.geometry import transforms
from core.sim.board import BoardSpec
from core.sim.calibset import STAGE_GRID, TwinViews, robot_twin
from core.sim.rig import default_rig

URL = "/api/calibration/captures"


def _png(image: np.ndarray) -> str:
    ok, data = cv2.imencode(".png", image)
    assert ok
    return base64.b64encode(data.tobytes()).decode()


def _plane_errors(res: dict, truth) -> list[tuple[float, float]]:
    out = []
    for p in res["planes"]:
        n = np.array(p["normal"])
        best = max(truth, key=lambda q: abs(q.normal @ n))
        out.append((float(np.degrees(np.arccos(min(1.0, abs(best.normal @ n))))),
                    abs(p["d_mm"] - best.d)))
    return out


def _pose_errors(T: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    rot = np.degrees(Rotation.from_matrix(T[:3, :3].T @ truth[:3, :3]).magnitude())
    return float(rot), float(np.linalg.norm(T[:3, 3] - truth[:3, 3]))


def _open(client, step: str, source: str = "simulated") -> int:
    r = client.post(URL, json={"step": step, "source": source})
    assert r.status_code == 201, r.text
    assert r.json()["step"] == step
    return r.json()["id"]


def test_laser_planes_from_the_twin_match_the_truth(client):
    cid = _open(client, "laser")
    first = client.post(f"{URL}/{cid}/views", json={}).json()
    assert first["views"][0]["stripes"] == 2 and first["needs"] == [
        "2 more view(s) with the board"]
    for _ in range(7):
        status = client.post(f"{URL}/{cid}/views", json={}).json()
    assert status["needs"] == []
    r = client.post(f"{URL}/{cid}/solve", params={"author": "op"})
    assert r.status_code == 200, r.text
    res = r.json()
    for angle, dd in _plane_errors(res, default_rig().laser_planes):
        assert angle < 0.05 and dd < 0.01, (angle, dd)
    assert [v["name"] for v in res["views"]] == [f"view {k}" for k in range(1, 9)]
    assert all(0 < mm < 0.005 for v in res["views"] for mm in v["rms_mm"])
    for p in res["planes"]:
        assert p["poses"] == 8 and 0 < p["uncertainty"]["point_mm"] < 0.002
    v = client.get(f"/api/calibration/versions/{res['version']}").json()
    assert not v["active"] and "laser planes from 8 poses" in v["note"]
    assert len(v["document"]["laser_plane_rms_mm"]) == 2
    # the intrinsics are the ones in use: the change is in the planes only
    assert res["change"]["focal_pct"] == 0 and res["change"]["plane_deg"] > 0


def test_laser_views_without_the_laser_or_the_board_are_rejected_and_named(client):
    twin, rng = TwinViews(default_rig(), BoardSpec()), np.random.default_rng(2)
    cid = _open(client, "laser", "upload")
    board, laser = twin.laser_view(0, rng)
    r = client.post(f"{URL}/{cid}/views", json={"image_png_base64": _png(board)})
    assert r.status_code == 422 and "laser_png_base64" in r.text
    dark = np.zeros_like(laser)
    blank = np.full_like(board, 90)
    for b, la in [(blank, laser), (board, dark)]:
        r = client.post(f"{URL}/{cid}/views", json={"image_png_base64": _png(b),
                                                    "laser_png_base64": _png(la)})
        assert r.status_code == 200, r.text
    st = r.json()
    assert not st["views"][0]["found"] and st["views"][1]["stripes"] == 0
    assert any("laser lines" in n for n in st["needs"])
    for k in range(6):
        b, la = twin.laser_view(k, rng)
        client.post(f"{URL}/{cid}/views", json={"image_png_base64": _png(b),
                                                "laser_png_base64": _png(la)})
    res = client.post(f"{URL}/{cid}/solve").json()
    assert set(res["rejected"]) == {"view 1", "view 2"}
    assert "stripes" in res["rejected"]["view 2"]
    for angle, dd in _plane_errors(res, twin.rig.laser_planes):
        assert angle < 0.05 and dd < 0.01, (angle, dd)


def test_the_stage_hand_eye_from_the_twin_matches_the_truth(client):
    cid = _open(client, "stage")
    for _ in range(len(STAGE_GRID)):
        status = client.post(f"{URL}/{cid}/views", json={}).json()
    assert any("tool-point view" in n for n in status["needs"])
    status = client.post(f"{URL}/{cid}/views", json={}).json()  # the tool-point step
    assert status["needs"] == [] and "tool_point" in status["views"][-1]
    r = client.post(f"{URL}/{cid}/solve")
    assert r.status_code == 200, r.text
    res = r.json()
    rot, trans = _pose_errors(np.array(res["T_world_camera"]), default_rig().T_world_camera)
    assert rot < 0.05 and trans < 0.05, (rot, trans)
    assert len(res["views"]) == len(STAGE_GRID) and res["tool_point_view"].endswith(
        "(tool point)")
    assert all(0 <= v["residual_mm"] < 0.01 for v in res["views"])
    assert res["change"]["hand_eye_mm"] == pytest.approx(trans, abs=1e-6)


def test_the_stage_step_uploaded_names_what_is_missing(client):
    twin, rng = TwinViews(default_rig(), BoardSpec()), np.random.default_rng(3)
    cid = _open(client, "stage", "upload")
    img = twin.stage_view((0.0, 0.0), rng)
    r = client.post(f"{URL}/{cid}/views", json={"image_png_base64": _png(img)})
    assert r.status_code == 422 and "stage" in r.text
    r = client.post(f"{URL}/{cid}/views", json={"image_png_base64": _png(img),
                                                "stage": [0.0, 1e9]})
    assert r.status_code == 422 and "stage" in r.text
    for sx, sy in STAGE_GRID:
        img = twin.stage_view((sx, sy), rng)
        assert client.post(f"{URL}/{cid}/views", json={"image_png_base64": _png(img),
                                                       "stage": [sx, sy]}).status_code == 200
    r = client.post(f"{URL}/{cid}/solve")
    assert r.status_code == 422 and "tool-point" in r.text
    img, point, touch, where = twin.tool_point_view(rng)
    client.post(f"{URL}/{cid}/views", json={
        "image_png_base64": _png(img), "stage": where.tolist(),
        "tool_point": {"board_point_mm": point.tolist(), "touch_stage": touch.tolist()}})
    res = client.post(f"{URL}/{cid}/solve").json()
    rot, trans = _pose_errors(np.array(res["T_world_camera"]), twin.rig.T_world_camera)
    assert rot < 0.05 and trans < 0.05, (rot, trans)


def test_the_robot_hand_eye_from_the_twin_and_from_a_pose_file(client):
    twin = robot_twin()
    cid = _open(client, "robot")
    for _ in range(12):
        client.post(f"{URL}/{cid}/views", json={})
    res = client.post(f"{URL}/{cid}/solve", params={"method": "tsai"}).json()
    rot, trans = _pose_errors(np.array(res["T_flange_camera"]), twin.T_flange_camera)
    assert rot < 0.05 and trans < 0.05, (rot, trans)
    assert res["method"] == "tsai" and len(res["views"]) == 12
    assert all(v["residual_mm"] < 0.05 and v["residual_deg"] < 0.05 for v in res["views"])
    # uploaded views, their flange poses later from the robot's pose file
    views, rng = TwinViews(default_rig(), BoardSpec()), np.random.default_rng(4)
    cid = _open(client, "robot", "upload")
    poses = []
    for k in range(10):
        image, T = views.board_view(k, rng)
        poses.append(T)
        client.post(f"{URL}/{cid}/views", json={"image_png_base64": _png(image)})
    status = client.get(f"{URL}/{cid}").json()
    assert any("flange pose" in n for n in status["needs"])
    r = client.post(f"{URL}/{cid}/solve")
    assert r.status_code == 422 and "pose file" in r.text
    flanges = [twin.flange_for(T).tolist() for T in poses]
    r = client.put(f"{URL}/{cid}/poses", json={"poses": flanges[:-1]})
    assert r.status_code == 422 and "9 flange poses for 10 views" in r.text
    bent = [row[:] for row in flanges[0]]
    bent[0] = [2.0, 0.0, 0.0, 0.0]
    r = client.put(f"{URL}/{cid}/poses", json={"poses": [bent] + flanges[1:]})
    assert r.status_code == 422 and "poses[0]" in r.text and "rigid" in r.text
    assert client.put(f"{URL}/{cid}/poses", json={"poses": flanges}).json()["needs"] == []
    res = client.post(f"{URL}/{cid}/solve").json()
    rot, trans = _pose_errors(np.array(res["T_flange_camera"]), twin.T_flange_camera)
    assert rot < 0.05 and trans < 0.05, (rot, trans)
    # a pose file on another step's capture
    other = _open(client, "laser")
    r = client.put(f"{URL}/{other}/poses", json={"poses": flanges[:1]})
    assert r.status_code == 422 and "robot" in r.text


def test_bad_steps_and_sources(client):
    r = client.post(URL, json={"step": "focus"})
    assert r.status_code == 422 and "step" in r.text
    r = client.post(URL, json={"source": "camera"})
    assert r.status_code == 409 and "no camera selected" in r.text
    cid = _open(client, "robot", "upload")
    r = client.post(f"{URL}/{cid}/views", json={"T_base_flange": [[1, 0, 0], [0, 1, 0]]})
    assert r.status_code == 422 and "T_base_flange" in r.text
    r = client.post(f"{URL}/{cid}/solve", params={"method": "magic"})
    assert r.status_code == 422 and "method" in r.text
    flange = transforms.make_transform(np.eye(3), [0.0, 0.0, 100.0])
    flange[:3, :3] *= 2
    r = client.post(f"{URL}/{cid}/views", json={"T_base_flange": flange.tolist()})
    assert r.status_code == 422 and "T_base_flange" in r.text and "rigid" in r.text


@pytest.fixture(scope="module")
def laser_recording(tmp_path_factory):
    from core.sim.calibset import write_calibration_recording

    return write_calibration_recording(tmp_path_factory.mktemp("calrec") / "laser_step",
                                       poses=8, seed=6)


def test_the_laser_step_from_the_selected_camera(pylon, laser_recording, tmp_path):
    """pylon's emulation plays a recording of the laser step (board lit, then its
    stripes, pose after pose); each view takes the camera's newest LED frame and the
    laser frame after it."""
    from fastapi.testclient import TestClient

    from backend.app import create_app
    from tests.backend.conftest import make_settings

    settings = make_settings(tmp_path, camera_emulation=laser_recording, preview=True)
    with TestClient(create_app(settings)) as c:
        assert c.put("/api/camera", json={"serial": "0815-0000"}).status_code == 200
        cid = _open(c, "laser", "camera")
        for _ in range(10):
            r = c.post(f"{URL}/{cid}/views", json={})
            assert r.status_code == 200, r.text
        views = r.json()["views"]
        assert sum(v["found"] and v["stripes"] == 2 for v in views) >= 8, views
        res = c.post(f"{URL}/{cid}/solve").json()
        for angle, dd in _plane_errors(res, default_rig().laser_planes):
            assert angle < 0.05 and dd < 0.01, (angle, dd)
        # a session holds the camera: a view then is refused, naming why
        assert c.post("/api/teach/start", json={"source": {"kind": "basler"}}
                      ).status_code == 202
        r = c.post(f"{URL}/{cid}/views", json={})
        assert r.status_code == 409 and "session" in r.text


#: the README's worst errors of the guided calibration (as written there; units in the
#: names): the tests' bound is 1.5× each
GUIDED_CLAIMS = {"principal_px": "0.61", "focal_pct": "0.030", "plane_deg": "0.0194",
                 "plane_mm": "0.0022", "hand_eye_deg": "0.0488", "hand_eye_mm": "0.0190"}


def test_the_published_guided_calibration_results_are_the_claims():
    """bench/results/guided_calibration.json makes each README figure no worse than
    :data:`GUIDED_CLAIMS` (half the last digit for the rounding)."""
    import json
    from pathlib import Path

    results = json.loads((Path(__file__).parents[2] / "bench" / "results" /
                          "guided_calibration.json").read_text())["guided"]
    for k, claim in GUIDED_CLAIMS.items():
        worst = max(r[k] for r in results.values())
        assert worst <= float(claim) + 0.5 * 10.0 ** -len(claim.split(".")[1]), (k, worst)


def test_the_chained_guided_calibration_keeps_the_readme_figures(client):
    """Seed 7 (not a bench seed), the three steps as the console chains them (each
    activated before the next): every error within 1.5× the README's worst
    (:data:`GUIDED_CLAIMS`), and the fx error within 3 of its σ."""
    worst = {k: float(v) for k, v in GUIDED_CLAIMS.items()}
    rig = default_rig()
    solved = {}
    for step, views in (("intrinsics", 15), ("laser", 8), ("stage", 10)):
        cid = client.post(URL, json={"step": step, "seed": 7}).json()["id"]
        for _ in range(views):
            client.post(f"{URL}/{cid}/views", json={})
        solved[step] = client.post(f"{URL}/{cid}/solve").json()
        assert client.post(f"/api/calibration/versions/{solved[step]['version']}/activate"
                           ).status_code == 200
    i, cam = solved["intrinsics"]["intrinsics"], rig.camera
    got = {"principal_px": max(abs(i["cx"] - cam.cx), abs(i["cy"] - cam.cy)),
           "focal_pct": 100 * max(abs(i["fx"] / cam.fx - 1), abs(i["fy"] / cam.fy - 1))}
    assert abs(i["fx"] - cam.fx) <= 3 * solved["intrinsics"]["std"]["fx"]
    errors = _plane_errors(solved["laser"], rig.laser_planes)
    got["plane_deg"] = max(a for a, _ in errors)
    got["plane_mm"] = max(d for _, d in errors)
    got["hand_eye_deg"], got["hand_eye_mm"] = _pose_errors(
        np.array(solved["stage"]["T_world_camera"]), rig.T_world_camera)
    for k, v in got.items():
        assert v <= 1.5 * worst[k], (k, v, worst[k])


def test_every_capture_write_needs_the_token(tmp_path):
    from fastapi.testclient import TestClient

    from backend.app import create_app
    from tests.backend.conftest import make_settings

    with TestClient(create_app(make_settings(tmp_path, api_token="s3cret"))) as c:
        auth = {"Authorization": "Bearer s3cret"}
        cid = c.post(URL, json={"step": "robot"}, headers=auth).json()["id"]
        for method, url, body in (("post", URL, {"step": "laser"}),
                                  ("post", f"{URL}/{cid}/views", {}),
                                  ("put", f"{URL}/{cid}/poses", {"poses": []}),
                                  ("post", f"{URL}/{cid}/solve", None),
                                  ("delete", f"{URL}/{cid}", None)):
            r = c.request(method, url, json=body)
            assert r.status_code == 401, (method, url, r.status_code)
        assert c.get(f"{URL}/{cid}").status_code == 200  # reading needs none
