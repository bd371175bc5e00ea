"""The console as an operator meets it, in Chromium: the controls and the LED image on
screen without scrolling at 1440×900 and 1280×720, Start answering at once, Stop right
after a reload, one panel per browser, the taught path visible at the default view, and
the questions asked before deleting or reusing a name.

Latencies are measured by ``bench/console.py``, never asserted here (machines are noisy):
these tests check what the operator sees, with timeouts generous enough for a loaded CI.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager

import cv2
import httpx
import numpy as np
import pytest

from tests.backend.conftest import LiveServer, make_settings
from tests.e2e.test_console_browser import _wait

pytestmark = pytest.mark.slow  # (scheduled first: the longest browser module)

TIMEOUT_MS = 60_000
#: the README's picture of the console (docs/console.png) is this test's screenshot, kept
#: where SEAMTEACH_SCREENSHOT names (bench/screenshot.py sets it); a plain run writes only
#: to its temporary folder
SCREENSHOT_ENV = "SEAMTEACH_SCREENSHOT"


def _open(browser, url: str, size: tuple[int, int] = (1440, 900)):
    page = browser.new_page(viewport={"width": size[0], "height": size[1]})
    page.goto(f"{url}/console/")
    page.get_by_role("button", name="Start teaching", exact=True).wait_for(timeout=TIMEOUT_MS)
    return page


def _inside(box, size: tuple[int, int]) -> bool:
    return box is not None and box["x"] >= 0 and box["y"] >= 0 and \
        box["x"] + box["width"] <= size[0] + 0.5 and box["y"] + box["height"] <= size[1] + 0.5


@contextmanager
def _console(tmp_path, workpiece: str, preview: bool = False) -> Iterator[tuple]:
    """The app with its console on a free port: (server, REST client, console)."""
    settings = make_settings(tmp_path / "data", viser_enabled=True, preview=preview,
                             workpiece=workpiece)
    with LiveServer(settings) as srv, httpx.Client(base_url=srv.url, timeout=30) as api:
        yield srv, api, srv.app.state.console


def _state(api) -> dict:
    return api.get("/api/status").json()


def _colour_mask(page, rgb, tolerance: float = 40.0) -> np.ndarray:
    """The scene canvas's pixels within ``tolerance`` of the colour ``rgb`` (H×W bool)."""
    png = np.frombuffer(page.locator("canvas").first.screenshot(), np.uint8)
    shot = cv2.imdecode(png, cv2.IMREAD_COLOR)[:, :, ::-1].astype(float)
    return np.linalg.norm(shot - np.asarray(rgb, float), axis=2) < tolerance


def _open_with_path(browser, srv, api, console, name: str, document: dict):
    """A saved path posted over REST, then the console opened on it."""
    assert api.post("/api/paths", json={"name": name, "document": document}
                    ).status_code == 201
    console.paths_changed()
    return _open(browser, srv.url)


def _posted(name: str, api, headers=None) -> int:
    doc = {"format": "seamteach-path/1", "points": [
        {"p": [0.0, float(y), 0.0], "n": [0.0, 0.0, 1.0]} for y in range(20)]}
    r = api.post("/api/paths", json={"name": name, "document": doc}, headers=headers or {})
    assert r.status_code == 201, r.text
    return r.json()["id"]


@pytest.mark.parametrize("size", [(1440, 900), (1280, 720)])
def test_the_job_fits_the_screen_without_scrolling(browser, tmp_path, size) -> None:
    with _console(tmp_path, "flat", preview=True) as (srv, _api, _app_console):
        page = _open(browser, srv.url, size)
        must_see = {
            "hint": page.get_by_text("Choose a source and press", exact=False).first,
            "state": page.get_by_text("idle · no session yet", exact=False).first,
            "source": page.get_by_role("combobox", name="Source", exact=True),
            "speed": page.get_by_role("textbox", name="Speed (mm/min)", exact=True),
            "start": page.get_by_role("button", name="Start teaching", exact=True),
            "stop": page.get_by_role("button", name="Stop", exact=True),
            "LED image": page.get_by_text("LED: groove", exact=False)
            .locator("xpath=following::img[1]"),
        }
        for what, locator in must_see.items():
            locator.wait_for(timeout=TIMEOUT_MS)
            assert _inside(locator.bounding_box(), size), (what, locator.bounding_box())
        led = must_see["LED image"].bounding_box()
        assert led["width"] >= 300 and led["height"] >= 200  # an image one can read
        # the rest is one click away, in tabs
        for tab in ("Paths", "Export", "Robot", "View", "Cell"):
            assert _inside(page.get_by_role("tab", name=tab).bounding_box(), size), tab
        page.close()


