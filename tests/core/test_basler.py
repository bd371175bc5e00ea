"""Basler cameras through the real pylon SDK and its camera emulation playing recordings:
the taught path equals the replay of the same recording; dropped frames, timeouts and a
closed device end or go on with their reasons. Without pypylon these fail under CI."""

from __future__ import annotations

import shutil
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from core.camera.basler import (
    BaslerGrabber,
    BaslerOptions,
    CameraSetupError,
    _Nodes,
    configure,
    list_cameras,
)
from core.camera.emulation import playback
from core.camera.source import CameraSource, FrameCounter, LightScheme
from core.formats.recording import Recording
from core.teach.session import TeachingSession
from core.teach.sources import RecordingSource


def _camera_session(recording: Path, **options) -> tuple[TeachingSession, CameraSource]:
    rec = Recording.open(recording, check_images=False)
    opts = BaslerOptions(**options)
    grabber, stage = playback(rec, opts)
    src = CameraSource(grabber, rec.calibration, stage=stage, fps=rec.fps,
                       timeout_s=opts.timeout_s,
                       waiting_for=grabber.inner.waiting_for)
    return TeachingSession(src), src


def _max_distance(a: np.ndarray, b: np.ndarray) -> float:
    assert a.shape == b.shape
    return float(np.linalg.norm(a - b, axis=1).max())


def test_the_emulation_is_enumerated_with_serial_and_model(pylon) -> None:
    cams = list_cameras()
    emulated = [c for c in cams if c.emulated]
    assert emulated, cams
    assert emulated[0].serial == "0815-0000" and emulated[0].model == "Emulation"
    assert emulated[0].vendor == "Basler"


@pytest.mark.parametrize("which", ["generated", "foreign"])
def test_the_emulated_camera_teaches_the_path_of_the_replay(pylon, camera_recording,
                                                             sample_dir, which) -> None:
    recording = camera_recording if which == "generated" else sample_dir
    session, src = _camera_session(recording)
    st = session.run()
    ref = TeachingSession(RecordingSource(recording)).run()
    assert st.state == ref.state == "done", (st.reason, ref.reason)
    # both end where the recording's teaching ends (the replay at the recording's end or
    # where the groove is lost; the camera session there too, or at the stage's limit)
    assert st.reason in (ref.reason, "the stage reached its travel limit")
    assert st.frames == ref.frames
    assert st.dropped == 0 and (st.led_frames, st.laser_frames) == (ref.led_frames,
                                                                    ref.laser_frames)
    assert st.raw_count == ref.raw_count > 0
    assert _max_distance(st.raw_points.p, ref.raw_points.p) < 0.001
    assert _max_distance(st.path.p, ref.path.p) < 0.001
    assert _max_distance(st.path.n, ref.path.n) < 1e-6
    assert not src.grabber.inner.camera.IsOpen()  # the camera is always closed


def test_a_frame_pylon_fails_to_grab_is_dropped_and_the_rest_keep_their_lights(
        pylon, camera_recording, tmp_path) -> None:
    broken = tmp_path / "broken"
    shutil.copytree(camera_recording, broken)
    rec = Recording.open(broken)
    (broken / rec.frames[40].file).write_bytes(b"not a png")  # pylon cannot load it
    session, _ = _camera_session(broken)
    st = session.run()
    ref = TeachingSession(RecordingSource(camera_recording)).run()
    assert st.state == "done" and st.dropped == 1
    assert st.frames == ref.frames > 40  # it ends where the replay ends
    lights = [f.light for k, f in enumerate(rec.frames[:ref.frames]) if k != 40]
    assert (st.led_frames, st.laser_frames) == (lights.count("led"), lights.count("laser"))
    # one frame fewer: the path is still the replay's, within the fusion's noise
    assert st.path is not None and len(st.path.p) > 0.9 * len(ref.path.p)


