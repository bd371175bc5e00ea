"""Synthetic calibration image sets from the digital twin, with their ground truth.

Views of a chessboard for the intrinsics, board + laser image pairs for the light
planes, and board views at known stage displacements (plus a tool-point step) for the
hand-eye calibration of the paper's rig. :func:`write_calibration_set` lays them out as
the ``seamteach calibrate`` commands read them.
"""

from __future__ import annotations

import json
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
    tilt turning between views (about x, y and the diagonals, 28°), depths 27–33 mm;
    each pose pulled toward the image centre until the board is fully in view."""
    cam = rig.camera
    spots = [(0.5, 0.5), (0.2, 0.2), (0.8, 0.2), (0.2, 0.8), (0.8, 0.8), (0.5, 0.2),
             (0.2, 0.5), (0.8, 0.5), (0.5, 0.8)]
    out: list[NDArray[np.float64]] = []
    for k in range(count):
        fu, fv = spots[k % len(spots)]
        which, tilt = _GUIDED_TILTS[k % len(_GUIDED_TILTS)]
        angle = np.radians(45.0 * which)
        axis = np.array([np.cos(angle), np.sin(angle), 0.0])
        R = Rotation.from_rotvec(axis * np.radians(tilt if k % 2 == 0 or tilt == 0
                                                   else -tilt)).as_matrix()
        z = 27.0 + 6.0 * ((k * 7) % 10) / 9.0
        for pull in np.linspace(0.0, 1.0, 11):
            uv = np.array([(fu + (0.5 - fu) * pull) * cam.width,
                           (fv + (0.5 - fv) * pull) * cam.height])
            T = transforms.make_transform(R, cam.rays(uv, normalize=False) * z
                                          - R @ _board_centre(board))
            if _visible(rig, board, T):
                out.append(T)
                break
    return out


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
        T_work_board = stage_board_pose(rig, board)
        T_camera_world = transforms.invert(rig.T_world_camera)
        views = []
        grid = [(x, y) for x in (-2.5, 0.0, 2.5) for y in (-2.5, 0.0, 2.5)]
        for k, (sx, sy) in enumerate(grid):
            T = T_camera_world @ transforms.translation([sx, sy, 0.0]) @ T_work_board
            save(tmp / "handeye" / f"stage_{k:02d}.png", renderer.render(T, rng))
            views.append({"file": f"stage_{k:02d}.png", "stage": [sx, sy]})
        # tool point: a corner near the board's centre, touched by the torch tip (the
        # world origin), then moved back under the camera
        corner = np.array([(board.cols // 2) * board.square_mm,
                           (board.rows // 2) * board.square_mm, 0.0])
        p_work = transforms.apply(T_work_board, corner)
        touch = -p_work[:2]
        view_stage = np.array([0.4, -0.3])
        T = T_camera_world @ transforms.translation([*view_stage, 0.0]) @ T_work_board
        save(tmp / "handeye" / "tool_point.png", renderer.render(T, rng))
        (tmp / "handeye" / "handeye.json").write_text(json.dumps({
            "format": HANDEYE_SET_FORMAT, "board": board_doc, "views": views,
            "tool_point": {"board_point_mm": corner[:2].tolist(), "touch_stage": touch.tolist(),
                           "view": {"file": "tool_point.png", "stage": view_stage.tolist()}},
        }, indent=1))
        save_calibration(rig.calibration(), tmp / "calibration_truth.json")
    return Path(out)
