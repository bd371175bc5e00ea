"""Laser light planes from synthetic board + laser views, against the simulator's planes."""

from __future__ import annotations

import numpy as np
import pytest

from calibration.board import Chessboard
from calibration.errors import CalibrationError
from calibration.laser_planes import calibrate_laser_planes, fit_plane
from calibration.sets import read_laser_set
from core.formats.calibfile import LaserPlane
from core.sim.rig import default_rig


def _match(fitted: LaserPlane, truth: tuple[LaserPlane, ...]) -> tuple[float, float]:
    """Angle (°) and d difference (mm) to the nearest true plane (same sign convention)."""
    best = max(truth, key=lambda q: abs(q.normal @ fitted.normal))
    assert best.normal @ fitted.normal > 0  # d ≥ 0 on both sides fixes the sign
    angle = np.degrees(np.arccos(min(1.0, float(best.normal @ fitted.normal))))
    return angle, abs(fitted.d - best.d)


def test_planes_recovered_within_005_deg_and_001_mm(calset):
    rig = default_rig()
    board, poses = read_laser_set(calset / "laser" / "laser.json")
    r = calibrate_laser_planes(poses, board, rig.camera)
    assert len(r.planes) == 2 and not r.skipped
    matched = set()
    for f in r.planes:
        angle, dd = _match(f.plane, rig.laser_planes)
        assert angle < 0.05 and dd < 0.01, (angle, dd)
        assert f.rms_mm < 0.005 and f.poses == len(poses)
        matched.add(int(np.argmax([abs(q.normal @ f.plane.normal) for q in rig.laser_planes])))
    assert matched == {0, 1}  # one fitted plane per true plane


def test_one_pose_repeated_is_degenerate(calset):
    board, poses = read_laser_set(calset / "laser" / "laser.json")
    with pytest.raises(CalibrationError, match="lie on one line"):
        calibrate_laser_planes([poses[0]] * 3, board, default_rig().camera)


def test_poses_without_board_or_stripes_are_skipped_and_named(calset):
    board, poses = read_laser_set(calset / "laser" / "laser.json")
    blank = np.zeros_like(poses[0].laser_image)
    bad = [type(p)(p.board_name, p.board_image, p.laser_name, blank) for p in poses[:2]]
    r = calibrate_laser_planes(bad + poses[2:], board, default_rig().camera)
    assert set(r.skipped) == {poses[0].board_name, poses[1].board_name}
    assert all("laser stripes" in why for why in r.skipped.values())
    with pytest.raises(CalibrationError, match="2 usable board poses"):
        calibrate_laser_planes(bad + poses[2:4], board, default_rig().camera)


def test_wrong_board_is_reported(calset):
    _, poses = read_laser_set(calset / "laser" / "laser.json")
    with pytest.raises(CalibrationError, match="0 usable.*no 7×5 chessboard"):
        # (one pose: a board that is not there is searched for exhaustively, ~10 s an image)
        calibrate_laser_planes(poses[:1], Chessboard(7, 5, 1.0), default_rig().camera)


def test_plane_fit_rejects_outliers():
    rng = np.random.default_rng(2)
    n = np.array([0.3, -0.5, 0.8])
    n /= np.linalg.norm(n)
    pts = rng.uniform(-5, 5, (500, 3))
    pts -= np.outer(pts @ n - 12.0, n) - rng.normal(0, 0.001, (500, 1)) * n
    pts[:20] += 0.2 * n  # specks off the plane
    plane, residual, keep = fit_plane(pts)
    assert not keep[:20].any() and keep[20:].mean() > 0.98
    assert np.degrees(np.arccos(plane.normal @ n)) < 0.01
    assert plane.d == pytest.approx(12.0, abs=2e-4) and residual < 0.0015


def test_each_plane_says_how_certain_it_is_and_the_truth_agrees(calset):
    """The poses resampled: the fitted plane's 1σ of direction, offset and triangulated
    point at the working distance; the simulator's true plane meets the same rays within
    3σ of the fitted one (consistent), and the σ is not vacuous (under 0.01 mm here)."""
    rig = default_rig()
    board, poses = read_laser_set(calset / "laser" / "laser.json")
    r = calibrate_laser_planes(poses, board, rig.camera)
    for f in r.planes:
        u = f.uncertainty
        assert u is not None and 0 < u.point_mm < 0.01 and u.normal_deg > 0 and u.d_mm > 0
        true = max(rig.laser_planes, key=lambda q: abs(q.normal @ f.plane.normal))
        # the optical axis (the seam is imaged at the image's middle) meets the plane at
        # the working distance (the cross-line laser's planes are tilted ~60° to it)
        ray = np.array([0.0, 0.0, 1.0])
        x_fit = ray * (f.plane.d / (ray @ f.plane.normal))
        x_true = ray * (true.d / (ray @ true.normal))
        assert abs(x_fit[2] - u.distance_mm) < 0.1 * u.distance_mm
        assert np.linalg.norm(x_fit - x_true) <= 3 * u.point_mm + 1e-4, (
            np.linalg.norm(x_fit - x_true), u.point_mm)


def test_the_bootstrap_matches_the_analytic_uncertainty_of_a_plane():
    """Poses of points with independent noise σ on a known plane: the offset's 1σ over
    resampled poses is σ/√N (N points) within a third."""
    from calibration.laser_planes import plane_uncertainty

    rng = np.random.default_rng(3)
    sigma, per_pose, n_poses = 0.01, 200, 12
    parts = []
    for _ in range(n_poses):
        xy = rng.uniform(-20, 20, (per_pose, 2))
        z = 150.0 + rng.normal(0.0, sigma, per_pose)
        parts.append(np.c_[xy, z])
    plane = LaserPlane.from_normal([0.0, 0.0, 1.0], 150.0)
    u = plane_uncertainty(parts, plane, resamples=400)
    assert u is not None
    assert u.d_mm == pytest.approx(sigma / np.sqrt(per_pose * n_poses), rel=0.34)
    assert u.distance_mm == pytest.approx(150.0, abs=0.1)
