"""How certain a camera calibration is, and where in the image it is weak.

The intrinsics' covariance from the calibration's own normal equations: the Jacobian of
every corner's reprojection (``cv2.projectPoints``) with respect to the shared intrinsics
(fx, fy, cx, cy, k1, k2, p1, p2, k3) and each view's pose (6 per view); the views' poses
eliminated (a Schur complement per view), the rest inverted and scaled by the residual
variance σ² = SSE / (2·corners − parameters). This is what OpenCV's
``calibrateCameraExtended`` reports as standard deviations (tested to agree), with the
correlations kept.

The projection uncertainty, after mrcal: a grid of pixels unprojected with the
calibrated camera, each such point projected again with the intrinsics perturbed within
their covariance — 1σ in px of the worst direction (the largest eigenvalue of J Σ Jᵀ,
J = ∂pixel/∂intrinsics), less what a common rotation of the camera frame explains over
the image (the board poses take that up in the calibration: a principal point moved
with a slightly turned camera projects the world the same way; mrcal fits the implied
transform likewise). A simplification of mrcal's: the rotation is fitted to the whole
image and translation is left out (the points are taken at infinity, so the figure does
not depend on the distance); the half-split check (:func:`projection_difference`
between two halves of the views, the same rotation fitted, against both halves'
predictions) shows whether it is consistent on a given set of views.

Units: px; arrays documented per function.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from calibration.errors import CalibrationError
from core.geometry.camera import CameraModel

#: the intrinsics in the order of OpenCV's Jacobian and of ``stdDeviationsIntrinsics``
NAMES = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")
#: lens models beyond the 5 coefficients: their covariance is not computed here
UNSUPPORTED = cv2.CALIB_RATIONAL_MODEL | cv2.CALIB_THIN_PRISM_MODEL | cv2.CALIB_TILTED_MODEL
#: where the seam is imaged (fractions of the width and height: u from, to, v from, to):
#: the sensor is aimed so that the groove crosses the image's middle rows
SEAM_REGION = (0.2, 0.8, 0.4, 0.6)
#: the seam's measurement needs each camera ray within this much (1σ, across the ray)
#: where the seam is, the working distance (mm): the laser's triangulated point needs the
#: same (:data:`calibration.laser_planes.NEEDED_POINT_MM`)
NEEDED_LATERAL_MM = 0.002


def needed_px(camera: CameraModel, distance_mm: float) -> float:
    """The projection 1σ (px) the measurement needs: :data:`NEEDED_LATERAL_MM` at the
    working distance ``distance_mm`` is that many pixels by the focal length (the
    shorter one; e.g. 0.16 px for the twin's 2400 px at 30 mm — a fixed threshold in
    pixels would mean a different accuracy for every lens and distance)."""
    return NEEDED_LATERAL_MM * min(camera.fx, camera.fy) / distance_mm
#: which intrinsics each cv2.CALIB_* flag holds fixed (not estimated: no uncertainty)
_FIXED = {cv2.CALIB_FIX_PRINCIPAL_POINT: ("cx", "cy"), cv2.CALIB_FIX_FOCAL_LENGTH: ("fx", "fy"),
          cv2.CALIB_ZERO_TANGENT_DIST: ("p1", "p2"), cv2.CALIB_FIX_K1: ("k1",),
          cv2.CALIB_FIX_K2: ("k2",), cv2.CALIB_FIX_K3: ("k3",)}


@dataclass(frozen=True)
class IntrinsicsCovariance:
    """``covariance`` 9×9 of :data:`NAMES` (px², zero rows and columns for the fixed
    ones), ``std`` 9 (their 1σ), ``sigma_px`` the corners' residual 1σ (px), ``dof`` the
    degrees of freedom it was estimated with."""

    covariance: NDArray[np.float64]
    std: NDArray[np.float64]
    sigma_px: float
    dof: int

    def of(self, name: str) -> float:
        return float(self.std[NAMES.index(name)])


@dataclass(frozen=True)
class ProjectionUncertainty:
    """1σ of the projection (px, worst direction) on a grid over the image: ``u`` Gu and
    ``v`` Gv (px) the grid's pixels, ``sigma_px`` Gv×Gu."""

    u: NDArray[np.float64]
    v: NDArray[np.float64]
    sigma_px: NDArray[np.float64]

    def worst_in(self, region: tuple[float, float, float, float], size: tuple[int, int]
                 ) -> float:
        """The largest 1σ (px) on the grid within ``region`` (fractions of the image
        ``size``: u from, to, v from, to)."""
        w, h = size
        cu = (self.u >= region[0] * (w - 1)) & (self.u <= region[1] * (w - 1))
        cv = (self.v >= region[2] * (h - 1)) & (self.v <= region[3] * (h - 1))
        inside = self.sigma_px[np.ix_(cv, cu)]
        return float(inside.max()) if inside.size else float(self.sigma_px.max())

    def at(self, u: float, v: float) -> float:
        """The grid's value nearest the pixel (u, v)."""
        i = int(np.argmin(np.abs(self.v - v)))
        j = int(np.argmin(np.abs(self.u - u)))
        return float(self.sigma_px[i, j])


