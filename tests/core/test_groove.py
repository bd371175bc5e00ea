"""Groove detection against the simulator's ground truth, and its failure modes."""

import numpy as np
import pytest

from core.geometry.polyline import polyline_distance
from core.sim.workpieces import WORKPIECES
from core.vision.groove import GrooveParams, detect_groove
from tests.conftest import open_loop_frames, renderer


def _errors(name: str, setting: GrooveParams, measured_only: bool = False
            ) -> tuple[np.ndarray, int, int]:
    errors, frames, invalid = [], 0, 0
    for f in open_loop_frames(name):
        if f.light != "led" or len(f.truth.seam_px) < 400:
            continue
        frames += 1
        d = detect_groove(f.image, setting)
        if not d.valid:
            invalid += 1
            continue
        assert np.all(np.diff(d.pixels[:, 0]) > 0)  # ordered by u
        # at most 4 px apart (a seam's end point up to one column step beyond)
        assert np.diff(d.pixels[:, 0]).max() <= 8.0 + 1e-9
        assert np.diff(d.pixels[1:-1, 0]).max() <= 4.0 + 1e-9
        keep = ~d.interpolated if measured_only else slice(None)
        errors.append(polyline_distance(d.pixels[keep], f.truth.seam_px))
    return np.concatenate(errors), frames, invalid


@pytest.mark.parametrize("name", WORKPIECES)
def test_improved_detector_meets_the_accuracy_targets(name: str) -> None:
    """Every workpiece, hard ones included: the measured points within the targets
    (RMS ≤ 0.15 px, worst ≤ 1.0 px), and the bridged ones never far off (no scratch
    followed)."""
    err, frames, invalid = _errors(name, GrooveParams(), measured_only=True)
    assert frames >= 20 and invalid == 0
    rms_px = float(np.sqrt(np.mean(err**2)))
    assert rms_px <= 0.15, rms_px
    assert err.max() <= 1.0, err.max()
    every, _, _ = _errors(name, GrooveParams())
    assert every.max() <= 10.0, every.max()  # bridged: flagged, and still on the seam


@pytest.mark.parametrize("name", ["s_curve", "corner"])
def test_improved_detector_beats_the_paper_on_curves(name: str) -> None:
    improved, _, _ = _errors(name, GrooveParams())
    paper, _, _ = _errors(name, GrooveParams.paper())
    assert np.sqrt(np.mean(improved**2)) < 0.5 * np.sqrt(np.mean(paper**2))
    assert improved.max() < paper.max()


def test_tack_welds_are_bridged_and_flagged() -> None:
    r = renderer("flat", True)
    wp = r.wp
    tack = wp.tacks[0]
    from core.sim.openloop import start_stage

    s = start_stage(r, tack.y)
    img, truth = r.render("led", s, [0.0, -38.3], np.random.default_rng(0))
    d = detect_groove(img)
    assert d.valid and d.interpolated.any()
    bridged = d.pixels[d.interpolated]
    assert polyline_distance(bridged, truth.seam_px).max() < 1.5
    assert np.isnan(d.width_px[d.interpolated]).all()


def test_gap_width_is_measured() -> None:
    """The median width of one frame (at the nominal 30 mm depth) within 1.5× of the
    errors measured: −0.0018, −0.0034, −0.0056 mm for gaps of 0.03, 0.06, 0.1 mm."""
    for gap in (0.03, 0.06, 0.1):
        r = renderer("flat", True, gap)
        from core.sim.openloop import start_stage

        img, _ = r.render("led", start_stage(r, 60.0), [0.0, -38.3], np.random.default_rng(1))
        d = detect_groove(img)
        width_mm = d.median_width_px * 30.0 / r.rig.camera.fx
        assert abs(width_mm - gap) < 0.0085, (gap, width_mm)


def _synthetic(angle_deg: float = 0.0, offset: float = 0.0, dtype=np.uint8) -> np.ndarray:
    h, w = 1200, 1600
    vv, uu = np.mgrid[0:h, 0:w].astype(np.float64)
    a = np.radians(angle_deg)
    d = (vv - 600 - offset) * np.cos(a) - (uu - 800) * np.sin(a)
    img = 220.0 * (1 - 0.9 * np.exp(-0.5 * (d / 1.8) ** 2))
    img += np.random.default_rng(0).normal(0, 2, img.shape)
    top = 255 if dtype == np.uint8 else 65535
    return np.clip(img * top / 255, 0, top).astype(dtype)


@pytest.mark.parametrize("angle", [-30.0, 0.0, 30.0])
def test_groove_at_an_angle_and_16_bit(angle: float) -> None:
    for dtype in (np.uint8, np.uint16):
        d = detect_groove(_synthetic(angle, dtype=dtype))
        assert d.valid, d.reason
        a = np.radians(angle)
        v_true = 600 + (d.pixels[:, 0] - 800) * np.tan(a)
        assert np.abs(d.pixels[:, 1] - v_true).max() < 0.5