def test_start_answers_at_once_and_stop_right_after_a_reload_ends_the_session(
        browser, tmp_path) -> None:
    with _console(tmp_path, "saddle", preview=False) as (srv, api, _):
        page = _open(browser, srv.url)
        speed = page.get_by_role("textbox", name="Speed (mm/min)", exact=True)
        speed.fill("600")  # a slow run: still teaching after the reload
        speed.press("Enter")
        _wait(lambda: srv.app.state.console.panel.teach.speed.value == 600.0, 10, "the speed")
        start = page.get_by_role("button", name="Start teaching", exact=True)
        start.click()
        # the click is answered before the sensor is open: Start off, the state shown
        _wait(lambda: start.is_disabled(), 30, "Start to be disabled")
        page.get_by_text("Starting", exact=False).first.wait_for(timeout=TIMEOUT_MS)
        _wait(lambda: _state(api)["state"] == "running", 60, "the session to run")
        page.get_by_text("running · session 1", exact=False).first.wait_for(timeout=TIMEOUT_MS)

        page.reload()
        stop = page.get_by_role("button", name="Stop", exact=True)
        stop.click(timeout=TIMEOUT_MS)  # as soon as it is there and enabled
        done = _wait(lambda: (s := _state(api))["state"] in ("done", "error") and s, 60,
                     "the session to end")
        assert done["state"] == "done" and done["reason"] == "stopped", done
        page.get_by_text("taught", exact=False).first.wait_for(timeout=TIMEOUT_MS)
        page.close()


def test_each_browser_has_its_own_panel_and_sees_every_change(browser, tmp_path) -> None:
    with _console(tmp_path, "flat", preview=False) as (srv, api, console):
        a, b = _open(browser, srv.url), _open(browser, srv.url)
        assert console.wait_clients(2, timeout=30)
        panel_a, panel_b = list(console.panels.values())
        for page in (a, b):
            page.get_by_role("tab", name="Paths").click()
        name_a = a.locator("xpath=//label[normalize-space()='Path name']/following::input[1]")
        name_a.fill("operator A")
        name_a.press("Enter")
        _wait(lambda: panel_a.paths.name.value == "operator A", 10, "A's name")
        name_b = b.locator("xpath=//label[normalize-space()='Path name']/following::input[1]")
        assert name_b.input_value() == "seam" and panel_b.paths.name.value == "seam"
        a.get_by_role("tab", name="Export").click()
        a.get_by_role("combobox", name="Format", exact=True).click()
        a.get_by_role("option", name="ABB RAPID module (.mod) (abb)", exact=True).click()
        _wait(lambda: "abb" in panel_a.export.format.value, 10, "A's format")
        assert "abb" not in panel_b.export.format.value

        # shared: a path saved elsewhere appears in both lists
        _posted("from REST", api)
        console.paths_changed()
        for page in (a, b):
            page.get_by_role("tab", name="Paths").click()
            page.get_by_role("combobox", name="Saved paths", exact=True).click()
            page.get_by_role("option", name="from REST", exact=False).first.wait_for(
                timeout=TIMEOUT_MS)
            page.keyboard.press("Escape")
        # a tab that leaves takes its panel along; the other keeps working
        a.close()
        _wait(lambda: len(console.panels) == 1, 30, "A's panel to go")
        assert next(iter(console.panels.values())) is panel_b
        b.close()


