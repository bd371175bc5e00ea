"""The simulator's ground truth agrees with its pictures.

LED frames: the true seam pixels are dark (below 25 % of the local base level) and the
pixels 10 px to either side are not. Laser frames: the brightest pixels across each
stripe, triangulated with the true light planes, land on the true surface within
0.005 mm. Places where the picture is legitimately disturbed are left out and counted:
tack welds (the gap is filled), scratches crossing the line, the gap under a stripe and
the crossing of the two stripes.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from core.geometry import transforms
from core.sim.openloop import start_stage
from core.sim.render import Renderer
from core.sim.workpieces import BASIC as WORKPIECES  # the hard ones: test_hard_twin.py
from tests.conftest import renderer


def defect_distance(r: Renderer, T_part_cam: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Image distance (px) from each pixel in ``pts`` to the nearest scratch or tack weld."""
    cam = r.rig.camera
    wp = r.wp
    T_cp = transforms.invert(T_part_cam)
    dist = np.full(len(pts), np.inf)
    for s in wp.scratches:
        line = np.linspace([*s.a, 0.0], [*s.b, 0.0], 80)
        line[:, 2] = wp.part.height(line[:, 0], line[:, 1])
        uv = cam.project(transforms.apply(T_cp, line))
        uv = uv[np.all(np.isfinite(uv), axis=1)]
        if len(uv):
            dist = np.minimum(dist, cKDTree(uv).query(pts)[0])
    for t in wp.tacks:
        seam = wp.part.seam_points(np.linspace(t.y - t.length, t.y + t.length, 60))
        uv = cam.project(transforms.apply(T_cp, seam))
        radius_px = 0.5 * t.width / 0.0125
        dist = np.minimum(dist, cKDTree(uv).query(pts)[0] - radius_px)
    return dist


def stages(r: Renderer, n: int = 4) -> list[np.ndarray]:
    return [start_stage(r, y) for y in np.linspace(*r.wp.y_range, n)]


@pytest.mark.parametrize("name", WORKPIECES)
@pytest.mark.parametrize("gap", [0.06, 0.03])
def test_led_frames_are_dark_on_the_true_seam_only(name: str, gap: float) -> None:
    r = renderer(name, True, gap)
    rng = np.random.default_rng(3)
    checked = excluded = 0
    for s in stages(r):
        img, truth = r.render("led", s, [0.0, -38.3], rng)
        seam = truth.seam_px
        assert len(seam) > 1000, "the seam crosses the image"
        tangent = np.gradient(seam, axis=0)
        normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
        normal /= np.linalg.norm(normal, axis=1, keepdims=True)
        pts = seam[::2]
        normal = normal[::2]
        T_pc = r.T_part_camera(s)
        keep = defect_distance(r, T_pc, pts) > 16
        # a gap narrower than 2 px cannot go that dark (the saddle's far ends at 0.03 mm)
        p_part = r.intersect(T_pc[:3, 3], r.rig.camera.rays(pts) @ T_pc[:3, :3].T)
        depth = (p_part - T_pc[:3, 3]) @ T_pc[:3, 2]
        keep &= gap / (depth / r.rig.camera.fx) >= 2.0
        keep &= (pts[:, 0] > 12) & (pts[:, 0] < 1587) & (pts[:, 1] > 70) & (pts[:, 1] < 1130)
        excluded += int((~keep).sum())
        for (u, v), n in zip(pts[keep], normal[keep], strict=True):
            c, row = int(round(u)), int(round(v))
            column = img[:, c].astype(np.float64)
            side = np.r_[row - 60:row - 20, row + 21:row + 61]
            base = np.median(column[side])
            # the two pixels of the column that straddle the true centre line
            straddle = [img[int(np.floor(v)), c], img[int(np.ceil(v)), c]]
            assert min(straddle) < 0.25 * base, (name, u, v, straddle, base)
            for sign in (-1, 1):
                q = np.rint([u + sign * 10 * n[0], v + sign * 10 * n[1]]).astype(int)
                assert img[q[1], q[0]] >= 0.25 * base, (name, u, v, sign)
            checked += 1
    assert checked > 1500, (checked, excluded)
    assert excluded < 0.4 * (checked + excluded)


@pytest.mark.parametrize("name", WORKPIECES)
def test_groove_centre_in_clean_frames_sits_on_the_true_seam(name: str) -> None:
    """Darkness-weighted centroid across the groove vs the true centre line (sub-pixel)."""
    r = renderer(name, False)
    offsets = []
    for s in stages(r, 3):
        img, truth = r.render("led", s, [0.0, -38.3], np.random.default_rng(0))
        pts = truth.seam_px[(truth.seam_px[:, 0] > 10) & (truth.seam_px[:, 0] < 1590)][::5]
        pts = pts[defect_distance(r, r.T_part_camera(s), pts) > 16]
        for u, v in pts:
            c, row = int(round(u)), int(round(v))
            col = img[row - 8:row + 9, c].astype(np.float64)
            base = np.median(img[np.r_[row - 40:row - 15, row + 16:row + 41], c])
            dark = np.clip(base - col, 0, None)
            offsets.append(row - 8 + (dark * np.arange(17)).sum() / dark.sum() - v)
    offsets = np.array(offsets)
    assert len(offsets) > 600
    # the column profile of a sloped groove is symmetric about the centre line too
    # (texture inside the gap modulates single columns; there is no bias)
    spread_px = float(np.sqrt(np.mean(offsets**2)))
    assert abs(offsets.mean()) < 0.03 and spread_px < 0.25 and np.abs(offsets).max() < 1.0, (
        offsets.mean(), spread_px, np.abs(offsets).max())


