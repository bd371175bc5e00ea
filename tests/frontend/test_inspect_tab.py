"""The console's *Inspect* tab inside the real app (no browser): a saved path with known
gap and step profiles judged by a preset and by custom limits, the path coloured by the
verdict in the scene where the profiles say, the stretches listed and the view moved to
one, the plot's series, the reports downloaded, a specification stored (then a new
version) and chosen for the part — the same as REST answers."""

from __future__ import annotations

import contextlib

import numpy as np

from frontend.scene import VERDICT_COLOURS, vertex_colours
from frontend.tabs.inspect import CUSTOM
from tests.backend.inspection_data import closing_gap, seam_document, step_profile
from tests.frontend.conftest import FakeEvent, open_test_panel
from tests.frontend.test_console import app_client  # noqa: F401  (the fixture)


class Camera:
    fov, image_width, image_height = 0.8, 800, 600
    up_direction = position = look_at = None


def test_the_tab_judges_colours_lists_and_reports(app_client):  # noqa: F811
    client, console = app_client
    (panel, browser) = open_test_panel(console)
    pid = client.post("/api/paths", json={"name": "door", "document": seam_document()}
                      ).json()["id"]
    console.paths_every = 1
    console.refresh()
    tab, event = panel.inspection, FakeEvent(client=browser)
    assert not tab.inspect.disabled
    tab.spec.value = CUSTOM
    tab.thickness.value, tab.gap_max.value, tab.step_max.value = 1.0, 0.05, 0.3
    assert panel.run(tab.on_inspect, event), browser.errors
    rest = client.get(f"/api/paths/{pid}/inspection", params={
        "thickness_mm": 1.0, "gap_max_mm": 0.05, "step_max_mm": 0.3}).json()
    assert "**NO-GO**" in tab.verdict.content and rest["reason"] in tab.verdict.content
    assert len(tab.stretches.options) - 1 == len(rest["stretches"]) == 3
    assert tab.stretches.options[1].startswith("1. step 19.8–35.2 mm")
    # the scene: each segment in its first point's verdict colour; the step's points red
    seg_colours = console.scene.verdict.colors[:, 0]
    s = np.arange(0.0, 100.0 + 1e-9, 0.5)
    fail = vertex_colours(np.array(VERDICT_COLOURS["fail"], np.uint8))
    in_step = (step_profile(s) > 0.3)[:-1]
    assert np.all(np.all(seg_colours[in_step] == fail, axis=1))
    low_gap = ((closing_gap(s) < 0.03) & (step_profile(s) == 0) & (s < 80))[:-1]
    ok = vertex_colours(np.array(VERDICT_COLOURS["pass"], np.uint8))
    assert np.all(np.all(seg_colours[low_gap] == ok, axis=1))
    # the plot: gap and step along the seam with their limits
    x, gap, gap_lim, step, step_lim = tab.plot.data
    assert np.allclose(x, s) and np.nanmax(gap) == 0.08 and np.all(gap_lim == 0.05)
    assert np.all(step_lim == 0.3) and np.nanmax(step) == 0.4
    # choosing a stretch moves this browser's view over it (from above)
    browser.camera = Camera()
    browser.atomic = contextlib.nullcontext
    tab.stretches.value = tab.stretches.options[1]
    assert panel.run(tab.on_stretch, event)
    y_look = browser.camera.look_at[1] * 1000.0
    offset = console.scene.workpiece_frame.position[1] * 1000.0
    assert abs(y_look - offset - 27.5) < 1.0  # the middle of the stretch (19.8–35.2 mm)
    # reports
    for fmt, magic in (("pdf", b"%PDF"), ("csv", b"part,seam"), ("html", b"<!doctype")):
        assert panel.run(lambda e, f=fmt: tab.on_report(e, f), event), browser.errors
        assert browser.files[-1][0] == f"door-inspection.{fmt}"
        assert browser.files[-1][1].startswith(magic)
    # the specification stored, a new version, chosen for the part
    tab.spec_name.value = "door gap"
    assert panel.run(tab.on_store, event), browser.errors
    tab.gap_max.value = 0.09
    tab.spec.value = CUSTOM
    assert panel.run(tab.on_store, event), browser.errors
    specs = client.get("/api/specs").json()
    assert [(v["name"], v["version"]) for v in specs] == [("door gap", 2)]
    assert tab.spec.value == f"#{specs[0]['id']} door gap (v2)"
    assert panel.run(tab.on_choose, event), browser.errors
    assert client.get(f"/api/paths/{pid}").json()["spec_id"] == specs[0]["id"]
    assert panel.run(tab.on_inspect, event), browser.errors
    # version 2 allows 0.09 mm: 0.08 + 1.645 × 0.005 mm stays under it, only the step fails
    assert [o.split(" ")[1] for o in tab.stretches.options[1:]] == ["step"]


def test_the_tab_charts_the_parts_of_a_seam(app_client):  # noqa: F811
    """Four parts of one seam, their gaps offset by known amounts: the tab's I chart
    plots each part's median gap (computed here from the profile) and shows the Cpk REST
    gives."""
    client, console = app_client
    (panel, browser) = open_test_panel(console)
    offsets = [0.0, 0.003, -0.001, 0.004]
    for k, o in enumerate(offsets):
        r = client.post("/api/paths", json={"name": f"door {k}", "seam": "door",
                                            "document": seam_document(bridged=None,
                                                                      gap_offset_mm=o)})
        assert r.status_code == 201
    console.paths_every = 1
    console.refresh()
    tab, event = panel.inspection, FakeEvent(client=browser)
    tab.spec.value = CUSTOM
    tab.thickness.value, tab.gap_max.value, tab.step_max.value = 1.0, 0.05, 0.3
    assert panel.run(tab.on_spc, event), browser.errors
    s = np.arange(0.0, 100.0 + 1e-9, 0.5)
    k, values, ucl, _lcl, usl = tab.spc_plot.data
    assert np.allclose(values, [np.median(closing_gap(s) + o) for o in offsets], atol=1e-5)
    assert np.all(usl == 0.05) and tab.spc_plot.visible
    pid = client.get("/api/paths").json()["items"][0]["id"]
    rest = client.get(f"/api/paths/{pid}/spc", params={
        "thickness_mm": 1.0, "gap_max_mm": 0.05, "step_max_mm": 0.3}).json()
    gap = next(c for c in rest["charts"] if c["quantity"] == "gap")
    assert np.all(ucl == gap["ucl_mm"]) and f"Cpk {gap['cpk']:.2f}" in tab.spc_text.content
    assert "**seam door**: 4 parts" in tab.spc_text.content
