"""Laser stripes, triangulation and fusion against the simulator's ground truth."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial import cKDTree

from core.geometry.polyline import polyline_distance
from core.sim.rig import default_rig
from core.sim.workpieces import BASIC as WORKPIECES  # hard: test_hard_cases
from core.sim.workpieces import make_workpiece
from core.vision.fusion import FusionParams, fuse, laser_near, to_workpiece
from core.vision.groove import detect_groove
from core.vision.laser import LaserPoints, extract_stripes, triangulate
from tests.conftest import HELD_OUT_SEED, open_loop_frames

CAL = default_rig().calibration()


def NEIGHBOURS(k: int) -> tuple[int, ...]:
    """The laser frames fused with LED frame k."""
    return (k - 3, k - 1, k + 1, k + 3)


@pytest.mark.parametrize("name", WORKPIECES)
def test_stripes_are_assigned_to_their_planes(name: str) -> None:
    total = wrong = 0
    for f in open_loop_frames(name)[1::8]:
        if f.light != "laser":
            continue
        stripes = extract_stripes(f.image, CAL)
        assert [s.plane for s in stripes.stripes] == [0, 1]
        for s in stripes.stripes:
            assert len(s.uv) > 150, (name, f.index, s.plane)
            own = polyline_distance(s.uv, f.truth.stripes_px[s.plane])
            other = polyline_distance(s.uv, f.truth.stripes_px[1 - s.plane])
            wrong += int(np.sum(other < own))
            total += len(s.uv)
            assert np.median(own) < 0.6  # sub-pixel centres
    assert total > 1000 and wrong == 0


def test_assignment_follows_the_calibration_not_the_order() -> None:
    f = next(f for f in open_loop_frames("flat") if f.light == "laser")
    swapped = type(CAL)(CAL.camera, CAL.laser_planes[::-1], CAL.T_world_camera)
    a = extract_stripes(f.image, CAL)
    b = extract_stripes(f.image, swapped)
    assert np.allclose(a.stripes[0].uv, b.stripes[1].uv)
    assert np.allclose(a.stripes[1].uv, b.stripes[0].uv)


def test_one_stripe_missing() -> None:
    f = next(f for f in open_loop_frames("flat") if f.light == "laser")
    img = f.image.copy()
    stripe = f.truth.stripes_px[0]
    for u, v in stripe[::1]:  # paint stripe 0 out
        img[max(int(v) - 14, 0):int(v) + 15, int(u)] = 5
    stripes = extract_stripes(img, CAL)
    assert len(stripes.stripes[1].uv) > 150
    assert len(stripes.stripes[0].uv) < 20 or 0 in stripes.reasons
    pts = triangulate(stripes, CAL)
    assert set(np.unique(pts.plane)) <= {0, 1} and len(pts) > 150


def test_blank_laser_frame() -> None:
    stripes = extract_stripes(np.zeros((1200, 1600), np.uint8), CAL)
    assert stripes.count == 0 and len(triangulate(stripes, CAL)) == 0
    with pytest.raises(ValueError, match="calibration is for"):
        extract_stripes(np.zeros((100, 100), np.uint8), CAL)


def _fused_errors(name: str, params: FusionParams, compensate: bool):
    wp = make_workpiece(name, seed=HELD_OUT_SEED)
    seam, normals = wp.seam_truth()
    tree = cKDTree(seam)
    frames = open_loop_frames(name)
    laser = {f.index: triangulate(extract_stripes(f.image, CAL), CAL)
             for f in frames if f.light == "laser"}
    pos, ang, width, centre = [], [], [], []
    for f in frames:
        if f.light != "led" or len(f.truth.seam_px) < 100 or f.index + 1 not in laser:
            continue
        if compensate:
            pts = laser_near([(laser[k], frames[k].stage) for k in NEIGHBOURS(f.index)
                              if k in laser], CAL, f.stage)
        else:
            pts = laser[f.index + 1]
        sp = fuse(detect_groove(f.image), pts, CAL, params)
        assert sp.valid, (name, f.index, sp.reason)
        P, N = to_workpiece(sp.points_cam, sp.normals_cam, CAL, f.stage)
        e = polyline_distance(P, seam)
        _, k = tree.query(P)
        pos.append(e)
        centre.append(e[sp.centre])
        ang.append(np.degrees(np.arccos(np.clip(np.sum(N * normals[k], axis=1), -1, 1))))
        width.append(sp.width_mm[np.isfinite(sp.width_mm)] - wp.gap)
    return (np.concatenate(pos), np.concatenate(ang), np.concatenate(width), np.array(centre))


@pytest.mark.parametrize("name", WORKPIECES)
def test_fused_seam_position_and_width(name: str) -> None:
    """Guards at ~1.5× the measured figures (over these parts: position RMS 0.0013–0.0027
    mm, worst 0.0081; the seam point's RMS ≤ 0.0025; width p95 ≤ 0.0069 mm, s_curve)."""
    pos, ang, width, centre = _fused_errors(name, FusionParams(), compensate=True)
    assert np.sqrt(np.mean(pos**2)) <= 0.004 and pos.max() <= 0.012, \
        (np.sqrt(np.mean(pos**2)), pos.max())
    assert np.sqrt(np.mean(centre**2)) <= 0.004, np.sqrt(np.mean(centre**2))
    assert np.percentile(np.abs(width), 95) <= 0.01
    assert np.all(np.isfinite(ang))


@pytest.mark.parametrize("name", WORKPIECES)
def test_fused_normals(name: str) -> None:
    """Measured: RMS 0.085–0.163°, worst 0.69°; guards at ~1.5×."""
    _, ang, _, _ = _fused_errors(name, FusionParams(), compensate=True)
    assert np.sqrt(np.mean(ang**2)) <= 0.25 and ang.max() <= 1.0, \
        (np.sqrt(np.mean(ang**2)), ang.max())


@pytest.mark.parametrize("name", ["saddle", "lifted"])
def test_motion_compensation_beats_the_paper_where_the_surface_is_not_level(name) -> None:
    ours, *_ = _fused_errors(name, FusionParams(), compensate=True)
    paper, *_ = _fused_errors(name, FusionParams.paper(), compensate=False)
    assert np.sqrt(np.mean(ours**2)) < 0.3 * np.sqrt(np.mean(paper**2))


def test_fusion_failure_modes() -> None:
    f = next(f for f in open_loop_frames("flat") if f.light == "led")
    g = detect_groove(f.image)
    empty = LaserPoints(np.zeros((0, 3)), np.zeros(0, np.intp), np.zeros((0, 2)))
    assert "too few laser points" in fuse(g, empty, CAL).reason
    blank = detect_groove(np.full((1200, 1600), 200, np.uint8))
    assert not fuse(blank, empty, CAL).valid
    # each stage's failure, with its reason, from a real LED frame and its laser frame
    frames = open_loop_frames("flat")
    k = next(i for i, f in enumerate(frames) if f.light == "led" and i + 1 < len(frames))
    g = detect_groove(frames[k].image)
    pts = triangulate(extract_stripes(frames[k + 1].image, CAL), CAL)
    assert fuse(g, pts, CAL).valid
    far = LaserPoints(pts.points_cam + np.array([0.0, 40.0, 0.0]), pts.plane, pts.uv)
    assert fuse(g, far, CAL).reason == "too few laser points near the groove (0)"
    one = LaserPoints(pts.points_cam[pts.plane == 0], pts.plane[pts.plane == 0],
                      pts.uv[pts.plane == 0])
    assert "do not span a surface" in fuse(g, one, CAL).reason
    heavy = FusionParams(min_weight=1e9)
    assert fuse(g, pts, CAL, heavy).reason == (
        "no groove pixel has enough laser weight near its ray")
    backwards = replace(g, pixels=g.pixels[::-1].copy())
    assert fuse(backwards, pts, CAL).reason == (
        "the groove is not a function of the image column")