def _free(flags: int) -> NDArray[np.bool_]:
    free = np.ones(len(NAMES), bool)
    for flag, names in _FIXED.items():
        if flags & flag:
            for n in names:
                free[NAMES.index(n)] = False
    return free


def intrinsics_covariance(object_points: NDArray, image_points: Sequence[NDArray],
                          camera: CameraModel, rvecs: Sequence[NDArray],
                          tvecs: Sequence[NDArray], flags: int = 0) -> IntrinsicsCovariance:
    """The covariance of the intrinsics (see the module) from the board's corners
    ``object_points`` C×3 (mm), each view's detected corners ``image_points`` (C×2 px)
    and pose (``rvecs``, ``tvecs``, as cv2.calibrateCamera returns them) and the
    calibrated ``camera`` (5 distortion coefficients); ``flags`` the calibration's."""
    if flags & UNSUPPORTED:
        raise CalibrationError("the uncertainty is computed for the 5-coefficient lens "
                               "model only (no rational, thin-prism or tilted model)")
    K, dist = camera.K, np.zeros(5)
    dist[:min(5, camera.dist.size)] = camera.dist.reshape(-1)[:5]
    free = _free(flags)
    obj = np.asarray(object_points, np.float64).reshape(-1, 3)
    A = np.zeros((9, 9))  # the intrinsics' block, views eliminated
    sse, n_obs = 0.0, 0
    for uv, r, t in zip(image_points, rvecs, tvecs, strict=True):
        proj, jac = cv2.projectPoints(obj, np.asarray(r, np.float64), np.asarray(t, np.float64),
                                      K, dist)
        res = proj.reshape(-1, 2) - np.asarray(uv, np.float64).reshape(-1, 2)
        sse += float(np.sum(res**2))
        n_obs += res.size
        Je, Ji = jac[:, :6], jac[:, 6:15]  # pose (rvec, tvec); fx fy cx cy k1 k2 p1 p2 k3
        Ji = Ji * free  # a fixed parameter does not move
        Aee, Aei, Aii = Je.T @ Je, Je.T @ Ji, Ji.T @ Ji
        A += Aii - Aei.T @ np.linalg.solve(Aee, Aei)
    n_params = int(free.sum()) + 6 * len(image_points)
    dof = n_obs - n_params
    if dof <= 0:
        raise CalibrationError(f"{n_obs} corner coordinates for {n_params} parameters: "
                               "too few views for an uncertainty")
    sigma2 = sse / dof
    cov = np.zeros((9, 9))
    idx = np.flatnonzero(free)
    try:
        cov[np.ix_(idx, idx)] = np.linalg.inv(A[np.ix_(idx, idx)]) * sigma2
    except np.linalg.LinAlgError:
        raise CalibrationError("the views do not determine the intrinsics (singular "
                               "normal equations): add views tilted and across the image"
                               ) from None
    return IntrinsicsCovariance(cov, np.sqrt(np.maximum(np.diag(cov), 0.0)),
                                float(np.sqrt(sigma2)), dof)