def test_the_taught_path_is_visible_at_the_default_view(browser, tmp_path) -> None:
    """Pixels of the path's own colours (the gap-width scale, OpenCV's viridis at the
    widths the path measured) are on the canvas at the default view, and go when the path
    layer is switched off: they are the path, not something else of that colour."""
    with _console(tmp_path, "s_curve", preview=False) as (srv, api, console):
        page = _open(browser, srv.url)
        page.get_by_role("combobox", name="Workpiece", exact=True).click()
        page.get_by_role("option", name="s_curve", exact=True).click()
        _wait(lambda: console.panel.teach.workpiece.value == "s_curve", 10, "the choice")
        page.get_by_role("button", name="Start teaching", exact=True).click()
        _wait(lambda: _state(api)["state"] == "done", 120, "the session to end")
        _wait(lambda: console.scene.final, 30, "the final path in the scene")
        widths = np.array([p["width_mm"] for p in api.get("/api/teach/current").json()
                           ["points"] if p.get("width_mm") is not None])
        level = np.clip(widths / 0.15, 0, 1)  # the legend's range, 0–0.15 mm
        expected = cv2.applyColorMap((np.unique(np.round(level * 255))).astype(np.uint8)
                                     .reshape(-1, 1), cv2.COLORMAP_VIRIDIS).reshape(-1, 3)
        expected = expected[:, ::-1].astype(float)  # RGB

        def path_pixels() -> int:
            canvas = page.locator("canvas").first
            png = np.frombuffer(canvas.screenshot(), np.uint8)
            shot = cv2.imdecode(png, cv2.IMREAD_COLOR)[:, :, ::-1].reshape(-1, 1, 3).astype(
                float)
            d = np.linalg.norm(shot - expected[None], axis=2).min(axis=1)
            return int(np.count_nonzero(d < 45.0))  # (shading and antialiasing)

        page.reload()  # a fresh browser: its default view
        page.get_by_role("button", name="Start teaching", exact=True).wait_for(
            timeout=TIMEOUT_MS)
        shown = _wait(lambda: (n := path_pixels()) > 300 and n, 60, "path pixels")
        # the README's picture of the console: made here, so it shows today's console
        # (without the browser's notices, e.g. viser's "software WebGL" warning)
        for close in page.locator(".mantine-Notification-closeButton").all():
            close.click()
        page.wait_for_timeout(500)  # (the notices fade out)
        shot = tmp_path / "console.png"
        page.screenshot(path=str(shot))
        assert cv2.imread(str(shot)).shape[:2] == (900, 1440)
        if os.environ.get(SCREENSHOT_ENV):
            shutil.copyfile(shot, os.environ[SCREENSHOT_ENV])
        page.get_by_role("tab", name="View").click()
        page.get_by_role("checkbox", name="Taught path", exact=True).uncheck()
        _wait(lambda: not console.scene.layers["path"], 10, "the layer switch")
        _wait(lambda: path_pixels() < 0.1 * shown, 30, "the path pixels to go")
        page.close()


def test_a_used_name_and_a_delete_ask_first(browser, tmp_path) -> None:
    with _console(tmp_path, "flat", preview=False) as (srv, api, console):
        page = _open(browser, srv.url)
        page.get_by_role("button", name="Start teaching", exact=True).click()
        _wait(lambda: _state(api)["state"] == "done", 120, "the session to end")
        first = _posted("seam", api)
        console.paths_changed()
        page.get_by_role("tab", name="Paths").click()
        save = page.get_by_role("button", name="Save path", exact=True)
        _wait(lambda: not save.is_disabled(), 30, "Save path enabled")
        save.click()  # the name "seam" is used: a question, nothing saved yet
        page.get_by_text("A path named", exact=False).first.wait_for(timeout=TIMEOUT_MS)
        assert api.get("/api/paths").json()["total"] == 1
        page.get_by_role("button", name="Save as 'seam 2'", exact=True).click()
        _wait(lambda: api.get("/api/paths").json()["total"] == 2, 30, "the second path")
        names = sorted(p["name"] for p in api.get("/api/paths").json()["items"])
        assert names == ["seam", "seam 2"]

        # delete asks: Cancel keeps the path, Delete removes it
        page.get_by_role("combobox", name="Saved paths", exact=True).click()
        page.get_by_role("option", name=f"#{first} seam (", exact=False).click()
        page.get_by_role("button", name="Delete…", exact=True).click()
        page.get_by_text("This cannot be undone", exact=False).first.wait_for(
            timeout=TIMEOUT_MS)
        page.get_by_role("button", name="Cancel", exact=True).click()
        assert api.get(f"/api/paths/{first}").status_code == 200
        page.get_by_role("button", name="Delete…", exact=True).click()
        page.get_by_role("button", name="Delete", exact=True).click()
        _wait(lambda: api.get(f"/api/paths/{first}").status_code == 404, 30, "the delete")
        page.close()


