"""``seamteach record`` end to end: the files alone reproduce the ground truth."""

from pathlib import Path

import numpy as np
from typer.testing import CliRunner

from backend.cli import app
from core.formats.recording import Recording
from core.geometry import transforms

runner = CliRunner()


def test_record_writes_a_recording_the_reader_takes(tmp_path: Path) -> None:
    out = tmp_path / "rec"
    result = runner.invoke(app, ["record", "--workpiece", "saddle", "--frames", "6", "--out",
                                 str(out), "--seed", "3", "--speed", "2300", "--fps", "30"])
    assert result.exit_code == 0, result.output
    assert "wrote 6 frames" in result.output
    rec = Recording.open(out)
    assert [f.light for f in rec.frames] == ["led", "laser"] * 3
    assert rec.meta["speed_mm_min"] == 2300.0 and rec.fps == 30.0
    gt = rec.ground_truth()
    assert gt["workpiece"] == "saddle" and gt["seed"] == 3
    assert [f["index"] for f in gt["frames"]] == [0, 2, 4]
    assert [f["index"] for f in gt["laser_frames"]] == [1, 3, 5]
    seam = np.array(gt["seam"])
    assert len(seam) == len(gt["normals"]) > 1000
    # reproduce each frame's seam pixels from the files: seam, calibration and stage
    cal = rec.calibration
    for entry in gt["frames"]:
        info = rec.frames[entry["index"]]
        T_camera_work = transforms.invert(cal.T_world_camera) @ transforms.translation(
            info.stage)
        uv = cal.camera.project(transforms.apply(T_camera_work, seam))
        truth = np.array(entry["seam_px"])
        assert len(truth) > 1000
        truth = truth[(truth[:, 0] > 10) & (truth[:, 0] < 1590)]
        inside = (uv[:, 0] > 5) & (uv[:, 0] < 1595) & (uv[:, 1] > 5) & (uv[:, 1] < 1195)
        v_at = np.interp(truth[:, 0], uv[inside, 0], uv[inside, 1])
        assert np.abs(v_at - truth[:, 1]).max() < 0.05  # encoder quantisation only
    # consecutive LED frames: the workpiece moved 2.56 mm along −y
    dy = np.diff([rec.frames[i].stage[1] for i in (0, 2, 4)])
    assert np.allclose(dy, -2 * 2300 / 60 / 30, atol=0.01)
    result = runner.invoke(app, ["check", str(out)])
    assert result.exit_code == 0 and "ok: 6 frames (3 LED, 3 laser)" in result.output


def test_record_refuses_bad_arguments(tmp_path: Path) -> None:
    result = runner.invoke(app, ["record", "--workpiece", "teapot", "--out", str(tmp_path / "x")])
    assert result.exit_code != 0 and "unknown workpiece 'teapot'" in result.output
    (tmp_path / "exists").mkdir()
    result = runner.invoke(app, ["record", "--out", str(tmp_path / "exists"), "--frames", "2"])
    assert result.exit_code == 2 and "already exists" in result.output
    result = runner.invoke(app, ["record", "--out", str(tmp_path / "y"), "--frames", "0"])
    assert result.exit_code != 0
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_check_reports_a_broken_recording(tmp_path: Path) -> None:
    out = tmp_path / "rec"
    assert runner.invoke(app, ["record", "--workpiece", "flat", "--frames", "2", "--out",
                               str(out)]).exit_code == 0
    (out / "frames" / "000001.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 30)
    result = runner.invoke(app, ["check", str(out)])
    assert result.exit_code == 1 and "frame 1" in result.output
