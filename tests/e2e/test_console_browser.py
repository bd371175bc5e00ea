"""The operator's whole job in a real browser: open the console, start teaching, watch
points arrive, stop, save the path by name, export a robot program and receive the
download — checked over REST, with a screenshot that is not blank."""

from __future__ import annotations

import time

import cv2
import httpx
import numpy as np

from tests.backend.conftest import LiveServer, make_settings


def _wait(test, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = test()
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def test_teach_save_export_in_the_browser(browser, tmp_path) -> None:
    settings = make_settings(tmp_path / "data", viser_enabled=True, preview=True,
                             workpiece="flat")
    with LiveServer(settings) as srv, httpx.Client(base_url=srv.url, timeout=30) as api:
        console = srv.app.state.console
        page = browser.new_page(viewport={"width": 1400, "height": 1000},
                                accept_downloads=True)
        page.goto(f"{srv.url}/console/")  # one port: the app relays the console
        start = page.get_by_role("button", name="Start teaching", exact=True)
        start.wait_for(timeout=60_000)
        assert console.wait_clients(1, timeout=30)  # the browser is connected
        assert page.get_by_role("combobox", name="Workpiece", exact=True).input_value() == "flat"

        start.click()
        status = _wait(lambda: (s := api.get("/api/status").json())["raw_points"] > 0 and s,
                       60, "path points over REST")
        assert status["state"] in ("running", "finishing", "done")
        # the console shows them: the path is in the scene before we stop
        _wait(lambda: console.scene.path_lines, 30, "path chunks in the scene")
        page.get_by_role("button", name="Stop", exact=True).click()
        done = _wait(lambda: (s := api.get("/api/status").json())["state"] in
                     ("done", "error") and s, 30, "the session to end")
        assert done["state"] == "done", done
        page.get_by_role("tab", name="Paths").click()
        _wait(lambda: not page.get_by_role("button", name="Save path", exact=True)
              .is_disabled(), 30, "Save path to be enabled")

        name_box = page.locator("xpath=//label[normalize-space()='Path name']"
                                "/following::input[1]")
        name_box.fill("browser seam")
        name_box.press("Enter")
        _wait(lambda: console.panel.paths.name.value == "browser seam", 10, "the name to arrive")
        page.get_by_role("button", name="Save path", exact=True).click()
        saved = _wait(lambda: api.get("/api/paths").json()["items"], 30, "the saved path")
        assert [p["name"] for p in saved] == ["browser seam"]
        path_id = saved[0]["id"]
        assert saved[0]["points"] >= 5

        page.get_by_role("tab", name="Export").click()
        page.get_by_role("combobox", name="Format", exact=True).click()
        page.get_by_role("option", name="ABB RAPID module (.mod) (abb)", exact=True).click()
        _wait(lambda: "abb" in console.panel.export.format.value, 10, "the format to arrive")
        with page.expect_download(timeout=30_000) as info:
            page.get_by_role("button", name="Download program", exact=True).click()
        download = info.value
        target = tmp_path / download.suggested_filename
        download.save_as(target)
        program = target.read_text()
        assert target.suffix == ".mod" and "MODULE" in program and "ENDMODULE" in program
        assert program.count("MoveL") >= 3

        detail = api.get(f"/api/paths/{path_id}").json()
        assert detail["name"] == "browser seam"
        assert [e["format"] for e in detail["exports"]] == ["abb"]
        assert detail["exports"][0]["filename"] == download.suggested_filename
        assert len(detail["document"]["points"]) == saved[0]["points"]

        # the preview: summary and program text in the panel, torch frames in the scene
        page.get_by_role("button", name="Preview program", exact=True).click()
        _wait(lambda: console.scene.torch_frames is not None, 30, "torch frames drawn")
        page.get_by_text("exact stops", exact=False).first.wait_for(timeout=30_000)
        page.get_by_text("MODULE browser_seam_mod", exact=False).first.wait_for(
            timeout=30_000)
        frames = console.scene.torch_frames.batched_positions
        preview = api.get(f"/api/paths/{path_id}/export/preview",
                          params={"format": "abb"}).json()
        assert len(frames) == len(preview["frames"]) == preview["summary"]["targets"]
        assert [e["format"] for e in api.get(f"/api/paths/{path_id}").json()["exports"]] \
            == ["abb"]  # the preview is not an export

        shot = tmp_path / "console.png"
        page.screenshot(path=str(shot), full_page=True)
        import os

        if os.environ.get("SEAMTEACH_SCREENSHOT"):
            import shutil

            shutil.copy(shot, os.environ["SEAMTEACH_SCREENSHOT"])
        img = cv2.imread(str(shot))
        assert img is not None and img.shape[0] >= 900
        colours = np.unique(img.reshape(-1, 3) // 16, axis=0)
        assert img.std() > 20 and len(colours) > 40, "the screenshot looks blank"
        page.close()


def test_with_a_token_the_browser_logs_in_before_it_can_teach(browser, tmp_path) -> None:
    settings = make_settings(tmp_path / "data", viser_enabled=True, preview=False,
                             workpiece="flat", api_token="s3cret")
    with LiveServer(settings) as srv, httpx.Client(base_url=srv.url, timeout=30) as api:
        console = srv.app.state.console
        page = browser.new_page(viewport={"width": 1400, "height": 1000})
        page.goto(f"{srv.url}/console/")
        page.get_by_text("The console needs its token", exact=False).wait_for(timeout=60_000)
        assert console.wait_clients(1, timeout=30)
        token = page.locator("xpath=//label[normalize-space()='Token']/following::input[1]")
        token.fill("wrong")
        token.press("Enter")
        page.get_by_role("button", name="Log in", exact=True).click()
        page.get_by_text("Wrong token", exact=False).first.wait_for(timeout=30_000)
        assert not console.logged_in
        assert api.get("/api/status").json()["state"] == "idle"
        token.fill("s3cret")
        token.press("Enter")
        page.get_by_role("button", name="Log in", exact=True).click()
        _wait(lambda: console.logged_in, 30, "the login")
        page.get_by_role("button", name="Start teaching", exact=True).click()
        _wait(lambda: api.get("/api/status").json()["state"] != "idle", 60,
              "the session to start")
        if api.get("/api/status").json()["state"] == "running":
            api.post("/api/teach/stop", headers={"Authorization": "Bearer s3cret"})
        _wait(lambda: api.get("/api/status").json()["state"] in ("done", "error"), 60,
              "the session to end")
        page.close()
