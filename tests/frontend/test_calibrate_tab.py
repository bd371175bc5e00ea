"""The console's *Calibrate* tab inside the real app (no browser): a guided capture on
the simulated sensor — views taken, the corners drawn on the last one, the coverage map
filling in, the empty regions named —, solved (the twin's true focal length within the
3σ the tab shows, the same version REST lists), activated (the calibration in use is the
new one), and refused while a session runs."""

from __future__ import annotations

import re

import numpy as np

from core.sim.rig import default_rig
from frontend.fields import set_value
from frontend.tabs.calibrate import EMPTY, SEEN
from tests.backend.conftest import wait_state
from tests.frontend.conftest import FakeEvent, open_test_panel
from tests.frontend.test_console import app_client  # noqa: F401  (the fixture)


def test_a_guided_capture_in_the_console(app_client):  # noqa: F811
    client, console = app_client
    (panel, browser) = open_test_panel(console)
    tab, event = panel.calibrate, FakeEvent(client=browser)
    assert tab.take.disabled and tab.solve.disabled
    assert panel.run(tab.on_open, event), browser.errors
    assert panel.run(tab.on_take, event), browser.errors
    assert "1 of 1 views" in tab.status.content and "add views near the" in tab.status.content
    # the corners drawn in green on the view
    view = tab.view.image
    assert ((view[..., 1] > 180) & (view[..., 0] < 90)).sum() > 100
    cov = tab.coverage.image
    h, w = cov.shape[:2]  # the centre region seen, the top-left corner's not yet
    assert np.all(cov[h // 2, w // 2] == SEEN[::-1]) and np.all(cov[5, 5] == EMPTY[::-1])
    for _ in range(14):
        assert panel.run(tab.on_take, event), browser.errors
    assert "the whole image is covered" in tab.status.content
    assert not np.any(np.all(tab.coverage.image == EMPTY[::-1], axis=2))
    assert panel.run(tab.on_solve, event), browser.errors
    m = re.search(r"fx ([\d.]+) ±([\d.]+)", tab.result.content)
    assert m is not None
    fx, sigma = float(m.group(1)), float(m.group(2))
    assert abs(fx - default_rig().camera.fx) <= 3 * sigma + 0.01
    versions = client.get("/api/calibration/versions").json()
    assert versions[0]["version"] == tab.version and not versions[0]["active"]
    # refused while a session runs, then activated
    r = client.post("/api/teach/start", json={"source": {"kind": "simulated",
                                                         "workpiece": "flat"}, "fps": 5.0})
    assert r.status_code == 202
    try:
        assert not panel.run(tab.on_activate, event)
        assert any("session is running" in e for e in browser.errors)
    finally:
        client.post("/api/teach/stop")
    wait_state(client, ("done", "stopped", "failed"))
    assert panel.run(tab.on_activate, event), browser.errors
    assert client.get("/api/calibration/versions").json()[0]["active"]
    solved = client.get(f"/api/calibration/versions/{tab.version}").json()["document"]
    assert client.get("/api/calibration").json()["camera_matrix"] == solved["camera_matrix"]


def _take(panel, tab, event, n: int) -> None:
    for _ in range(n):
        assert panel.run(tab.on_take, event), panel_errors(event)


def panel_errors(event) -> list[str]:
    return event.client.errors


def test_the_intrinsics_show_their_uncertainty_map(app_client):  # noqa: F811
    from frontend.tabs.calibrate import uncertainty_image

    _, console = app_client
    (panel, browser) = open_test_panel(console)
    tab, event = panel.calibrate, FakeEvent(client=browser)
    assert panel.run(tab.on_open, event), browser.errors
    _take(panel, tab, event, 15)
    assert panel.run(tab.on_solve, event), browser.errors
    assert tab.uncertainty.visible
    pic = tab.uncertainty.image
    assert pic.shape[1] == 320 and pic.shape[0] == 240  # the image's 4:3
    # the seam's region outlined white, the map's colours spread (centre low, corner high)
    assert np.all(pic[int(0.4 * 240), 160] == 255)
    # (turbo: low values blue, high ones red; a corner cell's pixel off its cross)
    centre, corner = pic[120, 160].astype(int), pic[4, 14].astype(int)
    assert centre[2] > centre[0] and corner[0] > corner[2], (centre, corner)
    assert "needed ≤ " in tab.result.content
    # the residual table: one row per view used
    assert tab.residuals.content.count(" px |") == 15
    # the map alone: a cell over the need is crossed, one under it is not
    sigma = [[0.01, 0.3], [0.01, 0.01]]
    img, top = uncertainty_image({"sigma": sigma, "seam_region": [0, 0, 0, 0]}, 0.1, (40, 40),
                                 width=40)
    assert top == 0.3 and np.all(img[10, 30] == 0) and not np.all(img[10, 10] == 0)


def test_the_laser_and_hand_eye_steps_in_the_console(app_client):  # noqa: F811
    client, console = app_client
    (panel, browser) = open_test_panel(console)
    tab, event = panel.calibrate, FakeEvent(client=browser)
    rig = default_rig()
    set_value(tab.step, "Laser planes")
    assert panel.run(tab.on_open, event), browser.errors
    _take(panel, tab, event, 2)
    assert tab.solve.disabled and "still needed: 1 more view" in tab.status.content
    assert "2 laser lines" in tab.status.content
    # the stripes drawn red on the last view
    v = tab.view.image
    assert ((v[..., 0] > 200) & (v[..., 1] < 120)).sum() > 200
    _take(panel, tab, event, 6)
    assert not tab.solve.disabled
    assert panel.run(tab.on_solve, event), browser.errors
    ds = sorted(float(d) for d in re.findall(r"plane \d: d ([\d.]+) mm", tab.result.content))
    assert np.allclose(ds, sorted(p.d for p in rig.laser_planes), atol=0.01)
    assert tab.residuals.content.count(" µm |") == 8
    laser_version = tab.version
    # the stage rig: the grid, then the tool point
    set_value(tab.step, "Hand-eye (stage rig)")
    assert panel.run(tab.on_open, event), browser.errors
    _take(panel, tab, event, 9)
    assert "still needed: the tool-point view" in tab.status.content
    _take(panel, tab, event, 1)
    assert panel.run(tab.on_solve, event), browser.errors
    m = re.search(r"translation ([-\d.]+), ([-\d.]+), ([-\d.]+) mm", tab.result.content)
    assert m is not None
    assert np.allclose([float(x) for x in m.groups()], rig.T_world_camera[:3, 3], atol=0.05)
    assert tab.version == laser_version + 1
    assert client.get(f"/api/calibration/versions/{tab.version}").json()["note"].endswith(
        "and a tool point")


def test_the_robot_step_takes_the_robots_pose_file(app_client):  # noqa: F811
    import json
    from types import SimpleNamespace

    from viser import UploadedFile

    from core.geometry import transforms
    from core.sim.board import BoardSpec
    from core.sim.calibset import guided_poses, robot_twin

    client, console = app_client
    (panel, browser) = open_test_panel(console)
    tab, event = panel.calibrate, FakeEvent(client=browser)
    set_value(tab.step, "Hand-eye (robot)")
    tab.on_step(event)
    assert tab.method.visible and tab.poses.visible
    assert panel.run(tab.on_open, event), browser.errors
    _take(panel, tab, event, 10)
    twin = robot_twin()
    # the robot's pose file, as a robot set's views; each pose 0.2 mm off in z, as a robot
    # whose base is 0.2 mm lower than it believes: the hand-eye absorbs it in z only
    poses = [twin.flange_for(T) for T in guided_poses(default_rig(), BoardSpec(), 60)[:10]]
    shifted = [transforms.translation([0.0, 0.0, 0.2]) @ T for T in poses]
    def upload(content: bytes) -> FakeEvent:  # what viser's event brings: the handle
        return FakeEvent(client=browser, target=SimpleNamespace(
            value=UploadedFile("poses.json", content)))

    assert not panel.run(tab.on_poses, upload(b"{not json"))
    assert "pose file: not JSON" in browser.errors[-1]
    doc = {"views": [{"T_base_flange": T.tolist()} for T in shifted]}
    assert panel.run(tab.on_poses, upload(json.dumps(doc).encode())), browser.errors
    set_value(tab.method, "tsai")
    assert panel.run(tab.on_solve, event), browser.errors
    assert "(tsai)" in tab.result.content
    T = np.array(client.get(f"/api/calibration/versions/{tab.version}").json()[
        "document"]["T_world_camera"])
    truth = twin.T_flange_camera
    assert np.allclose(T[:3, :3], truth[:3, :3], atol=1e-3)
    # the board scatter stays small: a common shift of the base is not an inconsistency
    assert re.search(r"board scatter ([\d.]+) µm", tab.result.content)
    assert tab.residuals.content.count("°") == 10


def test_the_history_shows_each_versions_change_and_rolls_back(app_client):  # noqa: F811
    client, console = app_client
    (panel, browser) = open_test_panel(console)
    tab, event = panel.calibrate, FakeEvent(client=browser)
    set_value(tab.step, "Laser planes")
    assert panel.run(tab.on_open, event), browser.errors
    _take(panel, tab, event, 8)
    assert panel.run(tab.on_solve, event), browser.errors
    laser = tab.version
    assert panel.run(tab.on_activate, event), browser.errors
    set_value(tab.step, "Hand-eye (stage rig)")
    assert panel.run(tab.on_open, event), browser.errors
    _take(panel, tab, event, 10)
    assert panel.run(tab.on_solve, event), browser.errors
    assert panel.run(tab.on_activate, event), browser.errors
    # the list after the activation: the stage version in use, the laser one not
    labels = [o for o in tab.history.options if o.startswith("v")]
    in_use = [o for o in labels if o.endswith("(in use)")]
    assert len(in_use) == 1 and in_use[0].startswith(f"v{tab.version} ")
    older = next(o for o in labels if o.startswith(f"v{laser} "))
    set_value(tab.history, older)
    assert panel.run(tab.on_history, event), browser.errors
    info = tab.history_info.content
    assert f"version {laser}" in info and "laser planes: RMS" in info
    # its change against the one in use: the hand-eye the stage step measured
    want = client.get(f"/api/calibration/versions/{laser}").json()["change"]["hand_eye_mm"]
    assert want > 0 and f"{want:.4f} mm" in info
    assert not tab.rollback.disabled
    assert panel.run(tab.on_rollback, event), browser.errors
    assert client.get(f"/api/calibration/versions/{laser}").json()["active"]
    assert tab.rollback.disabled
