"""The compiled column scans and profile kernels against numpy on the same samples."""

import numpy as np
import pytest

from core.vision.columns import dark_candidates, stripe_peaks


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
    # the stripes' peaks (every 4th column): the brightest sample, then the brightest
    # more than 12 rows away, each refined to its window's centroid
    idx, centre, peak, width = stripe_peaks(image, 4, row_step, 12, 5)
    rows = np.arange(0, image.shape[0], row_step)[:, None]
    cols = np.arange(0, image.shape[1], 4)
    samples = image[::row_step][:, cols].astype(np.int64)
    first = row_step * np.argmax(samples, axis=0)
    second = row_step * np.argmax(np.where(np.abs(rows - first[None, :]) <= 12, -1, samples),
                                  axis=0)
    expected = []
    for found in (first, second):
        for j, r in enumerate(found):
            r0 = min(max(r, 5), image.shape[0] - 6)
            vals = image[r0 - 5:r0 + 6, cols[j]].astype(np.float64)
            w = np.maximum(vals - 0.5 * vals.max(), 0.0)
            c = r0 + (w @ np.arange(-5, 6)) / max(w.sum(), 1e-6)
            if 5 <= c < image.shape[0] - 6:
                expected.append((j, c, vals.max(), int((w > 0).sum())))
    assert len(expected) > 5
    np.testing.assert_array_equal(idx, [e[0] for e in expected])
    np.testing.assert_allclose(centre, [e[1] for e in expected], rtol=0, atol=1e-3)
    np.testing.assert_array_equal(peak, [e[2] for e in expected])
    np.testing.assert_array_equal(width, [e[3] for e in expected])


def test_a_column_with_every_sample_excluded_has_no_second_peak():
    image = np.zeros((40, 4), np.uint8)
    image[20] = 200
    idx, centre, _, _ = stripe_peaks(image, 1, 2, 50, 5)
    np.testing.assert_array_equal(idx, np.arange(4))  # the first peaks only
    np.testing.assert_allclose(centre, 20.0)


def test_median_of_twelve_by_its_network():
    """The bands' median network against np.median: every 0-1 input (by the 0-1
    principle, then right for every input), and random ones with ties."""
    from core.vision._profile_kernels import _median12

    for bits in range(1 << 12):
        a = np.array([(bits >> i) & 1 for i in range(12)], np.float64)
        assert _median12(a.copy()) == np.median(a)
    rng = np.random.default_rng(0)
    for _ in range(200):
        a = rng.integers(0, 6, 12).astype(np.float64)
        assert _median12(a.copy()) == np.median(a)