def test_every_workpiece_starts_from_the_browser(browser, tmp_path) -> None:
    """Each of the built-in workpieces the dropdown offers, chosen and started in Chromium,
    teaches that workpiece (the engine's source names it); stopped over REST."""
    from core.sim.workpieces import WORKPIECES

    with _console(tmp_path, "flat", preview=False) as (srv, api, console):
        page = _open(browser, srv.url)
        start = page.get_by_role("button", name="Start teaching", exact=True)
        for k, name in enumerate(WORKPIECES, start=1):
            page.get_by_role("combobox", name="Workpiece", exact=True).click()
            page.get_by_role("option", name=name, exact=True).click()
            _wait(lambda n=name: console.panel.teach.workpiece.value == n, 10, "the choice")
            _wait(lambda: not start.is_disabled(), 60, "Start to be enabled")
            start.click()
            st = _wait(lambda k=k: (s := _state(api))["state"] in ("running", "done", "error")
                       and s["session"] == k and s, 120, f"{name} to run")
            assert st["state"] != "error" and st["source"] == f"simulated {name}", st
            api.post("/api/teach/stop")
            _wait(lambda: _state(api)["state"] in ("done", "error"), 60, f"{name} to stop")
        page.close()


def test_the_robot_is_drawn_and_moves_with_the_scrubber(browser, tmp_path) -> None:
    """The program checked in the browser (Robot tab): the verdict shows, the arm's pixels
    (its own colour, used nowhere else in the scene) are on the canvas, and they move when
    the scrubber moves."""
    from frontend.scene import ARM_COLOUR
    from tests.core.test_robots import line_seam

    with _console(tmp_path, "flat", preview=False) as (srv, api, console):
        r = api.put("/api/cell", json={
            "work_object": {"pose": {"position_mm": [-150.0, -450.0, 0.0]}},
            "tool": {"tcp": {"position_mm": [0.0, 0.0, 150.0]}}, "robot": {"model": "ur10e"}})
        assert r.status_code == 200, r.text
        page = _open_with_path(browser, srv, api, console, "robot", line_seam())
        page.get_by_role("tab", name="Export").click()
        page.get_by_role("combobox", name="Format", exact=True).click()
        page.get_by_role("option", name="(urscript)", exact=False).click()
        page.get_by_role("tab", name="Robot").click()
        page.get_by_role("button", name="Check the program", exact=True).click()
        page.get_by_text("the robot can run it", exact=False).first.wait_for(
            timeout=TIMEOUT_MS)
        # look at the robot: from beside its base, 2.5 m away (scene metres)
        T = np.eye(4)
        T[:3, 3] = [-150.0, -450.0, 0.0]
        base = np.linalg.inv(T)[:3, 3] * 1e-3
        for client in console.server.get_clients().values():
            client.camera.position = tuple(base + np.array([1.2, -2.2, 1.0]))
            client.camera.look_at = tuple(base + np.array([0.0, 0.0, 0.3]))

        def arm_pixels() -> np.ndarray:
            return _colour_mask(page, ARM_COLOUR)

        first = _wait(lambda: (m := arm_pixels()).sum() > 200 and (m,), 60,
                      "the arm's pixels")[0]
        slider = page.get_by_role("slider").first
        slider.focus()
        slider.press("End")
        _wait(lambda: console.scene.arm_index > 0, 20, "the scrubber's pose")
        moved = _wait(lambda: (m := arm_pixels()).sum() > 200 and
                      (m & ~first).sum() > 100 and (m,), 60, "the arm to move")[0]
        assert (moved ^ first).sum() > 200
        assert "/ " in console.panels[next(iter(console.panels))].robot.at.content
        page.close()


