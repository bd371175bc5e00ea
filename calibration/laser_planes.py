"""Laser light planes from board views (Zhou & Zhang 2005).

At each board pose two images: the board lit (its corners give the pose by
``cv2.solvePnP`` with the calibrated intrinsics) and the laser on (the stripes). Each
stripe centre's camera ray meets the board plane: 3D points of the light plane in the
camera frame. Pooled over ≥ 3 poses at different depths/tilts, each stripe's points get
a plane by SVD, refitted without the points farther than 3σ. A cross-line laser's two
stripes are told apart by their image direction (ordered by angle, the same order at
every pose).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from calibration.board import Chessboard, find_corners
from calibration.errors import CalibrationError
from core.formats.calibfile import LaserPlane
from core.geometry.camera import CameraModel
from core.vision.laser import extract_lines


@dataclass(frozen=True)
class LaserPose:
    """One board pose: file names (for messages) and the two images (H×W grey)."""

    board_name: str
    board_image: np.ndarray
    laser_name: str
    laser_image: np.ndarray


#: the triangulated point's 1σ the seam's measurement needs (mm)
NEEDED_POINT_MM = 0.002


@dataclass(frozen=True)
class PlaneUncertainty:
    """How certain a fitted light plane is, from resampling its board poses (each pose's
    stripe points stay together: a pose's board error moves them all): 1σ of the
    normal's direction (``normal_deg``) and of the offset along it (``d_mm``), and of the
    triangulated point at the working distance (``point_mm``: the rays through the
    plane's own points near their median depth, ``distance_mm``, met with each resampled
    plane)."""

    normal_deg: float
    d_mm: float
    point_mm: float
    distance_mm: float


@dataclass(frozen=True)
class PlaneFit:
    """A fitted light plane with its point-to-plane ``rms_mm``, the points used and
    rejected, how many poses contributed, and its ``uncertainty`` (None with fewer than
    3 poses)."""

    plane: LaserPlane
    rms_mm: float
    points: int
    rejected: int
    poses: int
    uncertainty: PlaneUncertainty | None = None


@dataclass(frozen=True)
class LaserPlanesResult:
    """The fitted planes; ``skipped``: pose (board file) → why it gave no points;
    ``per_pose``: pose → each plane's RMS distance (mm) of that pose's stripe points to
    the fitted plane (a pose whose board pose is off shows here)."""

    planes: tuple[PlaneFit, ...]
    skipped: dict[str, str]
    warnings: tuple[str, ...]
    per_pose: dict[str, tuple[float, ...]] = field(default_factory=dict)


def board_pose(corners_uv: NDArray, board: Chessboard, camera: CameraModel
               ) -> NDArray[np.float64]:
    """The board's pose from its detected corners.

    Parameters
    ----------
    corners_uv : (N, 2) float
        The board's inner corners in the image, px, in the board's order.
    board : Chessboard
        The board (square size, mm).
    camera : CameraModel
        The calibrated camera.

    Returns
    -------
    (4, 4) float
        ``T_camera_board``: board frame to camera frame, mm.
    """
    ok, rvec, tvec = cv2.solvePnP(board.object_points(), corners_uv.astype(np.float64),
                                  camera.K, camera.dist, flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        raise CalibrationError("solvePnP failed on the board corners")
    rvec, tvec = cv2.solvePnPRefineLM(board.object_points(), corners_uv.astype(np.float64),
                                      camera.K, camera.dist, rvec, tvec)
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(rvec)[0]
    T[:3, 3] = tvec.reshape(3)
    return T


def stripe_points_on_board(uv: NDArray, T_camera_board: NDArray, camera: CameraModel
                           ) -> NDArray[np.float64]:
    """Camera-frame points (N×3, mm) where the rays through pixels ``uv`` meet the board
    plane (z_board = 0)."""
    n = T_camera_board[:3, 2]
    t = T_camera_board[:3, 3]
    rays = camera.rays(uv, normalize=False)
    return rays * ((t @ n) / (rays @ n))[:, None]


def fit_plane(points: NDArray, max_iterations: int = 5, min_outlier_mm: float = 0.003
              ) -> tuple[LaserPlane, float, NDArray[np.bool_]]:
    """Plane n·X = d (d ≥ 0) through ``points`` (N×3 mm) by SVD, refitted without the
    points farther than max(3·rms, ``min_outlier_mm``). Returns the plane, the inliers'
    RMS distance (mm) and the inlier mask."""
    keep = np.ones(len(points), bool)
    for _ in range(max_iterations):
        c = points[keep].mean(axis=0)
        vt = np.linalg.svd(points[keep] - c, full_matrices=False)[2]
        n = vt[2]
        dist = (points - c) @ n
        rms = float(np.sqrt(np.mean(dist[keep] ** 2)))
        new = np.abs(dist) <= max(3.0 * rms, min_outlier_mm)
        if np.array_equal(new, keep):
            break
        keep = new
    d = float(n @ c)
    if d < 0:
        n, d = -n, -d
    return LaserPlane.from_normal(n, d), rms, keep


def plane_uncertainty(parts: Sequence[NDArray], plane: LaserPlane, *, resamples: int = 200,
                      seed: int = 0) -> PlaneUncertainty | None:
    """The uncertainty of ``plane`` fitted to the poses' points ``parts`` (each K×3 mm,
    camera frame) by the bootstrap over poses (see :class:`PlaneUncertainty`); None
    with fewer than 3 poses."""
    if len(parts) < 3:
        return None
    rng = np.random.default_rng(seed)
    pts = np.vstack(parts)
    depth = pts[:, 2]
    median = float(np.median(depth))
    near = pts[np.abs(depth - median) <= 0.05 * median]
    if len(near) < 3:
        near = pts
    rays = near / near[:, 2:3]
    n0, d0 = plane.normal, plane.d
    x0 = rays * (d0 / (rays @ n0))[:, None]
    angles, offsets, moves = [], [], []
    for _ in range(resamples):
        pick = rng.integers(0, len(parts), len(parts))
        sample = np.vstack([parts[i] for i in pick])
        try:
            fit, _, _ = fit_plane(sample)
        except np.linalg.LinAlgError:
            continue
        n = fit.normal if fit.normal @ n0 >= 0 else -fit.normal
        d = fit.d if fit.normal @ n0 >= 0 else -fit.d
        angles.append(float(np.degrees(np.arccos(min(1.0, float(n @ n0))))))
        offsets.append(d - d0)
        x = rays * (d / (rays @ n))[:, None]
        moves.append(float(np.sqrt(np.mean(np.sum((x - x0) ** 2, axis=1)))))
    if len(angles) < 10:
        return None
    return PlaneUncertainty(float(np.sqrt(np.mean(np.square(angles)))),
                            float(np.std(offsets)), float(np.sqrt(np.mean(np.square(moves)))),
                            median)


def calibrate_laser_planes(poses: Sequence[LaserPose], board: Chessboard,
                           camera: CameraModel, n_planes: int = 2, min_poses: int = 3,
                           progress: Callable[[str], None] | None = None
                           ) -> LaserPlanesResult:
    """Light planes of an ``n_planes``-line laser from board poses; see the module.

    Parameters
    ----------
    poses : sequence of LaserPose
        Each pose's board image (its corners) and laser image (the stripes on the board)
        at one board position, (H, W) grey.
    board : Chessboard
        The board (square size, mm).
    camera : CameraModel
        The calibrated camera (intrinsics, distortion).
    n_planes : int
        The laser's light planes (the cross-line laser: 2).
    min_poses : int
        Poses that must give a board pose and every stripe.
    progress : callable, optional
        Called with a line of text as the work proceeds.

    Returns
    -------
    LaserPlanesResult
        Per plane its fit (unit normal and offset ``d`` mm in the camera frame), the RMS
        distance of its points (mm), their number and poses, its uncertainty; per pose
        the residuals; the poses skipped and why, warnings.

    Raises
    ------
    CalibrationError
        When fewer than ``min_poses`` poses give a board pose and all stripes, or when a
        plane's points lie on one line (degenerate poses).
    """
    per_plane: list[list[NDArray]] = [[] for _ in range(n_planes)]
    skipped: dict[str, str] = {}
    names: list[str] = []
    for pose in poses:
        if progress:
            progress(pose.board_name)
        size = (pose.board_image.shape[1], pose.board_image.shape[0])
        if size != camera.image_size or pose.laser_image.shape != pose.board_image.shape:
            skipped[pose.board_name] = (f"image size {size} (laser image "
                                        f"{pose.laser_image.shape[::-1]}) is not the "
                                        f"camera's {camera.image_size}")
            continue
        corners = find_corners(pose.board_image, board)
        if not corners.found:
            skipped[pose.board_name] = corners.reason
            continue
        stripes = extract_lines(pose.laser_image, n_planes)
        if len(stripes) < n_planes or any(len(s.uv) < 10 for s in stripes):
            skipped[pose.board_name] = (f"{pose.laser_name}: found {len(stripes)} of "
                                        f"{n_planes} laser stripes")
            continue
        T = board_pose(corners.uv, board, camera)
        for k, s in enumerate(stripes):
            per_plane[k].append(stripe_points_on_board(s.uv, T, camera))
        names.append(pose.board_name)
    used = len(names)
    if used < min_poses:
        detail = "; ".join(f"{k}: {v}" for k, v in skipped.items()) or "none skipped"
        raise CalibrationError(f"{used} usable board poses, at least {min_poses} are "
                               f"needed ({detail})")
    fits = []
    warnings = []
    for k, parts in enumerate(per_plane):
        pts = np.vstack(parts)
        sv = np.linalg.svd(pts - pts.mean(axis=0), compute_uv=False) / np.sqrt(len(pts))
        if sv[1] < 0.5:
            raise CalibrationError(
                f"the points of laser plane {k} lie on one line (spread {sv[1]:.2f} mm): "
                "move the board to different depths and tilts between poses")
        plane, rms, keep = fit_plane(pts)
        fits.append(PlaneFit(plane, rms, int(keep.sum()), int((~keep).sum()), len(parts),
                             plane_uncertainty(parts, plane)))
        if sv[1] < 1.0:
            warnings.append(f"laser plane {k}: the poses span only {sv[1]:.1f} mm out of "
                            "the stripe's line; the plane's tilt is poorly determined")
        u = fits[-1].uncertainty
        if u is not None and u.point_mm > NEEDED_POINT_MM:
            warnings.append(f"laser plane {k}: the triangulated point's 1σ at the working "
                            f"distance ({u.distance_mm:.0f} mm) is {u.point_mm:.4f} mm, over "
                            f"the {NEEDED_POINT_MM} mm the measurement needs: add poses at "
                            "more depths and tilts")
    per_pose = {name: tuple(
        float(np.sqrt(np.mean((per_plane[k][i] @ f.plane.normal - f.plane.d) ** 2)))
        for k, f in enumerate(fits)) for i, name in enumerate(names)}
    return LaserPlanesResult(tuple(fits), skipped, tuple(warnings), per_pose)
