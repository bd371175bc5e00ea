"""The PI tracker and the path processing, on exact inputs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from core.errors import FormatError
from core.formats.pathfile import (
    Detection,
    RawPoints,
    load_path,
    path_document,
    path_from_document,
    save_path,
)
from core.teach.path import PathParams, process
from core.teach.tracking import PIController, TrackingParams


def test_pi_output_units_and_sign():
    pi = PIController(TrackingParams(kp=100.0, ki=0.01))
    # 0.5 mm to +x: move the workpiece toward −x at Kp·e (+ Ki·e) mm/min
    assert pi.update(0.5) == pytest.approx(-(100 * 0.5 + 0.01 * 0.5))
    assert pi.integral == pytest.approx(0.5)
    assert pi.update(0.5, feed_forward_mm_min=200.0) == pytest.approx(
        200.0 - (50.0 + 0.01 * 1.0))


def test_pi_saturates_without_winding_up():
    pi = PIController(TrackingParams(kp=100.0, ki=1.0, speed_limit_mm_min=300.0))
    for _ in range(50):
        out = pi.update(10.0)
    assert out == -300.0 and pi.integral == 0.0  # saturated from the start: no windup
    assert pi.update(0.0) == 0.0


def test_pi_without_a_seam_holds_the_feed_forward():
    pi = PIController()
    pi.update(0.2)
    integral = pi.integral
    assert pi.update(float("nan"), 123.0) == 123.0 and pi.integral == integral
    with pytest.raises(ValueError):
        TrackingParams(kp=-1.0)


def _polyline(y: np.ndarray) -> np.ndarray:
    """A seam with two corners (25° and −25°) on a plate tilted 10° about y."""
    x = np.where(y < 30, 0.0, (y - 30) * np.tan(np.radians(25)))
    x = np.where(y < 60, x, 30 * np.tan(np.radians(25)))
    return np.column_stack([x, y, x * np.tan(np.radians(10))])


def _raw(rng, outliers: int = 0) -> tuple[RawPoints, np.ndarray]:
    y = np.sort(rng.uniform(0, 90, 3000))
    p = _polyline(y) + rng.normal(0, 0.003, (len(y), 3))
    n = np.tile([-np.sin(np.radians(10)), 0.0, np.cos(np.radians(10))], (len(y), 1))
    bad = rng.choice(len(y), outliers, replace=False)
    p[bad, 0] += rng.choice([-1, 1], outliers) * rng.uniform(0.2, 2.0, outliers)
    raw = RawPoints(p, n, y / 38.0, (y // 2.6).astype(np.int64) * 2,
                    np.full(len(y), 0.06), np.ones(len(y)))
    return raw, bad


def _distance_to_truth(p: np.ndarray) -> np.ndarray:
    fine = _polyline(np.linspace(-1, 91, 92001))
    from scipy.spatial import cKDTree

    return cKDTree(fine).query(p)[0]


def test_corners_stay_sharp_and_outliers_go():
    raw, bad = _raw(np.random.default_rng(0), outliers=60)
    path = process(raw)
    assert not path.inliers[bad].any()
    assert path.inliers.mean() > 0.97
    d = _distance_to_truth(path.p)
    assert d.max() < 0.02  # at the corners too
    # the corner apex itself is on the path (not cut)
    apex = _polyline(np.array([30.0, 60.0]))
    assert np.linalg.norm(path.p[:, None] - apex[None], axis=2).min(axis=0).max() < 0.6
    assert np.allclose(np.linalg.norm(path.n, axis=1), 1.0)
    assert np.abs(np.einsum("ij,ij->i", path.n, path.tangent)).max() < 1e-9
    assert np.nanmedian(path.width) == pytest.approx(0.06)


@pytest.mark.parametrize("seed", range(10, 16))
def test_a_corner_is_never_run_past(seed):
    """Past a corner the path follows the outgoing line, never the incoming one extended:
    at every resampled point within 2 mm of a corner, within 0.006 mm of the truth (the
    fit's own noise; a line extended 0.2 mm past a 25° corner is 0.08 mm off)."""
    path = process(_raw(np.random.default_rng(seed))[0])
    apex = _polyline(np.array([30.0, 60.0]))
    near = np.linalg.norm(path.p[:, None] - apex[None], axis=2).min(axis=1) < 2.0
    assert near.sum() >= 6
    assert _distance_to_truth(path.p[near]).max() <= 0.006, \
        _distance_to_truth(path.p[near]).max()


def test_a_plain_average_would_round_the_corners():
    raw, _ = _raw(np.random.default_rng(1))
    sharp = process(raw)
    round_ = process(raw, PathParams(prefer_centred=1e9))  # one-sided fits never chosen
    assert _distance_to_truth(round_.p).max() > 3 * _distance_to_truth(sharp.p).max()


def test_path_document_round_trip(tmp_path):
    raw, _ = _raw(np.random.default_rng(2))
    path = process(raw)
    dets = [Detection(0, True, np.array([[0.0, 1.0], [4.0, 1.5]])), Detection(2, False,
                                                                            np.zeros((0, 2)))]
    out = save_path(path_document(path, dets, raw, {"source": "test"}), tmp_path / "p.json")
    back = load_path(out)
    assert np.allclose(back.p, path.p, atol=1e-5) and np.allclose(back.n, path.n, atol=1e-6)
    assert [d.valid for d in back.detections] == [True, False]
    assert back.document["source"] == "test" and back.document["format"] == "seamteach-path/1"
    assert len(back.document["raw_points"]["p"]) == len(raw)


@pytest.mark.parametrize("doc, match", [
    ([], "must be a JSON object"),
    ({"format": "seamteach-path/2", "points": []}, "major version 2"),
    ({"format": "seamteach-path/1", "points": [{"p": [0, 0], "n": [0, 0, 1]}]},
     r"points\[0\].p: must be a list of 3"),
    ({"format": "seamteach-path/1", "points": [{"p": [0, 0, 0], "n": [0, 0, 2]}]},
     r"points\[0\].n has length 2"),
    ({"format": "seamteach-path/1", "units": "inch", "points": []}, "units must be 'mm'"),
])
def test_bad_path_documents(doc, match):
    with pytest.raises(FormatError, match=match):
        path_from_document(json.loads(json.dumps(doc)))


def test_too_few_points_give_an_empty_path():
    raw, _ = _raw(np.random.default_rng(3))
    few = RawPoints(raw.p[:2], raw.n[:2], raw.t[:2], raw.frame[:2], raw.width[:2],
                    raw.weight[:2])
    assert len(process(few)) == 0 and len(process(RawPoints.empty())) == 0
