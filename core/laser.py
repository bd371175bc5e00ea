"""Laser frames: sub-pixel centres of the cross-line laser's stripes, and triangulation.

:func:`extract_stripes` samples every ``column_step``-th column, takes the two brightest
peaks of each column, refines each to a sub-pixel centre (intensity-weighted centroid
above half the peak, which is exact for saturated, flat-topped stripes as well) and
assigns each peak to a light plane from the calibration: a Hough search restricted to
directions near the plane's expected image direction finds that plane's stripe and seeds
a quadratic fit with shrinking tolerance (stripes bend on curved parts), whose inliers
are the stripe. Peaks that fit neither stripe — speckle, stray reflections — are
dropped, and so are the points where the two stripes cross (merged profiles); where the
gap swallows the light there is simply no peak. Never the order of detection decides
the plane.

:func:`triangulate` intersects each centre's camera ray with its plane,
``Q = d / (nᵀS) · S`` (camera frame, mm).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from core.calibfile import Calibration
from core.columns import every_other_row


@dataclass(frozen=True)
class StripeParams:
    column_step: int = 4
    min_peak: float = 40.0  # DN (8-bit scale) a stripe peak must reach
    min_relative_peak: float = 0.3  # … and this fraction of the frame's stripe level
    separation_px: int = 12  # rows between the two peaks of a column
    window: int = 10  # half window of the centroid (rows)
    angle_range_deg: float = 25.0  # search around each plane's expected image direction
    hough_rho_px: float = 4.0
    fit_tolerance_px: float = 3.0  # final inlier distance to a stripe's fitted curve


@dataclass(frozen=True)
class Stripe:
    """One stripe: centres ``uv`` (N×2 px, ordered by u), their peak ``intensity`` and the
    index of the calibration's light plane it belongs to."""

    plane: int
    uv: NDArray[np.float64]
    intensity: NDArray[np.float64]


@dataclass(frozen=True)
class StripeSet:
    """The stripes of one laser frame, one per light plane (possibly empty), and why a
    plane has no stripe (``reasons[plane]``)."""

    stripes: tuple[Stripe, ...]
    reasons: dict[int, str] = field(default_factory=dict)

    @property
    def count(self) -> int:
        return int(sum(len(s.uv) for s in self.stripes))


def expected_slopes(calibration: Calibration) -> NDArray[np.float64]:
    """Image slope dv/du of each plane's stripe on a surface facing the camera.

    On a plane of constant depth the stripe satisfies n_x·x + n_y·y = const in
    normalized coordinates x = (u − cx)/fx, y = (v − cy)/fy, so its image direction is
    (du, dv) = (−n_y·fx, n_x·fy).
    """
    cam = calibration.camera
    out = []
    for plane in calibration.laser_planes:
        n = plane.normal
        du, dv = -n[1] * cam.fx, n[0] * cam.fy
        out.append(dv / du if abs(du) > 1e-9 else np.inf)
    return np.array(out)


def _polyfit(x: np.ndarray, y: np.ndarray, deg: int) -> np.ndarray:
    """Least-squares polynomial (highest power first, as numpy's), centred for
    conditioning: returns (coefficients, centre) packed as an array [centre, c_deg..c_0]."""
    x0 = float(x.mean()) if x.size else 0.0
    V = np.vander(x - x0, deg + 1)
    # normal equations: a (deg+1)² solve (x is centred, and a few hundred px wide)
    coef = np.linalg.solve(V.T @ V + 1e-9 * np.eye(deg + 1), V.T @ y)
    return np.r_[x0, coef]


def _polyval(packed: np.ndarray, x: np.ndarray) -> np.ndarray:
    x0, coef = packed[0], packed[1:]
    out = np.zeros_like(np.asarray(x, dtype=np.float64))
    for c in coef:
        out = out * (x - x0) + c
    return out


def _polyslope(packed: np.ndarray, x: np.ndarray) -> np.ndarray:
    x0, coef = packed[0], packed[1:]
    deg = coef.size - 1
    return _polyval(np.r_[x0, coef[:-1] * np.arange(deg, 0, -1)], x) if deg > 0 else \
        np.zeros_like(np.asarray(x, dtype=np.float64))


