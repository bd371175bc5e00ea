"""Closed-form least-squares fits of short point runs (a line, a quadratic): numpy's
``polyfit`` costs tens of µs per call in scaling and LAPACK, these a few (the quadratic
compiled: one pass over the points, the shrinking-tolerance refit of a stripe's points
in one call, the groove's unmeasured runs bridged by it). Private to the detectors
(:mod:`core.vision.groove`, :mod:`core.vision.laser`)."""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

_jit = numba.njit(cache=True, nogil=True)


@_jit
def _quadratic(u: NDArray, v: NDArray, mask: NDArray
               ) -> tuple[float, float, float, float, bool]:
    """(u0, a, b, c, ok) of the least-squares v = a·t² + b·t + c, t = u − u0 (u0 the mean
    u) over the points where ``mask`` (normal equations by Cramer's rule; all u (nearly)
    equal: not ok, a = b = 0, c the mean v)."""
    n = 0
    su = 0.0
    for i in range(u.size):
        if mask[i]:
            n += 1
            su += u[i]
    s0 = float(n)
    u0 = su / max(s0, 1.0)
    s1 = s2 = s3 = s4 = b0 = b1 = b2 = 0.0
    for i in range(u.size):
        if mask[i]:
            t = u[i] - u0
            t2 = t * t
            s1 += t
            s2 += t2
            s3 += t2 * t
            s4 += t2 * t2
            b0 += v[i]
            b1 += t * v[i]
            b2 += t2 * v[i]
    # Cramer's rule on [[s4, s3, s2], [s3, s2, s1], [s2, s1, s0]]·(a, b, c) = (b2, b1, b0)
    m00, m01, m02 = s2 * s0 - s1 * s1, s3 * s0 - s1 * s2, s3 * s1 - s2 * s2
    det = s4 * m00 - s3 * m01 + s2 * m02
    if abs(det) < 1e-12 * max(s4 * s2 * s0, 1e-300):
        return u0, 0.0, 0.0, b0 / max(s0, 1.0), False
    a = (b2 * m00 - s3 * (b1 * s0 - s1 * b0) + s2 * (b1 * s1 - s2 * b0)) / det
    b = (s4 * (b1 * s0 - s1 * b0) - b2 * m01 + s2 * (s3 * b0 - b1 * s2)) / det
    c = (s4 * (s2 * b0 - s1 * b1) - s3 * (s3 * b0 - s1 * b2) + s2 * (s3 * b1 - s2 * b2)) / det
    return u0, a, b, c, True


@_jit
def refit_quadratic(u: NDArray, v: NDArray, inliers: NDArray, tolerances: NDArray,
                    min_points: int) -> tuple[NDArray, float, float, float, float, bool]:
    """A quadratic through the ``inliers`` (mask over the points u, v), then, for each
    tolerance in turn, the points within it of the last fit refitted: (the final
    inliers, u0, a, b, c, whether every round had ``min_points``)."""
    mask = inliers.copy()
    u0 = a = b = c = 0.0
    for tol in tolerances:
        if np.count_nonzero(mask) < min_points:
            return mask, u0, a, b, c, False
        u0, a, b, c, _ = _quadratic(u, v, mask)
        for i in range(u.size):
            t = u[i] - u0
            mask[i] = abs((a * t + b) * t + c - v[i]) <= tol
    return mask, u0, a, b, c, True


@_jit
def bridge_runs(u: NDArray, v: NDArray, measured: NDArray, u_meas: NDArray,
                v_meas: NDArray, side: int) -> None:
    """In place: across each run of unmeasured points of ``v`` (at ``u``), a quadratic
    through up to ``side`` measurements (``u_meas``, ``v_meas``, increasing u) on either
    side, when there are at least 3 on each (see :func:`core.vision.groove._curve`)."""
    n = u.size
    m = u_meas.size
    i = 0
    while i < n:
        if measured[i]:
            i += 1
            continue
        j = i
        while j < n and not measured[j]:
            j += 1
        # measurements before the run: those with u_meas < u[i]
        k = np.searchsorted(u_meas, u[i])
        lo, hi = max(k - side, 0), min(k + side, m)
        if k - lo >= 3 and hi - k >= 3:
            u0, a, b, c, ok = _quadratic(u_meas[lo:hi], v_meas[lo:hi],
                                         np.ones(hi - lo, np.bool_))
            if ok:
                for r in range(i, j):
                    t = u[r] - u0
                    v[r] = (a * t + b) * t + c
        i = j


@_jit
def local_median(x: NDArray, half: int) -> NDArray:
    """Median of each value's window of 2·``half`` + 1 neighbours, the ends repeated
    (scipy's ``median_filter(x, 2·half + 1, mode="nearest")``; same dtype)."""
    n = x.size
    m = 2 * half + 1
    out = np.empty(n, x.dtype)
    buf = np.empty(m, x.dtype)
    for i in range(n):
        for k in range(m):  # insertion sort of the window
            y = x[min(max(i - half + k, 0), n - 1)]
            j = k - 1
            while j >= 0 and buf[j] > y:
                buf[j + 1] = buf[j]
                j -= 1
            buf[j + 1] = y
        out[i] = buf[half]
    return out


def line_fit(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Least-squares line y = slope·x + intercept (closed form; ≥ 2 distinct x)."""
    xm, ym = float(x.mean()), float(y.mean())
    dx = x - xm
    sxx = float(dx @ dx)
    slope = float(dx @ (y - ym)) / sxx if sxx > 0 else 0.0
    return slope, ym - slope * xm


@dataclass(frozen=True)
class Quadratic:
    """v(u) = a·t² + b·t + c with t = u − u0 (centred for conditioning)."""

    u0: float
    a: float
    b: float
    c: float

    @staticmethod
    def fit(u: np.ndarray, v: np.ndarray) -> Quadratic:
        """Least squares from the normal equations (compiled, one pass)."""
        u = np.asarray(u, np.float64)
        u0, a, b, c, _ = _quadratic(u, np.asarray(v, np.float64), np.ones(u.size, np.bool_))
        return Quadratic(u0, a, b, c)

    def __call__(self, u: np.ndarray) -> np.ndarray:
        t = u - self.u0
        return (self.a * t + self.b) * t + self.c

    def slope(self, u: np.ndarray) -> np.ndarray:
        return 2.0 * self.a * (u - self.u0) + self.b
