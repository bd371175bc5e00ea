"""The panel's images: downscaled, RGB, with the detections drawn where they were
detected (measured green, bridged magenta, stripes in their plane's colour)."""

from __future__ import annotations

import numpy as np

from core.vision.groove import GrooveDetection
from core.vision.laser import Stripe, StripeSet
from frontend.images import BRIDGED, MEASURED, STRIPES, laser_view, led_view, preview_rgb


def test_preview_is_rgb_640_wide_from_8_and_16_bit() -> None:
    img8 = np.full((1200, 1600), 200, np.uint8)
    rgb, s = preview_rgb(img8)
    assert rgb.shape == (480, 640, 3) and rgb.dtype == np.uint8 and s == 0.4
    assert np.all(rgb == 200)
    rgb16, _ = preview_rgb(img8.astype(np.uint16) << 8)
    np.testing.assert_array_equal(rgb16, rgb)
    small, s = preview_rgb(np.zeros((100, 200), np.uint8))
    assert small.shape == (100, 200, 3) and s == 1.0  # never upscaled


def test_groove_drawn_green_where_measured_magenta_where_bridged() -> None:
    img = np.full((1200, 1600), 230, np.uint8)
    u = np.arange(0, 1600, 4.0)
    v = np.full_like(u, 600.0)
    bridged = (u > 700) & (u < 900)
    g = GrooveDetection(True, np.column_stack([u, v]), bridged, np.ones_like(u))
    out = led_view(img, g)
    row = out[int(round((600 + 0.5) * 0.4 - 0.5))]
    cols_measured = [40, 100, 500]
    cols_bridged = [int(800 * 0.4)]
    for c in cols_measured:
        assert tuple(row[c]) == MEASURED
    for c in cols_bridged:
        assert tuple(row[c]) == BRIDGED
    assert tuple(out[50, 50]) == (230, 230, 230)  # off the groove: the image
    failed = led_view(img, GrooveDetection.failed("no groove"))
    assert np.all(failed == 230)


def test_stripe_centres_in_their_plane_colour() -> None:
    img = np.zeros((1200, 1600), np.uint8)
    u = np.arange(0, 1600, 2.0)
    s0 = Stripe(0, np.column_stack([u, 0.5 * u]), np.ones_like(u))
    s1 = Stripe(1, np.column_stack([u, 1100 - 0.5 * u]), np.ones_like(u))
    out = laser_view(img, StripeSet((s0, s1)))
    r = lambda x: int(round((x + 0.5) * 0.4 - 0.5))  # noqa: E731
    assert tuple(out[r(200), r(400)]) == STRIPES[0]
    assert tuple(out[r(900), r(400)]) == STRIPES[1]
    assert np.count_nonzero(out.any(axis=2)) > 500


def test_status_line_reports_how_much_of_the_groove_was_measured() -> None:
    """The console's groove line: the share of measured points, the mean confidence, and
    the seam's ends in view — from the detection, counted here independently."""
    from frontend.status import groove_line

    u = np.arange(0, 1600, 4.0)
    bridged = u >= 1200  # a quarter bridged
    conf = np.where(bridged, 0.0, 0.8)
    g = GrooveDetection(True, np.column_stack([u, np.full_like(u, 600.0)]), bridged,
                        np.ones_like(u), confidence=conf, ends=(True, False))
    line = groove_line(g)
    assert "75 % measured" in line and "confidence 0.60" in line
    assert "seam ends in view (left)" in line
    assert groove_line(None) == "groove —"
    assert "no groove" in groove_line(GrooveDetection.failed("no groove"))


def test_the_status_block_says_what_to_do_next_in_every_state() -> None:
    from dataclasses import replace

    from core.teach.session import STATES, SessionState
    from frontend.status import HINTS, headline

    assert set(HINTS) == set(STATES)
    assert headline(None, 0).startswith(f"**{HINTS['idle']}**")
    for state in STATES:
        text = headline(replace(SessionState(source="simulated flat"), state=state), 3)
        first, second = text.splitlines()
        assert first.strip() == f"**{HINTS[state]}**"
        assert second == f"{state} · session 3 · simulated flat"


def test_a_normal_end_shows_a_summary_not_the_last_problem() -> None:
    """After a taught session: length, points, gap width min/median/max, bridged share,
    step, tracking error and dropped frames — and no 'last problem' (a fusion hiccup on
    a frame is not a fault); while running and on an error it still shows."""
    from dataclasses import replace

    from core.formats.pathfile import ProcessedPath
    from core.teach.session import SessionState
    from frontend.status import status_markdown

    m = 11
    p = np.column_stack([np.zeros(m), np.arange(m, dtype=float), np.zeros(m)])
    n = np.tile([0.0, 0.0, 1.0], (m, 1))
    width = np.linspace(0.05, 0.07, m)
    conf = np.r_[np.zeros(2), np.ones(m - 2)]
    path = ProcessedPath(p, np.tile([0.0, 1.0, 0.0], (m, 1)), n, width, np.zeros(m),
                         np.zeros(m, np.int64), np.ones(m, bool), conf, np.full(m, 0.3))
    st = replace(SessionState(source="simulated flat"), state="done", path=path,
                 last_problem="frame 56: a single stripe", dropped=1,
                 tracking=((0.0, 0.03), (0.1, -0.04)))
    text = status_markdown(st, m, path.length_mm, 0.06)
    assert "taught** 11 points over 10.0 mm" in text
    assert "min 0.050 · median 0.060 · max 0.070 mm" in text
    assert "bridged 18 %" in text and "high-low step median 0.300 mm" in text
    assert "tracking error RMS 0.035 mm · frames dropped 1" in text
    assert "last problem" not in text
    running = replace(st, state="running", path=None)
    assert "last problem: frame 56" in status_markdown(running, 0, 0.0, 0.06)