def test_groove_leaving_the_image() -> None:
    img = _synthetic(30.0, offset=300.0)  # crosses the bottom edge
    d = detect_groove(img)
    assert d.valid and d.pixels[:, 0].max() < 1400 and d.pixels[:, 1].max() <= 1199


@pytest.mark.parametrize("image, words", [
    (np.full((1200, 1600), 200, np.uint8), "no dark groove"),
    (np.full((1200, 1600), 255, np.uint8), "no dark groove"),
    (np.zeros((1200, 1600), np.uint8), "no dark groove"),
])
def test_no_groove_is_a_result_with_a_reason(image, words) -> None:
    for params in (GrooveParams(), GrooveParams.paper()):
        d = detect_groove(image, params)
        assert not d.valid and d.reason and len(d.pixels) == 0
    assert words in detect_groove(image).reason


def test_strided_input_and_bad_input() -> None:
    img = _synthetic()
    big = np.zeros((1200, 3200), np.uint8)
    big[:, ::2] = img
    d = detect_groove(big[:, ::2])
    assert d.valid and np.abs(d.pixels[:, 1] - 600).max() < 0.5
    with pytest.raises(ValueError, match="2-D"):
        detect_groove(np.zeros((10, 10, 3), np.uint8))
    with pytest.raises(ValueError, match="uint8 or uint16"):
        detect_groove(np.zeros((100, 100), np.float32))


def test_a_long_scratch_near_the_seam_is_not_followed() -> None:
    """A 6 mm scratch 0.4 mm beside the seam and nearly parallel to it, as dark as a
    deep scratch gets, under a tack weld that hides the gap."""
    from dataclasses import replace

    from core.sim.openloop import start_stage
    from core.sim.render import Renderer
    from core.sim.rig import default_rig
    from core.sim.workpieces import Scratch, TackWeld, make_workpiece

    base = make_workpiece("flat", scratches=False, tacks=False)
    wp = replace(base, scratches=(Scratch((0.4, 27.0), (0.55, 33.0), 0.03, 0.65),),
                 tacks=(TackWeld(30.0, 3.0, 1.6),))
    r = Renderer(default_rig(), wp)
    for y in (28.0, 30.0, 32.0):
        img, truth = r.render("led", start_stage(r, y), [0.0, -38.3], np.random.default_rng(2))
        d = detect_groove(img)
        assert d.valid, d.reason
        assert polyline_distance(d.pixels, truth.seam_px).max() < 1.5


def test_laser_stripes_in_16_bit() -> None:
    from core.sim.rig import default_rig
    from core.vision.laser import extract_stripes

    f = next(f for f in open_loop_frames("flat") if f.light == "laser")
    cal = default_rig().calibration()
    a = extract_stripes(f.image, cal)
    b = extract_stripes(f.image.astype(np.uint16) * 257, cal)
    for sa, sb in zip(a.stripes, b.stripes, strict=True):
        assert len(sa.uv) == len(sb.uv) and np.allclose(sa.uv, sb.uv, atol=0.05)


def test_odd_image_sizes() -> None:
    img = _synthetic(10.0)[:1197, :1597]
    d = detect_groove(img)
    assert d.valid
    v_true = 600 + (d.pixels[:, 0] - 800) * np.tan(np.radians(10.0))
    assert np.abs(d.pixels[:, 1] - v_true).max() < 0.5


def _signed_offset(pixels: np.ndarray, truth_px: np.ndarray) -> np.ndarray:
    """v of each detected point (N×2 [u, v], px) minus the true seam's v at its u, over
    the points within the true seam's span of u (the groove runs along the image's u)."""
    order = np.argsort(truth_px[:, 0])
    tu, tv = truth_px[order, 0], truth_px[order, 1]
    inside = (pixels[:, 0] >= tu[0]) & (pixels[:, 0] <= tu[-1])
    return pixels[inside, 1] - np.interp(pixels[inside, 0], tu, tv)


#: seeds no parameter was ever tuned on (the harness and the tuning use 0, 1, 2)
HELD_OUT = {"flat": 17, "s_curve": 23, "corner": 31, "saddle": 41, "lifted": 53,
            "scratched": 61, "high_low": 67, "narrowing": 71, "glare": 79, "ends": 83}


