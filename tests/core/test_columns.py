"""The compiled column scans against numpy's argmin/argmax on the same samples."""

import numpy as np
import pytest

from core.vision.columns import brightest_rows, dark_candidates


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
@pytest.mark.parametrize("row_step", [1, 2, 4])
@pytest.mark.parametrize("layout", ["C", "F", "view"])
def test_scans_match_numpy(dtype, row_step, layout):
    rng = np.random.default_rng(row_step)
    image = rng.integers(0, 60000 if dtype == np.uint16 else 250, (121, 97)).astype(dtype)
    if layout == "F":
        image = np.asfortranarray(image)
    elif layout == "view":
        image = np.ascontiguousarray(np.pad(image, 3))[3:-3, 3:-3]
    cols = np.array([0, 5, 17, 50, 96])
    samples = image[::row_step][:, cols].astype(np.int64)
    # one candidate, nothing excluded as unlit: the darkest sample (the first on ties)
    rows, _ = dark_candidates(image, cols, row_step, 1, 6, 18, 0.0)
    np.testing.assert_array_equal(rows[:, 0], row_step * np.argmin(samples, axis=0))
    first = brightest_rows(image, cols, row_step)
    np.testing.assert_array_equal(first, row_step * np.argmax(samples, axis=0))
    rows = np.arange(0, image.shape[0], row_step)[:, None]
    masked = np.where(np.abs(rows - first[None, :]) <= 12, -1, samples)
    np.testing.assert_array_equal(brightest_rows(image, cols, row_step, first, 12),
                                  row_step * np.argmax(masked, axis=0))


def test_a_column_with_every_sample_excluded_reports_none():
    image = np.zeros((20, 4), np.uint8)
    out = brightest_rows(image, np.arange(4), 2, np.full(4, 10), 50)
    np.testing.assert_array_equal(out, -1)
