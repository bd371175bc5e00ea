"""The Robot and Inspect tabs driven in Chromium, as an operator clicks them: the program
check, Play moving the arm along the motion and Pause stopping it; a saved seam inspected,
its verdict, its stretches out of window listed and its plot drawn."""

from __future__ import annotations

from tests.backend.inspection_data import seam_document
from tests.core.test_robots import line_seam
from tests.e2e.test_console_browser import _wait
from tests.e2e.test_console_operator import TIMEOUT_MS, _console, _open_with_path

UR_CELL = {"work_object": {"pose": {"position_mm": [-150.0, -450.0, 0.0]}},
           "tool": {"tcp": {"position_mm": [0.0, 0.0, 150.0]}}, "robot": {"model": "ur5e"}}


def test_the_robot_tab_checks_and_plays_the_arm_in_the_browser(browser, tmp_path) -> None:
    with _console(tmp_path, "flat") as (srv, api, console):
        assert api.put("/api/cell", json=UR_CELL).status_code == 200
        page = _open_with_path(browser, srv, api, console, "line", line_seam())
        panel = console.panel
        # (the Export tab's format, which the check runs: set as its dropdown would)
        panel.export.format.value = next(k for k, v in panel.export.format_keys.items()
                                         if v == "urscript")
        page.get_by_role("tab", name="Robot").click()
        page.get_by_role("button", name="Check the program", exact=True).click()
        _wait(lambda: panel.robot.checked is not None, 120, "the program check")
        page.get_by_text("ur5e", exact=False).first.wait_for(timeout=TIMEOUT_MS)
        play = page.get_by_role("button", name="Play", exact=True)
        _wait(lambda: play.is_enabled(), 30, "Play to be offered")
        play.click()
        _wait(lambda: console.scene.arm_index > 0, 60, "the arm to move")
        pause = page.get_by_role("button", name="Pause", exact=True)
        pause.wait_for(timeout=TIMEOUT_MS)  # the button says what it does now
        pause.click()
        _wait(lambda: panel.robot.player is not None and not panel.robot.player.is_alive(),
              30, "the player to stop")
        page.get_by_role("button", name="Play", exact=True).wait_for(timeout=TIMEOUT_MS)
        stopped = console.scene.arm_index
        assert stopped > 0
        # the joints and margins at the sample shown, as the page shows them
        page.get_by_text(f"{stopped + 1} / ", exact=False).first.wait_for(timeout=TIMEOUT_MS)
        page.close()


def test_the_inspect_tab_shows_the_verdict_stretches_and_plot_in_the_browser(
        browser, tmp_path) -> None:
    with _console(tmp_path, "flat") as (srv, api, console):
        page = _open_with_path(browser, srv, api, console, "door", seam_document())
        panel = console.panel
        page.get_by_role("tab", name="Inspect").click()
        gap = page.get_by_role("textbox", name="Gap ≤ (mm)", exact=True)
        if not gap.is_visible():  # (the custom limits: chosen as the dropdown would)
            panel.inspection.spec.value = panel.inspection.spec.options[-1]
        page.get_by_role("button", name="Inspect the saved path", exact=True).click()
        _wait(lambda: getattr(panel.inspection, "report", None) is not None, 120,
              "the inspection")
        rep = panel.inspection.report
        page.get_by_text("NO-GO", exact=False).first.wait_for(timeout=TIMEOUT_MS)
        assert rep.stretches  # (the seam fails in places: its stretches are listed)
        # the stretches list offered (its prompt shown, enabled) with one entry per stretch
        out = page.get_by_label("Out of window", exact=True)
        _wait(lambda: out.count() > 0 and out.first.is_enabled(), 30, "the stretches list")
        assert len(panel.inspection.stretches.options) == 1 + len(rep.stretches)
        assert out.first.input_value() == "(choose one to go there)"
        plot = page.locator(".uplot canvas")
        _wait(lambda: plot.count() > 0 and plot.first.is_visible(), 60, "the plot")
        box = plot.first.bounding_box()
        assert box is not None and box["width"] > 100 and box["height"] > 50
        page.close()
