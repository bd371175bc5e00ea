"""Fusion of the 2D groove with the laser point cloud: the seam in 3D with its normal.

For a groove pixel, the camera ray is intersected with the surface fitted to the laser
points near it, each weighted by a Gaussian of its distance to the ray (the paper's
Eqs. 6-14: weighted centroid and covariance, the smallest eigenvector is the normal).

Improvements over the paper (``FusionParams()``; ``FusionParams.paper()`` is the
baseline): laser points of the laser frames before *and* after the LED frame, moved into
the LED frame's camera coordinates with the stage positions (:func:`motion_compensate`:
the workpiece moves ~1.3 mm between frames at 2300 mm/min and 30 fps), and a local
quadric instead of a plane where the surface curves.

All points and normals are in the camera frame of the LED frame, in mm; normals point
out of the material, toward the camera.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from core import transforms
from core.calibfile import Calibration
from core.groove import GrooveDetection
from core.laser import LaserPoints
from core.scoring import polyline_distance


@dataclass(frozen=True)
class FusionParams:
    sigma_mm: float = 0.8  # Gaussian weight of a laser point by its distance to the ray
    support_mm: float = 2.5  # points farther from the ray are ignored
    min_points: int = 12
    quadric: bool = False  # local quadric refinement where the surface curves (experimental)
    pixel_step: int = 8  # evaluate every n-th groove pixel (px along u)
    min_spread_mm: float = 0.25  # the points must span a surface, not a line
    curved_rms_mm: float = 0.006  # plane residual above which a quadric is fitted
    quadric_reg: float = 1e-2  # ridge weight on the quadric's curvature terms
    robust_iterations: int = 2  # refits without the points off the plane
    min_outlier_mm: float = 0.02  # never call a point within this of the plane an outlier
    groove_clearance_px: float = 6.0  # laser points this close to the groove are dropped

    @classmethod
    def paper(cls) -> FusionParams:
        """The paper's Gaussian-weighted plane fit."""
        return cls(quadric=False, robust_iterations=0, groove_clearance_px=0.0)


@dataclass(frozen=True)
class SeamPoints:
    """Fused seam points of one LED frame (camera frame of that frame, mm).

    ``points_cam`` N×3, ``normals_cam`` N×3 unit (toward the camera), ``pixels`` N×2 the
    groove pixels they belong to, ``weight`` N (sum of Gaussian weights), ``residual_mm``
    N (weighted RMS distance of the laser points from the fitted surface), ``width_mm`` N
    (gap width; NaN where the groove width was not measured), ``centre`` the index of
    the point nearest the image centre column (−1 if none). ``valid`` False with a
    ``reason`` when no groove pixel had laser support.
    """

    valid: bool
    points_cam: NDArray[np.float64]
    normals_cam: NDArray[np.float64]
    pixels: NDArray[np.float64]
    weight: NDArray[np.float64]
    residual_mm: NDArray[np.float64]
    width_mm: NDArray[np.float64]
    centre: int = -1
    reason: str = ""

    def __len__(self) -> int:
        return len(self.points_cam)

    @staticmethod
    def failed(reason: str) -> SeamPoints:
        z2, z3, z1 = np.zeros((0, 2)), np.zeros((0, 3)), np.zeros(0)
        return SeamPoints(False, z3, z3.copy(), z2, z1, z1.copy(), z1.copy(), -1, reason)


def motion_compensate(points: LaserPoints, calibration: Calibration, stage_laser: ArrayLike,
                      stage_led: ArrayLike) -> LaserPoints:
    """Move laser points seen at stage position ``stage_laser`` into the camera frame of
    a frame taken at ``stage_led`` (the workpiece moved by the stage difference).

    ``P_work = T_world_camera · P_C − s`` holds for both frames, so
    ``P_C' = T_world_camera⁻¹ · (T_world_camera · P_C + s_led − s_laser)``.
    """
    ds = np.zeros(3)
    diff = np.asarray(stage_led, dtype=np.float64) - np.asarray(stage_laser, dtype=np.float64)
    ds[: diff.size] = diff
    R = calibration.T_world_camera[:3, :3]
    shift_cam = R.T @ ds  # a pure translation, expressed in the camera frame
    return LaserPoints(points.points_cam + shift_cam, points.plane, points.uv)


