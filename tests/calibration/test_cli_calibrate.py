"""The calibration flow on the command line: simulate a set, calibrate the intrinsics,
the laser planes and the hand-eye, and compare calibration.json with the truth."""

from __future__ import annotations

import json
import shutil

import numpy as np
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from backend.cli import app
from core.calibfile import load_calibration

runner = CliRunner()


def _run(*args: str):
    return runner.invoke(app, ["calibrate", *map(str, args)])


def test_whole_flow_from_images_to_calibration_json(calset, tmp_path):
    cal = tmp_path / "calibration.json"
    r = _run("intrinsics", *sorted((calset / "intrinsics").glob("*.png")), "--board", "9x6",
             "--square", "1.0", "-o", cal)
    assert r.exit_code == 0, r.output
    assert "RMS" in r.output and "wrote" in r.output
    r = _run("laser", calset / "laser" / "laser.json", "-c", cal)
    assert r.exit_code == 0, r.output
    r = _run("hand-eye", calset / "handeye" / "handeye.json", "-c", cal)
    assert r.exit_code == 0, r.output
    got, truth = load_calibration(cal), load_calibration(calset / "calibration_truth.json")
    assert abs(got.camera.fx / truth.camera.fx - 1) < 3e-3
    for plane in got.laser_planes:
        best = max(truth.laser_planes, key=lambda q: q.normal @ plane.normal)
        assert np.degrees(np.arccos(min(1.0, best.normal @ plane.normal))) < 0.05
        assert abs(best.d - plane.d) < 0.02  # (with the estimated intrinsics)
    rot = Rotation.from_matrix(got.T_world_camera[:3, :3].T @ truth.T_world_camera[:3, :3])
    assert np.degrees(rot.magnitude()) < 0.05
    assert np.linalg.norm(got.T_world_camera[:3, 3] - truth.T_world_camera[:3, 3]) < 0.05
    doc = json.loads(cal.read_text())
    assert doc["reprojection_rms_px"] < 0.1 and len(doc["laser_plane_rms_mm"]) == 2
    assert (tmp_path / "calibration.previous.json").exists()  # the step before is kept


def test_a_failing_step_leaves_the_good_calibration_untouched(calset, tmp_path):
    cal = tmp_path / "calibration.json"
    shutil.copy(calset / "calibration_truth.json", cal)
    before = cal.read_bytes()
    shutil.copytree(calset / "laser", tmp_path / "laser")
    broken = tmp_path / "laser" / "laser.json"
    doc = json.loads(broken.read_text())
    doc["poses"][1]["laser"] = "missing.png"
    broken.write_text(json.dumps(doc))
    r = _run("laser", broken, "-c", cal)
    assert r.exit_code == 2 and "missing.png (missing)" in r.output
    r = _run("intrinsics", *sorted((calset / "laser").glob("*laser.png"))[:2], "-o", cal)
    assert r.exit_code == 2 and "found in" in r.output
    assert cal.read_bytes() == before and not (tmp_path / "calibration.previous.json").exists()


def test_steps_need_intrinsics_first(calset, tmp_path):
    r = _run("laser", calset / "laser" / "laser.json", "-c", tmp_path / "none.json")
    assert r.exit_code == 2 and "calibrate the intrinsics first" in r.output


def test_simulate_refuses_an_existing_folder(tmp_path):
    r = _run("simulate", "--out", tmp_path)
    assert r.exit_code == 2 and "already exists" in r.output
