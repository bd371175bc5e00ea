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

from dataclasses import dataclass, field, replace

import cv2
import numpy as np
from numpy.typing import NDArray

from core.formats.calibfile import Calibration
from core.vision._fits import Quadratic, local_median, refit_quadratic
from core.vision._stripe_kernels import second_piece
from core.vision.columns import stripe_peaks


@dataclass(frozen=True)
class StripeParams:
    column_step: int = 4
    min_peak: float = 40.0  # DN (8-bit scale) a stripe peak must reach
    min_relative_peak: float = 0.5  # … and this fraction of the frame's stripe level (a
    # stripe dimmed by a dark scratch under it has a biased centre)
    separation_px: int = 12  # rows between the two peaks of a column
    search_row_step: int = 4  # rows between samples of the coarse peak search (keep it
    # below the stripe's width along a column: the centroid is then full resolution)
    window: int = 10  # half window of the centroid (rows)
    angle_range_deg: float = 25.0  # search around each plane's expected image direction
    hough_rho_px: float = 4.0
    fit_tolerance_px: float = 3.0  # final inlier distance to a stripe's fitted curve
    piece_tolerance_px: float = 3.0  # inlier distance of a stripe piece's line (a step)
    # a high-low step between the plates breaks a stripe in two: a second piece is taken
    # when it runs parallel to the first, offset by at most this, beyond its end
    max_jump_px: float = 60.0
    min_width_fraction: float = 0.6  # of the stripes' median width above half the peak
    min_local_peak: float = 0.7  # of the neighbours' median peak along the stripe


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


def _fit_stripe(u: np.ndarray, v: np.ndarray, slope: float, p: StripeParams,
                taken: np.ndarray, image_diag: float) -> tuple[np.ndarray, Quadratic | None]:
    """Indices of the peaks that form the stripe whose image slope is about ``slope``,
    and the stripe's quadratic v(u).

    A Hough search over lines within ±``angle_range_deg`` of the expected direction (the
    real direction depends on the surface) finds the stripe; a quadratic fitted with
    shrinking tolerance then follows its bend on curved parts.
    """
    none = np.zeros(0, np.intp), None
    free = np.flatnonzero(~taken)
    if free.size < 6:
        return none
    # the Hough search only seeds the fit: every other peak and 2° steps are plenty
    pts = np.stack([u[free[::2]], v[free[::2]]], axis=1).astype(np.float32).reshape(-1, 1, 2)
    theta0 = (np.arctan(slope) + np.pi / 2) % np.pi
    span = np.radians(p.angle_range_deg)
    lo, hi = max(theta0 - span, 0.0), min(theta0 + span, np.pi)
    lines = cv2.HoughLinesPointSet(pts, 1, 1, -image_diag, image_diag, p.hough_rho_px,
                                   lo, hi, np.radians(2.0))
    if lines is None or lines.size == 0:
        return none
    _votes, rho, theta = lines.reshape(-1, 3)[0]
    uf, vf = u[free], v[free]
    inl = np.abs(uf * np.cos(theta) + vf * np.sin(theta) - rho) <= 3 * p.hough_rho_px
    tol0 = p.fit_tolerance_px
    inl, u0, a, b, c, ok = refit_quadratic(uf, vf, inl, np.array([6 * tol0, 2 * tol0, tol0]),
                                           6)
    return (free[inl], Quadratic(u0, a, b, c)) if ok else none


def _bright_enough(peak: np.ndarray, p: StripeParams) -> np.ndarray:
    """Mask of a stripe's points (in order along it) whose peak reaches
    ``min_local_peak`` of the median of their neighbours along the stripe: where the
    stripe runs over a dark scratch it dims, and where the scratch covers part of its
    profile the centre is biased by pixels."""
    if peak.size < 5:
        return np.ones(peak.size, bool)
    return peak >= p.min_local_peak * local_median(peak, 4)


