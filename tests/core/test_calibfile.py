import json
from pathlib import Path

import numpy as np
import pytest

from core.errors import FormatError
from core.formats.calibfile import (
    LaserPlane,
    calibration_from_dict,
    load_calibration,
    save_calibration,
)


def _doc(sample_dir: Path) -> dict:
    return json.loads((sample_dir / "calibration.json").read_text())


def test_reads_the_shared_sample_calibration(sample_dir: Path) -> None:
    doc = _doc(sample_dir)
    cal = load_calibration(sample_dir / "calibration.json")
    assert cal.image_size == (1600, 1200)
    assert np.allclose(cal.camera.K, doc["camera_matrix"])
    assert np.allclose(cal.camera.dist, doc["dist_coeffs"])
    assert np.allclose(cal.T_world_camera, doc["T_world_camera"])
    assert len(cal.laser_planes) == 2
    for plane, raw in zip(cal.laser_planes, doc["laser_planes"], strict=True):
        assert np.allclose(plane.normal, raw["normal"]) and plane.d == raw["d"]


def test_round_trip_keeps_values_and_extra_keys(tmp_path: Path, rig) -> None:
    cal = rig.calibration()
    doc = cal.to_dict()
    doc["reprojection_rms_px"] = 0.12
    cal2 = calibration_from_dict(doc)
    path = save_calibration(cal2, tmp_path / "c" / "calibration.json")
    back = load_calibration(path)
    assert back.extras["reprojection_rms_px"] == 0.12
    assert np.array_equal(back.camera.K, cal.camera.K)
    assert np.array_equal(back.T_world_camera, cal.T_world_camera)
    assert [p.d for p in back.laser_planes] == [p.d for p in cal.laser_planes]
    assert list(tmp_path.joinpath("c").iterdir()) == [path]  # no temporary file left


def _bad(sample_dir: Path, tmp_path: Path, mutate) -> Path:
    doc = _doc(sample_dir)
    mutate(doc)
    path = tmp_path / "calibration.json"
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("mutate, match", [
    (lambda d: d["laser_planes"][1].update(normal=[0.0, 0.6, 0.9]), r"laser_planes\[1\]\.normal"),
    (lambda d: d.update(format="seamteach-calibration/2"), "major version 2"),
    (lambda d: d.update(format="other-format/1"), "expected 'seamteach-calibration/1'"),
    (lambda d: d.pop("camera_matrix"), "missing field 'camera_matrix'"),
    (lambda d: d.update(camera_matrix=[[1, 0], [0, 1]]), "'camera_matrix' has shape"),
    (lambda d: d.update(dist_coeffs=[0.1, 0.2, 0.3]), "'dist_coeffs'"),
    (lambda d: d.update(image_size=[1600]), "'image_size'"),
    (lambda d: d["T_world_camera"][0].__setitem__(0, 2.0), "'T_world_camera' is not a rigid"),
    (lambda d: d["laser_planes"][0].update(d="far"), r"laser_planes\[0\]\.d"),
    (lambda d: d["camera_matrix"][0].__setitem__(0, float("nan")), "non-finite"),
])
def test_bad_calibrations_name_the_field(sample_dir, tmp_path, mutate, match) -> None:
    path = _bad(sample_dir, tmp_path, mutate)
    with pytest.raises(FormatError, match=match) as err:
        load_calibration(path)
    assert str(path) in str(err.value)


def test_minor_versions_and_unknown_keys_are_accepted(sample_dir, tmp_path) -> None:
    path = _bad(sample_dir, tmp_path, lambda d: d.update(format="seamteach-calibration/1.3",
                                                         vendor={"note": "extra"}))
    assert load_calibration(path).extras["vendor"] == {"note": "extra"}


def test_invalid_json_reports_the_line(tmp_path: Path) -> None:
    path = tmp_path / "calibration.json"
    path.write_text('{\n "format": "seamteach-calibration/1",\n "image_size": [1, \n')
    with pytest.raises(FormatError, match="line 4"):
        load_calibration(path)
    with pytest.raises(FormatError, match="not found"):
        load_calibration(tmp_path / "missing.json")


def test_failed_save_leaves_the_good_file(tmp_path: Path, rig) -> None:
    path = save_calibration(rig.calibration(), tmp_path / "calibration.json")
    good = path.read_text()
    broken = rig.calibration()
    object.__setattr__(broken, "extras", {"not_json": object()})
    with pytest.raises(TypeError):
        save_calibration(broken, path)
    assert path.read_text() == good
    assert [p.name for p in tmp_path.iterdir()] == ["calibration.json"]


def test_laser_plane_geometry() -> None:
    plane = LaserPlane.from_normal([0.0, 0.0, 2.0], 20.0)  # z = 10
    assert np.allclose(plane.normal, [0, 0, 1]) and plane.d == 10.0
    rays = np.array([[0.0, 0.0, 1.0], [0.1, 0.2, 1.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    q = plane.intersect_rays(rays)
    assert np.allclose(q[:2, 2], 10.0) and np.allclose(q[1], [1.0, 2.0, 10.0])
    assert np.isnan(q[2:]).all()  # parallel, and behind the camera
    assert np.allclose(plane.distance(q[:2]), 0.0)
    with pytest.raises(ValueError, match="unit vector"):
        LaserPlane(np.array([0.0, 0.0, 2.0]), 1.0)
