"""The capture's coverage (corners in the image's 5×5 regions, the empty ones named) and
the difference between two calibrations, against values built here."""

from __future__ import annotations

import numpy as np
import pytest

from calibration.compare import calibration_change
from calibration.coverage import coverage
from core.sim.rig import default_rig


def test_the_empty_regions_are_named_corners_first():
    w, h = 1000, 500
    # corners only in the left half's upper rows and the bottom-right cell
    uv = [np.array([[50, 50], [450, 150]]), np.array([[950, 480]])]
    c = coverage(uv, (w, h))
    assert c.seen[0, 0] and c.seen[1, 2] and c.seen[4, 4] and c.counts.sum() == 3
    assert "top-left corner" not in c.missing and "bottom-left corner" in c.missing
    assert "top-right corner" in c.missing and len(c.missing) == 25 - 3
    assert c.hint.startswith("add views near the top-right corner, the bottom-left corner")
    full = coverage([np.array([[x, y] for x in np.linspace(0, w - 1, 9)
                               for y in np.linspace(0, h - 1, 9)])], (w, h))
    assert full.missing == () and full.hint == ""


def test_untilted_views_ask_for_tilt():
    T = np.eye(4)
    uv = [np.array([[x, y] for x in np.linspace(0, 99, 9) for y in np.linspace(0, 99, 9)])]
    c = coverage(uv, (100, 100), [T, T])
    assert c.tilts_deg == (0.0, 0.0) and "tilt" in c.hint


def test_the_change_between_two_calibrations():
    a = default_rig().calibration()
    doc = a.to_dict()
    doc["camera_matrix"][1][1] *= 1.003  # fy +0.3 %
    doc["camera_matrix"][0][2] += 3.0  # cx
    doc["camera_matrix"][1][2] -= 4.0  # cy: the principal point moves 5 px
    doc["laser_planes"][1]["d"] += 0.02
    doc["T_world_camera"][0][3] += 0.1
    from core.formats.calibfile import calibration_from_dict

    b = calibration_from_dict(doc)
    ch = calibration_change(a, b)
    assert ch.focal_pct == pytest.approx(0.3, rel=1e-6)
    assert ch.principal_px == pytest.approx(5.0, rel=1e-9)
    assert ch.plane_mm == pytest.approx(0.02, abs=1e-9) and ch.plane_deg == pytest.approx(0)
    assert ch.hand_eye_mm == pytest.approx(0.1) and ch.hand_eye_deg == pytest.approx(0)
    assert not ch.image_size_changed