def grid(camera: CameraModel, cells: tuple[int, int] = (16, 12)
         ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Pixel centres of a ``cells`` (across, down) grid spanning the image, edge to edge."""
    w, h = camera.image_size
    return np.linspace(0.0, w - 1.0, cells[0]), np.linspace(0.0, h - 1.0, cells[1])


def _points_at(camera: CameraModel, u: NDArray, v: NDArray) -> NDArray[np.float64]:
    """The grid's pixels unprojected (z = 1 rays, camera frame), Gv·Gu×3."""
    uu, vv = np.meshgrid(u, v)
    rays = camera.rays(np.stack([uu.ravel(), vv.ravel()], axis=1))
    return rays / rays[:, 2:3]


def _jacobians(camera: CameraModel, X: NDArray[np.float64]
               ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """∂pixel/∂intrinsics (2G×9) and ∂pixel/∂rotation of the camera frame (2G×3) at the
    points X (G×3, camera frame)."""
    dist = np.zeros(5)
    dist[:min(5, camera.dist.size)] = camera.dist.reshape(-1)[:5]
    _, jac = cv2.projectPoints(X, np.zeros(3), np.zeros(3), camera.K, dist)
    return jac[:, 6:15], jac[:, 0:3]


def _without_rotation(R: NDArray[np.float64], fitted: NDArray[np.bool_] | None = None
                      ) -> NDArray[np.float64]:
    """The projector (2G×2G) removing what a common rotation of the camera frame explains
    over the grid points ``fitted`` (G; all by default): the board poses take it up in a
    calibration, and mrcal's diffs fit it likewise over where the boards were."""
    W = np.ones(len(R)) if fitted is None else np.repeat(np.asarray(fitted, float), 2)
    if not W.any():
        W = np.ones(len(R))
    RW = R * W[:, None]
    return np.eye(len(R)) - R @ np.linalg.pinv(RW.T @ R) @ RW.T


def covered(u: NDArray, v: NDArray, observed_uv: NDArray | None) -> NDArray[np.bool_] | None:
    """The grid points (Gv·Gu) within one grid cell of an observed corner (N×2 px)."""
    if observed_uv is None or not len(observed_uv):
        return None
    from scipy.spatial import cKDTree

    uu, vv = np.meshgrid(u, v)
    reach = max(float(u[1] - u[0]) if len(u) > 1 else 1.0,
                float(v[1] - v[0]) if len(v) > 1 else 1.0)
    d, _ = cKDTree(np.asarray(observed_uv, float).reshape(-1, 2)).query(
        np.stack([uu.ravel(), vv.ravel()], axis=1))
    return d <= reach


def projection_uncertainty(camera: CameraModel, cov: IntrinsicsCovariance,
                           cells: tuple[int, int] = (16, 12),
                           observed_uv: NDArray | None = None) -> ProjectionUncertainty:
    """1σ of the projection over the image (see the module); the camera frame's rotation
    fitted over the grid points near the ``observed_uv`` corners (N×2 px; all points
    when None)."""
    u, v = grid(camera, cells)
    J, R = _jacobians(camera, _points_at(camera, u, v))
    PJ = _without_rotation(R, covered(u, v, observed_uv)) @ J
    S = (PJ @ cov.covariance @ PJ.T).reshape(len(u) * len(v), 2, len(u) * len(v), 2)
    blocks = np.einsum("iaib->iab", S)  # each point's own 2×2
    worst = np.linalg.eigvalsh(blocks)[:, -1]
    return ProjectionUncertainty(u, v, np.sqrt(np.maximum(worst, 0.0)).reshape(len(v), len(u)))


def projection_difference(a: CameraModel, b: CameraModel, cells: tuple[int, int] = (16, 12),
                          observed_uv: NDArray | None = None) -> NDArray[np.float64]:
    """How far (px) two calibrations of one camera put the same point: each grid pixel
    unprojected with ``a`` and projected with ``b``, less the common rotation of the
    camera frame that best explains the differences near ``observed_uv`` (Gv×Gu)."""
    u, v = grid(a, cells)
    X = _points_at(a, u, v)
    uu, vv = np.meshgrid(u, v)
    uv = np.stack([uu.ravel(), vv.ravel()], axis=1)
    _, R = _jacobians(a, X)
    P = _without_rotation(R, covered(u, v, observed_uv))
    d = (P @ (b.project(X) - uv).reshape(-1)).reshape(-1, 2)
    return np.linalg.norm(d, axis=1).reshape(len(v), len(u))


def uncertainty_document(cov: IntrinsicsCovariance, projection: ProjectionUncertainty
                         ) -> dict[str, object]:
    """The optional quality keys a calibration file carries (``docs/formats.md``):
    ``intrinsics_std`` (name → 1σ, px for fx fy cx cy, unitless for the distortion; the
    estimated ones only), ``residual_px`` and ``projection_uncertainty_px`` (the grid's
    ``u``, ``v`` and ``sigma`` Gv×Gu, px)."""
    free = cov.std > 0
    return {"intrinsics_std": {n: float(f"{s:.6g}") for n, s, f in zip(NAMES, cov.std, free,
                                                                          strict=True) if f},
            "residual_px": round(cov.sigma_px, 5),
            "projection_uncertainty_px": {
                "u": [round(float(x), 2) for x in projection.u],
                "v": [round(float(x), 2) for x in projection.v],
                "sigma": [[round(float(x), 4) for x in row] for row in projection.sigma_px]}}