def _longest_run(u: np.ndarray, v: np.ndarray, inl: np.ndarray, quad: Quadratic,
                 p: StripeParams, taken: np.ndarray, max_gap_px: float = 64.0
                 ) -> tuple[np.ndarray, Quadratic]:
    """A fit that straddles the two pieces of a stripe broken by a high-low step keeps
    the outer ends of both with a hole between: keep the longest run of inliers (no hole
    over ``max_gap_px`` along u), refit it and take the free peaks on its curve."""
    order = inl[np.argsort(u[inl])]
    holes = np.flatnonzero(np.diff(u[order]) > max_gap_px)
    if holes.size == 0:
        return inl, quad
    runs = np.split(order, holes + 1)
    run = max(runs, key=lambda r: float(np.ptp(u[r])) if r.size else -1.0)
    if run.size < 6:
        return inl, quad
    quad = Quadratic.fit(u[run], v[run])
    free = np.flatnonzero(~taken)
    near = free[np.abs(quad(u[free]) - v[free]) <= p.piece_tolerance_px]
    near = near[np.argsort(u[near])]
    # only the peaks that continue the run without a hole
    pos = np.searchsorted(u[near], [u[run[0]], u[run[-1]]])
    lo, hi = int(pos[0]), int(pos[1])
    gaps = np.diff(u[near]) > max_gap_px
    while lo > 0 and not gaps[lo - 1]:
        lo -= 1
    while hi < near.size - 1 and not gaps[hi]:
        hi += 1
    keep = near[lo:hi + 1] if near.size else run
    return (keep, Quadratic.fit(u[keep], v[keep])) if keep.size >= 6 else (run, quad)


def _second_piece(u: np.ndarray, v: np.ndarray, first: np.ndarray, quad: Quadratic,
                  p: StripeParams, taken: np.ndarray) -> np.ndarray:
    """Indices of the free peaks that continue a stripe beyond a high-low step: a straight
    piece parallel to the first piece's end (±3°), offset across it by 2 px to
    ``max_jump_px``, that starts where the first piece ends (overlapping it by at most
    ``max_jump_px`` along the stripe) and holds at least 8 peaks. Empty when none."""
    return second_piece(u, v, np.asarray(first, np.int64), taken, quad.u0, quad.a, quad.b,
                        quad.c, p.max_jump_px, p.piece_tolerance_px,
                        float(np.tan(np.radians(3.0))))  # (compiled)


def _check_image(image: np.ndarray) -> None:
    if not isinstance(image, np.ndarray) or image.ndim != 2:
        raise ValueError(f"image must be a 2-D array, got {getattr(image, 'shape', None)}")
    if image.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"image must be uint8 or uint16, got {image.dtype}")


def _strong_peaks(image: np.ndarray, p: StripeParams) -> tuple[np.ndarray, ...]:
    """Column peaks (u, v px; peak on the 8-bit scale) and the mask of the weak ones
    (faint, or narrower than the stripes are)."""
    scale = 255.0 / np.iinfo(image.dtype).max
    step = max(int(p.column_step), 1)
    u_cols = np.arange(0, image.shape[1], step, dtype=np.float64)
    # two brightest, separated peaks per sampled column, searched on every
    # ``search_row_step``-th row (a stripe is several pixels wide), their centroids on
    # the full-resolution column around them (compiled)
    c, v, peak, width = stripe_peaks(image, step, max(int(p.search_row_step), 1),
                                     p.separation_px, p.window)
    peak = peak * scale
    k90 = int(0.9 * (peak.size - 1))
    level = float(np.partition(peak, k90)[k90]) if peak.size else 0.0  # 90th percentile
    strong = peak >= max(p.min_peak, p.min_relative_peak * level)
    # a profile cut on one side (the stripe running over a dark scratch's edge) is
    # narrower than the stripe, and its centre biased: not a stripe point
    if np.count_nonzero(strong) >= 10:
        strong &= width >= p.min_width_fraction * float(np.median(width[strong]))
    return u_cols[c], v, peak, ~strong


