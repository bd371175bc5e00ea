"""``seamteach teach`` and ``seamteach replay`` end to end."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

from backend.cli import app
from backend.schemas import StartTeaching
from core.formats.pathfile import load_path
from core.formats.recording import Recording
from core.geometry.polyline import polyline_distance
from core.sim.workpieces import WORKPIECES, make_workpiece

runner = CliRunner()
pytestmark = pytest.mark.database_free


def test_teach_writes_a_path_and_a_recording(tmp_path):
    out, rec = tmp_path / "path.json", tmp_path / "rec"
    r = runner.invoke(app, ["teach", "--workpiece", "s_curve", "--out", str(out),
                            "--record", str(rec)])
    assert r.exit_code == 0, r.output
    assert "path length" in r.output and "mean |tracking error|" in r.output
    path = load_path(out)
    seam, _ = make_workpiece("s_curve").seam_truth()
    d = polyline_distance(path.p, seam)
    assert np.sqrt(np.mean(d**2)) < 0.03
    stats = path.document["statistics"]
    assert stats["frames"] == len(Recording.open(rec)) and stats["dropped_frames"] == 0
    assert len(path.detections) == stats["led_frames"]


def test_replay_writes_one_detection_per_led_frame(sample_dir, tmp_path):
    out = tmp_path / "replayed.json"
    r = runner.invoke(app, ["replay", str(sample_dir), "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "frames / s" in r.output and "groove" in r.output  # throughput and timings
    path = load_path(out)
    led = [f.index for f in Recording.open(sample_dir).frames if f.light == "led"]
    assert [d.frame for d in path.detections] == led
    assert all(len(d.seam_px) > 0 for d in path.detections if d.valid)


def test_bad_arguments(tmp_path):
    r = runner.invoke(app, ["teach", "--workpiece", "cube", "--out", str(tmp_path / "p")])
    assert r.exit_code == 2 and "--workpiece" in r.output and "cube" in r.output
    text = " ".join(r.output.replace("│", " ").split())
    assert all(name in text for name in WORKPIECES)  # every one it may be
    # the ranges are the REST start model's: its bounds, read from its JSON schema
    speed = StartTeaching.model_json_schema()["properties"]["speed_mm_min"]
    for value in (speed["minimum"] - 1, speed["maximum"] + 1):
        r = runner.invoke(app, ["teach", "--speed", str(value), "--out", str(tmp_path / "p")])
        assert r.exit_code == 2 and "--speed" in r.output, r.output
        assert not (tmp_path / "p").exists()
    r = runner.invoke(app, ["replay", str(tmp_path), "--out", str(tmp_path / "p.json")])
    assert r.exit_code == 1 and "recording.json" in r.output


def test_serve_takes_host_port_viser_port_and_data():
    r = runner.invoke(app, ["serve", "--help"])
    assert r.exit_code == 0
    for flag in ("--host", "--port", "--viser-port", "--data"):
        assert flag in r.output
