"""Closed-loop teaching on the twin, the assembly-error experiment and the sample replay,
against ground truth."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from core.geometry import transforms
from core.geometry.polyline import polyline_distance
from core.sim.workpieces import BASIC as WORKPIECES  # the hard ones: test_hard_cases.py
from core.teach.session import TeachingSession
from core.teach.sources import RecordingSource
from tests.conftest import closed_loop_run


def _root_mean_square(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(a**2)))


@pytest.mark.parametrize("name", WORKPIECES)
def test_closed_loop_teaching_follows_the_whole_seam(name):
    wp, st, session = closed_loop_run(name)
    assert st.state == "done", st.reason
    assert st.reason == "end of the source"
    seam, normals = wp.seam_truth()
    path = st.path
    # the whole teaching range, both ends
    ends = transforms.apply(wp.T_work_part, wp.part.seam_points(np.array(wp.y_range)))
    assert np.linalg.norm(path.p - ends[0], axis=1).min() < 1.0
    assert np.linalg.norm(path.p - ends[1], axis=1).min() < 1.0
    # the seam stayed in the field of view: every LED frame found the groove, and the
    # tracking error stayed far inside the half field (±7 mm across)
    assert all(d.valid for d in session.detections)
    errors = np.array([e for _, e in st.tracking])
    assert np.abs(errors).max() < 1.0
    dist = polyline_distance(path.p, seam)
    spread = _root_mean_square(dist)
    # the figures the README quotes (the paper: ≤ 0.24 mm / 0.54°)
    assert spread <= 0.005 and dist.max() <= 0.015, (spread, dist.max())
    _, k = cKDTree(seam).query(path.p)
    angle = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", path.n, normals[k]), -1, 1)))
    assert _root_mean_square(angle) <= 0.25
    # resampled at 1 mm with unit tangents along the travel
    step = np.linalg.norm(np.diff(path.p, axis=0), axis=1)
    # (1 mm of arc; the chord across a corner is shorter)
    assert np.median(step) == pytest.approx(1.0, abs=1e-3)
    assert step.max() <= 1.0 + 1e-6 and step.min() > 0.9
    assert np.allclose(np.linalg.norm(path.tangent, axis=1), 1.0)
    assert np.all(path.tangent[:, 1] > 0.5)  # in travel order, never reversed
    assert np.all(np.einsum("ij,ij->i", path.tangent[1:], path.tangent[:-1]) > 0.9)
    # the gap width carried along: the workpiece's gap
    assert np.nanmedian(path.width) == pytest.approx(wp.gap, abs=0.01)
    assert st.dropped == 0 and st.finished


def test_the_papers_assembly_error_experiment():
    _, flat, _ = closed_loop_run("flat")
    lifted_wp, lifted, _ = closed_loop_run("lifted")
    # the far end of the plate (part y = 120) in the workpiece frame: 5 mm up
    end = transforms.apply(lifted_wp.T_work_part, np.array([[0.0, 120.0, 0.0]]))[0]
    z_f = np.interp(end[1], flat.path.p[:, 1], flat.path.p[:, 2])
    z_l = np.interp(end[1], lifted.path.p[:, 1], lifted.path.p[:, 2])
    assert z_l - z_f == pytest.approx(5.0, abs=0.05)

    def direction(p: np.ndarray) -> np.ndarray:
        c = p - p.mean(axis=0)
        d = np.linalg.svd(c, full_matrices=False)[2][0]
        return d if d[1] > 0 else -d

    d_f, d_l = direction(flat.path.p), direction(lifted.path.p)
    yaw = np.degrees(np.arctan2(d_l[0], d_l[1]) - np.arctan2(d_f[0], d_f[1]))
    pitch = np.degrees(np.arcsin(d_l[2]) - np.arcsin(d_f[2]))
    assert abs(yaw) == pytest.approx(2.0, abs=0.1)  # turned 2° about z
    assert pitch == pytest.approx(np.degrees(np.arcsin(5.0 / 120.0)), abs=0.1)


def test_replay_of_the_shared_sample_against_its_ground_truth(sample_dir):
    src = RecordingSource(sample_dir)
    gt = src.recording.ground_truth()
    session = TeachingSession(src)
    st = session.run()
    assert st.state == "done" and st.dropped == 0
    dist = polyline_distance(st.path.p, np.array(gt["seam"]))
    # the README's 0.005 mm: measured 0.0038 RMS, 0.0071 worst; guards at 1.5×
    assert _root_mean_square(dist) <= 0.0057 and dist.max() <= 0.011, \
        (_root_mean_square(dist), dist.max())
    led = [f.index for f in src.recording.frames if f.light == "led"]
    assert [d.frame for d in session.detections] == led  # one detection per LED frame


#: the README's figure for teaching at 100 frames/s and 6000 mm/min (mm, as written there):
#: the taught path's RMS distance to the truth at the worst workpiece and seed
FAST_RMS_CLAIM = "0.0021"


@pytest.mark.parametrize("name", ["s_curve", "scratched"])
def test_teaching_at_100_fps_and_6000_mm_min_keeps_the_accuracy(name):
    """The twin rendered at 100 frames/s, taught closed loop at 6000 mm/min (seed 7, not
    a bench seed): within the bar (0.005 mm RMS, 0.015 mm worst) and within 1.5× the
    worst the README reports (:data:`FAST_RMS_CLAIM`)."""
    from core.sim.source import SimulatedSource
    from core.sim.workpieces import make_workpiece

    wp = make_workpiece(name, seed=7)
    st = TeachingSession(SimulatedSource(wp, fps=100.0, speed_mm_min=6000.0, seed=7)).run()
    assert st.state == "done", st.reason
    seam, _ = wp.seam_truth()
    d = polyline_distance(st.path.p, seam)
    distance_rms_mm = float(np.sqrt(np.mean(d**2)))  # the path's distance to the seam
    assert distance_rms_mm <= min(0.005, 1.5 * float(FAST_RMS_CLAIM)) and d.max() <= 0.015, (
        distance_rms_mm, d.max(), FAST_RMS_CLAIM)
    assert st.path_length_mm > 90


def test_the_published_fast_teaching_results_are_the_claim():
    """bench/results/fast_teaching.json makes the README's figure no worse than
    :data:`FAST_RMS_CLAIM` (half its last digit for the rounding)."""
    import json
    from pathlib import Path

    rows = json.loads((Path(__file__).parents[2] / "bench" / "results" /
                       "fast_teaching.json").read_text())["rows"]
    figure = max(r["fast"]["rms_mm"] for r in rows)
    assert figure <= float(FAST_RMS_CLAIM) + 0.5e-4, (figure, FAST_RMS_CLAIM)
