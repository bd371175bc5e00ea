"""The scene on a real viser server: handles created once, updated in place, the path
sent in chunks (only the newest change), against the simulator's ground truth."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from core.sim.rig import default_rig
from core.sim.workpieces import make_workpiece
from core.teach.compare import compare_paths
from core.teach.livepath import split_path
from frontend.scene import NO_WIDTH, SceneView, vertex_colours, width_colours
from tests.conftest import closed_loop_run


def _mm(handle) -> np.ndarray:
    """A line handle's vertices back in millimetres (K×3)."""
    seg = np.asarray(handle.points, float) * 1e3
    return np.vstack([seg[:, 0], seg[-1:, 1]])


def test_sensor_frustum_at_the_calibrated_pose(server) -> None:
    scene = SceneView(server)
    cal = default_rig().calibration()
    scene.set_calibration(cal)
    T = cal.T_world_camera
    np.testing.assert_allclose(scene.sensor.position, T[:3, 3] * 1e-3, atol=1e-9)
    w, x, y, z = scene.sensor.wxyz
    R = Rotation.from_quat([x, y, z, w]).as_matrix()
    np.testing.assert_allclose(R, T[:3, :3], atol=1e-9)
    fy = cal.camera.K[1, 1]
    assert np.isclose(scene.sensor.fov, 2 * np.arctan(0.5 * cal.image_size[1] / fy))
    handle = scene.sensor
    scene.set_calibration(cal)
    assert scene.sensor is handle  # the same calibration: nothing re-created


def test_workpiece_surface_and_truth_follow_the_part(server) -> None:
    scene = SceneView(server)
    wp = make_workpiece("s_curve")
    scene.set_workpiece(wp.true_part)
    mesh, truth = scene._surface
    seam, _ = wp.seam_truth(0.5)
    np.testing.assert_allclose(_mm(truth), seam, atol=1e-3)
    scene.set_workpiece(wp.true_part)
    assert scene._surface[0] is mesh  # unchanged part: not re-sent
    scene.set_workpiece(make_workpiece("flat").true_part)
    assert scene._surface[0] is not mesh and mesh._impl.removed
    scene.set_workpiece(None)
    assert scene._surface == []
    scene.move_stage(np.array([1.5, -40.0]))
    np.testing.assert_allclose(scene.workpiece_frame.position, [1.5e-3, -40e-3, 0.0])


def test_path_grows_in_chunks_updated_in_place(server) -> None:
    wp, state, _ = closed_loop_run("s_curve")
    scene = SceneView(server, chunk_mm=10.0)
    handles: dict[int, object] = {}
    updates = 0
    for i in range(1, len(state.raw) + 1, 3):
        changed = scene.update_path(state.raw[:i])
        updates += 1
        newest = max(scene.path_lines) if scene.path_lines else 0
        for c in changed:  # only the chunks at the growing end change
            assert c.key >= newest - 2
        for key, h in scene.path_lines.items():
            assert handles.setdefault(key, h) is h  # never re-created
    scene.update_path(state.raw)
    keys = sorted(scene.path_lines)
    assert len(keys) >= 8
    # a chunk is sent a few times while the camera passes over it, not on every update
    assert max(scene.sent.values()) <= 12 and sum(scene.sent.values()) < updates * 4
    # what the browser has is the live path, and it lies on the true seam
    for key in keys:
        np.testing.assert_allclose(_mm(scene.path_lines[key]),
                                   scene.live.chunks[key].vertices, atol=1e-4)
    for key in keys[1:3]:  # each segment coloured by the gap width where it ends
        chunk = scene.live.chunks[key]
        np.testing.assert_array_equal(scene.path_lines[key].colors[:, 1],
                                      vertex_colours(width_colours(chunk.width)))
    drawn = np.vstack([_mm(scene.path_lines[k]) for k in keys])
    truth, _ = wp.seam_truth(0.05)
    assert compare_paths(truth, drawn).max_mm < 0.03
    # normals: one arrow every 5 mm, pointing along the path's normals
    arrows = np.asarray(scene.path_normals[keys[2]].points, float) * 1e3
    chunk = scene.live.chunks[keys[2]]
    np.testing.assert_allclose(arrows[:, 0], chunk.p[::5], atol=1e-4)
    np.testing.assert_allclose((arrows[:, 1] - arrows[:, 0]) / 2.5, chunk.n[::5], atol=1e-3)