def _column_peaks(image: np.ndarray, cols: np.ndarray, p: StripeParams
                  ) -> tuple[np.ndarray, ...]:
    """Two brightest, separated peaks per sampled column: (index into ``cols``, centre
    row, peak value).

    The peaks are searched on every other row (a stripe is several pixels wide), their
    centroids computed on the full-resolution column around them.
    """
    h = image.shape[0]
    n = cols.size
    work = every_other_row(image, cols)  # n × h/2, one row per column (a copy)
    idx = np.arange(n)
    out_c, out_v, out_i = [], [], []
    win_half = p.window
    offs = np.arange(-win_half, win_half + 1)
    sep = np.arange(-(p.separation_px // 2), p.separation_px // 2 + 1)
    for _ in range(2):
        r2 = np.argmax(work, axis=1)
        rows = np.clip(2 * r2, 0, h - 1)
        win = np.clip(rows[:, None] + offs[None, :], 0, h - 1)
        vals = image[win, cols[:, None]].astype(np.float32)
        peak = vals.max(axis=1)
        wts = np.clip(vals - 0.5 * peak[:, None], 0.0, None)
        wsum = wts.sum(axis=1)
        centre = rows + (wts @ offs.astype(np.float32)) / np.maximum(wsum, 1e-6)
        # a centroid window cut by the image border is biased: no centre there
        inside = (centre >= win_half) & (centre < h - 1 - win_half)
        out_c.append(idx[inside])
        out_v.append(centre[inside])
        out_i.append(peak[inside])
        # blank this peak (and its flanks) before looking for the second one
        work[idx[:, None], np.clip(r2[:, None] + sep[None, :], 0, work.shape[1] - 1)] = 0
    return np.concatenate(out_c), np.concatenate(out_v).astype(np.float64), np.concatenate(out_i)


def _fit_stripe(u: np.ndarray, v: np.ndarray, slope: float, p: StripeParams,
                taken: np.ndarray, image_diag: float) -> np.ndarray:
    """Indices of the peaks that form the stripe whose image slope is about ``slope``.

    A Hough search over lines within ±``angle_range_deg`` of the expected direction (the
    real direction depends on the surface) finds the stripe; a quadratic fitted with
    shrinking tolerance then follows its bend on curved parts.
    """
    free = np.flatnonzero(~taken)
    if free.size < 6:
        return np.zeros(0, np.intp)
    # the Hough search only seeds the fit: every other peak and 2° steps are plenty
    pts = np.stack([u[free[::2]], v[free[::2]]], axis=1).astype(np.float32).reshape(-1, 1, 2)
    theta0 = (np.arctan(slope) + np.pi / 2) % np.pi
    span = np.radians(p.angle_range_deg)
    lo, hi = max(theta0 - span, 0.0), min(theta0 + span, np.pi)
    lines = cv2.HoughLinesPointSet(pts, 1, 1, -image_diag, image_diag, p.hough_rho_px,
                                   lo, hi, np.radians(2.0))
    if lines is None or lines.size == 0:
        return np.zeros(0, np.intp)
    _votes, rho, theta = lines.reshape(-1, 3)[0]
    dist = np.abs(u[free] * np.cos(theta) + v[free] * np.sin(theta) - rho)
    inl = free[dist <= 3 * p.hough_rho_px]
    tol0 = p.fit_tolerance_px
    for tol in (6 * tol0, 2 * tol0, tol0):
        if inl.size < 6:
            return np.zeros(0, np.intp)
        coef = _polyfit(u[inl], v[inl], 2)
        inl = free[np.abs(_polyval(coef, u[free]) - v[free]) <= tol]
    return inl


def extract_stripes(image: np.ndarray, calibration: Calibration,
                    params: StripeParams | None = None) -> StripeSet:
    """Stripe centres of a laser frame (H×W uint8/uint16), one stripe per light plane."""
    p = params or StripeParams()
    if not isinstance(image, np.ndarray) or image.ndim != 2:
        raise ValueError(f"image must be a 2-D array, got {getattr(image, 'shape', None)}")
    if image.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"image must be uint8 or uint16, got {image.dtype}")
    h, w = image.shape
    if (w, h) != calibration.image_size:
        raise ValueError(f"image is {w}×{h}, the calibration is for "
                         f"{calibration.image_size[0]}×{calibration.image_size[1]}")
    scale = 255.0 / np.iinfo(image.dtype).max
    step = max(int(p.column_step), 1)
    u_cols = np.arange(0, w, step, dtype=np.float64)
    c, v, peak = _column_peaks(image, u_cols.astype(np.intp), p)
    peak = peak * scale
    level = float(np.percentile(peak, 90)) if peak.size else 0.0
    strong = peak >= max(p.min_peak, p.min_relative_peak * level)
    u = u_cols[c]
    taken = ~strong
    slopes = expected_slopes(calibration)
    stripes: list[Stripe] = []
    reasons: dict[int, str] = {}
    # a fixed order (steepest expected stripe first); the planes share no peaks, as the
    # taken ones are removed and the crossing is dropped below
    for i in np.argsort(-np.abs(slopes)):
        inl = _fit_stripe(u, v, float(slopes[i]), p, taken, float(np.hypot(w, h)))
        if inl.size == 0:
            reasons[int(i)] = "no stripe of this plane's direction in the image"
        taken[inl] = True
        order = inl[np.argsort(u[inl])]
        stripes.append(Stripe(int(i), np.stack([u[order], v[order]], axis=1), peak[order]))
    stripes.sort(key=lambda s: s.plane)
    if len(stripes) == 2 and all(len(s.uv) >= 6 for s in stripes):
        stripes = _drop_crossing(stripes, 1.5 * p.separation_px)
    return StripeSet(tuple(stripes), reasons)


def _drop_crossing(stripes: list[Stripe], clearance_px: float) -> list[Stripe]:
    """Where the two stripes cross their profiles merge and the centres are biased:
    drop each stripe's points within ``clearance_px`` of the other stripe."""
    out = []
    for s, other in ((stripes[0], stripes[1]), (stripes[1], stripes[0])):
        coef = _polyfit(other.uv[:, 0], other.uv[:, 1], 2)
        slope = _polyslope(coef, s.uv[:, 0])
        dist = np.abs(s.uv[:, 1] - _polyval(coef, s.uv[:, 0])) / np.sqrt(1 + slope**2)
        keep = dist > clearance_px
        out.append(Stripe(s.plane, s.uv[keep], s.intensity[keep]))
    return sorted(out, key=lambda s: s.plane)


@dataclass(frozen=True)
class LaserPoints:
    """Triangulated stripe points: ``points_cam`` N×3 (mm, camera frame), ``plane`` N
    (index of the light plane), ``uv`` N×2 the pixels they came from."""

    points_cam: NDArray[np.float64]
    plane: NDArray[np.intp]
    uv: NDArray[np.float64]

    def __len__(self) -> int:
        return len(self.points_cam)

    @staticmethod
    def concat(parts: list[LaserPoints]) -> LaserPoints:
        """All points of several sets (e.g. of the laser frames around an LED frame)."""
        if not parts:
            return LaserPoints(np.zeros((0, 3)), np.zeros(0, np.intp), np.zeros((0, 2)))
        return LaserPoints(np.vstack([p.points_cam for p in parts]),
                           np.concatenate([p.plane for p in parts]),
                           np.vstack([p.uv for p in parts]))


def triangulate(stripes: StripeSet, calibration: Calibration) -> LaserPoints:
    """3D points of every stripe centre on its calibrated light plane."""
    parts = []
    for s in stripes.stripes:
        if not len(s.uv):
            continue
        rays = calibration.camera.rays(s.uv, normalize=False)
        q = calibration.laser_planes[s.plane].intersect_rays(rays)
        ok = np.all(np.isfinite(q), axis=1)
        parts.append(LaserPoints(q[ok], np.full(int(ok.sum()), s.plane, np.intp), s.uv[ok]))
    return LaserPoints.concat(parts)
