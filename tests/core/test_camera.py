import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core.geometry.camera import CameraModel
from core.sim.rig import default_rig


def _grid(cam: CameraModel, n: int = 41) -> np.ndarray:
    u = np.linspace(-0.5, cam.width - 0.5, n)
    v = np.linspace(-0.5, cam.height - 0.5, n)
    uu, vv = np.meshgrid(u, v)
    return np.stack([uu.ravel(), vv.ravel()], axis=1)


STRONG = CameraModel((640, 480), np.array([[532.8, 0, 342.5], [0, 532.9, 233.9], [0, 0, 1]]),
                     np.array([-0.281, 0.0725, 0.0012, -0.00028, 0.1]))


@pytest.mark.parametrize("cam", [default_rig().camera, STRONG], ids=["sim", "strong-distortion"])
def test_rays_reproject_to_their_pixels_over_the_whole_image(cam: CameraModel) -> None:
    uv = _grid(cam)
    corners = np.array([[-0.5, -0.5], [cam.width - 0.5, -0.5], [-0.5, cam.height - 0.5],
                        [cam.width - 0.5, cam.height - 0.5]])
    uv = np.vstack([uv, corners])
    rays = cam.rays(uv)
    assert np.allclose(np.linalg.norm(rays, axis=1), 1.0)
    for depth in (10.0, 30.0, 200.0):
        back = cam.project(rays * (depth / rays[:, 2:3]))
        assert np.abs(back - uv).max() < 1e-3


def test_project_then_unproject_recovers_the_points(rig) -> None:
    cam = rig.camera
    rng = np.random.default_rng(1)
    uv = rng.uniform([-0.5, -0.5], [cam.width - 0.5, cam.height - 0.5], (2000, 2))
    depth = rng.uniform(20, 40, 2000)
    p = cam.rays(uv, normalize=False) * depth[:, None]
    assert np.allclose(cam.rays(cam.project(p), normalize=False) * depth[:, None], p, atol=1e-6)


def test_z1_rays_and_shapes(rig) -> None:
    cam = rig.camera
    uv = np.array([[[cam.cx, cam.cy], [0.0, 0.0]]])
    r = cam.rays(uv, normalize=False)
    assert r.shape == (1, 2, 3)
    assert np.allclose(r[..., 2], 1.0)
    assert np.allclose(r[0, 0], [0, 0, 1], atol=1e-9)  # the principal point
    assert cam.rays(np.zeros((0, 2))).shape == (0, 3)


@settings(max_examples=60, deadline=None, derandomize=True, database=None)
@given(x=st.floats(-0.3, 0.3), y=st.floats(-0.25, 0.25), z=st.floats(5.0, 500.0))
def test_round_trip_property(x: float, y: float, z: float) -> None:
    cam = default_rig().camera
    p = np.array([x * z, y * z, z])
    uv = cam.project(p)
    ray = cam.rays(uv)
    assert np.allclose(ray, p / np.linalg.norm(p), atol=1e-7)


def test_points_behind_the_camera_do_not_project(rig) -> None:
    uv = rig.camera.project(np.array([[0.0, 0.0, -5.0], [0.0, 0.0, 0.0], [1.0, 1.0, 30.0]]))
    assert np.isnan(uv[:2]).all() and np.isfinite(uv[2]).all()


@pytest.mark.parametrize("K, dist, size, match", [
    (np.eye(2), np.zeros(5), (10, 10), "3×3"),
    (np.diag([-1.0, 1.0, 1.0]), np.zeros(5), (10, 10), "positive"),
    (np.eye(3), np.zeros(3), (10, 10), "distortion"),
    (np.eye(3), np.zeros(5), (0, 10), "image_size"),
])
def test_invalid_intrinsics_are_refused(K, dist, size, match) -> None:
    with pytest.raises(ValueError, match=match):
        CameraModel(size, K, dist)


def test_bad_pixel_array_shape() -> None:
    with pytest.raises(ValueError, match=r"\(\.\.\., 2\)"):
        default_rig().camera.rays(np.zeros((4, 3)))


@pytest.mark.parametrize("dist", [np.array([-0.28, 0.07, 0.001, -0.0003, 0.1]),
                                  np.array([-0.2, 0.05, 0.001, 0.002]),
                                  np.array([-0.2, 0.05, 0.001, 0.002, 0.01, 0.001, 0.0, 0.0])])
def test_projection_is_opencvs(dist) -> None:
    import cv2

    cam = CameraModel((640, 480), np.array([[532.8, 0.0, 342.5], [0, 532.9, 233.9], [0, 0, 1]]),
                      dist)
    rng = np.random.default_rng(0)
    p = np.c_[rng.uniform(-12, 12, (2000, 2)), rng.uniform(20, 40, 2000)]
    ref, _ = cv2.projectPoints(p.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), cam.K, dist)
    assert np.abs(cam.project(p) - ref.reshape(-1, 2)).max() < 1e-9


def test_pixels_newton_cannot_invert_fall_back_to_opencv(monkeypatch) -> None:
    from core.geometry import _lens

    cam = STRONG
    uv = np.array([[5.0, 7.0], [cam.width / 2 + 3.3, cam.height / 2 - 1.1],
                   [cam.width - 2.0, 1.0]])
    fast = cam.normalized(uv)

    def fails_everywhere(uv, *args):
        return np.full((len(uv), 2), np.nan), np.ones(len(uv), bool)

    monkeypatch.setattr(_lens, "undistort", fails_everywhere)
    slow = cam.normalized(uv)
    np.testing.assert_allclose(cam.project(np.column_stack([slow, np.ones(3)])), uv, atol=1e-3)
    np.testing.assert_allclose(slow, fast, atol=1e-6)
