import cv2
import numpy as np
from scipy.spatial import cKDTree

from core.sim.openloop import start_stage
from core.sim.workpieces import WORKPIECES
from tests.conftest import renderer


def test_rig_matches_the_paper(rig) -> None:
    cam = rig.camera
    assert cam.image_size == (1600, 1200)
    assert 2350 < cam.fx < 2450 and 2350 < cam.fy < 2450  # ≈ 12.5 µm/px at 30 mm
    assert 0 < np.abs(cam.dist).max() < 0.2  # mild distortion
    R = rig.T_world_camera[:3, :3]
    tilt = np.degrees(np.arccos(-R[2, 2]))  # optical axis vs straight down
    assert 1.0 < tilt < 5.0
    assert rig.T_world_camera[1, 3] > 20  # ahead of the torch along the travel direction
    for plane in rig.laser_planes:
        assert abs(plane.d) > 5.0  # the plane does not contain the optical centre
        assert abs(plane.distance(rig.emitter_cam)) < 1e-9  # it comes from the emitter
    n0, n1 = (p.normal for p in rig.laser_planes)
    assert np.degrees(np.arccos(abs(n0 @ n1))) > 45  # a cross, not two parallel lines


def test_both_stripes_cross_the_seam_on_every_workpiece() -> None:
    for name in WORKPIECES:
        r = renderer(name, False)
        # where the seam exists under the sensor (a plate that ends does not have it)
        lo, hi = r.wp.part.seam_span
        for y in np.linspace(max(r.wp.y_range[0], lo + 12), min(r.wp.y_range[1], hi - 12), 6):
            truth = r.truth("laser", start_stage(r, y))
            tree = cKDTree(truth.seam_px)
            for stripe in truth.stripes_px:
                assert tree.query(stripe)[0].min() < 1.5, (name, y)


def test_texture_moves_with_the_workpiece() -> None:
    """Shifting the stage shifts the LED picture by the same amount (phase correlation)."""
    r = renderer("flat", False)
    s = start_stage(r, 30.0)
    a, _ = r.render("led", s, [0.0, 0.0], np.random.default_rng(0))
    b, _ = r.render("led", s + [0.0, -0.25], [0.0, 0.0], np.random.default_rng(0))
    crop = (slice(300, 900), slice(400, 1200))
    (du, dv), _ = cv2.phaseCorrelate(a[crop].astype(np.float64), b[crop].astype(np.float64))
    # the workpiece moved 0.25 mm along −y (world), i.e. along the camera's −x: ≈ −20 px
    expected = -0.25 / (30.0 / r.rig.camera.fx)
    assert abs(du - expected) < 0.6 and abs(dv) < 1.0, (du, dv, expected)
