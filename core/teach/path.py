"""Processing the taught path: outliers rejected, smoothed by local lines that switch to
one-sided fits at corners so that corners stay sharp, resampled at a fixed spacing with
tangent, normal and gap width (the data types are :mod:`core.formats.pathfile`).

The stage travels along y, so the seam is a function of the workpiece y over the taught
stretch; processing works on that parameter and resamples by arc length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from core.bounds import bounded, check_bounds
from core.formats.pathfile import ProcessedPath, RawPoints
from core.teach import _pathfit


@dataclass(frozen=True)
class PathParams:
    """Settings of :func:`process` (raw seam points to the taught path). Each field:
    default, unit, range and what it does, in its declaration."""

    spacing_mm: float = bounded(1.0, 0.1, 50.0, unit="mm", doc="the taught path's "
                                "resampling step along the seam")
    window_mm: float = bounded(0.8, 0.0, 100.0, lo_open=True, unit="mm", doc="half width "
                               "of the local line fits")
    prefer_centred: float = bounded(2.0, 1.0, math.inf, doc="a one-sided fit must be this "
                                    "much better than the centred one (corners)")
    outlier_mm: float = bounded(0.05, 0.0, 100.0, unit="mm", doc="a point closer than this "
                                "to the local fit is never rejected")
    outlier_sigma: float = bounded(4.0, 0.5, 100.0, doc="… else it is rejected beyond this "
                                   "many robust σ")

    def __post_init__(self) -> None:
        check_bounds(self)


def process(raw: RawPoints, params: PathParams | None = None) -> ProcessedPath:
    """The processed path from raw points (see the module).

    Parameters
    ----------
    raw : RawPoints
        The fused seam points of a session: ``p`` (M, 3) mm and ``n`` (M, 3) unit in the
        workpiece frame, with their widths, steps and confidences.
    params : PathParams, optional
        Resampling and fitting settings.

    Returns
    -------
    ProcessedPath
        ``p`` (N, 3) mm and ``n`` (N, 3) unit (out of the material), resampled every
        ``spacing_mm`` along the seam, with ``width`` / ``step`` (N,) mm and
        ``confidence`` (N,); empty when fewer than 3 raw points.
    """
    p = params or PathParams()
    n_raw = len(raw)
    if n_raw < 3:
        z = np.zeros((0, 3))
        return ProcessedPath(z, z, z, np.zeros(0), np.zeros(0), np.zeros(0, np.int64),
                             np.zeros(n_raw, bool))
    order = np.argsort(raw.p[:, 1], kind="stable")
    y = np.ascontiguousarray(raw.p[order, 1])
    xz = np.ascontiguousarray(raw.p[order][:, [0, 2]])
    w = np.ones(n_raw)
    # robust pass: residuals from edge-preserving fits without the outliers so far
    keep = np.ones(n_raw, bool)
    for _ in range(3):
        fit, _ = _pathfit.edge_preserving(y[keep], xz[keep], w[keep], y, p.window_mm,
                                          p.prefer_centred)
        resid = np.linalg.norm(xz - fit, axis=1)
        ok = np.isfinite(resid)
        mad = float(np.median(resid[ok & keep])) if np.any(ok & keep) else 0.0
        limit = max(p.outlier_sigma * 1.4826 * mad, p.outlier_mm)
        new = ok & (resid <= limit)
        if np.array_equal(new, keep) or np.count_nonzero(new) < 3:
            break
        keep = new
    yk, wk = y[keep], w[keep]
    fine = np.arange(yk[0], yk[-1] + 1e-9, min(0.1, p.spacing_mm / 4))
    cols = np.column_stack([xz[keep], raw.n[order][keep]])
    fit, support = _pathfit.edge_preserving(yk, np.ascontiguousarray(cols), wk, fine,
                                            p.window_mm, p.prefer_centred)
    good = support > 0
    fine, fit = fine[good], fit[good]
    if len(fine) < 2:
        z = np.zeros((0, 3))
        return ProcessedPath(z, z, z, np.zeros(0), np.zeros(0), np.zeros(0, np.int64), keep)
    curve = np.column_stack([fit[:, 0], fine, fit[:, 1]])
    # resample by arc length
    seg = np.linalg.norm(np.diff(curve, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    stations = np.arange(0.0, s[-1] + 1e-9, p.spacing_mm)
    P = np.column_stack([np.interp(stations, s, curve[:, k]) for k in range(3)])
    N = np.column_stack([np.interp(stations, s, fit[:, 2 + k]) for k in range(3)])
    tangent = np.gradient(P, axis=0) if len(P) > 1 else np.array([[0.0, 1.0, 0.0]])
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
    N -= np.einsum("ij,ij->i", N, tangent)[:, None] * tangent  # normal ⟂ tangent
    N /= np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-12)
    # width and step: the local medians of the measured values (NaN where none; the
    # step's of the signed values, then its magnitude: on a level joint the noise of
    # either sign cancels instead of adding up to a false step); the confidence: the
    # local mean
    wraw, sraw = raw.width[order][keep], raw.step[order][keep]
    craw = raw.confidence[order][keep]
    width = np.full(len(P), np.nan)
    step_mm = np.full(len(P), np.nan)
    conf = np.zeros(len(P))
    for i, yy in enumerate(P[:, 1]):
        sel = np.abs(yk - yy) <= p.window_mm
        for src, dst in ((wraw, width), (sraw, step_mm)):
            vals = src[sel]
            vals = vals[np.isfinite(vals)]
            if vals.size:
                dst[i] = float(np.median(vals))
        if np.any(sel):
            conf[i] = float(np.mean(craw[sel]))
    step_mm = np.abs(step_mm)
    nearest = np.clip(np.searchsorted(yk, P[:, 1]), 0, len(yk) - 1)
    inliers = np.zeros(n_raw, bool)
    inliers[order[keep]] = True
    return ProcessedPath(P, tangent, N, width, raw.t[order][keep][nearest],
                         raw.frame[order][keep][nearest], inliers, conf, step_mm)
