import numpy as np
import pytest

from core.sim.openloop import start_stage
from core.sim.workpieces import WORKPIECES, canonical_name, make_workpiece
from tests.conftest import renderer


@pytest.mark.parametrize("name", WORKPIECES)
def test_true_seam_lies_on_the_surface_with_unit_upward_normals(name: str) -> None:
    wp = make_workpiece(name)
    seam, normals = wp.seam_truth()
    assert len(seam) > 2000
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0)
    assert np.all(normals[:, 2] > 0.7)  # out of the material, toward the sensor
    steps = np.linalg.norm(np.diff(seam, axis=0), axis=1)
    assert steps.max() < 0.05  # dense polyline
    # the normal is perpendicular to the seam direction
    tangent = np.diff(seam, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    assert np.abs(np.sum(tangent * normals[:-1], axis=1)).max() < 0.02


def test_saddle_tilts_and_changes_working_distance() -> None:
    wp = make_workpiece("saddle")
    seam, normals = wp.seam_truth()
    inside = (seam[:, 1] >= wp.y_range[0]) & (seam[:, 1] <= wp.y_range[1])
    tilt = np.degrees(np.arccos(normals[inside, 2]))
    assert tilt.max() >= 20.0
    assert np.ptp(seam[inside, 2]) >= 5.0  # several mm of working distance
    assert np.ptp(seam[inside, 0]) >= 2.0  # the seam curves in x as well


def test_lifted_plate_is_the_flat_one_raised_and_turned() -> None:
    flat, lifted = make_workpiece("flat"), make_workpiece("lifted")
    seam_f, _ = flat.seam_truth()
    seam_l, _ = lifted.seam_truth()
    at = np.argmin(np.abs(seam_f[:, 1] - 120.0))
    assert seam_l[at, 2] - seam_f[at, 2] == pytest.approx(5.0, abs=1e-9)
    direction = seam_l[-1] - seam_l[0]
    assert np.degrees(np.arctan2(-direction[0], direction[1])) == pytest.approx(2.0, abs=1e-9)
    assert flat.scratches == lifted.scratches and flat.tacks == lifted.tacks


def test_corner_and_s_curve_bend_inside_the_field_of_view() -> None:
    for name in ("s_curve", "corner"):
        r = renderer(name, False)
        worst = 0.0
        for y in np.linspace(*r.wp.y_range, 12):
            seam = r.seam_pixels(start_stage(r, y))
            chord = np.interp(seam[:, 0], seam[[0, -1], 0], seam[[0, -1], 1])
            worst = max(worst, float(np.abs(seam[:, 1] - chord).max()))
        assert worst > 20.0, name  # a chord across the image misses the seam by > 20 px


def test_defects_are_seeded_and_sensible() -> None:
    a, b = make_workpiece("flat", seed=1), make_workpiece("flat", seed=1)
    c = make_workpiece("flat", seed=2)
    assert a.scratches == b.scratches and a.scratches != c.scratches
    assert len(a.scratches) > 20 and len(a.tacks) >= 2
    assert any(abs(np.arctan2(s.b[0] - s.a[0], s.b[1] - s.a[1])) < np.radians(8)
               for s in a.scratches)  # some run nearly parallel to the seam
    assert make_workpiece("flat", scratches=False, tacks=False).scratches == ()


def test_names_and_validation() -> None:
    assert canonical_name("S-Curve") == "s_curve"
    with pytest.raises(ValueError, match="unknown workpiece 'teapot'"):
        make_workpiece("teapot")
    with pytest.raises(ValueError, match="gap width"):
        make_workpiece("flat", gap=2.0)
    with pytest.raises(ValueError, match="material"):
        make_workpiece("flat", material="wood")
