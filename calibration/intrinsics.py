"""Camera intrinsics by Zhang's method (``cv2.calibrateCamera``) from chessboard views.

Corners are found and refined per image; views whose reprojection error stands out are
rejected one at a time (worst first) and the camera recalibrated; the result reports
the RMS, each view's error, the rejected views and why, and warns when the views do not
cover the image or the board is never tilted (focal length and distortion are then
poorly determined).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from calibration.board import SUBPIX_CRITERIA, SUBPIX_WINDOW, Chessboard, find_corners
from calibration.errors import CalibrationError
from calibration.uncertainty import (
    NEEDED_LATERAL_MM,
    SEAM_REGION,
    IntrinsicsCovariance,
    ProjectionUncertainty,
    intrinsics_covariance,
    needed_px,
    projection_uncertainty,
)
from core.bounds import bounded, check_bounds, param
from core.geometry.camera import CameraModel

Progress = Callable[[str], None]


@dataclass(frozen=True)
class IntrinsicsParams:
    """Settings of :func:`calibrate_intrinsics`. Each field: default, unit, range and
    what it does, in its declaration."""

    window: tuple[int, int] = param((7, 7), unit="px", doc="cornerSubPix's half window "
                                    "(columns, rows)")
    criteria: tuple[int, int, float] = param(
        (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 100, 1e-3),
        doc="cornerSubPix's termination (cv2.TERM_CRITERIA_* type, iterations, epsilon px)")
    flags: int = bounded(0, 0, 2**31 - 1, doc="cv2.calibrateCamera's cv2.CALIB_* flags (a "
                         "bit mask)")
    reject_factor: float | None = bounded(2.5, 1.0, 100.0, doc="a view is an outlier if its "
                                          "RMS exceeds this × the median view RMS (and "
                                          "reject_min_px); None keeps every view")
    reject_min_px: float = bounded(0.3, 0.0, 100.0, unit="px", doc="a view whose RMS is at "
                                   "most this is never an outlier")
    min_views: int = bounded(3, 1, 1000, doc="board views the solve needs")
    min_coverage: float = bounded(0.5, 0.0, 1.0, doc="fraction of a 5×5 grid over the image "
                                  "the corners reach")
    min_tilt_deg: float = bounded(10.0, 0.0, 90.0, unit="deg", doc="a warning unless some "
                                  "view is tilted at least this toward the camera (focal "
                                  "length and principal point poorly determined)")

    def __post_init__(self) -> None:
        check_bounds(self)

    @classmethod
    def opencv_sample_test(cls) -> IntrinsicsParams:
        """The settings of OpenCV's own test on its sample images: cornerSubPix window
        (5, 5), EPS+COUNT 30 / 0.1, flags 0, no rejection."""
        return cls(window=SUBPIX_WINDOW, criteria=SUBPIX_CRITERIA, reject_factor=None)


@dataclass(frozen=True)
class ViewResult:
    """One board view: its file ``name``, reprojection RMS (px) and the board pose
    ``T_camera_board`` (4×4, mm) in the calibrated camera."""

    name: str
    rms_px: float
    T_camera_board: NDArray[np.float64]


@dataclass(frozen=True)
class IntrinsicsResult:
    """The calibrated camera, overall RMS reprojection error (px), the views used, the
    views rejected with the reason (name → reason), warnings, and how certain it is:
    the intrinsics' ``covariance`` and the ``projection`` uncertainty over the image
    (:mod:`calibration.uncertainty`)."""

    camera: CameraModel
    rms_px: float
    views: tuple[ViewResult, ...]
    rejected: dict[str, str]
    warnings: tuple[str, ...]
    covariance: IntrinsicsCovariance | None = None
    projection: ProjectionUncertainty | None = None
    #: the projection 1σ the measurement needs where the seam is imaged (px, at the
    #: boards' median depth: where they were held is the working distance)
    needed_px: float | None = None


def _pose(rvec: np.ndarray, tvec: np.ndarray) -> NDArray[np.float64]:
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(rvec)[0]
    T[:3, 3] = np.asarray(tvec).reshape(3)
    return T


def calibrate_intrinsics(images: Sequence[tuple[str, np.ndarray]], board: Chessboard,
                         options: IntrinsicsParams | None = None,
                         progress: Progress | None = None) -> IntrinsicsResult:
    """Calibrate the camera from named board images.

    Parameters
    ----------
    images : sequence of (str, (H, W) uint8 or uint16)
        Each image's name and its grey values, all of one size.
    board : Chessboard
        The board: inner corners (columns, rows) and square size, mm.
    options : IntrinsicsParams, optional
        Corner refinement, rejection and warning settings.
    progress : callable, optional
        Called with a line of text as the work proceeds.

    Returns
    -------
    IntrinsicsResult
        The camera (fx, fy, cx, cy px; distortion), the reprojection RMS (px) overall and
        per view with each view's ``T_camera_board`` (4×4, mm), the rejected views and
        why, warnings, the parameters' covariance and the projection's 1σ over the image
        (px).

    Raises
    ------
    CalibrationError
        For images of different sizes, a board found in fewer than ``min_views`` images
        (naming the images without it), or a calibration that does not converge.
    """
    opt = options or IntrinsicsParams()
    if not images:
        raise CalibrationError("no board images given")
    sizes = {img.shape[:2] for _, img in images}
    if len(sizes) > 1:
        listing = ", ".join(f"{name} {img.shape[1]}×{img.shape[0]}" for name, img in images)
        raise CalibrationError(f"board images have different sizes: {listing}")
    h, w = images[0][1].shape[:2]
    found: list[tuple[str, NDArray]] = []
    rejected: dict[str, str] = {}
    for name, img in images:
        c = find_corners(img, board, opt.window, opt.criteria)
        if progress:
            progress(name)
        if c.found:
            found.append((name, c.uv))
        else:
            rejected[name] = c.reason
    if len(found) < opt.min_views:
        missing = ", ".join(rejected) or "none"
        raise CalibrationError(
            f"the {board.cols}×{board.rows} board was found in {len(found)} of "
            f"{len(images)} images, at least {opt.min_views} are needed "
            f"(not found in: {missing})")
    obj = board.object_points()
    while True:
        result = _calibrate(found, obj, (w, h), opt.flags)
        rms, K, dist, per_view, poses, rvecs, tvecs = result
        if opt.reject_factor is None or len(found) <= opt.min_views:
            break
        worst = int(np.argmax(per_view))
        limit = max(opt.reject_factor * float(np.median(per_view)), opt.reject_min_px)
        if per_view[worst] <= limit:
            break
        rejected[found[worst][0]] = (f"reprojection error {per_view[worst]:.3f} px, over "
                                     f"{limit:.3f} px ({opt.reject_factor:g}× the median)")
        del found[worst]
    camera = CameraModel((w, h), K, dist.reshape(-1)[:5] if dist.size >= 5 else dist)
    views = tuple(ViewResult(name, float(e), T)
                  for (name, _), e, T in zip(found, per_view, poses, strict=True))
    warnings = list(_warnings(found, views, (w, h), opt))
    cov, projection = None, None
    try:
        cov = intrinsics_covariance(obj, [uv for _, uv in found], camera, rvecs, tvecs,
                                    opt.flags)
        projection = projection_uncertainty(camera, cov,
                                            observed_uv=np.vstack([uv for _, uv in found]))
    except CalibrationError as exc:
        warnings.append(f"no uncertainty: {exc}")
    need = None
    if projection is not None:
        distance = float(np.median([v.T_camera_board[2, 3] for v in views]))
        need = needed_px(camera, distance)
        seam = projection.worst_in(SEAM_REGION, (w, h))
        if seam > need:
            warnings.append(f"the projection uncertainty where the seam is imaged (the "
                            f"image's middle rows) reaches {seam:.3f} px (1σ), over the "
                            f"{need:.3f} px the measurement needs ({NEEDED_LATERAL_MM} mm "
                            f"at the boards' {distance:.0f} mm): add views there")
    return IntrinsicsResult(camera, float(rms), views, rejected, tuple(warnings), cov,
                            projection, need)


def _calibrate(found: list[tuple[str, NDArray]], obj: NDArray, size: tuple[int, int],
               flags: int) -> tuple[float, NDArray, NDArray, NDArray, list[NDArray],
                                    list[NDArray], list[NDArray]]:
    objpoints = [obj] * len(found)
    imgpoints = [uv.astype(np.float32).reshape(-1, 1, 2) for _, uv in found]
    try:
        rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(objpoints, imgpoints, size, None,
                                                         None, flags=flags)
    except cv2.error as e:
        names = ", ".join(name for name, _ in found)
        raise CalibrationError(f"calibration failed on {names}: {e.err}") from None
    if not np.all(np.isfinite(K)) or not np.all(np.isfinite(dist)):
        raise CalibrationError("calibration did not converge (degenerate views?)")
    per_view = []
    for (_, uv), r, t in zip(found, rvecs, tvecs, strict=True):
        proj, _ = cv2.projectPoints(obj, r, t, K, dist)
        per_view.append(float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - uv) ** 2,
                                                      axis=1)))))
    poses = [_pose(r, t) for r, t in zip(rvecs, tvecs, strict=True)]
    return float(rms), K, dist, np.array(per_view), poses, list(rvecs), list(tvecs)


def _warnings(found: list[tuple[str, NDArray]], views: tuple[ViewResult, ...],
              size: tuple[int, int], opt: IntrinsicsParams) -> tuple[str, ...]:
    w, h = size
    uv = np.vstack([c for _, c in found])
    cells = np.unique(np.clip((uv[:, 0] * 5 // w), 0, 4) * 5 + np.clip(uv[:, 1] * 5 // h, 0, 4))
    out = []
    coverage = cells.size / 25.0
    if coverage < opt.min_coverage:
        out.append(f"the board views cover {coverage:.0%} of the image (5×5 grid); "
                   "distortion is poorly determined away from them: add views near the "
                   "edges and corners")
    tilts = [np.degrees(np.arccos(abs(v.T_camera_board[2, 2]))) for v in views]
    if max(tilts) < opt.min_tilt_deg:
        out.append(f"the board is never tilted more than {max(tilts):.1f}° toward the "
                   "camera; focal length and principal point are poorly determined: add "
                   "views tilted 20–45°")
    return tuple(out)


@dataclass(frozen=True)
class HalfSplit:
    """The half-split check: even and odd views calibrated apart. ``fx_sigmas``,
    ``fy_sigmas``: the focal lengths' difference in σ of the difference; ``ratio_max``,
    ``ratio_median``: of the projections' difference across the image to both halves'
    predicted 1σ; ``consistent`` when all are within 3."""

    fx_sigmas: float
    fy_sigmas: float
    ratio_max: float
    ratio_median: float

    @property
    def consistent(self) -> bool:
        return max(self.fx_sigmas, self.fy_sigmas, self.ratio_max) <= 3.0


def half_split(images: Sequence[tuple[str, np.ndarray]], board: Chessboard,
               options: IntrinsicsParams | None = None) -> HalfSplit:
    """Calibrate the even and the odd images apart (no rejection) and compare: whether
    the predicted uncertainty holds on these views (mrcal's cross-validation)."""
    from calibration.uncertainty import projection_difference

    base = options or IntrinsicsParams()
    opts = IntrinsicsParams(window=base.window, criteria=base.criteria, flags=base.flags,
                             reject_factor=None, min_views=base.min_views)
    a = calibrate_intrinsics(images[0::2], board, opts)
    b = calibrate_intrinsics(images[1::2], board, opts)
    if not (a.covariance and b.covariance and a.projection and b.projection):
        raise CalibrationError("the half-split check needs both halves' uncertainty")
    seen = [find_corners(img, board, opts.window, opts.criteria) for _, img in images]
    observed = np.vstack([c.uv for c in seen if c.found])
    diff = projection_difference(a.camera, b.camera, observed_uv=observed)
    ratio = diff / np.hypot(a.projection.sigma_px, b.projection.sigma_px)
    return HalfSplit(abs(a.camera.fx - b.camera.fx) / float(np.hypot(a.covariance.of("fx"),
                                                                      b.covariance.of("fx"))),
                     abs(a.camera.fy - b.camera.fy) / float(np.hypot(a.covariance.of("fy"),
                                                                      b.covariance.of("fy"))),
                     float(ratio.max()), float(np.median(ratio)))
