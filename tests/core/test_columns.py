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


def _dark_reference(image, cols, row_step, k, sep, probe, min_lit):
    """dark_candidates as its docstring states it, one column at a time in plain Python:
    down the sampled rows, a lit sample darker than the brightest kept spot replaces the
    kept spot within ``sep`` rows above it if darker than that one, else the brightest."""
    h = image.shape[0]
    rows = np.full((cols.size, k), -1)
    for j, c in enumerate(cols):
        kept = [[None, None] for _ in range(k)]  # [value, row]
        for r in range(0, h, row_step):
            x = int(image[r, c])
            if all(v is not None for v, _ in kept) and x >= max(v for v, _ in kept):
                continue
            lit = 0.0
            if r >= probe:
                lit = max(lit, float(image[r - probe, c]))
            if r + probe < h:
                lit = max(lit, float(image[r + probe, c]))
            if lit < min_lit:
                continue
            near = next((q for q, (v, rr) in enumerate(kept)
                         if rr is not None and r - rr <= sep), None)
            if near is not None:
                if x < kept[near][0]:
                    kept[near] = [x, r]
                continue
            free = [q for q, (v, _) in enumerate(kept) if v is None]
            q = free[0] if free else max(range(k), key=lambda q: (kept[q][0], -q))
            kept[q] = [x, r]
        rows[j] = [rr if rr is not None else -1 for _, rr in kept]
    return rows


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_dark_candidates_keep_separated_lit_spots(dtype):
    """Two candidates per column, spots closer than ``sep`` merged, samples beside an
    unlit fixture excluded: against the plain reference."""
    rng = np.random.default_rng(7)
    top = 60000 if dtype == np.uint16 else 250
    image = rng.integers(top // 2, top, (200, 130)).astype(dtype)
    image[:, 90:] //= 20  # a dark fixture beyond the plate's edge
    image[rng.integers(0, 200, 300), rng.integers(0, 130, 300)] //= 4  # dark specks
    # two dark streaks 6 rows apart (one spot at sep = 6), and 8 rows apart (two)
    image[40, :90], image[46, :60], image[48, 60:90] = top // 50, top // 60, top // 60
    cols = np.arange(0, 130, 3)
    rows, _ = dark_candidates(image, cols, 2, 2, 6, 9, 0.3 * top)
    merged = rows[cols < 60]
    assert np.all((merged == 46).any(axis=1)) and not np.any(merged == 40)
    assert np.all(np.sort(rows[(cols >= 60) & (cols < 90)], axis=1) == [40, 48])
    for k, sep in ((2, 6), (3, 2), (1, 0)):
        rows, ratio = dark_candidates(image, cols, 2, k, sep, 9, 0.3 * top)
        expected = _dark_reference(image, cols, 2, k, sep, 9, 0.3 * top)
        plate = cols < 90
        assert np.all(expected[plate] >= 0) and np.all(expected[~plate] < 0)
        np.testing.assert_array_equal(np.sort(rows, axis=1), np.sort(expected, axis=1))
        used = rows >= 0
        assert np.all(np.isfinite(ratio[used])) and np.all(np.isinf(ratio[~used]))
