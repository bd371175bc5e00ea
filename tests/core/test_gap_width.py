"""The gap width from the two ends of the groove's width, against geometry built here:
two plates at known heights (a high-low step or none), the rays through their edges from
the camera's centre, on and off the image's centre line."""

from __future__ import annotations

import numpy as np
import pytest

from core.vision._fusion_kernels import gap_widths as _gap_widths


def _rays(x_mm: np.ndarray, gap: float, step: float, z0: float = 120.0, y_c: float = 0.0):
    """Camera frame (mm, z forward): the low plate at z0 on the side of smaller y, the
    high plate (step nearer the camera: out of the material is −z) on the larger-y side;
    their edges at y = y_c ∓ gap/2. Returns e0, e1 (z = 1 rays), X (the mid-height seam
    points), the normals and the signed step as the fusion signs it."""
    n = len(x_mm)
    edge0 = np.c_[x_mm, np.full(n, y_c - gap / 2), np.full(n, z0)]
    edge1 = np.c_[x_mm, np.full(n, y_c + gap / 2), np.full(n, z0 - step)]
    X = np.c_[x_mm, np.full(n, y_c), np.full(n, z0 - step / 2)]
    normals = np.tile([0.0, 0.0, -1.0], (n, 1))
    return edge0 / edge0[:, 2:], edge1 / edge1[:, 2:], X, normals, np.full(n, step)


@pytest.mark.parametrize("step", [0.0, 0.3])
@pytest.mark.parametrize("x0", [0.0, 25.0])
@pytest.mark.parametrize("y_c", [0.0, 12.0])
def test_the_width_is_the_plates_distance_across_the_seam(step, x0, y_c):
    x = x0 + np.linspace(-0.6, 0.6, 5)
    e0, e1, X, n, s = _rays(x, 0.06, step, y_c=y_c)
    w = _gap_widths(np.full(len(x), 3.0), e0, e1, X, n, s)
    assert w == pytest.approx(np.full(len(x), 0.06), abs=1e-9)


def test_one_plane_across_a_step_is_off_by_the_step_times_the_view():
    """What one mid-height plane for both ends gives across a 0.3 mm step (the former
    rule): off by about 0.3 mm × the rays' slope across the seam, so the test above
    fails without the two plates."""
    x = np.linspace(-0.6, 0.6, 5)
    e0, e1, X, n, s = _rays(x, 0.06, 0.3, y_c=12.0)  # rays 0.1 across the seam
    one = _gap_widths(np.full(5, 3.0), e0, e1, X, n, np.zeros(5))
    assert np.all(np.abs(one - 0.06) > 0.02)
    assert _gap_widths(np.full(5, 3.0), e0, e1, X, n, s) == pytest.approx(
        np.full(5, 0.06), abs=1e-9)
