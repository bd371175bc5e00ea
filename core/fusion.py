"""Fusion of the 2D groove with the laser point cloud: the seam in 3D with its normal.

For a groove pixel, the camera ray is intersected with the surface fitted to the laser
points near it, each weighted by a Gaussian of its distance to the ray (the paper's
Eqs. 6-14: weighted centroid and covariance, the smallest eigenvector is the normal).

Improvements over the paper (``FusionParams()``; ``FusionParams.paper()`` is the
baseline): the laser points of the laser frames around the LED frame (k ± 1 and k ± 3),
moved into the LED frame's camera coordinates with the stage positions
(:func:`motion_compensate`, :func:`laser_near`: the workpiece moves ~1.3 mm between
frames at 2300 mm/min and 30 fps), so that the support around each ray is dense and
nearly symmetric and a small Gaussian support can be used where the surface curves;
points at the gap's edges (biased) and off the plane (robust refits) are left out; a
pixel needs enough weight close to its ray; the normal at each ray point comes from a
linear normal field fitted to the neighbouring plane fits (a plane's normal belongs to
its weighted centroid, which one-sided support moves off the ray on curved parts).

All points and normals are in the camera frame of the LED frame, in mm; normals point
out of the material, toward the camera.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from core import transforms
from core.calibfile import Calibration
from core.groove import GrooveDetection
from core.laser import LaserPoints


@dataclass(frozen=True)
class FusionParams:
    sigma_mm: float = 0.6  # Gaussian weight of a laser point by its distance to the ray
    support_mm: float = 3.0  # points farther from the ray are ignored (and beyond 3σ)
    min_points: int = 12
    min_weight: float = 10.0  # sum of weights a pixel needs: points close to its ray
    normal_field_mm: float | None = 3.0  # radius of the normal-field fit (None: off)
    pixel_step: int = 32  # evaluate a groove pixel every n px along u (0.4 mm)
    min_spread_mm: float = 0.25  # the points must span a surface, not a line
    robust_iterations: int = 1  # refits without the points off the plane
    min_outlier_mm: float = 0.02  # never call a point within this of the plane an outlier
    groove_clearance_px: float = 6.0  # laser points this close to the groove are dropped

    @classmethod
    def paper(cls) -> FusionParams:
        """The paper's Gaussian-weighted plane fit."""
        return cls(sigma_mm=0.8, support_mm=2.5, min_weight=0.0, robust_iterations=0,
                   groove_clearance_px=0.0, normal_field_mm=None)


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


def _normal_field(centroids: NDArray, normals: NDArray, at: NDArray, weight: NDArray,
                  radius: float, ridge: float = 0.05) -> NDArray[np.float64]:
    """Normals at the points ``at`` from a linear normal field fitted to the plane fits.

    A plane fit's normal is the surface normal at its weighted centroid, not at the ray's
    intersection; on a curved surface with one-sided support the two differ (by
    offset / radius). Fitting n(c) ≈ a + B (c − X_j) to the fits within ``radius`` mm and
    taking a evaluates the normal field at X_j itself (and averages the noise).
    """
    out = normals.copy()
    if len(normals) < 6:
        return out
    # all pixels at once: K[i, j] weights fit i in the neighbourhood of point j
    dist = np.linalg.norm(centroids[:, None, :] - at[None, :, :], axis=2)  # M×M
    K = np.where(dist <= radius, weight[:, None], 0.0)
    enough = (K > 0).sum(axis=0) >= 6
    D = centroids[:, None, :] - at[None, :, :]  # M×M×3, centroid i relative to point j
    A = np.concatenate([np.ones(D.shape[:2] + (1,)), D], axis=2)  # M×M×4
    lhs = np.einsum("ij,ija,ijb->jab", K, A, A)  # M×4×4
    lhs += ridge * K.sum(axis=0)[:, None, None] * np.diag([0.0, 1.0, 1.0, 1.0])
    rhs = np.einsum("ij,ija,ic->jac", K, A, normals)  # M×4×3
    ok = np.flatnonzero(enough)
    if ok.size == 0:
        return out
    coef = np.linalg.solve(lhs[ok], rhs[ok])  # k×4×3
    n = coef[:, 0, :]
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    sign = np.where(np.einsum("ij,ij->i", n, normals[ok]) < 0, -1.0, 1.0)
    out[ok] = n * sign[:, None]
    return out