def stripe_centres(img: np.ndarray, poly: np.ndarray, halfwin: int = 14) -> np.ndarray:
    """Sub-pixel stripe centre per column near the true stripe: intensity-weighted mean
    of the pixels above 20 % of the column's brightest."""
    out = []
    for u, v in poly[::3]:
        c, r0 = int(round(u)), int(round(v)) - halfwin
        r1 = r0 + 2 * halfwin + 1
        if r0 < 0 or r1 > img.shape[0] or not 0 <= c < img.shape[1]:
            continue
        col = img[r0:r1, c].astype(np.float64)
        w = np.clip(col - 0.2 * col.max(), 0, None)
        if col.max() > 60:
            out.append((c, r0 + (w * np.arange(len(col))).sum() / w.sum()))
    return np.array(out)


def surface_errors(r: Renderer, noise: bool) -> tuple[np.ndarray, int]:
    """Normal distance (mm) of triangulated stripe centres from the true surface."""
    cam = r.rig.camera
    rng = np.random.default_rng(5)
    errors, excluded = [], 0
    for s in stages(r, 5):
        img, truth = r.render("laser", s, [0.0, -38.3], rng)
        T_pc = r.T_part_camera(s)
        for i, plane in enumerate(r.rig.laser_planes):
            assert len(truth.stripes_px[i]) > 800, "each stripe crosses the image"
            pts = stripe_centres(img, truth.stripes_px[i])
            keep = cKDTree(truth.seam_px).query(pts)[0] > 15  # the gap swallows the light
            keep &= cKDTree(truth.stripes_px[1 - i]).query(pts)[0] > 30  # the other stripe
            keep &= defect_distance(r, T_pc, pts) > 12
            for stray in truth.stray:
                a, b = np.array(stray[:2]), np.array(stray[2:])
                line = np.linspace(a, b, 100)
                keep &= cKDTree(line).query(pts)[0] > 25
            excluded += int((~keep).sum())
            p_part = transforms.apply(T_pc, plane.intersect_rays(cam.rays(pts[keep])))
            n_z = r.wp.part.normal(p_part[:, 0], p_part[:, 1])[:, 2]
            errors.append((p_part[:, 2] - r.wp.part.height(p_part[:, 0], p_part[:, 1])) * n_z)
    return np.concatenate(errors), excluded


@pytest.mark.parametrize("name", WORKPIECES)
def test_laser_stripes_triangulate_onto_the_true_surface(name: str) -> None:
    err, excluded = surface_errors(renderer(name, False), noise=False)
    assert len(err) > 3000 and excluded < 0.2 * len(err)
    assert np.abs(err).max() <= 0.005, np.abs(err).max()
    assert np.sqrt(np.mean(err**2)) <= 0.002


@pytest.mark.parametrize("name", ["flat", "saddle"])
def test_laser_truth_holds_under_noise_and_speckle(name: str) -> None:
    """With sensor noise and speckle single columns scatter, but without bias."""
    err, _ = surface_errors(renderer(name, True), noise=True)
    assert abs(err.mean()) <= 0.001
    assert np.sqrt(np.mean(err**2)) <= 0.02
    assert np.median(np.abs(err)) <= 0.01


def test_render_geometry_matches_exact_ray_intersection() -> None:
    """The coarse-grid interpolation of the pixel→surface map costs < 1 µm (< 0.1 px)."""
    for name in ("saddle", "corner"):
        r = renderer(name, False)
        s = stages(r, 1)[0]
        T_pc = r.T_part_camera(s)
        rng = np.random.default_rng(0)
        rows = rng.integers(0, 1200, 300)
        cols = rng.integers(0, 1600, 300)
        surf = r._coarse_surface(T_pc)
        amap = r.albedo
        col_c, row_c = amap.texel_coords(surf[..., 0], surf[..., 1])
        x = amap.x0 + amap.texel * r._upsample(col_c)[rows, cols]
        y = amap.y0 + amap.texel * r._upsample(row_c)[rows, cols]
        rays = r.rig.camera.rays(np.stack([cols, rows], axis=1).astype(float))
        exact = r.intersect(T_pc[:3, 3], rays @ T_pc[:3, :3].T)
        assert np.hypot(exact[:, 0] - x, exact[:, 1] - y).max() < 1e-3
