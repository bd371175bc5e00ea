"""Compiled edge-preserving local linear fits for the path (private to core.teach.path)."""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray


@numba.njit(cache=True, nogil=True)
def _fit(y: NDArray, V: NDArray, w: NDArray, at: float, lo: float, hi: float,
         half: float, out: NDArray, slope: NDArray) -> tuple[float, float]:
    """Weighted (triangular kernel about ``at``, half width ``half``) straight-line fit
    of V (N×k) against y over y ∈ [lo, hi]; writes the value at ``at`` into out and the
    slope into ``slope``, and returns (weight sum, weighted residual mean square of the
    first two columns)."""
    a = np.searchsorted(y, lo)
    b = np.searchsorted(y, hi, side="right")
    s0 = s1 = s2 = 0.0
    k = V.shape[1]
    t0 = np.zeros(k)
    t1 = np.zeros(k)
    for i in range(a, b):
        d = y[i] - at
        kw = w[i] * max(1.0 - abs(d) / half, 0.0)
        s0 += kw
        s1 += kw * d
        s2 += kw * d * d
        for c in range(k):
            t0[c] += kw * V[i, c]
            t1[c] += kw * d * V[i, c]
    det = s0 * s2 - s1 * s1
    if b - a < 3 or s0 <= 0.0 or det <= 1e-12 * s0 * s0:
        return 0.0, np.inf
    rss = 0.0
    for c in range(k):
        alpha = (s2 * t0[c] - s1 * t1[c]) / det
        beta = (s0 * t1[c] - s1 * t0[c]) / det
        out[c] = alpha
        slope[c] = beta
        if c < 2:
            for i in range(a, b):
                d = y[i] - at
                kw = w[i] * max(1.0 - abs(d) / half, 0.0)
                r = V[i, c] - alpha - beta * d
                rss += kw * r * r
    return s0, rss / s0


@numba.njit(cache=True, nogil=True)
def _meets_before(left: NDArray, l_slope: NDArray, right: NDArray, r_slope: NDArray
                  ) -> int:
    """Where the left and the right one-sided lines meet (columns 0 and 1, least
    squares), relative to the station: 1 before it (the station is past the corner: the
    right line is the seam there), 0 after it (the left line), −1 when they are parallel
    (a step, not a corner: no side by geometry)."""
    num = 0.0
    den = 0.0
    for c in range(2):
        ds = l_slope[c] - r_slope[c]
        num += (right[c] - left[c]) * ds
        den += ds * ds
    if den <= 1e-6:
        return -1
    return 1 if num / den < 0.0 else 0


@numba.njit(cache=True, nogil=True)
def edge_preserving(y: NDArray, V: NDArray, w: NDArray, at: NDArray, half: float,
                    prefer: float) -> tuple[NDArray, NDArray]:
    """At each station: the centred local line over ±``half`` and the two one-sided ones
    over [−2·half, 0] and [0, 2·half]; a one-sided fit replaces the centred one when its
    residual mean square is below the centred one's / ``prefer`` (a corner or a step:
    the centred line straddles it, each one-sided line lies on one side and meets the
    corner). When both do, the side is the one the station is on: past the point where
    the two lines meet, the right one (by residual alone, the line whose window holds a
    few points beyond the corner would be extended past it). Columns 0 and 1 of V (N×k,
    y sorted) decide. Returns (M×k, support M)."""
    m = at.size
    k = V.shape[1]
    out = np.full((m, k), np.nan)
    support = np.zeros(m)
    c_out = np.empty(k)
    l_out = np.empty(k)
    r_out = np.empty(k)
    c_slope = np.empty(k)
    l_slope = np.empty(k)
    r_slope = np.empty(k)
    for j in range(m):
        x = at[j]
        sc, rc = _fit(y, V, w, x, x - half, x + half, half, c_out, c_slope)
        sl, rl = _fit(y, V, w, x, x - 2.0 * half, x, 2.0 * half, l_out, l_slope)
        sr, rr = _fit(y, V, w, x, x, x + 2.0 * half, 2.0 * half, r_out, r_slope)
        best, s, r = c_out, sc, rc
        if sc <= 0.0:
            r = np.inf
        left_ok = sl > 0.0 and rl * prefer < r
        right_ok = sr > 0.0 and rr * prefer < r
        if left_ok and right_ok:
            side = _meets_before(l_out, l_slope, r_out, r_slope)
            if side == 1 or (side == -1 and rr < rl):
                best, s, r = r_out, sr, rr
            else:
                best, s, r = l_out, sl, rl
        elif left_ok:
            best, s, r = l_out, sl, rl
        elif right_ok:
            best, s, r = r_out, sr, rr
        if s > 0.0 and np.isfinite(r):
            out[j] = best
            support[j] = s
    return out, support
