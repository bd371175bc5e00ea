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

import numpy as np
from numpy.typing import NDArray

from core.bounds import bounded, check_bounds
from core.formats.calibfile import Calibration
from core.vision._fits import Quadratic
from core.vision._stripe_kernels import (
    clear_of,
    fit_stripe,
    gather_uv,
    on_planes,
    plane_stripe,
    weak_peaks,
)
from core.vision.columns import stripe_peaks

#: a hole along u (px) that splits a stripe's inliers into runs (a fit straddling the two
#: pieces of a stripe broken by a high-low step keeps the outer ends of both)
_MAX_HOLE_PX = 64.0


@dataclass(frozen=True)
class StripeParams:
    """Settings of :func:`extract_stripes`. Each field: default, unit, range and what it
    does, in its declaration (DN: grey value on the 8-bit scale)."""

    column_step: int = bounded(4, 1, 64, unit="px", doc="columns between the sampled "
                               "columns")
    min_peak: float = bounded(40.0, 0.0, 255.0, unit="DN", doc="a stripe peak reaches at "
                              "least this")
    min_relative_peak: float = bounded(0.5, 0.0, 1.0, doc="… and this fraction of the "
                                       "frame's stripe level (a stripe dimmed by a dark "
                                       "scratch under it has a biased centre)")
    separation_px: int = bounded(12, 1, 500, unit="px", doc="rows between the two peaks "
                                 "of a column")
    search_row_step: int = bounded(4, 1, 32, unit="px", doc="rows between the samples of "
                                   "the coarse peak search (below the stripe's width "
                                   "along a column: the centroid is then full resolution)")
    window: int = bounded(10, 1, 64, unit="px", doc="half window (rows) of the centroid")
    angle_range_deg: float = bounded(25.0, 1.0, 90.0, unit="deg", doc="the search around "
                                     "each plane's expected direction in the image")
    hough_rho_px: float = bounded(4.0, 0.1, 100.0, unit="px", doc="the Hough transform's "
                                  "distance resolution")
    fit_tolerance_px: float = bounded(3.0, 0.1, 100.0, unit="px", doc="final inlier "
                                      "distance to a stripe's fitted curve")
    piece_tolerance_px: float = bounded(3.0, 0.1, 100.0, unit="px", doc="inlier distance "
                                        "of a stripe piece's line (a step)")
    max_jump_px: float = bounded(60.0, 0.0, 1000.0, unit="px", doc="a high-low step breaks "
                                 "a stripe in two: a second piece parallel to the first, "
                                 "offset by at most this, beyond its end is taken")
    min_width_fraction: float = bounded(0.6, 0.0, 1.0, doc="of the stripes' median width "
                                        "above half the peak")
    min_local_peak: float = bounded(0.7, 0.0, 1.0, doc="of the neighbours' median peak "
                                    "along the stripe")

    def __post_init__(self) -> None:
        check_bounds(self)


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
    shrinking tolerance then follows its bend on curved parts (compiled; the Hough
    search only seeds the fit: every other peak and 2° steps are plenty).
    """
    lo, hi = _theta_range(slope, p)
    inl, u0, a, b, c, ok = fit_stripe(u, v, taken, lo, hi, image_diag, p.hough_rho_px,
                                      3 * p.hough_rho_px, _tolerances(p))
    return (inl, Quadratic(u0, a, b, c)) if ok else (inl, None)


def _theta_range(slope: float, p: StripeParams) -> tuple[float, float]:
    """The Hough search's normal angles (rad): ±``angle_range_deg`` around the normal of
    a line of image slope ``slope``, within [0, π]."""
    theta0 = (np.arctan(slope) + np.pi / 2) % np.pi
    span = np.radians(p.angle_range_deg)
    return max(theta0 - span, 0.0), min(theta0 + span, np.pi)


def _tolerances(p: StripeParams) -> np.ndarray:
    """The shrinking inlier distances (px) of a stripe's quadratic refit."""
    tol = p.fit_tolerance_px
    return np.array([6 * tol, 2 * tol, tol])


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
    # faint peaks (against the frame's stripe level), and profiles cut on one side (the
    # stripe running over a dark scratch's edge: narrower than the stripe, its centre
    # biased) are not stripe points (compiled)
    weak = weak_peaks(peak, width, p.min_peak, p.min_relative_peak, p.min_width_fraction)
    return u_cols[c], v, peak, weak


