"""The console's *Robot* tab inside the real app (no browser): the cell's robot chosen in
*Cell*, the program checked, the arm drawn in the scene where UR's published kinematics
put it (tests/core/test_robots.py's, not the server's) and moved by the scrubber and by
Play; the flagged stretches coloured; the makers' meshes placed where the check's arm is."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from frontend.scene import ARM_FLAGGED, ARM_OK, vertex_colours
from tests.core.test_robots import arc_seam, fk_ur, line_seam
from tests.frontend.conftest import FakeEvent, open_test_panel
from tests.frontend.test_console import app_client  # noqa: F401  (the fixture)
from tests.needs import missing
from tests.support.wait import wait_until


def _setup(client, console, doc, position_mm, model="ur5e"):
    (panel, browser) = open_test_panel(console)
    pid = client.post("/api/paths", json={"name": "robot", "document": doc}).json()["id"]
    console.paths_every = 1
    console.refresh()
    event = FakeEvent(client=browser)
    panel.cell.tcp_xyz.value = (0.0, 0.0, 150.0)
    panel.cell.wobj_xyz.value = tuple(position_mm)
    panel.cell.robot.value = model
    assert panel.run(panel.cell.on_apply, event), browser.errors
    assert client.get("/api/cell").json()["setup"]["robot"]["model"] == model
    return panel, event, pid


def test_the_arm_is_drawn_where_the_robot_is_and_follows_the_scrubber(app_client):  # noqa: F811
    client, console = app_client
    panel, event, _ = _setup(client, console, line_seam(), (-150.0, -450.0, 0.0))
    panel.export.format.value = next(k for k, v in panel.export.format_keys.items()
                                     if v == "urscript")
    panel.robot.meshes.value = False
    assert panel.run(panel.robot.on_check, event), event.client.errors
    assert "the robot can run it" in panel.robot.verdict.content
    assert panel.run(panel.export.on_preview, event)  # the preview says it too
    assert "checked on **Universal Robots UR5e**: the robot can run it" in \
        panel.export.preview_text.content
    scene = console.scene
    assert scene.arm_lines is not None and scene.arm_trace is not None
    c = panel.robot.checked.check
    T_base_work = np.eye(4)
    T_base_work[:3, 3] = (-150.0, -450.0, 0.0)

    def drawn_flange() -> np.ndarray:  # the arm's flange as sent to the scene (mm, work)
        return scene.arm_lines.points[-2, 1] / 1e-3

    for i in (0, len(c.samples) // 2, len(c.samples) - 1):
        panel.robot.scrub.value = i
        panel.robot.on_scrub(event)
        flange = fk_ur("ur5e", c.q_deg[i])
        expected = np.linalg.inv(T_base_work) @ flange[:, 3]
        np.testing.assert_allclose(drawn_flange(), expected[:3], atol=0.01)
        assert f"**{i + 1} / {len(c.samples)}**" in panel.robot.at.content
    # the TCP's trace: all green on a seam the robot can run
    colours = scene.arm_trace.colors.reshape(-1, 3)
    assert (colours == vertex_colours(ARM_OK)).all()
    # Play moves the arm along the motion by itself, Pause stops it
    panel.robot.scrub.value = 0
    panel.robot.on_scrub(event)
    assert panel.run(panel.robot.on_play, event)
    assert wait_until(lambda: scene.arm_index > 0, 60)  # it moves by itself
    assert panel.run(panel.robot.on_play, event)  # pause: the player ends, nothing moves it
    assert panel.robot.player is not None
    panel.robot.player.join(10)
    assert not panel.robot.player.is_alive()
    stopped = scene.arm_index
    assert 0 < stopped and panel.robot.play.label == "Play"


def test_flagged_stretches_are_coloured_and_the_suggestion_is_shown(app_client):  # noqa: F811
    client, console = app_client
    panel, event, _ = _setup(client, console, arc_seam(), (450.0, -200.0, 0.0))
    panel.export.format.value = next(k for k, v in panel.export.format_keys.items()
                                     if v == "urscript")
    panel.export.travel.value = 0.0
    panel.robot.meshes.value = False
    assert panel.run(panel.robot.on_check, event), event.client.errors
    text = panel.robot.verdict.content
    assert "flagged" in text and "singular" in text and "suggestion: turn" in text
    colours = console.scene.arm_trace.colors.reshape(-1, 2, 3)[:, 1]
    flagged = panel.robot.checked.check.sample_flags != 0
    red = (colours == vertex_colours(ARM_FLAGGED)).all(axis=1)
    assert 0 < red.sum() <= flagged.sum()


def test_the_ur5e_meshes_sit_on_the_checked_arm(app_client):  # noqa: F811
    if importlib.util.find_spec("yourdfpy") is None or \
            importlib.util.find_spec("airo_models") is None:
        missing("yourdfpy and airo-models: the UR5e meshes (the robots extra)")
    import yourdfpy

    client, console = app_client
    panel, event, _ = _setup(client, console, line_seam(), (-150.0, -450.0, 0.0))
    panel.export.format.value = next(k for k, v in panel.export.format_keys.items()
                                     if v == "urscript")
    assert panel.run(panel.robot.on_check, event), event.client.errors
    scene = console.scene
    assert scene.arm_mesh is not None
    model = panel.robot.checked.model
    urdf = yourdfpy.URDF.load(str(model.mesh_urdf), load_meshes=False)
    c = panel.robot.checked.check
    for i in (0, len(c.samples) - 1):
        urdf.update_cfg(np.radians(c.q_deg[i]))
        T = np.array(urdf.get_transform(frame_to="tool0"))
        T[:3, 3] *= 1000.0
        # the mesh's tool0, placed where the scene puts the mesh root, is UR's flange
        np.testing.assert_allclose(model.T_base_mesh @ T, fk_ur("ur5e", c.q_deg[i]),
                                   atol=1e-3)
    panel.robot.scrub.value = len(c.samples) - 1
    panel.robot.on_scrub(event)
    assert np.allclose(scene.arm_q_rad[scene.arm_index], np.radians(c.q_deg[-1]))


@pytest.mark.parametrize("key", ["kr16_2"])
def test_the_kuka_meshes_resolve_and_sit_on_the_checked_arm(key):
    if importlib.util.find_spec("roboticstoolbox") is None or \
            importlib.util.find_spec("yourdfpy") is None:
        missing("roboticstoolbox, rtb-data and yourdfpy: the KUKA meshes (the robots extra)")
    import yourdfpy

    from core.robots import load_model

    model = load_model(key)
    urdf = yourdfpy.URDF.load(str(model.mesh_urdf), filename_handler=model.mesh_file,
                              load_meshes=True)
    assert len(urdf.scene.geometry) >= 6  # every link's visual mesh found and read
    q = np.radians([10, -80, 90, 20, 30, 40])
    urdf.update_cfg(q)
    T = np.array(urdf.get_transform(frame_to="tool0"))
    T[:3, 3] *= 1000.0
    np.testing.assert_allclose(model.T_base_mesh @ T,
                               model.arm.fk(q) @ np.linalg.inv(model.arm.T_end_flange),
                               atol=1e-3)
