"""Path comparison: the nearest points on the reference polyline (KD-tree) equal a brute
force over every segment, on curved, folded and noisy paths."""

from __future__ import annotations

import numpy as np
import pytest

from core.teach.compare import compare_paths


def _brute(poly: np.ndarray, pts: np.ndarray) -> np.ndarray:
    a, b = poly[:-1], poly[1:]
    ab = b - a
    t = np.clip(np.einsum("mij,ij->mi", pts[:, None] - a[None], ab)
                / np.einsum("ij,ij->i", ab, ab), 0, 1)
    q = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(q - pts[:, None], axis=2).min(axis=1)


@pytest.mark.parametrize("seed", range(6))
def test_deviation_equals_the_brute_force(seed):
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 10, 300)
    poly = np.column_stack([5 * np.cos(t * (seed + 1)), 3 * t * (-1) ** seed, np.sin(2 * t)])
    if seed % 2:  # a path folding back on itself, unevenly sampled
        poly = np.vstack([poly, poly[::-1][1:] + [0.3, 0, 0]])
        poly = poly[np.sort(rng.choice(len(poly), len(poly) // 2, replace=False))]
    other = poly[rng.integers(0, len(poly), 250)] + rng.normal(0, 0.2 + seed, (250, 3))
    c = compare_paths(poly, other)
    np.testing.assert_allclose(c.deviation_mm, _brute(poly, other), atol=1e-9)


def test_a_shifted_copy_deviates_by_the_shift():
    y = np.linspace(0, 2000, 20001)
    ref = np.column_stack([0 * y, y, 0 * y])
    c = compare_paths(ref, ref + [0.25, 0, 0])
    assert abs(c.max_mm - 0.25) < 1e-9 and abs(c.rms_mm - 0.25) < 1e-9
    np.testing.assert_allclose(c.mean_offset_mm, [0.25, 0, 0], atol=1e-9)