def _quadric(P: NDArray, w: NDArray, ray: NDArray, c: NDArray, frame: NDArray,
             t: float, reg_weight: float) -> tuple[NDArray, NDArray, float]:
    """Refine a plane solution with a local quadric height field over the plane.

    ``frame`` columns: (normal, minor axis, major axis) of the weighted point cloud;
    ``t`` the ray parameter of the plane intersection. Returns (point, normal, rms).
    """
    n, e2, e1 = frame[:, 0], frame[:, 1], frame[:, 2]
    D = P - c
    a, b, hgt = D @ e1, D @ e2, D @ n
    A = np.stack([np.ones_like(a), a, b, a * a, a * b, b * b], axis=1)
    wsum = w.sum()
    Aw = A * w[:, None]
    reg = np.diag([0.0, 0.0, 0.0, reg_weight, reg_weight, reg_weight]) * wsum
    q = np.linalg.solve(Aw.T @ A + reg, Aw.T @ hgt)
    rms = float(np.sqrt(np.sum(w * (hgt - A @ q) ** 2) / wsum))

    def height(tt: float) -> tuple[float, float, float, float]:
        d = tt * ray - c
        aa, bb = d @ e1, d @ e2
        h = q[0] + q[1] * aa + q[2] * bb + q[3] * aa * aa + q[4] * aa * bb + q[5] * bb * bb
        return d @ n - h, q[1] + 2 * q[3] * aa + q[4] * bb, q[2] + q[4] * aa + 2 * q[5] * bb, 0.0

    for _ in range(6):  # Newton on f(t) = n·(t·r − c) − h(a(t), b(t))
        f, ga, gb, _unused = height(t)
        df = ray @ n - ga * (ray @ e1) - gb * (ray @ e2)
        if abs(df) < 1e-9:
            break
        t -= f / df
    _f, ga, gb, _unused = height(t)
    normal = n - ga * e1 - gb * e2
    normal /= np.linalg.norm(normal)
    if normal @ ray > 0:
        normal = -normal
    return t * ray, normal, rms


def _weighted_planes(P: NDArray, W: NDArray) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Weighted centroid, covariance eigenvalues (ascending) and eigenvectors of the
    points ``P`` (N×3) for each weight column of ``W`` (N×M): the paper's Eqs. 6-14."""
    wsum = np.maximum(W.sum(axis=0), 1e-12)
    c = (W.T @ P) / wsum[:, None]
    # weighted second moments from the 6 distinct products (one matrix product)
    ii, jj = np.array([0, 0, 0, 1, 1, 2]), np.array([0, 1, 2, 1, 2, 2])
    m6 = (W.T @ (P[:, ii] * P[:, jj])) / wsum[:, None]
    S = np.empty((len(wsum), 3, 3))
    S[:, ii, jj] = m6
    S[:, jj, ii] = m6
    S -= c[:, :, None] * c[:, None, :]
    evals, evecs = np.linalg.eigh(S)
    return c, evals, evecs, wsum