def test_pylons_grab_status_of_a_broken_frame_is_its_reason(pylon, sample_dir, tmp_path):
    broken = tmp_path / "broken"
    shutil.copytree(sample_dir, broken)
    rec = Recording.open(broken)
    (broken / rec.frames[2].file).write_bytes(b"not a png")
    grabber, _ = playback(Recording.open(broken, check_images=False), BaslerOptions())
    try:
        got = [grabber.grab(2.0) for _ in range(4)]
    finally:
        grabber.close()
    assert [g.frame_counter for g in got] == [0, 1, 2, 3]
    assert got[2].image is None and got[2].error.startswith("frame 2 incomplete: Failed to "
                                                             "load image file")
    assert [g.light for g in got] == [f.light for f in rec.frames[:4]]
    assert all(g.image is not None for k, g in enumerate(got) if k != 2)


def test_a_grab_timeout_ends_the_session_with_its_reason(pylon, sample_dir) -> None:
    session, src = _camera_session(sample_dir, trigger="hardware", trigger_line="Line1",
                                   timeout_s=0.3)
    st = session.run()
    assert st.state == "error"
    assert st.reason.startswith("no frame from Basler Emulation (0815-0000) playing ")
    assert "within 0.3 s (waiting for a trigger on Line1)" in st.reason
    assert not src.grabber.inner.camera.IsOpen()


def test_a_camera_closed_while_teaching_ends_the_session_and_keeps_the_path(
        pylon, camera_recording) -> None:
    session, src = _camera_session(camera_recording, frame_rate=30.0)
    session.start()
    while session.snapshot().raw_count == 0 and session.alive:
        time.sleep(0.02)
    threading.Thread(target=src.grabber.inner.camera.DestroyDevice).start()
    session.join(10.0)
    st = session.snapshot()
    assert st.state == "error" and "was closed or stopped streaming" in st.reason
    assert st.reason.startswith("Basler Emulation (0815-0000) ")
    assert st.raw_count > 0 and st.path is not None and len(st.path.p) > 0


def test_exposure_and_gain_are_written_to_the_camera_and_checked(pylon, sample_dir) -> None:
    size = Recording.open(sample_dir).calibration.image_size
    g = BaslerGrabber(BaslerOptions(exposure_led_us=1500.0, gain_db=6.0, lights=None,
                                    frame_rate=25.0), size)
    try:
        cam = g.camera
        assert cam.ExposureTime.Value == pytest.approx(1500.0)
        assert cam.Gain.Value == pytest.approx(6.0, abs=0.01)  # (the raw gain's step)
        assert (cam.Width.Value, cam.Height.Value) == size
        assert cam.AcquisitionFrameRate.Value == pytest.approx(25.0)
    finally:
        g.close()
    assert not g.camera.IsOpen()
    with pytest.raises(CameraSetupError, match=r"Gain = 99 is outside the camera's range"):
        BaslerGrabber(BaslerOptions(gain_db=99.0, lights=None), size)


def test_a_camera_without_the_light_chunk_is_refused_at_open(pylon, sample_dir) -> None:
    """The emulation sends no chunks: the production path cannot name the lights and
    says so, rather than guessing from parity."""
    size = Recording.open(sample_dir).calibration.image_size
    with pytest.raises(CameraSetupError, match="ChunkSelector"):
        BaslerGrabber(BaslerOptions(lights=LightScheme("line_status")), size)
    with pytest.raises(CameraSetupError, match="ChunkSelector"):
        BaslerGrabber(BaslerOptions(), size)


def test_a_missing_serial_is_a_readable_failure(pylon, sample_dir) -> None:
    with pytest.raises(RuntimeError, match="no Basler camera with serial 1234-5678"):
        BaslerGrabber(BaslerOptions(serial="1234-5678"), (1600, 1200))


# -- without the SDK: the configuration a real camera gets, the counters, the chunks ------


class _Node:
    def __init__(self, log: list, name: str, lo: float = -1e12, hi: float = 1e12) -> None:
        self.log, self.name, self.lo, self.hi = log, name, lo, hi

    def SetValue(self, value):
        self.log.append((self.name, value))

    def Execute(self):
        self.log.append((self.name, "Execute"))

    def GetMin(self):
        return self.lo

    def GetMax(self):
        return self.hi


