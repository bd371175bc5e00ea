"""The calibration's uncertainty: the intrinsics' standard deviations as OpenCV's
``calibrateCameraExtended`` computes them (on its own sample photographs), the half-split
check consistent with the predicted uncertainty, and the views covering one corner of the
image dropped: that corner's predicted projection uncertainty grows."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from calibration.board import Chessboard, find_corners
from calibration.sets import load_images
from calibration.uncertainty import (
    NAMES,
    intrinsics_covariance,
    projection_difference,
    projection_uncertainty,
)
from core.geometry.camera import CameraModel

BOARD = Chessboard(9, 6, 1.0)


def _corners(paths) -> tuple[list[np.ndarray], tuple[int, int]]:
    images = load_images(paths)
    h, w = images[0][1].shape[:2]
    found = [c.uv for c in (find_corners(img, BOARD) for _, img in images) if c.found]
    return found, (w, h)


def _calibrate(found, size):
    obj = BOARD.object_points().astype(np.float32)
    _rms, K, dist, rv, tv, sd_in, _sd_ex, _per_view = cv2.calibrateCameraExtended(
        [obj] * len(found), [f.astype(np.float32).reshape(-1, 1, 2) for f in found], size,
        None, None)
    cam = CameraModel(size, K, dist.reshape(-1)[:5])
    return cam, intrinsics_covariance(obj, found, cam, rv, tv), sd_in.reshape(-1)[:9]


def test_the_standard_deviations_are_opencvs(opencv_images):
    found, size = _corners(opencv_images)
    _, cov, opencv_std = _calibrate(found, size)
    assert cov.std == pytest.approx(opencv_std, rel=1e-4)
    assert cov.of("fx") == pytest.approx(opencv_std[NAMES.index("fx")], rel=1e-4)
    assert np.allclose(cov.covariance, cov.covariance.T)
    assert 0.05 < cov.sigma_px < 0.3  # the corners' residual on these photographs


def test_the_half_split_agrees_with_the_predicted_uncertainty(opencv_images):
    """Even and odd views calibrated apart: their focal lengths differ by less than 3σ
    of the difference, and their projections across the image by less than 3× both
    halves' predicted 1σ together (consistent, as mrcal's check asks)."""
    found, size = _corners(opencv_images)
    a, ca, _ = _calibrate(found[0::2], size)
    b, cb, _ = _calibrate(found[1::2], size)
    for name, va, vb in (("fx", a.fx, b.fx), ("fy", a.fy, b.fy)):
        assert abs(va - vb) <= 3.0 * np.hypot(ca.of(name), cb.of(name)), name
    seen = np.vstack(found)
    diff = projection_difference(a, b, observed_uv=seen)
    predicted = np.hypot(projection_uncertainty(a, ca, observed_uv=np.vstack(found[0::2])
                                                ).sigma_px,
                         projection_uncertainty(b, cb, observed_uv=np.vstack(found[1::2])
                                                ).sigma_px)
    assert np.all(diff <= 3.0 * predicted)


def test_without_the_views_of_a_corner_that_corner_grows_uncertain(opencv_images):
    """OpenCV's photographs; the views reaching the image's upper left (u < 35 %,
    v < 40 %: 6 of 13) dropped: the predicted 1σ at the top-left corner grows at least
    twofold, more than at the centre and at the opposite corner."""
    found, (w, h) = _corners(opencv_images)
    corner = [bool(np.any((f[:, 0] < 0.35 * w) & (f[:, 1] < 0.4 * h))) for f in found]
    assert 1 <= sum(corner) <= len(found) - 5
    cam, cov, _ = _calibrate(found, (w, h))
    kept = [f for f, c in zip(found, corner, strict=True) if not c]
    cam2, cov2, _ = _calibrate(kept, (w, h))
    before = projection_uncertainty(cam, cov, observed_uv=np.vstack(found))
    after = projection_uncertainty(cam2, cov2, observed_uv=np.vstack(kept))

    def growth(u: float, v: float) -> float:
        return after.at(u, v) / before.at(u, v)
    assert growth(0, 0) >= 2.0
    assert growth(0, 0) > 2.0 * max(growth(w / 2, h / 2), growth(w - 1, h - 1))


def test_the_twin_is_certain_where_the_board_was_and_not_beyond(calset):
    """The twin's views span u 210–1370, v 210–960 of 1600×1200: inside, the predicted
    1σ is a small fraction of a pixel; at the image's corners, which no view reached, it
    is many times larger."""
    found, (w, h) = _corners(sorted((calset / "intrinsics").glob("*.png")))
    cam, cov, _ = _calibrate(found, (w, h))
    p = projection_uncertainty(cam, cov, observed_uv=np.vstack(found))
    assert p.at(w / 2, h / 2) < 0.1
    assert p.at(0, 0) > 10 * p.at(w / 2, h / 2)


def test_the_half_split_check_as_users_run_it(opencv_images):
    """``half_split`` (and ``seamteach calibrate intrinsics --check``) on OpenCV's
    photographs: consistent, the figures as the pieces above give them."""
    from calibration.intrinsics import half_split

    h = half_split(load_images(opencv_images), BOARD)
    assert h.consistent and 0 < h.ratio_median <= h.ratio_max <= 3.0
    assert 0 <= h.fx_sigmas <= 3.0 and 0 <= h.fy_sigmas <= 3.0
