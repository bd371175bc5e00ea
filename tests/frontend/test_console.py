"""The console inside the real app (viser on a free port, no browser): the panel's
controls act on the same engine and database as the REST API, and a session started
over REST shows in the scene."""

from __future__ import annotations

import copy
import time

import numpy as np
import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from frontend.tabs import NONE
from tests.backend.conftest import free_port, make_settings, wait_state
from tests.frontend.conftest import FakeEvent, open_test_panel


@pytest.fixture
def app_client(tmp_path):
    settings = make_settings(tmp_path, viser_enabled=True, viser_port=free_port())
    with TestClient(create_app(settings)) as c:
        yield c, c.app.state.console


def _refresh_until(console, test, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        console.refresh()
        if test():
            return
        time.sleep(0.05)
    raise AssertionError("the console did not show it in time")


def test_rest_session_shows_live_and_panel_saves_exports_compares(app_client) -> None:
    client, console = app_client
    (panel, browser), scene = open_test_panel(console), console.scene
    console.refresh()
    assert "no session yet" in panel.teach.status.content
    assert "Start teaching" in panel.headline.content
    teach = panel.teach
    assert not teach.start.disabled and teach.stop.disabled and panel.paths.save.disabled
    assert panel.paths.saved.options == (NONE,) and panel.export.download.disabled

    # a session started over REST shows live in the console
    r = client.post("/api/teach/start", json={"source": {"kind": "simulated",
                                                          "workpiece": "flat"}})
    assert r.status_code == 202, r.text
    _refresh_until(console, lambda: len(scene.path_lines) > 0)
    st = client.get("/api/status").json()
    if st["state"] == "running":
        assert panel.teach.start.disabled and not panel.teach.stop.disabled
    assert scene.part is not None and scene.part.name == "flat"
    assert panel.led.image.shape[1] == 640 and panel.laser.image.shape[1] == 640
    _refresh_until(console, lambda: scene.final)  # refreshing all along, as the thread does
    # every laser frame went into the surface cloud, none twice
    assert scene.accumulated == client.get("/api/status").json()["laser_frames"]
    assert "**taught**" in panel.teach.status.content and not panel.teach.start.disabled
    assert "done · session" in panel.headline.content and "Save" in panel.headline.content
    assert panel.teach.stop.disabled and not panel.paths.save.disabled
    # the last live images stay after the end (not the idle preview)
    assert panel.led.image is console.images["led"] and "last frames" in panel.teach.status.content
    current = client.get("/api/teach/current").json()
    drawn = sum(len(h.points) for h in scene.path_lines.values())
    assert abs(drawn - len(current["points"])) <= len(scene.path_lines)

    # saved in the browser → in GET /api/paths
    event = FakeEvent(client=browser)
    panel.paths.name.value = "flat before"
    assert panel.run(panel.paths.on_save, event)
    listed = client.get("/api/paths").json()["items"]
    assert [p["name"] for p in listed] == ["flat before"]
    assert listed[0]["points"] == len(current["points"])
    # the end-of-teaching summary carries the verdict against the Inspect tab's choice
    # (ISO 5817 B at 1 mm), as REST judges the saved path
    verdict = client.get(f"/api/paths/{listed[0]['id']}/inspection", params={
        "preset": "iso5817", "level": "B", "thickness_mm": 1.0}).json()
    console.refresh()
    assert (f"verdict **{verdict['verdict'].upper()}** against ISO 5817 B linear "
            f"misalignment: {verdict['reason']}") in panel.teach.status.content
    assert panel.paths.saved.value.startswith(f"#{listed[0]['id']} flat before")
    assert not panel.export.download.disabled and panel.paths.compare.disabled  # one path only
    assert panel.paths.save.disabled  # saved: not twice by a second click
    console.refresh()
    assert panel.paths.save.disabled  # … also after the next refresh of the same state
    # the same name again: a question (a free name, or replace), nothing saved meanwhile
    assert panel.run(panel.paths.on_save, event)
    assert set(panel.pending) == {"Save as 'flat before 2'", f"Replace #{listed[0]['id']}"}
    assert client.get("/api/paths").json()["total"] == 1
    assert panel.answer(f"Replace #{listed[0]['id']}", event)
    again = client.get("/api/paths").json()["items"]
    assert [(p["id"], p["name"]) for p in again] == [(listed[0]["id"], "flat before")]
    assert "Path replaced" in [title for title, _, _ in event.client.notes]

    # export: the same program the REST API gives for the same options
    panel.export.format.value = next(k for k, v in panel.export.format_keys.items() if v == "csv")
    assert panel.run(panel.export.on_download, event)
    (filename, content), = event.client.files
    rest = client.get(f"/api/paths/{listed[0]['id']}/export",
                      params={"format": "csv", "speed_mm_s": 10, "travel_deg": 10,
                              "work_deg": 0, "approach_mm": 20, "chord_tolerance_mm": 0.05})
    assert rest.status_code == 200 and content == rest.content
    assert filename in rest.headers["content-disposition"]

    # compare against a copy moved by a known offset (posted over REST)
    doc = copy.deepcopy(client.get(f"/api/paths/{listed[0]['id']}").json()["document"])
    for p in doc["points"]:
        p["p"][0] += 0.5
    r = client.post("/api/paths", json={"name": "flat after", "document": doc})
    assert r.status_code == 201
    console.paths_every = 1
    console.refresh()  # a path saved over REST appears in the console's lists
    assert any("flat after" in k for k in panel.paths.saved.options)
    assert not panel.paths.compare.disabled
    # compare defaults to the two newest paths: the new one against the one before
    assert "flat after" in panel.paths.other.value and "flat before" in panel.paths.reference.value
    panel.paths.reference.value = next(k for k in panel.paths.paths if "flat before" in k)
    panel.paths.other.value = next(k for k in panel.paths.paths if "flat after" in k)
    assert panel.run(panel.paths.on_compare, event)
    assert "max 0.5000 mm" in panel.paths.compare_text.content
    assert "mean offset [+0.5000, +0.0000, +0.0000] mm" in panel.paths.compare_text.content
    np.testing.assert_allclose(panel.paths.compare_plot.data[1], 0.5, atol=1e-4)

    # show / hide / delete
    panel.paths.saved.value = next(k for k in panel.paths.paths if "flat after" in k)
    assert panel.run(panel.paths.on_show, event)
    after_id = r.json()["id"]
    assert after_id in scene.saved
    assert "pink" not in panel.legend.content and f"#{after_id} flat after" in \
        panel.legend.content  # the legend names the saved path shown
    assert panel.run(panel.paths.on_delete, event)  # asks first: nothing deleted yet
    assert client.get(f"/api/paths/{after_id}").status_code == 200
    assert set(panel.pending) == {"Delete"}
    assert not panel.answer("Cancel", event)
    assert client.get(f"/api/paths/{after_id}").status_code == 200
    assert panel.run(panel.paths.on_delete, event)
    assert panel.answer("Delete", event)
    assert after_id not in scene.saved
    assert client.get(f"/api/paths/{after_id}").status_code == 404
    assert len(panel.paths.paths) == 1 and panel.paths.compare.disabled
    assert not event.client.errors


def test_panel_errors_become_notifications(app_client) -> None:
    client, console = app_client
    panel, browser = open_test_panel(console)
    event = FakeEvent(client=browser)
    assert not panel.run(panel.paths.on_save, event)  # no session
    assert "no teaching session" in event.client.errors[-1]
    assert not panel.run(panel.export.on_download, event)  # nothing saved
    assert "no saved path selected" in event.client.errors[-1]
    panel.paths.name.value = "   "
    assert not panel.run(panel.paths.on_save, event)
    panel.teach.source.value = "recording"
    panel.teach.on_source(event)
    assert panel.teach.recording.visible and not panel.teach.workpiece.visible
    assert not panel.run(panel.teach.on_start, event)
    assert "no recording" in event.client.errors[-1]
    assert not panel.teach.start.disabled  # a failed start leaves the button usable
    panel.teach.source.value = "camera"
    panel.teach.on_source(event)
    assert not panel.run(panel.teach.on_start, event)  # no GenTL producer on this server
    assert "GENTL_PRODUCER" in event.client.errors[-1]
    panel.teach.source.value = "simulated"
    panel.teach.on_source(event)
    panel.teach.speed.value = 2300.0
    assert panel.run(panel.teach.on_start, event)
    assert not panel.run(panel.teach.on_start, event)  # already running
    assert "already running" in event.client.errors[-1]
    assert panel.run(panel.teach.on_stop, event)
    st = wait_state(client, ("done", "error"))
    assert st["state"] == "done"
    console.refresh()
    assert not panel.teach.start.disabled
    assert client.get("/api/health").json()["status"] == "ok"
    # a broken calibration.json in the data folder: the console keeps the last frustum
    frustum = console.scene.sensor.position.copy()
    client.app.state.settings.calibration_file.write_text("{not json")
    console.paths_every = 1
    console.refresh()
    np.testing.assert_array_equal(console.scene.sensor.position, frustum)
    assert "done · session" in panel.headline.content


def test_cell_setup_and_program_preview_in_the_console(app_client) -> None:
    """The cell fields save a new version (REST sees it), bad values are a notification
    naming the field; the preview shows the summary and the first lines and draws the
    exported torch frames (the same as REST's preview) on the path."""
    from scipy.spatial.transform import Rotation

    client, console = app_client
    (panel, browser), scene = open_test_panel(console), console.scene
    y = np.arange(0.0, 31.0)
    doc = {"format": "seamteach-path/1", "points": [
        {"p": [float(2 * np.sin(v / 10)), float(v), 0.0], "n": [0.0, 0.0, 1.0]} for v in y]}
    pid = client.post("/api/paths", json={"name": "cell", "document": doc}).json()["id"]
    console.paths_every = 1
    console.refresh()
    event = FakeEvent(client=browser)
    assert "version 0" in panel.cell.version.content
    panel.cell.tcp_xyz.value = (0.0, 0.0, 410.0)
    panel.cell.tool_mass.value = 5.0
    panel.cell.wobj_xyz.value = (700.0, 50.0, 200.0)
    panel.cell.home.value = "0, -30, 60, 0, 60, 0"
    assert panel.run(panel.cell.on_apply, event)
    cell = client.get("/api/cell").json()
    assert cell["version"] == 1 and cell["setup"]["tool"]["tcp"]["position_mm"] == [0, 0, 410]
    assert cell["setup"]["home_joints_deg"] == [0, -30, 60, 0, 60, 0]
    panel.cell.home.value = "1 2 3"
    assert not panel.run(panel.cell.on_apply, event)
    assert "home_joints_deg" in event.client.errors[-1]
    assert client.get("/api/cell").json()["version"] == 1

    panel.export.format.value = next(k for k, v in panel.export.format_keys.items() if v == "abb")
    panel.export.weld.value = True
    assert panel.run(panel.export.on_preview, event)
    preview = panel.export.preview_text.content
    assert "targets" in preview and "weld on" in preview
    assert "MODULE cell_mod" in panel.export.preview_text.content
    rest = client.get(f"/api/paths/{pid}/export/preview", params={
        "format": "abb", **panel.export.options()}).json()
    frames = scene.torch_frames
    assert frames is not None
    np.testing.assert_allclose(frames.batched_positions / 1e-3,
                               [f["position_mm"] for f in rest["frames"]], atol=1e-3)
    z = Rotation.from_quat(frames.batched_wxyzs, scalar_first=True).as_matrix()[:, :, 2]
    assert np.all(z[:, 2] < -0.95)  # the torch points down into the plate
    assert client.get(f"/api/paths/{pid}").json()["exports"] == []  # a preview only


def test_the_panel_edits_with_the_rest_models_ranges_and_its_start_is_validated_as_rest(
        app_client) -> None:
    """One model per concept: the panel's number fields take their default and range
    from the REST request models (read here from the models' own field constraints), and
    a start from the panel is refused with the field REST names for the same body."""
    from backend.schemas import CellSetupModel, ExportRequest, StartTeaching, ToolModel

    client, console = app_client
    panel, _browser = open_test_panel(console)

    def bounds(model, name):
        info = model.model_fields[name]
        lo = next((m.ge for m in info.metadata if getattr(m, "ge", None) is not None), None)
        gt = next((m.gt for m in info.metadata if getattr(m, "gt", None) is not None), None)
        hi = next((m.le for m in info.metadata if getattr(m, "le", None) is not None), None)
        return info.default, lo, gt, hi

    default, lo, _, speed_max = bounds(StartTeaching, "speed_mm_min")
    speed = panel.teach.speed
    assert (speed.value, speed.min, speed.max) == (default, lo, speed_max)
    default, _, gt, hi = bounds(ExportRequest, "speed_mm_s")
    step = panel.export.tcp_speed.step
    assert panel.export.tcp_speed.value == default and panel.export.tcp_speed.max == hi
    assert panel.export.tcp_speed.min == pytest.approx(gt + step)  # exclusive bound: one step in
    default, lo, _, hi = bounds(ExportRequest, "travel_deg")
    travel = panel.export.travel
    assert (travel.value, travel.min, travel.max) == (default, lo, hi)
    _, lo, _, hi = bounds(ToolModel, "number")
    assert (panel.cell.tool_number.min, panel.cell.tool_number.max) == (lo, hi)
    _, lo, _, hi = bounds(CellSetupModel, "approach_speed_mm_s")
    assert (panel.cell.approach_speed.min, panel.cell.approach_speed.max) == (lo, hi)

    # a speed beyond the model's range (a client can send any value; viser clamps the
    # field, so the console's action is called as a forged message would call it):
    # refused by the same model, naming the same field as REST, and nothing starts
    from backend.services.library import Invalid

    with pytest.raises(Invalid, match="speed_mm_min"):
        console.actions.start({"source": {"kind": "simulated"},
                               "speed_mm_min": speed_max + 1.0})
    rest = client.post("/api/teach/start", json={"speed_mm_min": speed_max + 1.0})
    assert rest.status_code == 422 and "speed_mm_min" in str(rest.json()["detail"])
    with pytest.raises(Invalid, match="source.recording.path"):
        console.actions.start({"source": {"kind": "recording", "path": ""}})
    assert client.get("/api/status").json()["state"] == "idle"


def test_the_console_teaches_on_the_emulated_basler_camera_as_the_replay_does(
        pylon, camera_recording, tmp_path) -> None:
    from typer.testing import CliRunner

    from backend.cli import app as cli

    settings = make_settings(tmp_path, viser_enabled=True, viser_port=free_port(),
                             camera_emulation=camera_recording, preview=True)
    with TestClient(create_app(settings)) as client:
        console = client.app.state.console
        panel, browser = open_test_panel(console)
        event = FakeEvent(client=browser)
        panel.teach.source.value = "basler"
        assert panel.run(panel.teach.on_source, event), browser.errors
        assert panel.teach.camera.visible and panel.teach.gain.visible
        assert panel.teach.camera.value == "Emulation 0815-0000 (emulation)"
        # the exposures and gain edited while idle go to the camera the preview shows
        panel.teach.gain.value = 4.0
        assert panel.run(panel.teach.on_camera, event), browser.errors
        selected = client.get("/api/cameras").json()["selected"]
        assert selected["serial"] == "0815-0000" and selected["gain_db"] == 4.0
        _refresh_until(console, lambda: console.previewing and
                       client.get("/api/live").json()["frames"] >= 2)
        assert client.get("/api/live").json()["sensor"] == "basler"
        panel.teach.gain.value = 99.0  # out of the model's range: refused, naming the field
        assert not panel.run(panel.teach.on_camera, event)
        assert "gain_db" in browser.errors[-1]
        panel.teach.gain.value = 4.0
        assert panel.run(panel.teach.on_start, event), browser.errors
        console.refresh()
        assert panel.teach.gain.disabled and panel.teach.camera.disabled  # editable while idle only
        st = wait_state(client, ("done", "error"))
        assert st["state"] == "done", st
        assert st["source"].startswith("Basler Emulation (0815-0000) playing")
        doc = client.get("/api/teach/current").json()
    out = tmp_path / "replayed.json"
    assert CliRunner().invoke(cli, ["replay", str(camera_recording), "--out",
                                    str(out)]).exit_code == 0
    import json

    ref = np.array([p["p"] for p in json.loads(out.read_text())["points"]])
    got = np.array([p["p"] for p in doc["points"]])
    assert got.shape == ref.shape and float(np.linalg.norm(got - ref, axis=1).max()) < 0.001


def test_the_parts_and_speed_the_operator_sets_up_are_built_ahead_for_the_start(tmp_path) -> None:
    """Choosing the workpiece and the speed in *Teach* prepares that start in the spare
    sensor process: Start then takes the twin built ahead (issue 31, the operator's wait)."""
    settings = make_settings(tmp_path, viser_enabled=True, viser_port=free_port(),
                             warm_sensor=True)
    with TestClient(create_app(settings)) as client:
        console, service = client.app.state.console, client.app.state.service
        panel, _browser = open_test_panel(console)
        event = FakeEvent()
        panel.teach.workpiece.value = "s_curve"
        panel.teach.on_source(event)
        panel.teach.speed.value = 1200.0
        panel.teach.on_setup(event)
        workpiece, kwargs = service.spare.expected
        assert workpiece.name == "s_curve" and kwargs["speed_mm_min"] == 1200.0
        assert service.spare.process.wait_ready(120.0)
        assert service.kernels.wait(600)  # (Start is offered once they are ready)
        assert panel.run(panel.teach.on_start, event), _browser.errors
        wait_state(client, ("running",))
        assert service.session.source.prepared is True
        assert panel.run(panel.teach.on_stop, event)
        wait_state(client, ("done",))


def test_a_panel_is_listed_only_once_it_shows_the_saved_paths(app_client) -> None:
    """A browser's clicks reach its panel as soon as the panel is listed: listed before its
    path list was filled (a slow database), a Delete would act on an empty list."""
    client, console = app_client
    doc = {"format": "seamteach-path/1", "points": [
        {"p": [0.0, float(y), 0.0], "n": [0.0, 0.0, 1.0]} for y in range(5)]}
    assert client.post("/api/paths", json={"name": "kept", "document": doc}).status_code == 201
    listed_while_loading: list[bool] = []
    paths = console.actions.paths

    def slow_paths():  # what the panel's opening sees while the database answers
        listed_while_loading.append(7 in console.panels)
        return paths()

    console.actions.paths = slow_paths
    try:
        panel, _ = open_test_panel(console, client_id=7)
    finally:
        console.actions.paths = paths
    assert listed_while_loading == [False]
    assert console.panels[7] is panel
    assert panel.paths.saved.value != NONE and not panel.paths.delete.disabled


def test_the_cell_tab_shows_the_stage_link_and_trusts_the_plc_after_a_question(tmp_path):
    """The Cell tab: the stage's endpoint and state, a refused connect with its reason
    (the PLC's certificate not trusted), the thumbprint asked about before it is trusted,
    then connected; seamteach's own OPC UA server with its job state; the Teach tab
    offers the OPC UA stage and starts on it."""
    from tests.support.plc import sim_plc

    with sim_plc(tmp_path / "plc", security="sign_encrypt", user="cell",
                 password="pw") as plc:
        settings = make_settings(tmp_path / "app", viser_enabled=True, viser_port=free_port(),
                                 stage_endpoint=plc.endpoint, stage_user="cell",
                                 stage_password="pw", plc_server_port=free_port(),
                                 plc_server_security="none")
        with TestClient(create_app(settings)) as client:
            console = client.app.state.console
            panel, browser = open_test_panel(console)
            event = FakeEvent(client=browser)
            console.refresh()
            cell = panel.cell
            assert plc.endpoint in cell.stage_info.content
            assert "not connected" in cell.stage_info.content
            assert "job **Idle**" in cell.plc_info.content
            assert not panel.run(cell.on_connect, event)
            assert "not trusted" in browser.errors[-1]
            console.refresh()
            status = client.get("/api/stage").json()
            assert cell.stage_trust.visible and status["certificate"]
            assert panel.run(cell.on_trust, event)
            assert "Trust" in panel.pending  # asked, with the thumbprint, not yet trusted
            assert not client.get("/api/stage").json()["certificate_trusted"]
            assert panel.answer("Trust", event)
            console.refresh()
            assert client.get("/api/stage").json()["connected"]
            assert "ready" in cell.stage_info.content or "connected" in cell.stage_info.content
            assert "not connected" not in cell.stage_info.content
            assert not cell.stage_trust.visible
            teach = panel.teach
            assert teach.stage.visible
            teach.stage.value = "OPC UA"
            assert teach.start_request("simulated")["source"]["stage"] == "opcua"