class _FakeCamera:
    """A node map that logs every write: an SFNC 2 camera with a sequencer (or not)."""

    def __init__(self, missing: tuple[str, ...] = ()) -> None:
        self.log: list = []
        self.missing = set(missing)

    def GetNode(self, name):
        return None if name in self.missing else _Node(self.log, name)

    def nodes(self) -> _Nodes:
        class G:
            @staticmethod
            def IsAvailable(node):
                return node is not None

            IsWritable = IsAvailable

        return _Nodes(self, G)


def test_the_sequencer_alternates_led_and_laser_sets_with_their_exposures_and_lines() -> None:
    cam = _FakeCamera(missing=("GevTimestampTickFrequency", "ExposureTimeAbs"))
    configure(cam.nodes(), BaslerOptions(exposure_led_us=1800.0, exposure_laser_us=400.0),
              (1600, 1200))
    log = cam.log
    assert log.index(("SequencerMode", "Off")) < log.index(("SequencerConfigurationMode", "On"))
    assert ("PixelFormat", "Mono8") in log and ("Width", 1600) in log and ("Height", 1200) in log
    assert ("ChunkSelector", "SequencerSetActive") in log and ("ChunkEnable", True) in log
    start = log.index(("SequencerConfigurationMode", "On"))
    sets = []
    for k in range(2):
        i = log.index(("SequencerSetSelector", k), start)
        j = log.index(("SequencerSetSave", "Execute"), i)
        sets.append(dict((n, v) for n, v in log[i:j] if n not in ("LineSelector", "LineSource")))
        lines = [(log[m][1], log[m + 2][1] if log[m + 1][0] == "LineMode" else log[m + 1][1])
                 for m in range(i, j) if log[m][0] == "LineSelector"]
        sets[-1]["lines"] = dict(lines)
        start = j
    assert sets[0]["ExposureTime"] == 1800.0 and sets[1]["ExposureTime"] == 400.0
    assert sets[0]["lines"] == {"Line2": "ExposureActive", "Line3": "Off"}  # the LED
    assert sets[1]["lines"] == {"Line3": "ExposureActive", "Line2": "Off"}  # the laser
    assert (sets[0]["SequencerSetNext"], sets[1]["SequencerSetNext"]) == (1, 0)
    assert all(s["SequencerTriggerSource"] == "FrameStart" for s in sets)
    assert log[-1] == ("SequencerMode", "On")


def test_hardware_trigger_and_line_status_scheme_configuration() -> None:
    cam = _FakeCamera(missing=("SequencerMode",))
    waiting = configure(cam.nodes(), BaslerOptions(trigger="hardware", trigger_line="Line4",
                                                   lights=LightScheme("line_status")),
                        (800, 600))
    assert waiting == "a trigger on Line4"
    assert ("TriggerMode", "On") in cam.log and ("TriggerSource", "Line4") in cam.log
    assert ("ChunkSelector", "LineStatusAll") in cam.log
    assert not any(n.startswith("Sequencer") for n, _ in cam.log)


def test_a_camera_without_an_sfnc2_sequencer_is_refused_with_the_alternative() -> None:
    cam = _FakeCamera(missing=("SequencerConfigurationMode",))
    with pytest.raises(CameraSetupError, match="line_status"):
        configure(cam.nodes(), BaslerOptions(), (800, 600))


def test_light_schemes_decode_each_frames_chunk() -> None:
    seq = LightScheme("sequencer", led_set=1)
    assert seq.decode(sequencer_set=1, line_status=None) == "led"
    assert seq.decode(sequencer_set=0, line_status=None) == "laser"
    assert seq.decode(sequencer_set=None, line_status=0b111) is None
    line = LightScheme("line_status", led_line=3)
    assert line.decode(sequencer_set=None, line_status=0b100) == "led"
    assert line.decode(sequencer_set=None, line_status=0b011) == "laser"


def test_gige_frame_counters_unwrap_and_show_lost_frames() -> None:
    c = FrameCounter(period=65535)
    assert [c.step(r) for r in (65533, 65534, 65535, 1, 2, 5)] == \
        [65533, 65534, 65535, 65536, 65537, 65540]
    u = FrameCounter()
    assert [u.step(r) for r in (0, 1, 3)] == [0, 1, 3]
