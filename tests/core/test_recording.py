import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from core.errors import FormatError
from core.formats.calibfile import Calibration, LaserPlane
from core.formats.recording import Recording, RecordingWriter
from core.geometry.camera import CameraModel


def _small_calibration() -> Calibration:
    cam = CameraModel((64, 48), np.array([[80.0, 0, 32], [0, 80.0, 24], [0, 0, 1]]), np.zeros(5))
    return Calibration(cam, (LaserPlane(np.array([0.0, 0.6, 0.8]), 10.0),))


def _write(out: Path, n: int = 4, dtype=np.uint8) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    images = []
    top = 255 if dtype == np.uint8 else 65535
    with RecordingWriter(out, _small_calibration(), fps=30.0, meta={"note": "test"}) as w:
        for k in range(n):
            img = rng.integers(0, top, (48, 64), dtype=dtype)
            w.add_frame(img, "led" if k % 2 == 0 else "laser", k / 30.0, [0.5 * k, -1.25 * k],
                        exposure_s=0.001)
            images.append(img)
        w.write_json("ground_truth.json", {"seam": [[0, 0, 0]], "normals": [[0, 0, 1]],
                                           "frames": []})
    return images


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_round_trip(tmp_path: Path, dtype) -> None:
    images = _write(tmp_path / "rec", dtype=dtype)
    rec = Recording.open(tmp_path / "rec")
    assert len(rec) == 4 and rec.fps == 30.0 and rec.image_size == (64, 48)
    assert rec.meta["note"] == "test"
    assert [f.light for f in rec.frames] == ["led", "laser", "led", "laser"]
    assert np.allclose(rec.frames[3].stage, [1.5, -3.75])
    assert rec.frames[1].t == pytest.approx(1 / 30, abs=1e-6)
    assert rec.frames[2].extras == {"exposure_s": 0.001}
    for (info, img), ref in zip(rec, images, strict=True):
        assert img.dtype == dtype and np.array_equal(img, ref), info.index
    assert rec.ground_truth()["normals"] == [[0, 0, 1]]
    assert np.allclose(rec.calibration.laser_planes[0].normal, [0, 0.6, 0.8])


def test_reads_the_shared_sample_as_it_is(sample_dir: Path) -> None:
    rec = Recording.open(sample_dir)
    lines = [json.loads(x) for x in (sample_dir / "frames.jsonl").read_text().splitlines() if x]
    assert len(rec) == len(lines) == 16
    for info, line in zip(rec.frames, lines, strict=True):
        assert info.index == line["index"] and info.light == line["light"]
        assert np.allclose(info.stage, line["stage"]) and info.t == line["t"]
    img = rec.image(0)
    assert img.shape == (1200, 1600) and img.dtype == np.uint8
    assert np.array_equal(img, cv2.imread(str(sample_dir / "frames/000000.png"),
                                          cv2.IMREAD_UNCHANGED))
    gt = rec.ground_truth()
    assert len(gt["frames"]) == sum(f.light == "led" for f in rec.frames)
    assert rec.meta["description"].startswith("synthetic recording")


@pytest.fixture
def rec_dir(tmp_path: Path) -> Path:
    _write(tmp_path / "rec")
    return tmp_path / "rec"


def test_corrupt_png_is_named(rec_dir: Path) -> None:
    f = rec_dir / "frames" / "000002.png"
    data = f.read_bytes()
    f.write_bytes(data[:40] + b"\x00" * (len(data) - 40))  # header intact, data garbage
    rec = Recording.open(rec_dir)
    rec.image(1)
    with pytest.raises(FormatError, match=r"frame 2 \(frames/000002.png\).*decode"):
        rec.image(2)
    f.write_bytes(b"not a png at all")
    with pytest.raises(FormatError, match="frame 2 .*not a readable PNG"):
        Recording.open(rec_dir)


def test_wrong_image_size_is_named(rec_dir: Path) -> None:
    cv2.imwrite(str(rec_dir / "frames" / "000001.png"), np.zeros((48, 65), np.uint8))
    with pytest.raises(FormatError, match=r"frame 1 .*65×48.*64×48"):
        Recording.open(rec_dir)


def test_colour_png_is_refused(rec_dir: Path) -> None:
    cv2.imwrite(str(rec_dir / "frames" / "000003.png"), np.zeros((48, 64, 3), np.uint8))
    with pytest.raises(FormatError, match="frame 3 .*single-channel"):
        Recording.open(rec_dir)


