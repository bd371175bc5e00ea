"""Coarse column scans, the access pattern of both frame detectors: per sampled column,
among every ``row_step``-th row, the rows of the darkest spots on lit metal (the groove's
candidates) or of the brightest pixel (the stripes' peaks).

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
def _brightest(image: np.ndarray, cols: np.ndarray, row_step: int, skip_row: np.ndarray,
               skip_half: int) -> np.ndarray:
    n = cols.size
    best = np.full(n, -1, np.int64)
    val = np.full(n, -1, np.int64)
    for r in range(0, image.shape[0], row_step):
        row = image[r]
        for j in range(n):
            x = np.int64(row[cols[j]])
            if x > val[j] and (skip_half < 0 or abs(r - skip_row[j]) > skip_half):
                val[j] = x
                best[j] = r
    return best


def brightest_rows(image: np.ndarray, cols: NDArray[np.intp], row_step: int = 2,
                   exclude: NDArray[np.int64] | None = None, exclude_half: int = 0
                   ) -> NDArray[np.int64]:
    """Per column, the row (a multiple of ``row_step``) of its brightest sampled pixel,
    ignoring rows within ``exclude_half`` of ``exclude[j]`` when given (−1: the column has
    no sample left)."""
    cols = np.asarray(cols, np.int64)
    if exclude is None:
        return _brightest(image, cols, int(row_step), np.zeros(1, np.int64), -1)
    return _brightest(image, cols, int(row_step), np.asarray(exclude, np.int64),
                      int(exclude_half))
