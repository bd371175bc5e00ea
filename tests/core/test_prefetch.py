"""The prefetch hint changes nothing a kernel computes: on any 1-D array (a row of an
8- or 16-bit frame, flipped, strided) the loop that prefetches every element returns
what numpy does; anything but a 1-D array and an integer index does not compile."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from core.vision._prefetch import prefetch, prefetch_row


@numba.njit
def _prefetched_sum(rows: np.ndarray) -> int:
    total = 0
    for r in range(rows.shape[0]):
        row = rows[r]
        for i in range(row.size):
            prefetch(row, i)
            total += row[i]
        prefetch(row, row.size + 1000)  # beyond the row: a hint, never a fault
        prefetch_row(row)  # (every cache line of it)
    return total


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_prefetching_changes_nothing_on_any_layout(dtype):
    rng = np.random.default_rng(3)
    image = rng.integers(0, np.iinfo(dtype).max, (40, 70)).astype(dtype)
    for view in (image, image[::-1], image[:, ::-3], image[5:30, 7:60:2]):
        assert _prefetched_sum(view) == int(view.astype(np.int64).sum())


def test_prefetch_takes_a_row_and_an_integer_index():
    @numba.njit
    def on_image(image: np.ndarray) -> None:
        prefetch(image, 0)

    @numba.njit
    def float_index(row: np.ndarray) -> None:
        prefetch(row, 1.5)

    with pytest.raises(numba.core.errors.TypingError):
        on_image(np.zeros((3, 3), np.uint8))
    with pytest.raises(numba.core.errors.TypingError):
        float_index(np.zeros(3, np.uint8))