def test_truncated_frames_jsonl_names_the_line(rec_dir: Path) -> None:
    path = rec_dir / "frames.jsonl"
    text = path.read_text()
    path.write_text(text[: len(text) - 25])  # cut inside the last line
    with pytest.raises(FormatError, match=r"frames.jsonl, line 4: invalid JSON.*truncated"):
        Recording.open(rec_dir)


@pytest.mark.parametrize("edit, match", [
    (lambda d: d.update(light="infrared"), "line 2: unknown light 'infrared'"),
    (lambda d: d.update(stage=[1.0]), r"line 2: 'stage' must be"),
    (lambda d: d.update(index=0), "line 2: frame index 0 already used on line 1"),
    (lambda d: d.update(file="../../etc/passwd"), "must stay inside"),
    (lambda d: d.update(file="frames/999999.png"), "frame 1 .*image file missing"),
    (lambda d: d.pop("t"), "line 2: 't' must be"),
])
def test_bad_frame_lines(rec_dir: Path, edit, match) -> None:
    path = rec_dir / "frames.jsonl"
    lines = path.read_text().splitlines()
    doc = json.loads(lines[1])
    edit(doc)
    lines[1] = json.dumps(doc)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(FormatError, match=match):
        Recording.open(rec_dir)


def test_bad_recording_json(rec_dir: Path) -> None:
    meta = rec_dir / "recording.json"
    doc = json.loads(meta.read_text())
    meta.write_text(json.dumps({**doc, "format": "seamteach-recording/7"}))
    with pytest.raises(FormatError, match="major version 7"):
        Recording.open(rec_dir)
    meta.write_text("{ nope")
    with pytest.raises(FormatError, match="recording.json: invalid JSON"):
        Recording.open(rec_dir)
    meta.unlink()
    with pytest.raises(FormatError, match="recording.json: file not found"):
        Recording.open(rec_dir)


def test_bad_calibration_inside_a_recording(rec_dir: Path) -> None:
    cal = rec_dir / "calibration.json"
    doc = json.loads(cal.read_text())
    doc["laser_planes"][0]["normal"] = [0.0, 1.0, 1.0]
    cal.write_text(json.dumps(doc))
    with pytest.raises(FormatError, match=r"laser_planes\[0\]\.normal has length"):
        Recording.open(rec_dir)


def test_calibration_size_must_match(rec_dir: Path) -> None:
    cal = rec_dir / "calibration.json"
    doc = json.loads(cal.read_text())
    doc["image_size"] = [640, 480]
    cal.write_text(json.dumps(doc))
    with pytest.raises(FormatError, match="differs from the recording"):
        Recording.open(rec_dir)


def test_a_failed_write_leaves_nothing(tmp_path: Path) -> None:
    out = tmp_path / "rec"
    with pytest.raises(RuntimeError), RecordingWriter(out, _small_calibration(), 30.0) as w:
        w.add_frame(np.zeros((48, 64), np.uint8), "led", 0.0, [0.0, 0.0])
        raise RuntimeError("camera unplugged")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match="frame must be 48×64"), \
            RecordingWriter(out, _small_calibration(), 30.0) as w:
        w.add_frame(np.zeros((10, 10), np.uint8), "led", 0.0, [0.0, 0.0])
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match="at least one frame"), \
            RecordingWriter(out, _small_calibration(), 30.0):
        pass
    assert list(tmp_path.iterdir()) == []


def test_existing_recording_is_not_replaced_unless_asked(rec_dir: Path) -> None:
    before = (rec_dir / "frames.jsonl").read_text()
    with pytest.raises(FileExistsError), RecordingWriter(rec_dir, _small_calibration(), 30.0):
        pass
    assert (rec_dir / "frames.jsonl").read_text() == before
    with RecordingWriter(rec_dir, _small_calibration(), 30.0, overwrite=True) as w:
        w.add_frame(np.zeros((48, 64), np.uint8), "laser", 0.0, [0.0, 0.0])
    assert len(Recording.open(rec_dir)) == 1
    assert sorted(p.name for p in rec_dir.parent.iterdir()) == ["rec"]


def test_missing_folder(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="recording folder not found"):
        Recording.open(tmp_path / "nothing")
