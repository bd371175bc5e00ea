"""The hard workpieces of the twin (scratched, high_low, narrowing, glare, ends): their
ground truth, and the pipeline on them against the issue's targets on held-out seeds
(seeds chosen here, never tuned on). The 2D targets are in test_groove.py."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from core.formats.pathfile import path_document
from core.geometry import transforms
from core.geometry.polyline import polyline_distance
from core.sim.openloop import open_loop_run
from core.sim.rig import default_rig
from core.sim.scoring import Mode, score_open_loop
from core.sim.workpieces import HARD, make_workpiece
from core.vision.fusion import to_workpiece
from core.vision.laser import extract_stripes, triangulate
from tests.conftest import closed_loop_run
from tests.support.claims import FALSE_STEP_MEDIAN_MM, RAW_STEP_RMS_MM, STEP_RMS_MM, bound

HELD_OUT = {"scratched": 101, "high_low": 103, "narrowing": 107, "glare": 109, "ends": 113}


def test_the_hard_workpieces_carry_their_conditions() -> None:
    scratched = make_workpiece("scratched", seed=3)
    dark = [s for s in scratched.scratches if s.darkness >= 0.85]  # as dark as the gap
    assert len(dark) >= 8 and max(s.width for s in dark) > 0.1
    assert all(np.hypot(s.b[0] - s.a[0], s.b[1] - s.a[1]) >= 4 for s in dark)
    assert all(s.a[0] * s.b[0] < 0 for s in dark)  # they cross the seam (x = 0)
    angles = [np.degrees(np.arctan2(abs(s.b[0] - s.a[0]), abs(s.b[1] - s.a[1]))) for s in dark]
    assert min(angles) >= 15 - 1e-9 and max(angles) <= 90 + 1e-9
    assert make_workpiece("high_low").step == pytest.approx(0.3)
    narrowing = make_workpiece("narrowing")
    y = np.linspace(0, 100, 2001)
    assert narrowing.gap_at(y).min() == pytest.approx(0.01, abs=1e-4)
    assert narrowing.gap_at(np.array([0.0, 55.0, 100.0])) == pytest.approx(0.06)
    assert len(make_workpiece("glare").glare) == 2
    ends = make_workpiece("ends")
    assert ends.plate_edges and ends.y_range[0] < ends.part.seam_span[0]
    # the true seam point across the step: the gap centre at the mean height of the edges
    seam, _ = make_workpiece("high_low").seam_truth()
    assert np.allclose(seam[:, 2], 0.15)


def test_the_laser_sees_both_plates_of_a_high_low_step() -> None:
    """Triangulated stripe points lie on the low plate (z 0) and the high one (z 0.3),
    both sides as many as on a flat plate (the stripe's two pieces are both found)."""
    cal = default_rig().calibration()
    counts = {}
    for name in ("flat", "high_low"):
        wp = make_workpiece(name, seed=HELD_OUT["high_low"])
        n = 0
        for f in open_loop_run(wp, frames=8, seed=1):
            if f.light != "laser":
                continue
            pts = triangulate(extract_stripes(f.image, cal), cal)
            P, _ = to_workpiece(pts.points_cam, pts.points_cam, cal, f.stage)
            P = transforms.apply(transforms.invert(wp.T_work_part), P)
            d = wp.part.seam_distance(P[:, 0], P[:, 1])
            far = np.abs(d) > 0.2
            z_true = np.where(d > 0, wp.step, 0.0)
            assert np.sqrt(np.mean((P[far, 2] - z_true[far]) ** 2)) < 0.02
            n += int(np.count_nonzero(far))
        counts[name] = n
    assert counts["high_low"] >= 0.9 * counts["flat"], counts


def test_glare_saturates_and_plate_edges_are_dark() -> None:
    glare = next(f for f in open_loop_run(make_workpiece("glare"), frames=2) if f.light == "led")
    assert np.count_nonzero(glare.image >= 255) > 50_000  # saturated bands
    ends = next(f for f in open_loop_run(make_workpiece("ends"), frames=2) if f.light == "led")
    u_end = ends.truth.seam_px[0, 0]
    assert 50 < u_end < 1550  # the seam starts inside the image
    beyond = ends.image[:, : int(u_end) - 20]
    assert np.median(beyond) < 20  # the fixture beyond the plates' edge


def _fused(name: str, seed: int, mode: Mode) -> dict[str, np.ndarray]:
    s = score_open_loop(name, seed, (mode,))[mode]
    return {"e3": s.e3_mm, "ang": s.normal_deg, "step": s.step_mm}


def _rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(a**2)))


