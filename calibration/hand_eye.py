"""Hand-eye calibration: where the camera sits relative to the stage axes / the robot.

**The paper's rig** (camera on the torch, workpiece on a 2-axis stage, world frame {W}
fixed to the torch with its origin at the tool point and x, y along the stage axes).
A board on the workpiece is seen at several stage positions s_k. A board point fixed on
the workpiece is at ``P_W = P_work + s_k`` and ``P_W = R·P_C + t`` (``T_world_camera`` =
[R | t]), so its camera-frame positions satisfy ``P_C,k − P_C,0 = Rᵀ(s_k − s_0)``: the
camera-frame displacements of the board are the stage displacements rotated — Wahba's
problem, solved for R (two non-parallel displacements suffice; more average the
noise). The translation t cancels in every difference: the board's place on the
workpiece is unknown too, and a camera moved by δ with the board lying δ further along
sees exactly the same images at every stage position — pure translations cannot
determine t.
A **tool-point step** fixes it: the torch tip (origin of {W}) is touched to a marked
board point at stage position ``s_touch`` (so that point's ``P_work = −s_touch``), then
the stage moves the board under the camera to ``s_view``, where the camera measures the
point at P_C; hence ``t = s_view − s_touch − R·P_C``.

**A sensor on a robot** (eye-in-hand): ``cv2.calibrateHandEye`` from flange poses in the
robot base and board poses in the camera, wrapped so that OpenCV's names
(``R_gripper2base``, ``R_target2cam``, ``R_cam2gripper``) become ours (``T_base_flange``,
``T_camera_board``, ``T_flange_camera``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from calibration.errors import CalibrationError
from core.geometry import transforms
from core.geometry.stage import stage_xyz


@dataclass(frozen=True)
class StageHandEye:
    """``T_world_camera`` (4×4, mm) with the residuals: ``displacement_rms_mm`` (stage
    displacements vs the rotated board displacements) and ``board_rotation_deg`` (the
    largest change of the board's orientation between views: a stage that does not
    translate purely, or a moving board, shows here)."""

    T_world_camera: NDArray[np.float64]
    displacement_rms_mm: float
    board_rotation_deg: float
    warnings: tuple[str, ...]
    #: per view, how far the board's place on the workpiece it implies lies from the
    #: views' mean (mm; see :func:`stage_residuals`)
    per_view_mm: tuple[float, ...] = ()


def stage_rotation(stages: Sequence[ArrayLike], T_camera_board: Sequence[NDArray]
                   ) -> tuple[NDArray[np.float64], float, float]:
    """R_world_camera from board poses (camera frame) at stage positions ``stages``
    (2 or 3 values each, mm). Returns R, the displacement RMS (mm) and the largest board
    rotation between views (°)."""
    if len(stages) != len(T_camera_board):
        raise CalibrationError(f"{len(stages)} stage positions for {len(T_camera_board)} "
                               "board poses")
    if len(stages) < 3:
        raise CalibrationError(f"{len(stages)} board views; at least 3 stage positions "
                               "(two non-parallel displacements) are needed")
    s = np.array([stage_xyz(x) for x in stages])
    t = np.array([T[:3, 3] for T in T_camera_board])
    ds, dt = s[1:] - s[0], t[1:] - t[0]
    # two non-parallel displacements are needed for a rotation
    sv = np.linalg.svd(ds, compute_uv=False)
    if sv.size < 2 or sv[1] < 1e-3 * max(sv[0], 1e-12) or sv[0] < 1e-6:
        raise CalibrationError("the stage displacements are all parallel (or zero): move "
                               "the stage along both axes")
    rot, _ = Rotation.align_vectors(ds, dt)  # ds ≈ R·dt
    R = rot.as_matrix()
    rms = float(np.sqrt(np.mean(np.sum((ds - dt @ R.T) ** 2, axis=1))))
    R0 = T_camera_board[0][:3, :3]
    turn = max(float(np.degrees(Rotation.from_matrix(R0.T @ T[:3, :3]).magnitude()))
               for T in T_camera_board)
    return R, rms, turn


def stage_residuals(R_world_camera: NDArray, stages: Sequence[ArrayLike],
                    T_camera_board: Sequence[NDArray]) -> NDArray[np.float64]:
    """Per view (N, mm): a board point's place on the workpiece less the hand-eye
    translation, ``R·P_C,k − s_k``, is the same at every stage position; each view's
    distance from the views' mean says how well it agrees with the others."""
    q = np.array([R_world_camera @ T[:3, 3] - stage_xyz(st)
                  for st, T in zip(stages, T_camera_board, strict=True)])
    return np.linalg.norm(q - q.mean(axis=0), axis=1)