def test_the_inspection_colours_the_path_and_goes_to_a_stretch(browser, tmp_path) -> None:
    """Inspect in the browser (ISO 5817 B at 1 mm, the tab's default): the verdict shows,
    the failed stretch is listed, choosing it brings the camera over it, and the canvas
    shows the failing points in the verdict's red."""
    from frontend.scene import VERDICT_COLOURS
    from tests.backend.inspection_data import seam_document

    with _console(tmp_path, "flat", preview=False) as (srv, api, console):
        page = _open_with_path(browser, srv, api, console, "door", seam_document())
        page.get_by_role("tab", name="Inspect").click()
        page.get_by_role("button", name="Inspect the saved path", exact=True).click()
        page.get_by_text("NO-GO", exact=False).first.wait_for(timeout=TIMEOUT_MS)
        (client,) = console.server.get_clients().values()
        before = np.asarray(client.camera.look_at, float)
        page.get_by_role("combobox", name="Out of window", exact=True).click()
        page.get_by_role("option", name="1. step 19.8–35.2 mm", exact=False).click()
        # the camera over the stretch's middle (27.5 mm along the seam, workpiece y)
        offset = np.asarray(console.scene.workpiece_frame.position, float)
        _wait(lambda: abs((np.asarray(client.camera.look_at, float) - offset)[1] * 1e3
                          - 27.5) < 1.0, 30, "the view over the stretch")
        assert np.linalg.norm(np.asarray(client.camera.look_at, float) - before) > 1e-3
        _wait(lambda: _colour_mask(page, VERDICT_COLOURS["fail"], 45.0).sum() > 200, 60,
              "the failing stretch drawn red")
        page.close()


def test_a_guided_calibration_in_the_browser(browser, tmp_path) -> None:
    """Calibrate in Chromium, the three steps on the twin as the command line does them:
    the intrinsics from fifteen views (the reprojection RMS under 0.1 px, the true fx
    within the 3σ shown), activated; the laser planes from eight poses with the new
    intrinsics (each plane's offset within 0.01 mm of the truth), activated; the stage
    hand-eye from the 3×3 grid and the tool point (within 0.05 mm of the truth),
    activated — and the calibration in use over REST is the last one solved."""
    import re

    from core.sim.rig import default_rig

    rig = default_rig()
    with _console(tmp_path, "flat", preview=False) as (srv, api, _):
        page = _open(browser, srv.url)
        page.get_by_role("tab", name="Calibrate").click()
        take = page.get_by_role("button", name="Take view", exact=True)

        def capture(step: str, views: int) -> str:
            page.get_by_role("combobox", name="Step", exact=True).click()
            page.get_by_role("option", name=step, exact=True).click()
            page.get_by_role("button", name="New capture", exact=True).click()
            for k in range(1, views + 1):
                _wait(lambda: not take.is_disabled(), 30, "Take view enabled")
                take.click()
                page.get_by_text(f"of {k} views", exact=False).first.wait_for(
                    timeout=TIMEOUT_MS)
            page.get_by_role("button", name="Solve", exact=True).click()
            page.get_by_text("not active yet", exact=False).first.wait_for(timeout=TIMEOUT_MS)
            text = page.inner_text("body")
            before = api.get("/api/calibration/versions").json()[0]["version"]
            page.get_by_role("button", name="Activate this calibration", exact=True).click()
            _wait(lambda: api.get("/api/calibration/versions").json()[0]["active"], 30,
                  "the version activated")
            assert api.get("/api/calibration/versions").json()[0]["version"] == before
            return text

        text = capture("Intrinsics", 15)
        assert "the whole image is covered" in text
        reprojection_px = float(re.search(r"RMS ([\d.]+) px over 15 views", text).group(1))
        fx, sigma = (float(x) for x in re.search(r"fx ([\d.]+) ±([\d.]+)", text).groups())
        assert reprojection_px < 0.1  # the reprojection error, px (no timing)
        assert abs(fx - rig.camera.fx) <= 3 * sigma + 0.01
        text = capture("Laser planes", 8)
        ds = sorted(float(d) for d in re.findall(r"plane \d: d ([\d.]+) mm", text))
        assert np.allclose(ds, sorted(p.d for p in rig.laser_planes), atol=0.01), ds
        text = capture("Hand-eye (stage rig)", 10)
        t = [float(x) for x in re.search(r"translation ([-\d.]+), ([-\d.]+), ([-\d.]+) mm",
                                         text).groups()]
        assert np.allclose(t, rig.T_world_camera[:3, 3], atol=0.05), t
        version = api.get("/api/calibration/versions").json()[0]["version"]
        solved = api.get(f"/api/calibration/versions/{version}").json()["document"]
        in_use = api.get("/api/calibration").json()
        assert in_use["camera_matrix"] == solved["camera_matrix"] == \
            api.get(f"/api/calibration/versions/{version - 2}").json()["document"][
                "camera_matrix"]
        assert in_use["T_world_camera"] == solved["T_world_camera"]
        assert in_use["laser_planes"] == solved["laser_planes"]
        page.close()