@pytest.mark.parametrize("name", HARD)
def test_the_3d_seam_on_hard_surfaces_meets_the_targets(name: str) -> None:
    """3D RMS ≤ 0.005 mm, worst ≤ 0.015 mm and normals ≤ 0.3° RMS on every hard case,
    crossing scratches, the high-low step and the plates' edges included. The paper's
    pipeline fails on the cases the improved one claims (scratches: position; high-low:
    normals)."""
    seed = HELD_OUT[name]
    f = _fused(name, seed, "improved")
    assert _rms(f["e3"]) <= 0.005, _rms(f["e3"])
    assert f["e3"].max() <= 0.015, f["e3"].max()
    assert _rms(f["ang"]) <= 0.3, _rms(f["ang"])
    if name == "high_low":  # the step height, per point
        assert f["step"].size > 100
        assert _rms(f["step"] - 0.3) <= bound(RAW_STEP_RMS_MM), _rms(f["step"] - 0.3)
        paper = _fused(name, seed, "paper")
        assert _rms(paper["ang"]) > 1.0
    if name == "scratched":
        paper = _fused(name, seed, "paper")
        assert _rms(paper["e3"]) > 0.05


@pytest.mark.parametrize("name", ["scratched", "high_low", "ends"])
def test_teaching_on_hard_surfaces_follows_the_seam(name: str) -> None:
    """Closed loop: the tracker never follows a scratch; across the step the path
    carries the step height; a seam that starts and ends inside the teaching range is
    searched for, taught from end to end and the session says why it ended; every point
    carries the groove's confidence."""
    wp, st, _ = closed_loop_run(name)
    assert st.state == "done", st.reason
    if name == "ends":
        assert st.reason == "the seam ended in view (a plate's edge)"
        y = st.path.p[:, 1]
        lo, hi = wp.part.seam_span
        assert lo <= y.min() < lo + 2.0 and hi - 2.0 < y.max() <= hi, (y.min(), y.max())
    errors = np.array([e for _, e in st.tracking])
    if name == "ends":  # found mid-way: where the stage was when the seam came in view
        assert np.abs(errors[0]) < 2.0
        errors = errors[10:]  # then converged
    assert np.abs(errors).max() < 1.0
    seam, normals = wp.seam_truth()
    dist = polyline_distance(st.path.p, seam)
    assert _rms(dist) <= 0.005 and dist.max() <= 0.015, (_rms(dist), dist.max())
    # normals (the README's ≤ 0.25° RMS; measured 0.09–0.20°) and gap width (p95 error
    # measured 0.004–0.017 mm; guard at 1.5×) against the truth at each point
    _, k = cKDTree(seam).query(st.path.p)
    angle = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", st.path.n, normals[k]),
                                         -1.0, 1.0)))
    assert _rms(angle) <= 0.25, _rms(angle)
    measured = np.isfinite(st.path.width)
    assert measured.mean() > 0.9
    gap_error = st.path.width[measured] - wp.gap_at(st.path.p[measured, 1])
    assert np.percentile(np.abs(gap_error), 95) <= 0.025, np.percentile(np.abs(gap_error), 95)
    doc = path_document(st.path, [], st.raw_points)
    conf = np.array([p["confidence"] for p in doc["points"]])
    assert np.all((conf >= 0) & (conf <= 1)) and conf.mean() > 0.5
    assert len(doc["raw_points"]["confidence"]) == len(st.raw_points)
    steps = np.array([p["step_mm"] for p in doc["points"]], dtype=float)
    if name == "high_low":
        assert np.nanmedian(steps) == pytest.approx(0.3, abs=bound(STEP_RMS_MM))
    else:  # no step where there is none
        assert np.nanmedian(steps) < bound(FALSE_STEP_MEDIAN_MM), np.nanmedian(steps)
