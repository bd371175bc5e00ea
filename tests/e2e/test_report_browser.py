"""The HTML inspection report opened in Chromium from a file: every plot drawn by the
inlined plotly, no network request of any kind, no script error."""

from __future__ import annotations

from fastapi.testclient import TestClient

from backend.app import create_app
from tests.backend.conftest import make_settings
from tests.backend.inspection_data import seam_document

INLINE = {"thickness_mm": 1.0, "gap_max_mm": 0.05, "step_max_mm": 0.3, "format": "html"}


def test_the_html_report_draws_its_plots_offline(browser, tmp_path):
    with TestClient(create_app(make_settings(tmp_path))) as c:
        ids = [c.post("/api/paths", json={"name": f"door {k}", "seam": "door",
                                          "document": seam_document(gap_offset_mm=0.002 * k)}
                      ).json()["id"] for k in range(3)]
        r = c.get(f"/api/paths/{ids[-1]}/report", params=INLINE)
    assert r.status_code == 200
    page_file = tmp_path / "report.html"
    page_file.write_bytes(r.content)
    page = browser.new_page()
    requests, errors = [], []
    page.on("request", lambda req: requests.append(req.url))
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    try:
        page.goto(page_file.as_uri())
        page.wait_for_selector("body[data-plotted]", timeout=30_000)
        plotted = int(page.evaluate("document.body.dataset.plotted"))
        # gap, step, the top view and the I and MR charts of gap and step
        assert plotted == 7
        drawn = page.evaluate("[...document.querySelectorAll('div.plot')].filter("
                              "d => d.querySelector('svg.main-svg .plot path, "
                              "svg.main-svg .scatterlayer path')).length")
        assert drawn == plotted
        assert "NO-GO" in page.inner_text("#verdict")
        assert len(page.query_selector_all("#stretches tr")) == 1 + 3
        page.screenshot(path=str(tmp_path / "report.png"), full_page=True)
    finally:
        page.close()
    assert requests == [page_file.as_uri()], requests
    assert not errors, errors
