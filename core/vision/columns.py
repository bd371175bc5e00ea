"""Coarse column scans, the access pattern of both frame detectors: per sampled column,
among every ``row_step``-th row, the rows of the darkest spots on lit metal (the groove's
candidates) or of the two brightest separated peaks (the laser stripes'), refined.

Compiled (numba) row-major loops: the image is read once, in memory order, without the
strided copy and transpose that an ``argmin`` along columns needs in numpy; the rows two
samples ahead are prefetched while a row is compared (:mod:`core.vision._prefetch`).
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from core.vision._prefetch import prefetch_row

_jit = numba.njit(cache=True, nogil=True)


@_jit
def dark_candidates(image: np.ndarray, cols: np.ndarray, row_step: int, k: int, sep: int,
                    probe: int, min_lit: float) -> tuple[np.ndarray, np.ndarray]:
    """Per column ``cols[j]``: rows of up to ``k`` darkest spots at least ``sep`` rows
    apart, among every ``row_step``-th row (−1 for an unused slot), of those on lit
    metal: the brighter of the pixels ``probe`` rows above and below reaches
    ``min_lit`` (a dark fixture beyond a plate's edge has no dark spots). n×k int64,
    and n×k float64 of each spot's value over that brighter pixel (its rough depth).

    Per row, the samples darker than the brightest spot their column keeps are listed
    first, then their probe pixels read in one loop (independent loads, in flight
    together: they are on rows the scan does not read), then each is kept or not; the
    row two samples ahead is prefetched first, and the row the probes below will read
    two samples later (the probes above read rows prefetched so before)."""
    n = cols.size
    h = image.shape[0]
    ahead = 2 * row_step
    rows = np.full((n, k), -1, np.int64)
    vals = np.full((n, k), np.iinfo(np.int64).max, np.int64)
    ratio = np.full((n, k), np.inf)
    worst = np.full(n, np.iinfo(np.int64).max, np.int64)
    pass_j = np.empty(n, np.int64)
    pass_x = np.empty(n, np.int64)
    pass_lit = np.empty(n)
    for r in range(0, image.shape[0], row_step):
        if r + ahead < h:
            prefetch_row(image[r + ahead])
        if r + probe + ahead < h:  # and the row its probes will read then (never scanned)
            prefetch_row(image[r + probe + ahead])
        line = image[r]
        m = 0
        for j in range(n):
            x = np.int64(line[cols[j]])
            pass_j[m] = j  # (listed without a branch: whether it passes is unpredictable)
            pass_x[m] = x
            m += x < worst[j]
        for a in range(m):
            c = cols[pass_j[a]]
            lit = 0.0
            if r >= probe:
                lit = max(lit, float(image[r - probe, c]))
            if r + probe < h:
                lit = max(lit, float(image[r + probe, c]))
            pass_lit[a] = lit
        for a in range(m):
            j, x, lit = pass_j[a], pass_x[a], pass_lit[a]
            if lit < min_lit:
                continue
            near = -1
            for q in range(k):
                if rows[j, q] >= 0 and r - rows[j, q] <= sep:
                    near = q
                    break
            if near >= 0:
                if x >= vals[j, near]:
                    continue
                vals[j, near] = x
                rows[j, near] = r
                ratio[j, near] = x / max(lit, 1.0)
            else:
                qw = 0
                for q in range(1, k):
                    if vals[j, q] > vals[j, qw]:
                        qw = q
                vals[j, qw] = x
                rows[j, qw] = r
                ratio[j, qw] = x / max(lit, 1.0)
            w = vals[j, 0]
            for q in range(1, k):
                if vals[j, q] > w:
                    w = vals[j, q]
            worst[j] = w
    return rows, ratio


@_jit
def _window_centres(image: np.ndarray, step: int, found: np.ndarray, win: int,
                    idx: np.ndarray, centre: np.ndarray, peak: np.ndarray,
                    width: np.ndarray, m: int) -> int:
    """Append, for each sampled column j (``step`` px apart) with a peak row
    ``found[j]``, the centroid of the pixels above half the window's maximum (float32
    sums, exact for 8-bit images) if the window is not cut by the border; returns the
    new count."""
    h = image.shape[0]
    half = np.float32(0.5)
    for j in range(found.size):
        if found[j] < 0:
            continue
        c = j * step
        r0 = min(max(found[j], win), h - 1 - win)
        top = np.float32(0.0)
        for o in range(-win, win + 1):
            top = max(top, np.float32(image[r0 + o, c]))
        num = np.float32(0.0)
        den = np.float32(0.0)
        cnt = 0
        for o in range(-win, win + 1):
            w = max(np.float32(image[r0 + o, c]) - half * top, np.float32(0.0))
            if w > 0:
                cnt += 1
            num += w * np.float32(o)
            den += w
        y = float(r0) + float(num / max(den, np.float32(1e-6)))
        if y >= win and y < h - 1 - win:
            idx[m], centre[m], peak[m], width[m] = j, y, top, cnt
            m += 1
    return m


@_jit
def _stripe_peaks(image: np.ndarray, step: int, row_step: int, separation: int, win: int,
                  proto: np.ndarray, shift: int
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    h, w = image.shape
    n = (w + step - 1) // step
    ns = (h + row_step - 1) // row_step
    # a sample's key: its value above (``shift`` bits) its sample index counted down, so
    # that the largest key is the brightest sample and, on ties, the first (branch-free
    # and of ``proto``'s integer type: vectorized); the keys are kept for the second
    # pass (read once from the image, in memory order)
    low = (1 << shift) - 1
    keys = np.empty((ns, n), proto.dtype)
    best = np.zeros(n, proto.dtype)
    for s in range(ns):
        if s + 2 < ns:  # the row two samples ahead, fetched while this one is read
            prefetch_row(image[(s + 2) * row_step])
        row = image[s * row_step]
        out = keys[s]
        t = low - s
        for j in range(n):
            k = (proto.dtype.type(row[j * step]) << shift) | t
            out[j] = k
            best[j] = max(best[j], k)
    first = np.empty(n, np.int64)
    for j in range(n):
        first[j] = (low - (best[j] & low)) * row_step
        best[j] = -1
    for s in range(ns):
        r = s * row_step
        ks = keys[s]
        for j in range(n):
            d = r - first[j]
            best[j] = max(best[j], ks[j] if d > separation or d < -separation else -1)
    second = np.empty(n, np.int64)
    for j in range(n):
        second[j] = (low - (best[j] & low)) * row_step if best[j] >= 0 else -1
    idx = np.empty(2 * n, np.int64)
    centre = np.empty(2 * n)
    peak = np.empty(2 * n, np.float32)
    width = np.empty(2 * n, np.int64)
    m = _window_centres(image, step, first, win, idx, centre, peak, width, 0)
    m = _window_centres(image, step, second, win, idx, centre, peak, width, m)
    return idx[:m], centre[:m], peak[:m], width[:m]


def stripe_peaks(image: np.ndarray, column_step: int, row_step: int, separation: int,
                 window: int) -> tuple[NDArray[np.int64], NDArray[np.float64],
                                       NDArray[np.float32], NDArray[np.int64]]:
    """The two brightest, separated peaks of every ``column_step``-th column (laser
    stripes): the brightest of every ``row_step``-th row (the first on ties), then the
    brightest more than ``separation`` rows from it; each refined to the centroid of
    the pixels above half the maximum of the full-resolution column within ±``window``
    rows (dropped where that window would be cut by the image's border). Returns,
    first for the brightest peaks then for the second ones, in column order: the
    sampled column's index j (column j·``column_step``), the centre row (px), the peak
    value (image units) and the number of rows above half of it."""
    if image.shape[0] // max(int(row_step), 1) >= 1 << 15:
        raise ValueError(f"image too tall for the stripe scan: {image.shape}")
    # keys of 32 bits for 8-bit images (half the memory traffic), 64 for 16-bit ones
    wide = image.dtype.itemsize > 1
    return _stripe_peaks(image, int(column_step), int(row_step), int(separation),
                         int(window), np.zeros(0, np.int64 if wide else np.int32),
                         20 if wide else 16)
