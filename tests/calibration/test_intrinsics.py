"""Intrinsics: OpenCV's real sample photographs, the simulator's board views, bad input."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from calibration.board import Chessboard
from calibration.errors import CalibrationError
from calibration.intrinsics import IntrinsicsParams, calibrate_intrinsics
from calibration.sets import load_images
from core.geometry import transforms
from core.sim.board import BoardRenderer, BoardSpec
from core.sim.rig import default_rig

BOARD = Chessboard(9, 6, 1.0)
# OpenCV's modules/python/test/test_calibration.py on these 13 images
OPENCV_RMS = 0.196
OPENCV_K = {"fx": 532.81, "fy": 532.93, "cx": 342.50, "cy": 233.89}


def _k(cam) -> dict[str, float]:
    return {"fx": cam.fx, "fy": cam.fy, "cx": cam.cx, "cy": cam.cy}


def test_opencv_sample_settings_reproduce_opencvs_own_test(opencv_images):
    r = calibrate_intrinsics(load_images(opencv_images), BOARD,
                             IntrinsicsParams.opencv_sample_test())
    assert r.rms_px == pytest.approx(OPENCV_RMS, abs=0.01)
    for key, ref in OPENCV_K.items():
        assert _k(r.camera)[key] == pytest.approx(ref, abs=0.5), key
    assert len(r.views) == 13 and not r.rejected
    assert r.camera.dist.size == 5


def test_default_settings_do_at_least_as_well_on_opencvs_images(opencv_images):
    images = load_images(opencv_images)
    sample = calibrate_intrinsics(images, BOARD, IntrinsicsParams.opencv_sample_test())
    default = calibrate_intrinsics(images, BOARD)
    assert default.rms_px <= sample.rms_px
    for key, ref in OPENCV_K.items():  # and the same camera, to 0.2 %
        assert _k(default.camera)[key] == pytest.approx(ref, rel=2e-3), key
    # coverage and tilt are fine; only the middle rows' projection uncertainty (these
    # photographs are no seam sensor's: 0.18 px 1σ there) is over what a seam needs: 0.002
    # (board units here) across the ray at the boards' median distance, in pixels
    (warning,) = default.warnings
    assert "where the seam is imaged" in warning
    assert default.covariance is not None and default.projection is not None
    seam = default.projection.worst_in((0.2, 0.8, 0.4, 0.6), default.camera.image_size)
    depth = float(np.median([v.T_camera_board[2, 3] for v in default.views]))
    need = 0.002 * min(default.camera.fx, default.camera.fy) / depth
    assert default.needed_px == pytest.approx(need)
    assert seam > need and f"{seam:.3f} px" in warning and f"{need:.3f} px" in warning


def test_synthetic_views_recover_the_simulators_intrinsics(calset):
    truth = default_rig().camera
    r = calibrate_intrinsics(load_images(sorted((calset / "intrinsics").glob("*.png"))), BOARD)
    assert r.rms_px < 0.1
    for key, value in _k(truth).items():
        assert _k(r.camera)[key] == pytest.approx(value, rel=3e-3), key
    # the lens model as a whole (k3 trades off against k1, k2): the true rays land on the
    # same pixels over the whole image, up to the common shift of the principal point
    u, v = np.meshgrid(np.linspace(0, truth.width - 1, 9), np.linspace(0, truth.height - 1, 7))
    uv = np.stack([u.ravel(), v.ravel()], axis=1)
    err = r.camera.project(truth.rays(uv)) - uv
    assert np.abs(err - err.mean(axis=0)).max() < 0.3


def test_a_bad_view_is_rejected_with_its_reason(calset):
    images = load_images(sorted((calset / "intrinsics").glob("*.png"))[:8])
    name, img = images[3]
    kinked = img.copy()
    kinked[600:] = np.roll(img[600:], 3, axis=1)  # the lower half shifted by 3 px
    images[3] = (name, kinked)
    r = calibrate_intrinsics(images, BOARD)
    assert list(r.rejected) == [name]
    assert "reprojection error" in r.rejected[name]
    assert all(v.rms_px < 0.1 for v in r.views)
    kept = calibrate_intrinsics(images, BOARD, IntrinsicsParams(reject_factor=None))
    assert kept.rms_px > 3 * r.rms_px  # what rejection saved


def test_untilted_views_near_the_centre_warn():
    rig = default_rig()
    spec = BoardSpec(9, 6, 0.5)
    rng = np.random.default_rng(5)
    ren = BoardRenderer(rig.camera, spec)
    poses = []
    for k in range(4):  # nearly frontal, all within 60 px of the image centre
        R = Rotation.from_euler("xyz", [1.0 * k, -0.7 * k, 8.0 * k], degrees=True).as_matrix()
        centre = rig.camera.rays(np.array([800.0 + 20 * k, 600.0 - 15 * k]), normalize=False)
        poses.append(transforms.make_transform(R, 30.0 * centre - R @ [2.0, 1.25, 0.0]))
    images = [(f"v{k}", ren.render(T, rng)) for k, T in enumerate(poses)]
    r = calibrate_intrinsics(images, Chessboard(9, 6, 0.5))
    text = " ".join(r.warnings)
    assert "cover" in text and "tilted" in text


def test_images_of_different_sizes_are_named(opencv_images, calset):
    images = load_images([opencv_images[0], sorted((calset / "intrinsics").glob("*.png"))[0]])
    with pytest.raises(CalibrationError, match="different sizes.*left01.jpg 640×480.*1600×1200"):
        calibrate_intrinsics(images, BOARD)


def test_no_board_anywhere_names_the_images():
    blank = [(f"blank{k}.png", np.full((480, 640), 128, np.uint8)) for k in range(4)]
    with pytest.raises(CalibrationError, match=r"found in 0 of 4.*blank0.png.*blank3.png"):
        calibrate_intrinsics(blank, BOARD)


def test_too_few_views(opencv_images):
    with pytest.raises(CalibrationError, match="found in 2 of 2 images, at least 3"):
        calibrate_intrinsics(load_images(opencv_images[:2]), BOARD)


def test_unreadable_and_missing_images_are_all_named(tmp_path, opencv_images):
    junk = tmp_path / "junk.png"
    junk.write_bytes(b"not a png")
    with pytest.raises(CalibrationError,
                       match=r"cannot read 2 image.*junk.png.*gone.png \(missing\)"):
        load_images([opencv_images[0], junk, tmp_path / "gone.png"])


def test_16_bit_images_work(calset):
    images = [(n, img.astype(np.uint16) * 257) for n, img in
              load_images(sorted((calset / "intrinsics").glob("*.png"))[:6])]
    r = calibrate_intrinsics(images, BOARD)
    assert r.rms_px < 0.1


def test_board_notation():
    assert Chessboard.parse("9x6", 2.5) == Chessboard(9, 6, 2.5)
    for bad in ("9", "9x", "ax6", "2x6"):
        with pytest.raises(ValueError):
            Chessboard.parse(bad, 1.0)
    with pytest.raises(ValueError, match="positive"):
        Chessboard(9, 6, 0.0)


def test_colour_images_are_read_as_grey(tmp_path, opencv_images):
    img = cv2.imread(str(opencv_images[0]))
    path = tmp_path / "colour.png"
    cv2.imwrite(str(path), cv2.merge([img[:, :, 0]] * 3))
    [(_, grey)] = load_images([path])
    assert grey.ndim == 2
