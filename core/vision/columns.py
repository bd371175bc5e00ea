"""Coarse column scans, the access pattern of both frame detectors: per sampled column,
among every ``row_step``-th row, the rows of the darkest spots on lit metal (the groove's
candidates) or of the two brightest separated peaks (the laser stripes'), refined.

Compiled (numba) row-major loops: the image is read once, in memory order, without the
strided copy and transpose that an ``argmin`` along columns needs in numpy.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

_jit = numba.njit(cache=True, nogil=True)


@_jit
def dark_candidates(image: np.ndarray, cols: np.ndarray, row_step: int, k: int, sep: int,
                    probe: int, min_lit: float) -> tuple[np.ndarray, np.ndarray]:
    """Per column ``cols[j]``: rows of up to ``k`` darkest spots at least ``sep`` rows
    apart, among every ``row_step``-th row (−1 for an unused slot), of those on lit
    metal: the brighter of the pixels ``probe`` rows above and below reaches
    ``min_lit`` (a dark fixture beyond a plate's edge has no dark spots). n×k int64,
    and n×k float64 of each spot's value over that brighter pixel (its rough depth)."""
    n = cols.size
    h = image.shape[0]
    rows = np.full((n, k), -1, np.int64)
    vals = np.full((n, k), np.iinfo(np.int64).max, np.int64)
    ratio = np.full((n, k), np.inf)
    worst = np.full(n, np.iinfo(np.int64).max, np.int64)
    for r in range(0, image.shape[0], row_step):
        line = image[r]
        for j in range(n):
            x = np.int64(line[cols[j]])
            if x >= worst[j]:
                continue
            lit = 0.0
            if r >= probe:
                lit = max(lit, float(image[r - probe, cols[j]]))
            if r + probe < h:
                lit = max(lit, float(image[r + probe, cols[j]]))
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
def _window_centres(image: np.ndarray, cols: np.ndarray, found: np.ndarray, win: int,
                    idx: np.ndarray, centre: np.ndarray, peak: np.ndarray,
                    width: np.ndarray, m: int) -> int:
    """Append, for each column with a peak row ``found[j]``, the centroid of the pixels
    above half the window's maximum (float32 sums, exact for 8-bit images) if the
    window is not cut by the border; returns the new count."""
    h = image.shape[0]
    half = np.float32(0.5)
    for j in range(cols.size):
        if found[j] < 0:
            continue
        r0 = min(max(found[j], win), h - 1 - win)
        top = np.float32(0.0)
        for o in range(-win, win + 1):
            top = max(top, np.float32(image[r0 + o, cols[j]]))
        num = np.float32(0.0)
        den = np.float32(0.0)
        cnt = 0
        for o in range(-win, win + 1):
            w = max(np.float32(image[r0 + o, cols[j]]) - half * top, np.float32(0.0))
            if w > 0:
                cnt += 1
            num += w * np.float32(o)
            den += w
        c = float(r0) + float(num / max(den, np.float32(1e-6)))
        if c >= win and c < h - 1 - win:
            idx[m], centre[m], peak[m], width[m] = j, c, top, cnt
            m += 1
    return m


@_jit
def _stripe_peaks(image: np.ndarray, cols: np.ndarray, row_step: int, separation: int,
                  win: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    n = cols.size
    h = image.shape[0]
    ns = (h + row_step - 1) // row_step
    # a sample's key: its value above its sample index counted down, so that the largest
    # key is the brightest sample and, on ties, the first (branch-free: vectorized)
    low = np.int64(1 << 20)
    samples = np.empty((ns, n), image.dtype)  # (read once, in memory order)
    key = np.full(n, -1, np.int64)
    for s in range(ns):
        row = image[s * row_step]
        out = samples[s]
        t = low - 1 - s
        for j in range(n):
            x = row[cols[j]]
            out[j] = x
            key[j] = max(key[j], (np.int64(x) << 20) | t)
    first = np.empty(n, np.int64)
    for j in range(n):
        first[j] = (low - 1 - (key[j] & (low - 1))) * row_step if key[j] >= 0 else -1
        key[j] = -1
    for s in range(ns):
        r = s * row_step
        t = low - 1 - s
        row_s = samples[s]
        for j in range(n):
            k = (np.int64(row_s[j]) << 20) | t
            key[j] = max(key[j], k if abs(r - first[j]) > separation else -1)
    second = np.empty(n, np.int64)
    for j in range(n):
        second[j] = (low - 1 - (key[j] & (low - 1))) * row_step if key[j] >= 0 else -1
    idx = np.empty(2 * n, np.int64)
    centre = np.empty(2 * n)
    peak = np.empty(2 * n, np.float32)
    width = np.empty(2 * n, np.int64)
    m = _window_centres(image, cols, first, win, idx, centre, peak, width, 0)
    m = _window_centres(image, cols, second, win, idx, centre, peak, width, m)
    return idx[:m], centre[:m], peak[:m], width[:m]


def stripe_peaks(image: np.ndarray, cols: NDArray[np.intp], row_step: int, separation: int,
                 window: int) -> tuple[NDArray[np.int64], NDArray[np.float64],
                                       NDArray[np.float32], NDArray[np.int64]]:
    """The two brightest, separated peaks of each column ``cols[j]`` (laser stripes):
    the brightest of every ``row_step``-th row (the first on ties), then the brightest
    more than ``separation`` rows from it; each refined to the centroid of the pixels
    above half the maximum of the full-resolution column within ±``window`` rows
    (dropped where that window would be cut by the image's border). Returns, first for
    the brightest peaks then for the second ones, in column order: the index j, the
    centre row (px), the peak value (image units) and the number of rows above half
    of it."""
    return _stripe_peaks(image, np.asarray(cols, np.int64), int(row_step), int(separation),
                         int(window))