@pytest.mark.parametrize("name", sorted(HELD_OUT))
def test_on_a_held_out_seed_the_improved_detector_meets_targets_the_paper_misses(name):
    """On a seed nobody tuned on, over the measured (not bridged) points: RMS ≤ 0.15 px
    and worst ≤ 1.0 px, no frame with a point over 1.5 px, the seam's ends (plate edges)
    found within 2 px (the targets; corner seed 31 has a scratch crossing the seam at the
    image's first columns, which the end check of the chain flags); the paper's detector
    fails the RMS on every workpiece (0.17 px and more): a regression to it fails here."""
    from core.sim.openloop import open_loop_run
    from core.sim.workpieces import make_workpiece

    seed = HELD_OUT[name]
    frames = [f for f in open_loop_run(make_workpiece(name, seed=seed), seed=seed)
              if f.light == "led" and len(f.truth.seam_px) >= 400]
    assert len(frames) >= 20

    ends: list[float] = []
    signed: list[np.ndarray] = []

    def errors(params: GrooveParams) -> np.ndarray:
        out = []
        for f in frames:
            d = detect_groove(f.image, params)
            assert d.valid, d.reason
            measured = ~d.interpolated
            e = polyline_distance(d.pixels[measured], f.truth.seam_px)
            out.append(e)
            if params.mode == "improved":
                signed.append(_signed_offset(d.pixels[measured], f.truth.seam_px))
                assert e.max() <= 1.5, (f.index, e.max())  # no frame with a point off
                t = f.truth.seam_px
                if t[0, 0] > 8:  # the seam starts inside the image
                    assert d.ends[0], f.index
                    ends.append(abs(d.pixels[0, 0] - t[0, 0]))
                if t[-1, 0] < f.image.shape[1] - 9:
                    assert d.ends[1], f.index
                    ends.append(abs(d.pixels[-1, 0] - t[-1, 0]))
        return np.concatenate(out)

    improved, paper = errors(GrooveParams()), errors(GrooveParams.paper())
    rms = lambda e: float(np.sqrt(np.mean(e**2)))  # noqa: E731
    assert rms(improved) <= 0.15 and improved.max() <= 1.0, (rms(improved), improved.max())
    assert rms(paper) > 0.15, rms(paper)
    assert rms(improved) <= rms(paper) and improved.max() <= paper.max()
    assert max(ends, default=0.0) <= 2.0, ends  # the seam's end within 2 px
    # no bias across the groove: its distance is unsigned, a shifted centre would pass
    # the RMS for a long way (measured: |mean| ≤ 0.013 px on every held-out seed)
    bias = float(np.mean(np.concatenate(signed)))
    assert abs(bias) <= 0.03, bias
    if name == "ends":
        assert len(ends) >= 8


#: frames where a scratch crossing the groove at 15–20° took it over (found on seeds
#: held out from the tuning): a tracklet linked along the scratch into the groove at the
#: crossing, a scratch arm chosen at a join because its first point lies on the groove's
#: line at the crossing although it leaves it at its own angle
CROSSINGS = {4: (6, 10, 12, 74), 5: (24,), 14: (34,)}


@pytest.mark.parametrize("seed", sorted(CROSSINGS))
def test_a_crossing_scratch_never_takes_the_groove(seed):
    """On those frames every measured point is within 1.5 px of the true seam (the
    chain entered the scratch and left the groove for 40–150 px before)."""
    from core.sim.openloop import open_loop_run
    from core.sim.workpieces import make_workpiece

    wanted = CROSSINGS[seed]
    frames = open_loop_run(make_workpiece("scratched", seed=seed), frames=max(wanted) + 1,
                           seed=seed)
    checked = 0
    for f in frames:
        if f.index not in wanted:
            continue
        assert f.light == "led"
        d = detect_groove(f.image)
        assert d.valid, d.reason
        err = polyline_distance(d.pixels, f.truth.seam_px)[~d.interpolated]
        assert err.max() <= 1.5, (f.index, err.max())
        checked += 1
    assert checked == len(wanted)


def test_a_chain_end_joined_only_by_a_long_bridge_is_no_measurement():
    """The bench's worst frame (scratched, seed 21, frame 28): the chain's left end was a
    scratch's piece 44 px above the groove, joined to it through a 60 px bridge, and 3 of
    its columns counted as measured. Now no measured point is off by more than 1.5 px."""
    from core.sim.openloop import open_loop_run
    from core.sim.workpieces import make_workpiece

    wp = make_workpiece("scratched", seed=21)
    frame = next(f for f in open_loop_run(wp, seed=21) if f.index == 28)
    g = detect_groove(frame.image)
    assert g.valid, g.reason
    d = polyline_distance(g.pixels, frame.truth.seam_px)
    measured = ~np.asarray(g.interpolated, bool)
    assert measured.sum() > 200 and d[measured].max() <= 1.5, d[measured].max()


def test_end_islands_are_the_few_measurements_a_long_bridge_joins():
    from core.vision.groove import _without_end_islands

    p = GrooveParams()  # (6 points, 32 px: 8 samples of 4 px)
    u = np.arange(60) * 4.0
    m = np.ones(60, bool)
    m[2:17] = False  # two measured columns, then 15 bridged ones (60 px)
    m[18:40] = False  # one more, then 22 bridged: the main body from 40 on
    out = _without_end_islands(m, u, p)
    assert not out[:40].any() and out[40:].all()
    kept = np.ones(60, bool)
    kept[6:21] = False  # six measured columns at the end hold on their own
    assert (_without_end_islands(kept, u, p) == kept).all()
    short = np.ones(60, bool)
    short[2:9] = False  # a 7-column bridge (28 px + the step) is no separation
    assert (_without_end_islands(short, u, p) == short).all()
    right = m[::-1].copy()  # the same at the right end
    assert (_without_end_islands(right, u, p) == out[::-1]).all()