def fuse(groove: GrooveDetection, laser: LaserPoints, calibration: Calibration,
         params: FusionParams | None = None) -> SeamPoints:
    """3D seam points for the groove pixels that have laser support (camera frame).

    ``laser`` must already be in the LED frame's camera coordinates (see
    :func:`motion_compensate`). Evaluates every ``pixel_step``-th px of the groove and
    always the pixel nearest the image centre column. A pixel whose nearby laser points
    do not span a surface (e.g. one stripe only: a line) gets no point.
    """
    p = params or FusionParams()
    if not groove.valid:
        return SeamPoints.failed(f"no groove: {groove.reason}")
    if len(laser) < p.min_points:
        return SeamPoints.failed(f"too few laser points ({len(laser)})")
    cam = calibration.camera
    px = groove.pixels
    spacing = float(np.median(np.diff(px[:, 0]))) if len(px) > 1 else 1.0
    step = max(int(round(p.pixel_step / max(spacing, 1e-9))), 1)
    centre_idx = int(np.argmin(np.abs(px[:, 0] - cam.cx)))
    pick = np.unique(np.r_[np.arange(0, len(px), step), centre_idx])
    rays = cam.rays(px[pick])
    P = laser.points_cam
    uv = cam.project(P)
    if p.groove_clearance_px > 0:
        # stripe points at the gap's edges are biased (the gap swallows part of the
        # stripe's profile): keep only points clear of the groove in this image
        clear = polyline_distance(uv, px) > p.groove_clearance_px + 0.5 * np.nan_to_num(
            groove.median_width_px)
        P, uv = P[clear], uv[clear]
        if len(P) < p.min_points:
            return SeamPoints.failed(f"too few laser points clear of the groove ({len(P)})")
    # cheap image-space preselection: the pixels with enough points within the support
    # radius (in px at the points' depth), and only the points near those pixels
    radius_px = 1.2 * p.support_mm * cam.fx / float(np.median(P[:, 2]))
    tree = cKDTree(uv)
    supported = tree.query_ball_point(px[pick], r=radius_px, return_length=True) >= p.min_points
    if not np.any(supported):
        return SeamPoints.failed("no groove pixel has enough laser points near its ray")
    pick, rays = pick[supported], rays[supported]
    dist_px, _ = cKDTree(px[pick]).query(uv)
    P = P[dist_px <= radius_px]
    proj = P @ rays.T  # N×M: distance² of each point to each ray is |P|² − (P·r)²
    d2 = np.maximum(np.einsum("ij,ij->i", P, P)[:, None] - proj**2, 0.0)
    near = d2 <= p.support_mm**2
    ok = near.sum(axis=0) >= p.min_points
    if not np.any(ok):
        return SeamPoints.failed("no groove pixel has enough laser points near its ray")
    pick, rays, d2, near = pick[ok], rays[ok], d2[:, ok], near[:, ok]
    W = np.where(near, np.exp(-0.5 * d2 / p.sigma_mm**2), 0.0)  # N×M
    c, evals, evecs, wsum = _weighted_planes(P, W)
    for _ in range(p.robust_iterations):
        # drop points off the fitted plane (stripe ends biased by the gap, specks)
        n0 = evecs[:, :, 0]
        resid = P @ n0.T - np.einsum("ij,ij->i", n0, c)[None, :]
        limit = np.maximum(3.0 * np.sqrt(np.maximum(evals[:, 0], 0.0)), p.min_outlier_mm)
        W = np.where(np.abs(resid) <= limit[None, :], W, 0.0)
        c, evals, evecs, wsum = _weighted_planes(P, W)
    near = W > 0
    spread = np.sqrt(np.maximum(evals[:, 1], 0.0))
    good = spread >= p.min_spread_mm
    n = evecs[:, :, 0]
    n = n * np.where(np.einsum("ij,ij->i", n, c) > 0, -1.0, 1.0)[:, None]  # toward camera
    denom = np.einsum("ij,ij->i", n, rays)
    good &= np.abs(denom) > 1e-6
    t = np.einsum("ij,ij->i", n, c) / np.where(good, denom, 1.0)
    X = t[:, None] * rays
    rms = np.sqrt(np.maximum(evals[:, 0], 0.0))
    normals = n.copy()
    if p.quadric:
        for j in np.flatnonzero(good & (rms > p.curved_rms_mm)):
            sel = np.flatnonzero(near[:, j])
            X[j], normals[j], rms[j] = _quadric(P[sel], W[sel, j], rays[j], c[j], evecs[j],
                                                 float(t[j]), p.quadric_reg)
    if not np.any(good):
        return SeamPoints.failed("the laser points near the groove do not span a surface "
                                 "(a single stripe)")
    pick, X, normals, rays, rms, wsum = pick[good], X[good], normals[good], rays[good], \
        rms[good], wsum[good]
    widths = _gap_widths(groove, pick, X, normals, cam)
    centre = int(np.argmin(np.abs(px[pick, 0] - cam.cx)))
    return SeamPoints(True, X, normals, px[pick], wsum, rms, widths, centre)


def _gap_widths(groove: GrooveDetection, pick: NDArray, X: NDArray, normals: NDArray,
                cam) -> NDArray[np.float64]:
    """Gap width (mm): the groove's width across it, back-projected onto the local
    surface plane at each fused point."""
    px = groove.pixels
    tangent = np.gradient(px, axis=0) if len(px) > 1 else np.array([[1.0, 0.0]])
    t = tangent[pick] / np.maximum(np.linalg.norm(tangent[pick], axis=1, keepdims=True), 1e-9)
    m = np.stack([-t[:, 1], t[:, 0]], axis=1)
    wpx = groove.width_px[pick]
    half = 0.5 * np.nan_to_num(wpx)[:, None] * m
    ends = cam.rays(np.concatenate([px[pick] - half, px[pick] + half]))
    e0, e1 = ends[: len(pick)], ends[len(pick):]
    k = np.einsum("ij,ij->i", normals, X)
    q0 = e0 * (k / np.einsum("ij,ij->i", e0, normals))[:, None]
    q1 = e1 * (k / np.einsum("ij,ij->i", e1, normals))[:, None]
    return np.where(np.isfinite(wpx), np.linalg.norm(q1 - q0, axis=1), np.nan)


def to_workpiece(points_cam: NDArray, normals_cam: NDArray, calibration: Calibration,
                 stage: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Map camera-frame points and normals of a frame at ``stage`` into the workpiece
    frame: ``P_work = T_world_camera · P_C − s``."""
    s = np.zeros(3)
    st = np.asarray(stage, dtype=np.float64).reshape(-1)
    s[: st.size] = st
    T = calibration.T_world_camera
    return transforms.apply(T, points_cam) - s, transforms.rotate(T, normals_cam)