def test_final_path_replaces_the_live_chunks(server) -> None:
    _, state, _ = closed_loop_run("flat")
    scene = SceneView(server, chunk_mm=10.0)
    scene.update_path(state.raw)
    before = dict(scene.path_lines)
    scene.show_final(state.path)
    chunks = split_path(state.path, 10.0)
    assert sorted(scene.path_lines) == [c.key for c in chunks]
    for c in chunks:
        np.testing.assert_allclose(_mm(scene.path_lines[c.key]), c.vertices, atol=1e-4)
        if c.key in before:
            assert scene.path_lines[c.key] is before[c.key]  # updated in place
    assert scene.update_path(state.raw) == []  # finished: no more live updates
    scene.reset()
    assert not scene.path_lines and not scene.sent and not scene.final


def test_laser_points_and_accumulated_cloud(server) -> None:
    _, state, _ = closed_loop_run("flat")
    scene = SceneView(server)
    # the session keeps its last laser frames for viewers that read less often
    indices = [i for i, _ in state.laser_recent]
    assert len(indices) == 8 and indices == sorted(set(indices))
    assert state.laser_recent[-1][1] is state.laser_work
    scene.show_laser(state.laser_work)
    scene.accumulate(state.laser_work)
    np.testing.assert_allclose(np.asarray(scene.laser.points, float) * 1e3,
                               state.laser_work, atol=1e-3)
    assert scene.laser.visible and scene.cloud_handles
    total = len(scene.cloud)
    assert 0 < total <= len(state.laser_work)
    handles = dict(scene.cloud_handles)
    scene.accumulate(state.laser_work + [0.0, 0.25, 0.0])  # a quarter voxel on
    assert len(scene.cloud) >= total
    for key, h in scene.cloud_handles.items():
        if key in handles:
            assert h is handles[key]
    scene.accumulate(np.full((3, 3), np.nan))  # no valid point: nothing changes
    scene.show_laser(np.full((3, 3), np.nan))
    assert scene.laser.visible and len(scene.cloud) >= total


def test_saved_paths_shown_and_hidden(server) -> None:
    _, state, _ = closed_loop_run("flat")
    scene = SceneView(server)
    scene.show_saved(7, state.path)
    np.testing.assert_allclose(_mm(scene.saved[7]), state.path.p, atol=1e-4)
    first = scene.saved[7]
    scene.show_saved(7, state.path)
    assert first._impl.removed and scene.saved[7] is not first
    scene.hide_saved(7)
    assert 7 not in scene.saved
    scene.hide_saved(7)  # hiding twice is harmless


def test_vertex_colours_show_on_screen_as_asked() -> None:
    """The browser encodes vertex colours linear → sRGB (IEC 61966-2-1, written out here):
    what is sent must come back as the colour asked for (8-bit rounding of the linear
    value costs a few levels in the dark)."""
    asked = np.arange(30, 256, dtype=float)
    sent = vertex_colours(np.stack([asked] * 3, axis=1)).astype(float) / 255.0
    shown = np.where(sent <= 0.0031308, 12.92 * sent, 1.055 * sent ** (1 / 2.4) - 0.055)
    assert np.abs(shown * 255.0 - asked[:, None]).max() <= 4.5
    assert vertex_colours((255, 0, 128)).tolist() == [255, 0, 55]


def test_width_colours() -> None:
    rgb = width_colours(np.array([0.0, 0.075, 0.15, 0.5, np.nan]))
    assert rgb.dtype == np.uint8 and rgb.shape == (5, 3)
    assert tuple(rgb[4]) == NO_WIDTH
    assert tuple(rgb[2]) == tuple(rgb[3])  # clipped at the top of the range
    assert len({tuple(c) for c in rgb[:3]}) == 3


def test_a_two_metre_path_sends_only_its_newest_chunks(server) -> None:
    """The cost of an update does not grow with the path: a 2 m path (the flat run's raw
    chunks repeated end to end) sends as few points per update at the end as at the
    start."""
    from dataclasses import replace

    _, state, _ = closed_loop_run("flat")
    span = float(max(r.p[:, 1].max() for r in state.raw if len(r))
                 - min(r.p[:, 1].min() for r in state.raw if len(r)))
    raw = []
    copies = int(np.ceil(2000.0 / span))
    for k in range(copies):
        for r in state.raw:
            raw.append(replace(r, p=r.p + [0.0, k * span, 0.0]))
    scene = SceneView(server, chunk_mm=20.0)
    sent_points = []
    for i in range(1, len(raw) + 1):
        changed = scene.update_path(raw[:i])
        sent_points.append(sum(len(c.vertices) for c in changed))
    assert scene.live.length_mm > 1900
    assert len(scene.path_lines) >= 95
    n = len(sent_points)
    early, late = max(sent_points[: n // 10]), max(sent_points[-n // 10:])
    assert late <= early + 5 and late < 100  # a few chunks' worth, never the whole path
    assert scene.live.points > 20 * late