def extract_stripes(image: np.ndarray, calibration: Calibration,
                    params: StripeParams | None = None) -> StripeSet:
    """Stripe centres of a laser frame, one stripe per light plane.

    Parameters
    ----------
    image : (H, W) uint8 or uint16
        The laser frame (grey values).
    calibration : Calibration
        The sensor's calibration: the camera and its light planes (camera frame, mm),
        which give each plane's expected direction in the image.
    params : StripeParams, optional
        The extractor's settings.

    Returns
    -------
    StripeSet
        Per plane a :class:`Stripe` with ``uv`` (N, 2) px [u, v] ordered by u and its
        peak ``intensity`` (N,) DN, possibly empty; ``reasons[plane]`` says why a plane
        has no stripe.
    """
    p = params or StripeParams()
    _check_image(image)
    h, w = image.shape
    if (w, h) != calibration.image_size:
        raise ValueError(f"image is {w}×{h}, the calibration is for "
                         f"{calibration.image_size[0]}×{calibration.image_size[1]}")
    u, v, peak, taken = _strong_peaks(image, p)
    slopes = expected_slopes(calibration)
    orders: dict[int, np.ndarray] = {}
    curves: dict[int, Quadratic] = {}
    reasons: dict[int, str] = {}
    # a fixed order (steepest expected stripe first); the planes share no peaks, as the
    # taken ones are removed and the crossing is dropped below
    diag, tolerances = float(np.hypot(w, h)), _tolerances(p)
    tilt = float(np.tan(np.radians(3.0)))  # a second piece's largest tilt (slope)
    for i in np.argsort(-np.abs(slopes)):
        # the Hough seed, the fit, the longest run, a second piece beyond a high-low
        # step, then the points dimmer than their neighbours dropped (compiled)
        lo, hi = _theta_range(float(slopes[i]), p)
        order, u0, a, b, c, ok = plane_stripe(
            u, v, peak, taken, lo, hi, diag, p.hough_rho_px, 3 * p.hough_rho_px,
            tolerances, p.piece_tolerance_px, _MAX_HOLE_PX, p.max_jump_px, tilt,
            p.min_local_peak)
        orders[int(i)] = order
        if ok:
            curves[int(i)] = Quadratic(u0, a, b, c)
        else:
            reasons[int(i)] = "no stripe of this plane's direction in the image"
    if len(curves) >= 2:  # (the stripes' crossing dropped from both)
        orders = _clear_of_crossing(u, v, orders, curves, 1.5 * p.separation_px)
    stripes = [Stripe(i, gather_uv(u, v, orders[i]), peak[orders[i]]) for i in sorted(orders)]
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
    orders = {k: i for k, (i, _) in enumerate(found)}
    if len(found) >= 2:
        orders = _clear_of_crossing(u, v, orders, {k: q for k, (_, q) in enumerate(found)},
                                    1.5 * p.separation_px)
    return [Stripe(k, gather_uv(u, v, i), peak[i]) for k, i in orders.items()]


def _clear_of_crossing(u: np.ndarray, v: np.ndarray, orders: dict[int, np.ndarray],
                       curves: dict[int, Quadratic], clearance_px: float
                       ) -> dict[int, np.ndarray]:
    """Where two stripes cross their profiles merge and the centres are biased: each
    stripe's peaks (``orders[plane]``, indices of ``u``, ``v``) without those within
    ``clearance_px`` of another stripe's curve (``curves``, by plane)."""
    out = {}
    for k, idx in orders.items():
        for other, q in curves.items():
            if other != k:
                idx = idx[clear_of(u, v, idx, q.u0, q.a, q.b, q.c, clearance_px)]
        out[k] = idx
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
    for all stripes).

    Parameters
    ----------
    stripes : StripeSet
        The stripes of one laser frame (:func:`extract_stripes`).
    calibration : Calibration
        The camera (intrinsics, distortion) and the light planes (camera frame, mm).

    Returns
    -------
    LaserPoints
        ``points_cam`` (N, 3) mm in the camera frame of that laser frame, ``plane`` (N,)
        the light plane of each, ``uv`` (N, 2) px the stripe centres they came from.
    """
    parts = [s for s in stripes.stripes if len(s.uv)]
    if not parts:
        return LaserPoints.concat([])
    uv = np.concatenate([s.uv for s in parts])
    plane = np.repeat(np.array([s.plane for s in parts], np.intp), [len(s.uv) for s in parts])
    normals = np.array([p.normal for p in calibration.laser_planes], np.float64)
    offsets = np.array([p.d for p in calibration.laser_planes], np.float64)
    # each ray (x, y, 1) through the undistorted centre scaled onto its plane (compiled)
    points, ok = on_planes(calibration.camera.normalized(uv), plane, normals, offsets)
    if ok.all():
        return LaserPoints(points, plane, uv)
    return LaserPoints(points[ok], plane[ok], uv[ok])
