"""The console's *Calibrate* tab inside the real app (no browser): a guided capture on
the simulated sensor — views taken, the corners drawn on the last one, the coverage map
filling in, the empty regions named —, solved (the twin's true focal length within the
3σ the tab shows, the same version REST lists), activated (the calibration in use is the
new one), and refused while a session runs."""

from __future__ import annotations

import re

import numpy as np

from core.sim.rig import default_rig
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
