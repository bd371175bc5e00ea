"""The compiled stages of the laser stripes' extraction against independent references:
the Hough seed against OpenCV's ``HoughLinesPointSet`` itself, the weak-peak mask and the
crossing's clearance against direct numpy evaluations, the triangulation against the
light planes' own ray intersection."""

import cv2
import numpy as np
import pytest

from core.sim.rig import default_rig
from core.vision import _stripe_kernels as kernels
from core.vision.laser import extract_stripes, triangulate
from tests.conftest import open_loop_frames

CAL = default_rig().calibration()
DIAG = float(np.hypot(*CAL.image_size))


def _point_sets() -> list[np.ndarray]:
    """Float32 point sets: uniform clutter, and two noisy stripes with clutter (the
    shapes the seed sees), with ties of equal votes among them."""
    rng = np.random.default_rng(7)
    sets = [rng.uniform([0, 0], CAL.image_size, size=(int(rng.integers(3, 400)), 2))
            for _ in range(40)]
    for _ in range(40):
        u = np.arange(0.0, 1600.0, 8.0)
        a = u * rng.uniform(-0.6, 0.6) + rng.uniform(200, 1000) + rng.normal(0, 1.0, u.size)
        b = u * rng.uniform(2.0, 6.0) - rng.uniform(0, 4000)
        clutter = rng.uniform([0, 0], CAL.image_size, size=(int(rng.integers(0, 60)), 2))
        pts = np.concatenate([np.c_[u, a], np.c_[u, b][(b > 0) & (b < 1200)], clutter])
        sets.append(pts[rng.permutation(len(pts))])
    sets.append(np.array([[5.0, 5.0], [900.0, 700.0]]))  # too few votes: no line
    return [s.astype(np.float32) for s in sets]


@pytest.mark.parametrize("slope", [0.0, 0.3, -2.0, 5.0])
def test_hough_line_is_opencvs_first_line(slope: float) -> None:
    theta0 = (np.arctan(slope) + np.pi / 2) % np.pi
    span = np.radians(25.0)
    lo, hi = max(theta0 - span, 0.0), min(theta0 + span, np.pi)
    found = 0
    for pts in _point_sets():
        lines = cv2.HoughLinesPointSet(pts.reshape(-1, 1, 2), 1, 1, -DIAG, DIAG, 4.0, lo, hi,
                                       np.radians(2.0))
        votes, rho, theta = kernels.hough_line(pts[:, 0].copy(), pts[:, 1].copy(), -DIAG,
                                               DIAG, 4.0, lo, hi, np.radians(2.0))
        if lines is None or lines.size == 0:
            assert votes <= 1
            continue
        found += 1
        assert (votes, rho, theta) == tuple(lines.reshape(-1, 3)[0])
    assert found >= 70


@pytest.mark.parametrize("seed", range(4))
def test_weak_peaks_match_numpy(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 900))
    peak = (rng.integers(0, 256, n) * (255.0 / 255)).astype(np.float32)
    width = rng.integers(1, 22, n)
    # the reference: the 90th percentile by partition, np.median of the strong widths,
    # numpy's float32-against-Python-float comparison
    k90 = int(0.9 * (n - 1))
    level = float(np.partition(peak, k90)[k90])
    strong = peak >= max(40.0, 0.5 * level)
    if np.count_nonzero(strong) >= 10:
        strong &= width >= 0.6 * float(np.median(width[strong]))
    assert np.array_equal(kernels.weak_peaks(peak, width, 40.0, 0.5, 0.6), ~strong)
    assert kernels.weak_peaks(peak[:0], width[:0], 40.0, 0.5, 0.6).size == 0


def test_clearance_is_the_distance_normal_to_the_curve() -> None:
    rng = np.random.default_rng(3)
    u, v = rng.uniform(0, 1600, 500), rng.uniform(0, 1200, 500)
    idx = rng.permutation(500)[:300]
    u0, a, b, c = 800.0, 2e-4, 0.4, 600.0
    # the reference: the nearest point of a dense sampling of the curve (the kernel's
    # first-order distance is within a small fraction of a pixel of it near the curve)
    s = np.linspace(-2000, 2000, 400001)
    curve = np.c_[s + u0, a * s**2 + b * s + c]
    near = np.array([np.hypot(curve[:, 0] - u[i], curve[:, 1] - v[i]).min() for i in idx])
    keep = kernels.clear_of(u, v, idx, u0, a, b, c, 18.0)
    sure = np.abs(near - 18.0) > 0.5  # (away from the boundary)
    assert sure.sum() > 250
    assert np.array_equal(keep[sure], near[sure] > 18.0)


def test_triangulation_is_the_planes_ray_intersection() -> None:
    f = next(f for f in open_loop_frames("saddle") if f.light == "laser")
    pts = triangulate(extract_stripes(f.image, CAL), CAL)
    assert len(pts) > 300
    for k, plane in enumerate(CAL.laser_planes):
        on = pts.plane == k
        expected = plane.intersect_rays(CAL.camera.rays(pts.uv[on]))
        assert np.allclose(pts.points_cam[on], expected, rtol=0, atol=1e-9)
    # rays that meet a plane behind the camera or run parallel to it give no point
    xy = np.array([[0.0, 0.0], [1.0, 0.0]])
    normals = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    points, ok = kernels.on_planes(xy, np.array([0, 1]), normals, np.array([-5.0, 2.0]))
    assert ok.tolist() == [False, True] and np.allclose(points[1], [2.0, 0.0, 2.0])


def test_a_third_light_plane_is_served() -> None:
    f = next(f for f in open_loop_frames("flat") if f.light == "laser")
    three = type(CAL)(CAL.camera, (*CAL.laser_planes, CAL.laser_planes[0]),
                      CAL.T_world_camera)
    got = extract_stripes(f.image, three)
    assert [s.plane for s in got.stripes] == [0, 1, 2]
    # plane 0 or its copy takes the stripe, the other what is left; no peak in two
    assert max(len(got.stripes[0].uv), len(got.stripes[2].uv)) > 150
    assert len(got.stripes[1].uv) > 150
    uv = np.concatenate([s.uv for s in got.stripes])
    assert len(np.unique(uv, axis=0)) == len(uv)
