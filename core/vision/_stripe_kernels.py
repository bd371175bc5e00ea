"""Compiled stages of the laser stripes' extraction: the second piece of a stripe broken
by a high-low step. Private to :mod:`core.vision.laser`, which documents the method.

A numba loop, because the stage is a few dozen array operations on a few hundred peaks
per stripe: their per-call overhead, not the arithmetic, was its cost.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

_jit = numba.njit(cache=True, nogil=True)


@_jit
def _line(x: NDArray, y: NDArray, sel: NDArray) -> tuple[float, float]:
    """Least-squares y = slope·x + icpt over the points ``sel``."""
    m = sel.size
    xm = ym = 0.0
    for i in sel:
        xm += x[i]
        ym += y[i]
    xm /= m
    ym /= m
    sxx = sxy = 0.0
    for i in sel:
        sxx += (x[i] - xm) ** 2
        sxy += (x[i] - xm) * (y[i] - ym)
    slope = sxy / sxx if sxx > 0 else 0.0
    return slope, ym - slope * xm


@_jit
def second_piece(u: NDArray, v: NDArray, first: NDArray, taken: NDArray, u0: float,
                 a: float, b: float, c: float, max_jump: float, tolerance: float,
                 max_tilt: float) -> NDArray:
    """Indices of the free peaks (not ``taken``; peaks at ``u``, ``v``) that continue the
    stripe whose first piece is the peaks ``first`` (its quadratic v = a·t² + b·t + c,
    t = u − u0) beyond one of its ends: a straight piece parallel to the first piece's
    end (|tilt| ≤ ``max_tilt``, as a slope), offset across it by 2 px to ``max_jump``,
    that starts where the first piece ends (overlapping it by at most ``max_jump`` along
    the stripe) and holds at least 8 peaks; the larger of the two ends' pieces. Empty
    when none."""
    free = np.flatnonzero(~taken)
    none = np.zeros(0, np.int64)
    if free.size < 8 or first.size < 8:
        return none
    uf, vf = u[free], v[free]
    lo_end, hi_end = u[first].min(), u[first].max()
    best = none
    along = np.empty(free.size)
    across = np.empty(free.size)
    cand = np.empty(free.size, np.bool_)
    for side in range(2):
        end = lo_end if side == 0 else hi_end
        t = end - u0
        slope = 2.0 * a * t + b
        h = np.hypot(1.0, slope)
        d0, d1 = 1.0 / h, slope / h  # along the stripe; across: (−d1, d0)
        o0, o1 = end, (a * t + b) * t + c
        n_cand = 0
        for i in range(free.size):
            r0, r1 = uf[i] - o0, vf[i] - o1
            along[i] = r0 * d0 + r1 * d1
            across[i] = r0 * -d1 + r1 * d0
            outward = along[i] if end == hi_end else -along[i]
            cand[i] = (outward > -max_jump and abs(across[i]) <= max_jump
                       and abs(across[i]) >= 2.0)
            n_cand += cand[i]
        if n_cand < 8:
            continue
        # the offset most peaks share: 2 px bins, each counted with its neighbours in
        # the sorted list of occupied bins
        idx = np.flatnonzero(cand)
        bins = np.sort(np.rint(across[idx] / 2.0))
        vals = np.empty(bins.size)
        counts = np.zeros(bins.size, np.int64)
        k = -1
        for i in range(bins.size):
            if k < 0 or bins[i] != vals[k]:
                k += 1
                vals[k] = bins[i]
            counts[k] += 1
        n_bins = k + 1
        top, top_k = -1, 0
        for i in range(n_bins):
            s = counts[i] + (counts[i + 1] if i + 1 < n_bins else 0) + (
                counts[i - 1] if i > 0 else 0)
            if s > top:
                top, top_k = s, i
        sel = idx[np.abs(across[idx] - 2.0 * vals[top_k]) <= 4.0]
        for _ in range(2):
            if sel.size < 8:
                break
            tilt, icpt = _line(along, across, sel)
            if abs(tilt) > max_tilt:
                sel = none
                break
            sel = np.flatnonzero(cand & (np.abs(tilt * along + icpt - across) <= tolerance))
        if sel.size >= 8 and sel.size > best.size:
            best = free[sel]
    return best