def stage_hand_eye(stages: Sequence[ArrayLike], T_camera_board: Sequence[NDArray],
                   point_board: ArrayLike, touch_stage: ArrayLike, view_stage: ArrayLike,
                   T_camera_board_view: NDArray) -> StageHandEye:
    """The full ``T_world_camera`` of the paper's rig: the rotation from board views at
    several stage positions, the translation from a tool-point step (see the module).

    Parameters
    ----------
    stages : sequence of (2,) float
        The stage position (sx, sy) of each board view, mm.
    T_camera_board : sequence of (4, 4) float
        The board's pose in each view (camera frame, mm).
    point_board : (2,) or (3,) float
        The board point the torch tip was touched to, board frame, mm.
    touch_stage : (2,) float
        The stage position at the touch, mm.
    view_stage : (2,) float
        The stage position at which the touched board was then seen, mm.
    T_camera_board_view : (4, 4) float
        The board's pose in that view, mm.

    Returns
    -------
    StageHandEye
        ``T_world_camera`` (4×4, mm), the displacement RMS (mm) and per-view residuals
        (mm), the board's rotation (degrees), warnings.
    """
    R, rms, turn = stage_rotation(stages, T_camera_board)
    p_cam = transforms.apply(T_camera_board_view, stage_xyz(point_board))
    t = stage_xyz(view_stage) - stage_xyz(touch_stage) - R @ p_cam
    warnings = []
    if turn > 0.2:
        warnings.append(f"the board turned {turn:.2f}° between stage positions: a pure "
                        "translation stage should not turn it (board loose?)")
    if rms > 0.02:
        warnings.append(f"stage and board displacements disagree by {rms:.3f} mm RMS")
    per_view = tuple(float(x) for x in stage_residuals(R, stages, T_camera_board))
    return StageHandEye(transforms.make_transform(R, t), rms, turn, tuple(warnings), per_view)


HAND_EYE_METHODS = {
    "tsai": cv2.CALIB_HAND_EYE_TSAI,
    "park": cv2.CALIB_HAND_EYE_PARK,
    "horaud": cv2.CALIB_HAND_EYE_HORAUD,
    "andreff": cv2.CALIB_HAND_EYE_ANDREFF,
    "daniilidis": cv2.CALIB_HAND_EYE_DANIILIDIS,
}


def robot_hand_eye(T_base_flange: Sequence[NDArray], T_camera_board: Sequence[NDArray],
                   method: str = "park") -> NDArray[np.float64]:
    """``T_flange_camera`` of a camera carried by a robot (eye-in-hand), by
    ``cv2.calibrateHandEye``.

    Parameters
    ----------
    T_base_flange : sequence of (4, 4) float
        The flange's pose in the robot base for each view, mm.
    T_camera_board : sequence of (4, 4) float
        The board's pose in the camera for each view, mm.
    method : {"tsai", "park", "horaud", "andreff", "daniilidis"}
        ``cv2.calibrateHandEye``'s method.

    Returns
    -------
    (4, 4) float
        ``T_flange_camera``: camera frame to flange frame, mm.
    """
    if method not in HAND_EYE_METHODS:
        raise CalibrationError(f"unknown hand-eye method {method!r}; one of "
                               f"{', '.join(HAND_EYE_METHODS)}")
    if len(T_base_flange) != len(T_camera_board) or len(T_base_flange) < 3:
        raise CalibrationError(f"{len(T_base_flange)} flange poses and "
                               f"{len(T_camera_board)} board poses: at least 3 pairs needed")
    R_g2b = [T[:3, :3] for T in T_base_flange]
    t_g2b = [T[:3, 3].reshape(3, 1) for T in T_base_flange]
    R_t2c = [T[:3, :3] for T in T_camera_board]
    t_t2c = [T[:3, 3].reshape(3, 1) for T in T_camera_board]
    R_c2g, t_c2g = cv2.calibrateHandEye(R_g2b, t_g2b, R_t2c, t_t2c,
                                        method=HAND_EYE_METHODS[method])
    if not np.all(np.isfinite(R_c2g)) or not np.all(np.isfinite(t_c2g)):
        raise CalibrationError("hand-eye calibration did not converge (too little rotation "
                               "between the robot poses?)")
    # re-orthonormalize (OpenCV returns a rotation to its solver's precision)
    R = Rotation.from_matrix(R_c2g).as_matrix()
    return transforms.make_transform(R, t_c2g.reshape(3))


def robot_residuals(T_flange_camera: NDArray, T_base_flange: Sequence[NDArray],
                    T_camera_board: Sequence[NDArray]) -> list[tuple[float, float]]:
    """Per view (mm, °): the board, fixed in the robot's base, is at ``T_base_flange ·
    T_flange_camera · T_camera_board`` by every view; each view's distance from the
    views' mean position and its rotation from their mean orientation."""
    T_base_board = [Tf @ T_flange_camera @ Tc
                    for Tf, Tc in zip(T_base_flange, T_camera_board, strict=True)]
    p = np.array([T[:3, 3] for T in T_base_board])
    mean = Rotation.from_matrix(np.array([T[:3, :3] for T in T_base_board])).mean()
    return [(float(np.linalg.norm(p[k] - p.mean(axis=0))),
             float(np.degrees((mean.inv() * Rotation.from_matrix(T[:3, :3])).magnitude())))
            for k, T in enumerate(T_base_board)]