def extract_stripes(image: np.ndarray, calibration: Calibration,
                    params: StripeParams | None = None) -> StripeSet:
    """Stripe centres of a laser frame (H×W uint8/uint16), one stripe per light plane."""
    p = params or StripeParams()
    _check_image(image)
    h, w = image.shape
    if (w, h) != calibration.image_size:
        raise ValueError(f"image is {w}×{h}, the calibration is for "
                         f"{calibration.image_size[0]}×{calibration.image_size[1]}")
    u, v, peak, taken = _strong_peaks(image, p)
    slopes = expected_slopes(calibration)
    stripes: list[Stripe] = []
    curves: dict[int, Quadratic] = {}
    reasons: dict[int, str] = {}
    # a fixed order (steepest expected stripe first); the planes share no peaks, as the
    # taken ones are removed and the crossing is dropped below
    for i in np.argsort(-np.abs(slopes)):
        inl, quad = _fit_stripe(u, v, float(slopes[i]), p, taken, float(np.hypot(w, h)))
        if quad is None:
            reasons[int(i)] = "no stripe of this plane's direction in the image"
        else:
            inl, quad = _longest_run(u, v, inl, quad, p, taken)
            curves[int(i)] = quad
            taken[inl] = True
            inl = np.concatenate([inl, _second_piece(u, v, inl, quad, p, taken)])
        taken[inl] = True
        order = inl[np.argsort(u[inl])]
        order = order[_bright_enough(peak[order], p)]
        stripes.append(Stripe(int(i), np.stack([u[order], v[order]], axis=1), peak[order]))
    stripes.sort(key=lambda s: s.plane)
    if len(curves) == 2:
        stripes = _drop_crossing(stripes, curves, 1.5 * p.separation_px)
    return StripeSet(tuple(stripes), reasons)


def extract_lines(image: np.ndarray, n_lines: int = 2, params: StripeParams | None = None
                  ) -> list[Stripe]:
    """Stripes of a laser image without a calibration (e.g. on a calibration board): the
    ``n_lines`` strongest stripe curves of any direction, ordered by their image angle
    (atan of the mean slope dv/du, ascending); ``plane`` is that rank. Fewer are returned
    when fewer are found; the crossing of two stripes is dropped from both."""
    p = replace(params or StripeParams(), angle_range_deg=90.0)
    _check_image(image)
    h, w = image.shape
    u, v, peak, taken = _strong_peaks(image, p)
    found: list[tuple[np.ndarray, Quadratic]] = []
    for _ in range(n_lines):
        inl, quad = _fit_stripe(u, v, 0.0, p, taken, float(np.hypot(w, h)))
        if quad is None:
            break
        taken[inl] = True
        found.append((inl[np.argsort(u[inl])], quad))
    found.sort(key=lambda f: float(np.arctan(f[1].slope(u[f[0]]).mean())))
    stripes = [Stripe(k, np.stack([u[i], v[i]], axis=1), peak[i])
               for k, (i, _) in enumerate(found)]
    if len(stripes) == 2:
        stripes = _drop_crossing(stripes, {k: q for k, (_, q) in enumerate(found)},
                                 1.5 * p.separation_px)
    return stripes


def _drop_crossing(stripes: list[Stripe], curves: dict[int, Quadratic],
                   clearance_px: float) -> list[Stripe]:
    """Where the two stripes cross their profiles merge and the centres are biased:
    drop each stripe's points within ``clearance_px`` of the other stripe's curve."""
    out = []
    for s, other in ((stripes[0], stripes[1]), (stripes[1], stripes[0])):
        curve, u = curves[other.plane], s.uv[:, 0]
        dist = np.abs(s.uv[:, 1] - curve(u)) / np.sqrt(1 + curve.slope(u) ** 2)
        keep = dist > clearance_px
        out.append(Stripe(s.plane, s.uv[keep], s.intensity[keep]))
    return out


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
    """3D points of every stripe centre on its calibrated light plane (one undistortion
    for all stripes)."""
    parts = [s for s in stripes.stripes if len(s.uv)]
    if not parts:
        return LaserPoints.concat([])
    uv = np.concatenate([s.uv for s in parts])
    plane = np.concatenate([np.full(len(s.uv), s.plane, np.intp) for s in parts])
    rays = calibration.camera.rays(uv, normalize=False)
    scale = np.empty(len(uv))
    start = 0
    for s in parts:  # (each stripe's points one block of the rays)
        stop = start + len(s.uv)
        scale[start:stop] = calibration.laser_planes[s.plane].ray_scale(rays[start:stop])
        start = stop
    ok = np.isfinite(scale)
    return LaserPoints(rays[ok] * scale[ok, None], plane[ok], uv[ok])
