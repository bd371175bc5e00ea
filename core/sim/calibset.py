"""Synthetic calibration image sets from the digital twin, with their ground truth.

Views of a chessboard for the intrinsics, board + laser image pairs for the light
planes, and board views at known stage displacements (plus a tool-point step) for the
hand-eye calibration of the paper's rig. :func:`write_calibration_set` lays them out as
the ``seamteach calibrate`` commands read them.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from core.formats.atomic import atomic_directory
from core.formats.calibfile import save_calibration
from core.geometry import transforms
from core.sim.board import BoardRenderer, BoardSpec
from core.sim.rig import SimRig, default_rig

LASER_SET_FORMAT = "seamteach-laser-set/1"
HANDEYE_SET_FORMAT = "seamteach-handeye-set/1"


def _board_centre(board: BoardSpec) -> NDArray[np.float64]:
    return np.array([(board.cols - 1) * board.square_mm / 2,
                     (board.rows - 1) * board.square_mm / 2, 0.0])


def _outline(board: BoardSpec) -> NDArray[np.float64]:
    """The board's outer corners (pattern + margin), board frame."""
    a = board.square_mm
    x0, x1, y0, y1 = -2 * a, (board.cols + 1) * a, -2 * a, (board.rows + 1) * a
    return np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]], float)


def _visible(rig: SimRig, board: BoardSpec, T: NDArray, margin_px: float = 15.0) -> bool:
    cam = rig.camera
    p = transforms.apply(T, _outline(board))
    if np.any(p[:, 2] <= 0):
        return False
    uv = cam.project(p)
    return bool(np.all((uv[:, 0] > margin_px) & (uv[:, 0] < cam.width - 1 - margin_px)
                       & (uv[:, 1] > margin_px) & (uv[:, 1] < cam.height - 1 - margin_px)))


def free_poses(rig: SimRig, board: BoardSpec, n: int, rng: np.random.Generator,
               max_tilt_deg: float = 35.0, depth: tuple[float, float] = (26.0, 34.0)
               ) -> list[NDArray[np.float64]]:
    """``n`` random board poses T_camera_board fully in view: tilted up to
    ``max_tilt_deg`` about a random axis, centred anywhere the board still fits."""
    out: list[NDArray[np.float64]] = []
    cam = rig.camera
    for _ in range(200 * n):
        if len(out) == n:
            break
        axis = rng.normal(size=3)
        axis[2] = 0.0
        axis /= np.linalg.norm(axis)
        tilt = np.radians(rng.uniform(0.0, max_tilt_deg))
        R = (Rotation.from_rotvec(axis * tilt) * Rotation.from_euler(
            "z", rng.uniform(-20, 20), degrees=True)).as_matrix()
        z = rng.uniform(*depth)
        uv = np.array([rng.uniform(0.15, 0.85) * cam.width, rng.uniform(0.15, 0.85) * cam.height])
        ray = cam.rays(uv, normalize=False)
        T = transforms.make_transform(R, ray * z - R @ _board_centre(board))
        if _visible(rig, board, T):
            out.append(T)
    if len(out) < n:
        raise RuntimeError(f"found only {len(out)} of {n} board poses in view")
    return out


#: the guided capture's board tilts (axis in the board plane, degrees), in turn
_GUIDED_TILTS = ((0.0, 0.0), (1.0, 28.0), (0.0, 28.0), (-1.0, 28.0), (2.0, 28.0))


