"""Hand-eye: the paper's stage rig from synthetic board views, and a robot-carried
sensor through cv2.calibrateHandEye."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from calibration.board import find_corners
from calibration.errors import CalibrationError
from calibration.hand_eye import HAND_EYE_METHODS, robot_hand_eye, stage_hand_eye, stage_rotation
from calibration.laser_planes import board_pose
from calibration.sets import read_handeye_set
from core.geometry import transforms
from core.sim.rig import default_rig


def _errors(T: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    rot = np.degrees(Rotation.from_matrix(T[:3, :3].T @ truth[:3, :3]).magnitude())
    return float(rot), float(np.linalg.norm(T[:3, 3] - truth[:3, 3]))


def _poses(images, board, camera):
    out = []
    for _, img in images:
        c = find_corners(img, board)
        assert c.found
        out.append(board_pose(c.uv, board, camera))
    return out


def test_stage_hand_eye_within_005_deg_and_005_mm(calset):
    rig = default_rig()
    s = read_handeye_set(calset / "handeye" / "handeye.json")
    poses = _poses([(n, img) for n, _, img in s.views], s.board, rig.camera)
    point, touch, vname, vstage, vimage = s.tool_point
    [view] = _poses([(vname, vimage)], s.board, rig.camera)
    r = stage_hand_eye([st for _, st, _ in s.views], poses, point, touch, vstage, view)
    rot, trans = _errors(r.T_world_camera, rig.T_world_camera)
    assert rot < 0.05 and trans < 0.05, (rot, trans)
    assert r.displacement_rms_mm < 0.01 and not r.warnings


def test_translations_do_not_determine_the_translation():
    # the same board displacements seen from a camera 5 mm elsewhere give the same R:
    # nothing in them depends on t (which is why the tool-point step exists)
    rng = np.random.default_rng(0)
    R = Rotation.random(random_state=1).as_matrix()
    stages = rng.uniform(-3, 3, (5, 2))
    poses = []
    for s in stages:
        T = np.eye(4)
        T[:3, 3] = R.T @ np.r_[s, 0.0] + [1.0, 2.0, 30.0]
        poses.append(T)
    R_est, residual, _ = stage_rotation(stages, poses)
    assert np.allclose(R_est, R, atol=1e-9) and residual < 1e-9
    shifted = [T.copy() for T in poses]
    for T in shifted:
        T[:3, 3] += R.T @ [5.0, 0.0, 0.0]  # camera moved: board offset changes equally
    assert np.allclose(stage_rotation(stages, shifted)[0], R_est, atol=1e-9)


def test_parallel_stage_moves_are_refused():
    poses = [transforms.translation([k, 0.0, 30.0]) for k in range(4)]
    with pytest.raises(CalibrationError, match="parallel"):
        stage_rotation([[k, 0.0] for k in range(4)], poses)
    with pytest.raises(CalibrationError, match="at least 3"):
        stage_rotation([[0, 0], [1, 0]], poses[:2])


def _robot_views(n: int, rng, noise_mm: float = 0.005, noise_deg: float = 0.003):
    T_flange_camera = transforms.make_transform(
        Rotation.from_euler("xyz", [12.0, -7.0, 95.0], degrees=True), [35.0, -12.0, 60.0])
    T_base_board = transforms.make_transform(Rotation.from_euler("z", 20, degrees=True),
                                             [600.0, 100.0, 0.0])
    flanges, boards = [], []
    for _ in range(n):
        R = Rotation.from_euler("xyz", [180 + rng.uniform(-25, 25), rng.uniform(-25, 25),
                                        rng.uniform(-60, 60)], degrees=True)
        offset = rng.uniform([-80, -80, -40], [80, 80, 40])
        T_bf = transforms.make_transform(R, np.array([600.0, 100.0, 350.0]) + offset)
        T_cb = transforms.invert(T_flange_camera) @ transforms.invert(T_bf) @ T_base_board
        T_cb[:3, :3] = (Rotation.from_rotvec(np.radians(noise_deg) * rng.normal(size=3))
                        * Rotation.from_matrix(T_cb[:3, :3])).as_matrix()
        T_cb[:3, 3] += rng.normal(0, noise_mm, 3)
        flanges.append(T_bf)
        boards.append(T_cb)
    return flanges, boards, T_flange_camera


@pytest.mark.parametrize("method", sorted(HAND_EYE_METHODS))
def test_robot_hand_eye_every_method(method):
    flanges, boards, truth = _robot_views(15, np.random.default_rng(3))
    rot, trans = _errors(robot_hand_eye(flanges, boards, method), truth)
    assert rot < 0.05 and trans < 0.05, (rot, trans)


def test_robot_hand_eye_bad_input():
    flanges, boards, _ = _robot_views(4, np.random.default_rng(4))
    with pytest.raises(CalibrationError, match="unknown hand-eye method 'best'"):
        robot_hand_eye(flanges, boards, "best")
    with pytest.raises(CalibrationError, match="at least 3 pairs"):
        robot_hand_eye(flanges[:2], boards[:2])
    with pytest.raises(CalibrationError, match="4 flange poses and 3 board poses"):
        robot_hand_eye(flanges, boards[:3])
