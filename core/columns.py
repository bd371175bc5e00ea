"""Coarse column scans, the access pattern of both frame detectors: per sampled column,
the row of the darkest or brightest pixel among every ``row_step``-th row.

Compiled (numba) row-major loops: the image is read once, in memory order, without the
strided copy and transpose that an ``argmin`` along columns needs in numpy.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

_jit = numba.njit(cache=True, nogil=True)


@_jit
def _darkest(image: np.ndarray, cols: np.ndarray, row_step: int) -> np.ndarray:
    n = cols.size
    best = np.full(n, -1, np.int64)
    val = np.full(n, np.iinfo(np.int64).max, np.int64)
    for r in range(0, image.shape[0], row_step):
        row = image[r]
        for j in range(n):
            x = np.int64(row[cols[j]])
            if x < val[j]:
                val[j] = x
                best[j] = r
    return best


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


def darkest_rows(image: np.ndarray, cols: NDArray[np.intp], row_step: int = 2
                 ) -> NDArray[np.int64]:
    """Per column ``cols[j]`` of ``image`` (H×W), the row (a multiple of ``row_step``) of
    its darkest sampled pixel; the first one on ties."""
    return _darkest(image, np.asarray(cols, np.int64), int(row_step))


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
