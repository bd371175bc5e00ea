"""The 3D scene: the world frame (fixed to the torch) with the stage axes, the torch and
the sensor's frustum at its calibrated pose; the workpiece frame moving with the stage,
holding the true surface and seam (simulated parts), the laser points, the accumulated
surface cloud, the taught path in chunks with its normals, and saved paths.

The scene is in metres (viser's unit); every array handed in is in millimetres, in the
frame its name says. The path and the cloud arrive in chunks (:mod:`core.teach.livepath`,
:mod:`core.geometry.cloud`): only the chunks that changed are sent to the browsers.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from typing import Any

import cv2
import numpy as np
import viser
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from core.formats.calibfile import Calibration
from core.formats.pathfile import ProcessedPath, RawPoints
from core.geometry.cloud import VoxelCloud
from core.geometry.stage import stage_xyz
from core.teach.livepath import LivePath, PathChunk, split_path
from core.teach.path import PathParams
from core.teach.truth import TruePart

M = 1e-3  # scene metres per millimetre
#: gap widths mapped onto the colour scale (mm)
WIDTH_RANGE_MM = (0.0, 0.15)
NO_WIDTH = (150, 150, 150)
#: saved paths: colours used nowhere else in the scene (not on the gap-width scale, not
#: the true seam's orange, the cloud's pale blue, the normals' yellow or the laser's red)
SAVED_COLOURS = (((230, 40, 160), "pink"), ((130, 75, 20), "brown"), ((20, 20, 20), "black"),
                 ((150, 150, 0), "olive"), ((120, 120, 120), "grey"))
TRUE_SEAM = (255, 150, 40)
NORMALS = (215, 190, 0)
PATH_PX = 5.0  # the taught path's line (screen pixels): the thickest thing in the scene
#: the true surface and seam are references drawn this far below their place (mm, along
#: the part's z), so that the taught path and the cloud on the real surface are never
#: under them (the true seam shows where the path is not, or not yet)
SURFACE_DROP_MM = 0.3
#: the scene's layers the operator can switch (key → title), all shown at first
LAYERS = {"path": "Taught path", "normals": "Normals", "cloud": "Surface cloud",
          "laser": "Laser points", "surface": "True surface", "seam": "True seam",
          "saved": "Saved paths", "targets": "Program targets", "robot": "Robot",
          "verdict": "Inspection verdict"}
#: the inspection's verdict per point: pass, fail, not measured (bridged or unsure)
VERDICT_COLOURS = {"pass": (40, 170, 70), "fail": (220, 40, 40),
                   "not measured": (150, 150, 150)}
#: the program check's trace of the TCP: where the robot can run it, where it is flagged
ARM_OK, ARM_FLAGGED, ARM_COLOUR = (40, 170, 70), (220, 40, 40), (110, 70, 210)


def width_colours(width_mm: NDArray[np.float64]) -> NDArray[np.uint8]:
    """N gap widths (mm) → N×3 RGB on the viridis scale over :data:`WIDTH_RANGE_MM`,
    grey where the width was not measured."""
    w = np.asarray(width_mm, float)
    lo, hi = WIDTH_RANGE_MM
    level = np.clip((np.nan_to_num(w, nan=lo) - lo) / (hi - lo), 0.0, 1.0)
    bgr = cv2.applyColorMap((level * 255).astype(np.uint8).reshape(-1, 1),
                            cv2.COLORMAP_VIRIDIS).reshape(-1, 3)
    rgb = bgr[:, ::-1].copy()
    rgb[~np.isfinite(w)] = NO_WIDTH
    return rgb


def vertex_colours(rgb: Any) -> NDArray[np.uint8]:
    """sRGB colours (…×3, 0–255) as the values to send for line segments' per-vertex
    colours: viser's browser treats those as linear and encodes them to sRGB on screen
    (measured: viridis (44, 114, 142) showed as (117, 184, 201)), so each channel is
    linearized first and the screen shows the colour asked for. Point clouds and material
    colours (meshes, the frustum) show as sent (measured: (190, 190, 200) points showed as
    sent): they take the colours as they are."""
    c = np.asarray(rgb, float) / 255.0
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    return np.round(lin * 255.0).astype(np.uint8)


def legend_html(saved: tuple[tuple[str, tuple[int, int, int]], ...]) -> str:
    """The scene's colour legend (HTML): the gap-width scale of the taught path, grey
    where not measured, the true seam, and each saved path shown (name, colour)."""
    stops = width_colours(np.linspace(*WIDTH_RANGE_MM, 6))
    gradient = ", ".join(f"rgb({r},{g},{b})" for r, g, b in stops)
    lo, hi = WIDTH_RANGE_MM

    def swatch(rgb: tuple[int, int, int], label: str) -> str:
        return (f"<span style='display:inline-block;width:18px;height:4px;vertical-align:"
                f"middle;background:rgb{tuple(int(c) for c in rgb)}'></span>&nbsp;{label}")

    items = [swatch(NO_WIDTH, "not measured"), swatch(TRUE_SEAM, "true seam")]
    items += [swatch(rgb, name) for name, rgb in saved]
    return ("<div style='font-size:12px;line-height:1.5;padding:2px 4px'>"
            "<b>Taught path: gap width</b><div style='display:flex;align-items:center;"
            f"gap:6px'><span>{lo:g}</span><span style='flex:1;height:10px;border-radius:2px;"
            f"background:linear-gradient(to right, {gradient})'></span><span>{hi:g} mm"
            "</span></div>" + " &nbsp; ".join(items) + "</div>")


def _wxyz(R: NDArray[np.float64]) -> NDArray[np.float64]:
    x, y, z, w = Rotation.from_matrix(R).as_quat()
    return np.array([w, x, y, z])


def _finite(points: NDArray) -> NDArray[np.float64]:
    p = np.asarray(points, float).reshape(-1, 3)
    return p[np.isfinite(p).all(axis=1)]


def _segments(vertices_mm: NDArray[np.float64]) -> NDArray[np.float32]:
    v = np.asarray(vertices_mm, float) * M
    return np.stack([v[:-1], v[1:]], axis=1).astype(np.float32)


class SceneView:
    """Owns the scene's handles; every method may be called from any one thread at a
    time (the console serializes them)."""

    def __init__(self, server: viser.ViserServer, chunk_mm: float = 20.0,
                 path_params: PathParams | None = None, normal_every_mm: float = 5.0,
                 normal_length_mm: float = 2.5) -> None:
        self.server = server
        self.chunk_mm = chunk_mm
        self.path_params = path_params or PathParams()
        self.normal_every_mm = normal_every_mm
        self.normal_length_mm = normal_length_mm
        s = server.scene
        s.set_up_direction("+z")
        # no environment map and no shadows: in a browser without a GPU (software WebGL)
        # they cost seconds per page load and every frame, and the scene needs neither
        s.configure_environment_map(None, environment_intensity=0.0)
        s.configure_default_lights(True, cast_shadow=False)
        # the world frame's axes as unlit lines (x red, y green, z blue), 5 mm
        self.world = s.add_frame("/world", show_axes=False)
        s.add_line_segments("/world/axes", np.array(
            [[[0, 0, 0], [5 * M, 0, 0]], [[0, 0, 0], [0, 5 * M, 0]],
             [[0, 0, 0], [0, 0, 5 * M]]], np.float32),
            colors=vertex_colours([[[220, 40, 40]] * 2, [[40, 180, 40]] * 2,
                                   [[40, 80, 230]] * 2]), thickness=3.0,
            thickness_units="screen")
        axis = 80.0
        self.stage_axes = s.add_line_segments(
            "/world/stage_axes",
            np.array([[[-axis, 0, 0], [axis, 0, 0]], [[0, -axis, 0], [0, axis, 0]]],
                     np.float32) * M,
            colors=vertex_colours([[[200, 60, 60]] * 2, [[60, 170, 60]] * 2]),
            thickness=1.5, thickness_units="screen")
        s.add_label("/world/stage_axes/x", "stage x", position=(axis * M, 0, 0))
        s.add_label("/world/stage_axes/y", "stage y", position=(0, axis * M, 0))
        # the torch: the world frame is fixed to it, its tool point at the origin
        s.add_line_segments("/world/torch", np.array([[[0, 0, 4 * M], [0, 0, 60 * M]]],
                                                     np.float32),
                            colors=vertex_colours((150, 150, 160)), thickness=4.0,
                            thickness_units="screen")
        s.add_line_segments("/world/torch/wire", np.array([[[0, 0, 0], [0, 0, 4 * M]]],
                                                          np.float32),
                            colors=vertex_colours((200, 120, 50)), thickness=0.0012)
        self.sensor: viser.CameraFrustumHandle | None = None
        self._calibration_key: bytes | None = None
        self.workpiece_frame = s.add_frame("/workpiece", show_axes=False)
        #: the true part shown (None: none known)
        self.part: TruePart | None = None
        self._surface: list = []
        self._surface_bounds: tuple[NDArray, NDArray] | None = None
        #: one group node per layer: switching it hides everything under it
        self.layers = dict.fromkeys(LAYERS, True)
        self.groups = {key: s.add_frame(f"/workpiece/{key}", show_axes=False)
                       for key in LAYERS}
        self.laser = s.add_point_cloud("/workpiece/laser/points", np.zeros((1, 3), np.float32),
                                       colors=(255, 40, 30), point_size=0.0004,
                                       precision="float32", visible=False)
        self.path_lines: dict[int, viser.LineSegmentsHandle] = {}
        self.path_normals: dict[int, viser.LineSegmentsHandle] = {}
        self.cloud_handles: dict[int, viser.PointCloudHandle] = {}
        self.saved: dict[int, viser.LineSegmentsHandle] = {}
        self.torch_frames: viser.BatchedAxesHandle | None = None
        self.verdict: viser.LineSegmentsHandle | None = None
        #: the program check's arm: its polylines along the motion (N×K×3, mm, workpiece
        #: frame), the handles, and the meshes (viser's URDF) with their joint angles
        self.arm: NDArray[np.float64] | None = None
        self.arm_lines: viser.LineSegmentsHandle | None = None
        self.arm_trace: viser.LineSegmentsHandle | None = None
        self.arm_mesh: Any = None
        self.arm_q_rad: NDArray[np.float64] | None = None
        self.arm_index = 0
        #: chunk key → how often its line was sent (created or updated)
        self.sent: Counter[int] = Counter()
        self.live = LivePath(self.path_params, chunk_mm)
        self.cloud = VoxelCloud(voxel_mm=0.5, chunk_mm=chunk_mm)
        self.final = False
        #: laser frames added to the surface cloud
        self.accumulated = 0
        self._cloud_pending: set[int] = set()

    # -- fixed parts ----------------------------------------------------------------
    def set_calibration(self, cal: Calibration) -> None:
        """The sensor's frustum at ``T_world_camera`` (mm)."""
        key = cal.T_world_camera.tobytes() + np.asarray(cal.camera.K).tobytes()
        if key == self._calibration_key:
            return
        self._calibration_key = key
        w, h = cal.image_size
        fy = float(cal.camera.K[1, 1])
        T = cal.T_world_camera
        fov = 2.0 * np.arctan(0.5 * h / fy)
        if self.sensor is None:
            self.sensor = self.server.scene.add_camera_frustum(
                "/world/sensor", fov=fov, aspect=w / h, scale=0.012, thickness=1.5,
                thickness_units="screen", color=(30, 110, 230), wxyz=_wxyz(T[:3, :3]),
                position=T[:3, 3] * M)
        else:
            self.sensor.fov, self.sensor.aspect = fov, w / h
            self.sensor.wxyz, self.sensor.position = _wxyz(T[:3, :3]), T[:3, 3] * M

    def set_workpiece(self, wp: TruePart | None) -> None:
        """The true surface (light points) and seam (faint line) of a part whose true
        shape is known (a simulated one); none for a real one."""
        if (None if wp is None else wp.key) == (None if self.part is None else self.part.key):
            return
        self.part = wp
        for handle in self._surface:
            handle.remove()
        self._surface = []
        if wp is None:
            self._surface_bounds = None
            return
        verts, seam = wp.surface, wp.seam
        self._surface_bounds = wp.bounds
        self._surface = [
            # its grid as unlit points, one draw call with the cloud's shader: a lit mesh
            # (shader compile) or a wire grid of fat lines (thousands of instances) cost a
            # loaded browser ~1 s per click in software WebGL
            self.server.scene.add_point_cloud("/workpiece/surface/points",
                                              (verts * M).astype(np.float32),
                                              colors=(200, 200, 208),
                                              point_size=0.0004, precision="float32",
                                              position=(0.0, 0.0, -SURFACE_DROP_MM * M)),
            self.server.scene.add_line_segments("/workpiece/seam/truth", _segments(seam),
                                                colors=vertex_colours(TRUE_SEAM), thickness=2.0,
                                                thickness_units="screen",
                                                position=(0.0, 0.0, -SURFACE_DROP_MM * M))]

    def move_stage(self, stage_mm: NDArray[np.float64]) -> None:
        """Place the workpiece frame at the stage position [sx, sy] (mm, world)."""
        self.workpiece_frame.position = stage_xyz(stage_mm) * M

    # -- the live session -------------------------------------------------------------
    def reset(self) -> None:
        """Forget the live path and clouds (a new session begins)."""
        for handles in (self.path_lines, self.path_normals, self.cloud_handles):
            for h in handles.values():
                h.remove()
            handles.clear()
        self.sent.clear()
        self.live = LivePath(self.path_params, self.chunk_mm)
        self.cloud = VoxelCloud(voxel_mm=0.5, chunk_mm=self.chunk_mm)
        self.laser.visible = False
        self.final = False
        self.accumulated = 0
        self._cloud_pending = set()

    def update_path(self, raw: Sequence[RawPoints]) -> list[PathChunk]:
        """Take the session's raw chunks so far; send the path chunks that changed."""
        if self.final:
            return []
        changed = self.live.update(raw)
        for chunk in changed:
            self._draw(chunk)
        return changed

    def show_final(self, path: ProcessedPath) -> None:
        """Replace the live chunks with the finished path (sent once)."""
        if self.final:
            return
        chunks = split_path(path, self.chunk_mm)
        keys = {c.key for c in chunks}
        for key in [k for k in self.path_lines if k not in keys]:
            self.path_lines.pop(key).remove()
            normals = self.path_normals.pop(key, None)
            if normals is not None:
                normals.remove()
        for chunk in chunks:
            self._draw(chunk)
        self.final = True

    def _draw(self, chunk: PathChunk) -> None:
        v = chunk.vertices
        if len(v) < 2:
            return
        seg = _segments(v)
        # each segment takes the gap width of the point it ends at
        colours = np.repeat(vertex_colours(width_colours(
            chunk.width[len(chunk.p) - len(seg):]))[:, None, :], 2, axis=1)
        step = max(1, round(self.normal_every_mm / max(self.path_params.spacing_mm, 1e-6)))
        p = chunk.p[::step]
        arrows = np.stack([p, p + chunk.n[::step] * self.normal_length_mm], axis=1) * M
        line = self.path_lines.get(chunk.key)
        with self.server.atomic():
            if line is None:
                self.path_lines[chunk.key] = self.server.scene.add_line_segments(
                    f"/workpiece/path/{chunk.key}", seg, colors=colours, thickness=PATH_PX,
                    thickness_units="screen")
                # unlit lines, not arrows: lit meshes cost seconds in software WebGL
                self.path_normals[chunk.key] = self.server.scene.add_line_segments(
                    f"/workpiece/normals/{chunk.key}", arrows.astype(np.float32),
                    colors=vertex_colours(NORMALS), thickness=1.5, thickness_units="screen")
            else:
                line.points, line.colors = seg, colours
                self.path_normals[chunk.key].points = arrows.astype(np.float32)
        self.sent[chunk.key] += 1

    def show_laser(self, points_work: NDArray[np.float64]) -> None:
        """The latest laser frame's points (N×3, workpiece frame, mm)."""
        pts = _finite(points_work)
        if not len(pts):
            return
        self.laser.points = (pts * M).astype(np.float32)
        self.laser.visible = True

    def accumulate(self, points_work: NDArray[np.float64], send: bool = True) -> None:
        """Add one laser frame's points (N×3, workpiece frame, mm) to the decimated
        surface cloud; the cloud chunks that grew are sent now (``send``) or at the next
        :meth:`flush_cloud`."""
        self.accumulated += 1
        self._cloud_pending.update(self.cloud.add(_finite(points_work)))
        if send:
            self.flush_cloud()

    def flush_cloud(self) -> None:
        """Send the cloud chunks that grew since the last send."""
        for key in sorted(self._cloud_pending):
            data = (self.cloud.chunk(key) * M).astype(np.float32)
            handle = self.cloud_handles.get(key)
            if handle is None:
                self.cloud_handles[key] = self.server.scene.add_point_cloud(
                    f"/workpiece/cloud/{key}", data, colors=(165, 200, 235),
                    point_size=0.0002, precision="float32")
            else:
                handle.points = data
        self._cloud_pending.clear()

    # -- saved paths -----------------------------------------------------------------
    def show_saved(self, path_id: int, path: ProcessedPath) -> None:
        """A saved path (workpiece frame) as a line beside the live one."""
        self.hide_saved(path_id)
        if len(path.p) < 2:
            return
        colour, _ = saved_colour(path_id)
        self.saved[path_id] = self.server.scene.add_line_segments(
            f"/workpiece/saved/{path_id}", _segments(path.p), colors=vertex_colours(colour),
            thickness=3.0, thickness_units="screen")

    def saved_legend(self, names: dict[int, str]
                     ) -> tuple[tuple[str, tuple[int, int, int]], ...]:
        """(label, colour) of each saved path in the scene, for the legend."""
        return tuple((f"#{pid} {names.get(pid, '')}".strip(), saved_colour(pid)[0])
                     for pid in sorted(self.saved))

    def hide_saved(self, path_id: int) -> None:
        handle = self.saved.pop(path_id, None)
        if handle is not None:
            handle.remove()

    # -- the inspection's verdict ------------------------------------------------------
    def show_verdict(self, p_work_mm: NDArray[np.float64], state: list[str]) -> None:
        """The inspected path (M×3, workpiece frame, mm) coloured by each point's verdict
        (M states of :data:`VERDICT_COLOURS`; a segment takes its first point's)."""
        self.hide_verdict()
        p = np.asarray(p_work_mm, float).reshape(-1, 3)
        if len(p) < 2:
            return
        rgb = np.array([VERDICT_COLOURS.get(k, VERDICT_COLOURS["not measured"])
                        for k in state[:-1]], np.uint8)
        self.verdict = self.server.scene.add_line_segments(
            "/workpiece/verdict/path", _segments(p),
            colors=vertex_colours(np.repeat(rgb[:, None], 2, axis=1)),
            thickness=PATH_PX + 2.0, thickness_units="screen")

    def hide_verdict(self) -> None:
        if self.verdict is not None:
            self.verdict.remove()
            self.verdict = None

    def in_world(self, p_work_mm: NDArray[np.float64]) -> NDArray[np.float64]:
        """Workpiece-frame points (…×3, mm) in the world frame (mm)."""
        return np.asarray(p_work_mm, float) + np.asarray(self.workpiece_frame.position,
                                                         float) / M

    # -- exported torch frames -----------------------------------------------------------
    def show_torch_frames(self, positions_mm: NDArray[np.float64],
                          quaternions_wxyz: NDArray[np.float64], axes_mm: float = 4.0) -> None:
        """The exported program's targets as small axes (M×3 positions, mm, and M×4
        scalar-first quaternions, tool into workpiece frame): red x = travel, blue z = the
        torch axis into the material."""
        self.hide_torch_frames()
        p = np.asarray(positions_mm, float).reshape(-1, 3)
        q = np.asarray(quaternions_wxyz, float).reshape(-1, 4)
        if not len(p):
            return
        self.torch_frames = self.server.scene.add_batched_axes(
            "/workpiece/targets/axes", q.astype(np.float32), (p * M).astype(np.float32),
            axes_length=axes_mm * M, axes_radius=axes_mm * M * 0.06)

    def hide_torch_frames(self) -> None:
        if self.torch_frames is not None:
            self.torch_frames.remove()
            self.torch_frames = None

    # -- the robot of the program check ------------------------------------------------
    def show_arm(self, arm_mm: NDArray[np.float64], flagged: NDArray[np.bool_], *,
                 mesh: Any = None, T_work_mesh: NDArray[np.float64] | None = None,
                 q_rad: NDArray[np.float64] | None = None) -> None:
        """The program check's robot: ``arm_mm`` N×K×3 (mm, workpiece frame: the base,
        joints, flange and TCP at each sample of the motion; NaN out of reach) drawn as
        thick lines at sample 0, the TCP's trace coloured by ``flagged`` (N); ``mesh``: a
        yourdfpy URDF drawn by viser at ``T_work_mesh`` (4×4, mm) with the joint angles
        ``q_rad`` (N×6)."""
        self.hide_arm()
        s = self.server.scene
        self.arm = np.asarray(arm_mm, float)
        tcp = self.arm[:, -1]
        ok = np.all(np.isfinite(tcp), axis=1)
        colours = np.where(np.asarray(flagged, bool)[:, None], ARM_FLAGGED, ARM_OK)
        pairs = np.flatnonzero(ok[:-1] & ok[1:])
        if len(pairs):
            self.arm_trace = s.add_line_segments(
                "/workpiece/robot/trace", (np.stack([tcp[pairs], tcp[pairs + 1]], 1) * M
                                           ).astype(np.float32),
                colors=vertex_colours(np.repeat(colours[pairs + 1][:, None], 2, 1)),
                thickness=4.0, thickness_units="screen")
        if mesh is not None and T_work_mesh is not None and q_rad is not None:
            from viser.extras import ViserUrdf

            T = np.asarray(T_work_mesh, float)
            frame = s.add_frame("/workpiece/robot/mesh", show_axes=False,
                                wxyz=_wxyz(T[:3, :3]), position=T[:3, 3] * M)
            self.arm_mesh = (frame, ViserUrdf(self.server, mesh,
                                              root_node_name="/workpiece/robot/mesh"))
            self.arm_q_rad = np.asarray(q_rad, float)
        self.pose_arm(0)

    def pose_arm(self, index: int) -> None:
        """The arm at sample ``index`` of the motion (nothing drawn out of reach)."""
        if self.arm is None:
            return
        i = int(np.clip(index, 0, len(self.arm) - 1))
        self.arm_index = i
        pts = self.arm[i]
        if not np.all(np.isfinite(pts)):
            if self.arm_lines is not None:
                self.arm_lines.visible = False
            return
        seg = (np.stack([pts[:-1], pts[1:]], 1) * M).astype(np.float32)
        if self.arm_lines is None:
            self.arm_lines = self.server.scene.add_line_segments(
                "/workpiece/robot/arm", seg,
                colors=vertex_colours(np.tile(ARM_COLOUR, (len(seg), 2, 1))),
                thickness=8.0, thickness_units="screen")
        else:
            self.arm_lines.points = seg
            self.arm_lines.visible = True
        if self.arm_mesh is not None and self.arm_q_rad is not None and \
                np.all(np.isfinite(self.arm_q_rad[i])):
            self.arm_mesh[1].update_cfg(self.arm_q_rad[i])

    def hide_arm(self) -> None:
        for h in (self.arm_lines, self.arm_trace):
            if h is not None:
                h.remove()
        if self.arm_mesh is not None:
            self.arm_mesh[1].remove()
            self.arm_mesh[0].remove()
        self.arm = self.arm_lines = self.arm_trace = self.arm_mesh = self.arm_q_rad = None

    # -- layers and views ----------------------------------------------------------------
    def set_layer(self, layer: str, visible: bool) -> None:
        """Show or hide one layer (:data:`LAYERS`) for every browser."""
        if layer not in self.groups:
            raise ValueError(f"layer: one of {', '.join(LAYERS)}")
        self.layers[layer] = visible
        self.groups[layer].visible = visible

    def work_bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """The work in view as a box in the world frame (mm): the simulated part's true
        surface, else the taught path and the surface cloud; None before anything."""
        if self._surface_bounds is not None:
            lo, hi = self._surface_bounds
        else:
            pts = [c.p for c in self.live.ordered() if len(c.p)]
            pts += [self.cloud.chunk(k) for k in self.cloud_handles]
            pts = [p for p in pts if len(p)]
            if not pts:
                return None
            allp = np.concatenate(pts)
            lo, hi = allp.min(axis=0), allp.max(axis=0)
        offset = np.asarray(self.workpiece_frame.position, float) / M
        return lo + offset, hi + offset


def saved_colour(path_id: int) -> tuple[tuple[int, int, int], str]:
    return SAVED_COLOURS[path_id % len(SAVED_COLOURS)]


def camera_view(preset: str, bounds: tuple[NDArray, NDArray] | None, fov_rad: float
                ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A camera (position, look-at) in scene metres for a view preset: ``fit`` (the whole
    work from the front and above), ``top``, ``side`` (across the stage's y travel) or
    ``torch`` (close on the tool point); ``bounds`` the work's box (world, mm)."""
    if preset == "torch" or bounds is None:
        return np.array([0.05, -0.065, 0.05]), np.zeros(3)
    lo, hi = (np.asarray(b, float) for b in bounds)
    centre = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 5.0)
    distance = 1.15 * radius / np.tan(0.5 * max(fov_rad, 0.2))
    directions = {"fit": (0.55, -0.6, 0.58), "top": (0.0, -0.02, 1.0),
                  "side": (1.0, 0.0, 0.12)}
    if preset not in directions:
        raise ValueError("view: one of fit, top, side, torch")
    d = np.asarray(directions[preset], float)
    d /= np.linalg.norm(d)
    return (centre + distance * d) * M, centre * M