def guided_poses(rig: SimRig, board: BoardSpec, count: int = 15
                 ) -> list[NDArray[np.float64]]:
    """Board poses T_camera_board as an operator guided through the image would hold
    them: the centre, then the nine regions of a 3×3 grid (corners and edges first), the
    tilt turning between views (about x, y and the diagonals, 28° each way), depths
    27–33 mm;
    each pose pulled toward the image centre until the board is fully in view."""
    # (the corners aimed far out: a tilted board is pulled in until it fits)
    spots = [(0.5, 0.5), (0.12, 0.12), (0.88, 0.12), (0.12, 0.88), (0.88, 0.88), (0.5, 0.2),
             (0.2, 0.5), (0.8, 0.5), (0.5, 0.8)]
    out: list[NDArray[np.float64]] = []
    for k in range(count):
        fu, fv = spots[k % len(spots)]
        # after the level first view the tilt axis steps through 0°, 45°, 90°, 135° in
        # the board plane, each tilted both ways in turn: a corner detector's bias under
        # perspective cancels between the two (one-sided tilts shift the principal point)
        j = (k - 1) % 8
        axis = np.array([np.cos(np.radians(45.0 * (j // 2))),
                         np.sin(np.radians(45.0 * (j // 2))), 0.0])
        R = np.eye(3) if k == 0 else Rotation.from_rotvec(
            axis * np.radians(28.0) * (1 if j % 2 == 0 else -1)).as_matrix()
        z = 27.0 + 6.0 * ((k * 7) % 10) / 9.0
        T = _placed(rig, board, R, z, [(fu + (0.5 - fu) * pull, fv + (0.5 - fv) * pull)
                                       for pull in np.linspace(0.0, 1.0, 11)])
        if T is not None:
            out.append(T)
    return out


def _placed(rig: SimRig, board: BoardSpec, R: NDArray, z: float,
            aims: list[tuple[float, float]]) -> NDArray[np.float64] | None:
    """T_camera_board of the board turned by ``R`` with its centre at depth ``z`` (mm)
    on the ray of the first of ``aims`` (fractions of the image's width and height)
    where it is fully in view; None when it is at none."""
    cam = rig.camera
    for fu, fv in aims:
        uv = np.array([fu * cam.width, fv * cam.height])
        T = transforms.make_transform(R, cam.rays(uv, normalize=False) * z
                                      - R @ _board_centre(board))
        if _visible(rig, board, T):
            return T
    return None


def guided_laser_poses(rig: SimRig, board: BoardSpec, count: int = 8
                       ) -> list[NDArray[np.float64]]:
    """Board poses for the laser planes: the board under the cross of the laser lines
    (near the image centre), its tilt turning between views (about x, y and the
    diagonals, 22°) and its depth stepping through 27–33 mm, so that each plane's points
    span depth and tilt."""
    out: list[NDArray[np.float64]] = []
    for k in range(count):
        which, tilt = _GUIDED_TILTS[k % len(_GUIDED_TILTS)]
        axis = np.array([np.cos(np.radians(45.0 * which)), np.sin(np.radians(45.0 * which)),
                         0.0])
        R = Rotation.from_rotvec(axis * np.radians(22.0 / 28.0 * tilt
                                                   * (1 if k % 2 == 0 else -1))).as_matrix()
        z = 27.0 + 6.0 * ((k * 3) % 7) / 6.0
        T = _placed(rig, board, R, z, [(0.5 + 0.06 * np.cos(k) * (1 - pull),
                                        0.5 + 0.06 * np.sin(k) * (1 - pull))
                                       for pull in np.linspace(0.0, 1.0, 6)])
        if T is not None:
            out.append(T)
    return out


def render_laser_pose(rig: SimRig, board: BoardSpec, T_camera_board: NDArray,
                      rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The two images of a laser-plane pose: the board lit (its corners), the laser on
    (the stripes on the board)."""
    renderer = BoardRenderer(rig.camera, board)
    return (renderer.render(T_camera_board, rng),
            renderer.render(T_camera_board, rng, lit=False, laser_planes=rig.laser_planes,
                            laser_sigma_mm=rig.laser_sigma))


#: the stage positions of the hand-eye views (mm): a 3×3 grid
STAGE_GRID = tuple((x, y) for x in (-2.5, 0.0, 2.5) for y in (-2.5, 0.0, 2.5))


def stage_view(rig: SimRig, board: BoardSpec, stage: NDArray | tuple[float, float]
               ) -> NDArray[np.float64]:
    """T_camera_board of the board lying on the workpiece (:func:`stage_board_pose`)
    with the stage at ``stage`` (sx, sy mm)."""
    T_camera_world = transforms.invert(rig.T_world_camera)
    return T_camera_world @ transforms.translation([stage[0], stage[1], 0.0]) @ \
        stage_board_pose(rig, board)


def tool_point(rig: SimRig, board: BoardSpec
               ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The tool-point step of the hand-eye on the twin: the board corner nearest its
    centre (board frame, mm), the stage position at which the torch tip (the world
    origin) touches it, and the stage position it is then seen at."""
    corner = np.array([(board.cols // 2) * board.square_mm,
                       (board.rows // 2) * board.square_mm, 0.0])
    p_work = transforms.apply(stage_board_pose(rig, board), corner)
    return corner[:2], -p_work[:2], np.array([0.4, -0.3])


@dataclass(frozen=True)
class RobotTwin:
    """A sensor carried by a robot, for the eye-in-hand calibration: where the camera
    sits on the flange (``T_flange_camera``, the truth) and where the board lies in the
    robot's base (``T_base_board``), both 4×4 mm."""

    T_flange_camera: NDArray[np.float64]
    T_base_board: NDArray[np.float64]

    def flange_for(self, T_camera_board: NDArray) -> NDArray[np.float64]:
        """T_base_flange that shows the board at ``T_camera_board``."""
        return self.T_base_board @ transforms.invert(T_camera_board) @ \
            transforms.invert(self.T_flange_camera)


def robot_twin() -> RobotTwin:
    return RobotTwin(
        transforms.make_transform(Rotation.from_euler("xyz", [12.0, -7.0, 95.0],
                                                      degrees=True).as_matrix(),
                                  [35.0, -12.0, 60.0]),
        transforms.make_transform(Rotation.from_euler("xyz", [180.0, 0.0, 20.0],
                                                      degrees=True).as_matrix(),
                                  [600.0, 100.0, 0.0]))


@dataclass(frozen=True)
class TwinViews:
    """A chessboard on the twin as the guided capture presents it, step by step (the
    console's simulated source, the tests' uploads): view ``k`` of each step, rendered
    with ``rng``'s image noise. The poses are computed once per object.

    Parameters: ``rig`` the twin; ``board`` the chessboard; ``views`` how many guided
    intrinsics poses (the capture's view limit); ``laser_views`` how many laser poses."""

    rig: SimRig
    board: BoardSpec
    views: int = 15
    laser_views: int = 12

    @cached_property
    def renderer(self) -> BoardRenderer:
        return BoardRenderer(self.rig.camera, self.board)

    @cached_property
    def poses(self) -> list[NDArray[np.float64]]:
        """The intrinsics' guided poses T_camera_board (4×4 mm), :func:`guided_poses`."""
        return guided_poses(self.rig, self.board, self.views)

    @cached_property
    def laser_poses(self) -> list[NDArray[np.float64]]:
        """The laser step's poses T_camera_board (4×4 mm), :func:`guided_laser_poses`."""
        return guided_laser_poses(self.rig, self.board, self.laser_views)

    def board_view(self, k: int, rng: np.random.Generator
                   ) -> tuple[np.ndarray, NDArray[np.float64]]:
        """The intrinsics' view ``k`` (cycling through :attr:`poses`): the H×W grey
        image and its T_camera_board (4×4 mm)."""
        T = self.poses[k % len(self.poses)]
        return self.renderer.render(T, rng), T

    def laser_view(self, k: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """The laser step's view ``k``: the board lit and the laser on (two H×W grey
        images at one pose, :func:`render_laser_pose`)."""
        return render_laser_pose(self.rig, self.board,
                                 self.laser_poses[k % len(self.laser_poses)], rng)

    def stage_view(self, where: NDArray | tuple[float, float], rng: np.random.Generator
                   ) -> np.ndarray:
        """The board on the workpiece seen with the stage at ``where`` (sx, sy mm)."""
        return self.renderer.render(stage_view(self.rig, self.board, where), rng)

    def tool_point_view(self, rng: np.random.Generator
                        ) -> tuple[np.ndarray, NDArray[np.float64], NDArray[np.float64],
                                   NDArray[np.float64]]:
        """The hand-eye's tool-point step: the image at the viewing stage position,
        the touched corner (board frame, mm), the stage position of the touch and of the
        view (sx, sy mm), :func:`tool_point`."""
        point, touch, where = tool_point(self.rig, self.board)
        return self.stage_view(where, rng), point, touch, where


def stage_board_pose(rig: SimRig, board: BoardSpec) -> NDArray[np.float64]:
    """T_work_board of a board lying on the workpiece (z_work = 0, face up), centred
    where the optical axis meets it at stage position 0."""
    T_wc = rig.T_world_camera
    axis = T_wc[:3, 2]
    hit = T_wc[:3, 3] + axis * (-T_wc[2, 3] / axis[2])
    # board x along the travel (image u), z into the board = down
    R = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    return transforms.make_transform(R, hit - R @ _board_centre(board))


def write_calibration_set(out: str | Path, rig: SimRig | None = None,
                          board: BoardSpec | None = None, seed: int = 0,
                          n_intrinsics: int = 14, n_laser: int = 6,
                          progress=None) -> Path:
    """Render a complete calibration image set into the new folder ``out``:

    ``intrinsics/view_NN.png``; ``laser/laser.json`` + ``pose_NN_board.png`` /
    ``pose_NN_laser.png``; ``handeye/handeye.json`` + ``stage_NN.png``; and
    ``truth.json`` / ``calibration_truth.json``, the simulator's exact values.
    ``progress(text)`` is called after each image.
    """
    rig = rig or default_rig()
    board = board or BoardSpec()
    rng = np.random.default_rng(seed)
    renderer = BoardRenderer(rig.camera, board)
    board_doc = {"cols": board.cols, "rows": board.rows, "square_mm": board.square_mm}

    def save(path: Path, image: np.ndarray) -> None:
        if not cv2.imwrite(str(path), image):
            raise OSError(f"cannot write {path}")
        if progress:
            progress(path.name)

    with atomic_directory(Path(out)) as tmp:
        (tmp / "intrinsics").mkdir()
        for k, T in enumerate(free_poses(rig, board, n_intrinsics, rng)):
            save(tmp / "intrinsics" / f"view_{k:02d}.png", renderer.render(T, rng))
        (tmp / "laser").mkdir()
        poses = []
        for k, T in enumerate(free_poses(rig, board, n_laser, rng, max_tilt_deg=25.0,
                                         depth=(27.0, 33.0))):
            save(tmp / "laser" / f"pose_{k:02d}_board.png", renderer.render(T, rng))
            save(tmp / "laser" / f"pose_{k:02d}_laser.png",
                 renderer.render(T, rng, lit=False, laser_planes=rig.laser_planes,
                                 laser_sigma_mm=rig.laser_sigma))
            poses.append({"board": f"pose_{k:02d}_board.png", "laser": f"pose_{k:02d}_laser.png"})
        (tmp / "laser" / "laser.json").write_text(json.dumps(
            {"format": LASER_SET_FORMAT, "board": board_doc, "poses": poses}, indent=1))
        (tmp / "handeye").mkdir()
        views = []
        for k, (sx, sy) in enumerate(STAGE_GRID):
            save(tmp / "handeye" / f"stage_{k:02d}.png",
                 renderer.render(stage_view(rig, board, (sx, sy)), rng))
            views.append({"file": f"stage_{k:02d}.png", "stage": [sx, sy]})
        # tool point: a corner near the board's centre, touched by the torch tip (the
        # world origin), then moved back under the camera
        corner, touch, view_stage = tool_point(rig, board)
        save(tmp / "handeye" / "tool_point.png",
             renderer.render(stage_view(rig, board, view_stage), rng))
        (tmp / "handeye" / "handeye.json").write_text(json.dumps({
            "format": HANDEYE_SET_FORMAT, "board": board_doc, "views": views,
            "tool_point": {"board_point_mm": corner.tolist(), "touch_stage": touch.tolist(),
                           "view": {"file": "tool_point.png", "stage": view_stage.tolist()}},
        }, indent=1))
        save_calibration(rig.calibration(), tmp / "calibration_truth.json")
    return Path(out)


def write_calibration_recording(out: str | Path, rig: SimRig | None = None,
                                board: BoardSpec | None = None, poses: int = 8,
                                seed: int = 0, fps: float = 30.0) -> Path:
    """A recording of the laser-plane step as the sensor's camera streams it (for
    pylon's emulation to play): per board pose an LED frame (the board lit) and a laser
    frame (its stripes), the lights alternating, the stage still;
    ``calibration_truth.json`` beside the frames."""
    from core.formats.recording import RecordingWriter

    rig = rig or default_rig()
    board = board or BoardSpec()
    rng = np.random.default_rng(seed)
    with RecordingWriter(out, rig.calibration(), fps, meta={
            "calibration_board": {"cols": board.cols, "rows": board.rows,
                                  "square_mm": board.square_mm}}) as w:
        for k, T in enumerate(guided_laser_poses(rig, board, poses)):
            lit, laser = render_laser_pose(rig, board, T, rng)
            w.add_frame(lit, "led", t=2 * k / fps, stage=[0.0, 0.0])
            w.add_frame(laser, "laser", t=(2 * k + 1) / fps, stage=[0.0, 0.0])
    return Path(out)