def _robust_planes(P: NDArray, d2: NDArray, near: NDArray, sigma: float, p: FusionParams
                   ) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Gaussian-weighted plane per ray (weights from squared ray distances ``d2``, N×M),
    refitted without the points off the plane (stripe ends biased by the gap, specks).
    Returns centroids, eigenvalues, eigenvectors and weight sums."""
    W = np.where(near & (d2 <= (3.0 * sigma) ** 2), np.exp(-0.5 * d2 / sigma**2), 0.0)
    c, evals, evecs, wsum = _weighted_planes(P, W)
    for _ in range(p.robust_iterations):
        n0 = evecs[:, :, 0]
        resid = P @ n0.T - np.einsum("ij,ij->i", n0, c)[None, :]
        limit = np.maximum(3.0 * np.sqrt(np.maximum(evals[:, 0], 0.0)), p.min_outlier_mm)
        W = np.where(np.abs(resid) <= limit[None, :], W, 0.0)
        c, evals, evecs, wsum = _weighted_planes(P, W)
    return c, evals, evecs, wsum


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
    # one undistortion for the pixels and the ends of their gap widths
    end0, end1 = _gap_ends(groove, pick)
    all_rays = cam.rays(np.concatenate([px[pick], end0, end1]))
    rays, ends0, ends1 = np.split(all_rays, 3)
    P = laser.points_cam
    radius_px = 1.2 * p.support_mm * cam.fx / float(np.median(P[:, 2]))
    # a pinhole projection (distortion is a few px at most here) drops the points far
    # from the groove before the exact projection of the rest
    with np.errstate(divide="ignore", invalid="ignore"):
        u0 = cam.fx * P[:, 0] / P[:, 2] + cam.cx
        v0 = cam.fy * P[:, 1] / P[:, 2] + cam.cy
    band = np.abs(v0 - np.interp(u0, px[:, 0], px[:, 1])) <= radius_px + 20.0
    band &= (u0 >= px[0, 0] - radius_px - 20.0) & (u0 <= px[-1, 0] + radius_px + 20.0)
    P = P[band]
    if len(P) < p.min_points:
        return SeamPoints.failed(f"too few laser points near the groove ({len(P)})")
    uv = cam.project(P)
    # the groove is a function of u: each point's offset across it, from the groove's v
    # at the point's column (foreshortened by the groove's slope)
    v_groove = np.interp(uv[:, 0], px[:, 0], px[:, 1], left=np.nan, right=np.nan)
    slope = np.gradient(px[:, 1], px[:, 0]) if len(px) > 1 else np.zeros(1)
    across = np.abs(uv[:, 1] - v_groove) / np.sqrt(1.0 + np.interp(uv[:, 0], px[:, 0],
                                                                    slope) ** 2)
    # stripe points at the gap's edges are biased (the gap swallows part of the stripe's
    # profile): only points clear of the groove, and within the support of its rays
    clearance = p.groove_clearance_px + 0.5 * np.nan_to_num(groove.median_width_px) \
        if p.groove_clearance_px > 0 else -1.0
    keep = (across > clearance) & (across <= radius_px)
    P, uv = P[keep], uv[keep]
    if len(P) < p.min_points:
        return SeamPoints.failed(f"too few laser points near the groove ({len(P)})")
    # the pixels with enough points within the support radius (counted along u)
    u_sorted = np.sort(uv[:, 0])
    u_pick = px[pick, 0]
    count = (np.searchsorted(u_sorted, u_pick + radius_px, side="right")
             - np.searchsorted(u_sorted, u_pick - radius_px, side="left"))
    supported = count >= p.min_points
    if not np.any(supported):
        return SeamPoints.failed("no groove pixel has enough laser points near its ray")
    pick, rays = pick[supported], rays[supported]
    ends0, ends1 = ends0[supported], ends1[supported]
    inside = (uv[:, 0] >= px[pick, 0].min() - radius_px) & (uv[:, 0] <= px[pick, 0].max()
                                                              + radius_px)
    P = P[inside]
    proj = P @ rays.T  # N×M: distance² of each point to each ray is |P|² − (P·r)²
    d2 = np.maximum(np.einsum("ij,ij->i", P, P)[:, None] - proj**2, 0.0)
    near = d2 <= p.support_mm**2
    ok = near.sum(axis=0) >= p.min_points
    if not np.any(ok):
        return SeamPoints.failed("no groove pixel has enough laser points near its ray")
    pick, rays, d2, near = pick[ok], rays[ok], d2[:, ok], near[:, ok]
    ends0, ends1 = ends0[ok], ends1[ok]
    c, evals, evecs, wsum = _robust_planes(P, d2, near, p.sigma_mm, p)
    spread = np.sqrt(np.maximum(evals[:, 1], 0.0))
    good = (spread >= p.min_spread_mm) & (wsum >= p.min_weight)
    n = evecs[:, :, 0]
    n = n * np.where(np.einsum("ij,ij->i", n, c) > 0, -1.0, 1.0)[:, None]  # toward camera
    denom = np.einsum("ij,ij->i", n, rays)
    good &= np.abs(denom) > 1e-6
    t = np.einsum("ij,ij->i", n, c) / np.where(good, denom, 1.0)
    X = t[:, None] * rays
    rms = np.sqrt(np.maximum(evals[:, 0], 0.0))
    if not np.any(good):
        return SeamPoints.failed("the laser points near the groove do not span a surface "
                                 "(a single stripe)")
    pick, X, normals, rms, wsum = pick[good], X[good], n[good], rms[good], wsum[good]
    if p.normal_field_mm:
        normals = _normal_field(c[good], normals, X, wsum, p.normal_field_mm)
    widths = _gap_widths(groove.width_px[pick], ends0[good], ends1[good], X, normals)
    centre = int(np.argmin(np.abs(px[pick, 0] - cam.cx)))
    return SeamPoints(True, X, normals, px[pick], wsum, rms, widths, centre)


def _gap_ends(groove: GrooveDetection, pick: NDArray) -> tuple[NDArray, NDArray]:
    """The two pixels half a gap width to either side of each picked groove pixel,
    across the groove (the pixel itself where the width was not measured)."""
    px = groove.pixels
    tangent = np.gradient(px, axis=0) if len(px) > 1 else np.array([[1.0, 0.0]])
    t = tangent[pick] / np.maximum(np.linalg.norm(tangent[pick], axis=1, keepdims=True), 1e-9)
    m = np.stack([-t[:, 1], t[:, 0]], axis=1)
    half = 0.5 * np.nan_to_num(groove.width_px[pick])[:, None] * m
    return px[pick] - half, px[pick] + half


def _gap_widths(width_px: NDArray, e0: NDArray, e1: NDArray, X: NDArray, normals: NDArray
                ) -> NDArray[np.float64]:
    """Gap width (mm): the rays ``e0``, ``e1`` through the two ends of the groove's width
    met with the local surface plane (through X, normal n) at each fused point."""
    k = np.einsum("ij,ij->i", normals, X)
    q0 = e0 * (k / np.einsum("ij,ij->i", e0, normals))[:, None]
    q1 = e1 * (k / np.einsum("ij,ij->i", e1, normals))[:, None]
    return np.where(np.isfinite(width_px), np.linalg.norm(q1 - q0, axis=1), np.nan)


def laser_near(frames: list[tuple[LaserPoints, ArrayLike]], calibration: Calibration,
               stage_led: ArrayLike) -> LaserPoints:
    """The laser points of several laser frames, each given with its stage position,
    moved into the camera frame of an LED frame at ``stage_led`` and merged."""
    return LaserPoints.concat([motion_compensate(points, calibration, stage, stage_led)
                               for points, stage in frames])


def to_workpiece(points_cam: NDArray, normals_cam: NDArray, calibration: Calibration,
                 stage: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Map camera-frame points and normals of a frame at ``stage`` into the workpiece
    frame: ``P_work = T_world_camera · P_C − s``."""
    s = np.zeros(3)
    st = np.asarray(stage, dtype=np.float64).reshape(-1)
    s[: st.size] = st
    T = calibration.T_world_camera
    return transforms.apply(T, points_cam) - s, transforms.rotate(T, normals_cam)
