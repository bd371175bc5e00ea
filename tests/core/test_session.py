"""The teaching session's behaviour: states, stop, faults, pairing, recording."""

from __future__ import annotations

import os
import shutil
import threading
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import core.teach.session as session_module
from core.camera.source import CameraSource, Grabbed
from core.formats.recording import Recording, RecordingWriter
from core.sim.source import SimulatedSource
from core.sim.workpieces import make_workpiece
from core.teach.session import TeachingSession, TeachParams
from core.teach.sources import Frame, RecordingSource
from tests.support.wait import wait_until


class ListSource:
    """Frames from a list (a replay with a script): for pairing and fault tests."""

    closed_loop = False
    name = "list"
    vy = 0.0

    def __init__(self, frames, calibration, fps=30.0, delay=0.0, gate=None):
        self.frames = list(frames)
        self.calibration = calibration
        self.fps = fps
        self.delay = delay
        #: a semaphore the test releases once per frame it lets through (a driven clock)
        self.gate = gate
        self.closed = False

    def read(self):
        if self.delay:
            time.sleep(self.delay)
        if self.gate is not None:
            self.gate.acquire()
        return self.frames.pop(0) if self.frames and not self.closed else None

    def command_velocity(self, vx, vy):
        pass

    def at_limit(self):
        return False

    def close(self):
        self.closed = True


def _sample_frames(sample_dir: Path) -> tuple[list[Frame], object]:
    src = RecordingSource(sample_dir)
    frames = []
    while (f := src.read()) is not None:
        frames.append(f)
    return frames, src.calibration


def test_stop_joins_within_a_second_and_keeps_the_path(rig, kernels_ready):
    # (the kernels loaded first: a stop during their first compilation would wait for it)
    src = SimulatedSource(make_workpiece("flat"), realtime=True)
    s = TeachingSession(src)
    s.start()
    deadline = time.monotonic() + 20
    while len(s.snapshot().raw_points) == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    t0 = time.monotonic()
    assert s.stop(timeout=1.0)
    assert time.monotonic() - t0 < 1.0
    st = s.snapshot()
    assert st.state == "done" and st.reason == "stopped"
    assert len(st.path) > 0 and not s.alive
    assert [a.command for a in src.stage.axes] == [0.0, 0.0]  # the stage was told to stop


def test_states_and_snapshots_never_block(sample_dir):
    """The test lets the frames through one at a time (a driven clock, whatever the load):
    a snapshot held by a slow reader never changes while the worker goes on, and the
    frames counted only ever increase."""
    frames, cal = _sample_frames(sample_dir)
    gate = threading.Semaphore(0)
    s = TeachingSession(ListSource(frames, cal, gate=gate))
    assert s.snapshot().state == "idle"
    s.start()
    held = s.snapshot()  # a slow reader keeps an old state…
    frames_held = held.frames
    seen = []
    for k in range(1, 6):
        gate.release()
        assert wait_until(lambda k=k: s.snapshot().frames >= k, 60), k
        st = s.snapshot()
        seen.append((st.state, st.frames))
    assert held.frames == frames_held  # …what was published never changes
    assert {state for state, _ in seen} == {"running"}
    for _ in range(len(frames)):  # the rest, and the end of the source
        gate.release()
    gate.release()
    while s.alive:
        st = s.snapshot()
        seen.append((st.state, st.frames))
        s.join(0.005)
    final = s.snapshot()
    counts = [n for _, n in seen]
    assert counts == sorted(counts)  # frames only ever increase
    assert final.state == "done" and final.frames == len(frames)
    with pytest.raises(RuntimeError, match="runs once"):
        s.start()


def test_a_frame_that_fails_to_decode_is_counted_and_skipped(sample_dir, tmp_path):
    rec = tmp_path / "rec"
    shutil.copytree(sample_dir, rec)
    victim = Recording.open(rec).frames[5]
    data = (rec / victim.file).read_bytes()
    (rec / victim.file).write_bytes(data[:64])  # a valid header, a truncated body
    st = TeachingSession(RecordingSource(rec)).run()
    assert st.state == "done" and st.dropped == 1
    assert f"frame {victim.index}" in st.last_problem and "decode" in st.last_problem
    assert len(st.path) > 0


def test_an_exception_in_the_vision_code_ends_the_session_with_the_reason(sample_dir,
                                                                          monkeypatch):
    frames, cal = _sample_frames(sample_dir)

    def broken(image, params=None):
        raise ZeroDivisionError("boom")

    monkeypatch.setattr(session_module, "detect_groove", broken)
    src = ListSource(frames, cal)
    s = TeachingSession(src)
    st = s.run()
    assert st.state == "error"
    assert "ZeroDivisionError: boom (frame 0)" in st.reason
    assert not s.alive and src.closed
    assert threading.active_count() < 50 and not any(
        t.name == "seamteach-teach" for t in threading.enumerate())


def test_a_camera_that_stops_delivering_ends_the_session_with_the_reason(sample_dir):
    frames, cal = _sample_frames(sample_dir)

    class FewThenSilent:
        name = "scripted camera"

        def __init__(self):
            self.items = [Grabbed(f.image, k, 10.0 + f.t, f.light, f.stage) for k, f in
                          enumerate(frames)]
            self.closed = False

        def grab(self, timeout_s):
            if self.items:
                return self.items.pop(0)
            time.sleep(min(timeout_s, 0.05))
            return None

        def close(self):
            self.closed = True

    grabber = FewThenSilent()
    src = CameraSource(grabber, cal, timeout_s=0.05, waiting_for="a trigger on Line1")
    st = TeachingSession(src).run()
    assert st.state == "error" and grabber.closed
    assert st.reason == ("no frame from scripted camera within 0.05 s (waiting for a trigger "
                         "on Line1): is the camera streaming and its trigger wired?")
    # the path taught before the camera fell silent is kept
    replayed = TeachingSession(ListSource(frames, cal)).run()
    assert st.raw_count == replayed.raw_count > 0
    assert np.allclose(st.path.p, replayed.path.p)


def test_a_source_that_delivers_only_broken_frames_is_an_error(sample_dir):
    _, cal = _sample_frames(sample_dir)

    class Broken:
        name = "broken camera"

        def __init__(self):
            self.n = 0

        def grab(self, timeout_s):
            time.sleep(0.02)
            self.n += 1
            return Grabbed(None, self.n, None, error=f"frame {self.n} incomplete")

        def close(self):
            self.closed = True

    grabber = Broken()
    st = TeachingSession(CameraSource(grabber, cal), TeachParams(source_timeout_s=0.3)).run()
    assert st.state == "error" and "no image for" in st.reason and "incomplete" in st.reason
    assert grabber.closed and st.dropped >= 10


def test_out_of_order_frames_are_skipped_and_lights_come_from_the_frames(sample_dir):
    frames, cal = _sample_frames(sample_dir)
    # LED, LED, laser, laser… would break a parity rule; and frame 7 arrives late
    reordered = frames[:6] + frames[8:10] + [frames[7]] + frames[10:]
    st = TeachingSession(ListSource(reordered, cal)).run()
    assert st.state == "done" and st.dropped == 1
    assert "arrived after" in st.last_problem
    leds = sum(f.light == "led" for f in reordered[:8] + reordered[9:])
    assert st.led_frames == leds


def test_every_frame_is_recorded_while_teaching(tmp_path):
    src = SimulatedSource(make_workpiece("flat"), lead_in_mm=0.0, overrun_mm=-100.0)
    rec = RecordingWriter(tmp_path / "rec", src.calibration, src.fps)
    st = TeachingSession(src, recorder=rec).run()
    r = Recording.open(tmp_path / "rec")
    assert st.state == "done" and len(r) == st.frames > 10
    assert [f.light for f in r.frames][:4] == ["led", "laser", "led", "laser"]
    replayed = TeachingSession(RecordingSource(tmp_path / "rec")).run()
    assert len(replayed.raw_points) == len(st.raw_points)


def test_the_session_finishes_when_the_groove_ends():
    wp = make_workpiece("s_curve")
    src = SimulatedSource(wp, overrun_mm=60.0)  # past the seam's end
    st = TeachingSession(src).run()
    assert st.state == "done" and "groove was lost" in st.reason
    end = wp.part.seam_span[1]
    assert st.path.p[:, 1].max() < end + 1.0 and not src.at_limit()


def test_camera_source_frame_handling_without_hardware(sample_dir):
    frames, cal = _sample_frames(sample_dir)

    class Scripted:
        name = "scripted"

        def __init__(self):
            # counters start at 100; the camera lost counters 103 and 104 (frames 3, 4)
            self.items = [Grabbed(f.image, 100 + k, 10.0 + f.t, f.light, f.stage)
                          for k, f in enumerate(frames) if k not in (3, 4)]
            self.items[4] = Grabbed(None, 100 + 6, 10.0 + frames[6].t,
                                    error="frame 106 incomplete")
            self.items[5] = Grabbed(frames[7].image, 107, 10.0 + frames[7].t, None)
            self.closed = False

        def grab(self, timeout_s):
            return self.items.pop(0)

        def close(self):
            self.closed = True

    grabber = Scripted()
    src = CameraSource(grabber, cal)
    got = [src.read() for _ in range(len(frames) - 2)]
    assert [f.index for f in got] == [k for k in range(len(frames)) if k not in (3, 4)]
    assert [f.lost for f in got] == [0, 0, 0, 2] + [0] * (len(got) - 4)
    assert got[4].image is None and got[4].error == "frame 106 incomplete"
    assert got[5].image is None and "no light signal" in got[5].error
    good = [f for f in got if f.image is not None]
    # each frame keeps its own light across the gap: from the frame, not the parity
    assert [f.light for f in good] == [frames[f.index].light for f in good]
    assert all(f.t == pytest.approx(frames[f.index].t) for f in good)
    assert np.allclose(good[3].stage, frames[good[3].index].stage)
    src.close()
    assert grabber.closed and src.read() is None


def test_lost_frames_are_counted_by_the_session(sample_dir):
    frames, cal = _sample_frames(sample_dir)
    keep = [k for k in range(len(frames)) if k not in (5, 6, 7)]

    class Gappy:
        name = "gappy"

        def __init__(self):
            self.items = [Grabbed(frames[k].image, k, frames[k].t, frames[k].light,
                                  frames[k].stage) for k in keep]

        def grab(self, timeout_s):
            return self.items.pop(0) if self.items else None

        def close(self):
            pass

    st = TeachingSession(CameraSource(Gappy(), cal, timeout_s=0.01)).run()
    assert st.frames == len(keep) and st.dropped == 3
    assert st.led_frames == sum(frames[k].light == "led" for k in keep)


def test_a_long_replay_runs_in_constant_memory(sample_dir, tmp_path):
    """900 frames built from the sample's 16 by hard links (the stage positions repeat:
    the path overlaps itself, which is fine for a memory test); tracemalloc's tracing
    makes each frame slow, so not more."""
    rec = Recording.open(sample_dir)
    out = tmp_path / "long"
    (out / "frames").mkdir(parents=True)
    shutil.copy(sample_dir / "calibration.json", out)
    shutil.copy(sample_dir / "recording.json", out)
    lines = []
    period = rec.frames[-1].t + 1.0 / rec.fps
    for k in range(900):
        info = rec.frames[k % len(rec)]
        name = f"frames/{k:06d}.png"
        os.link(sample_dir / info.file, out / name)
        lines.append(f'{{"index": {k}, "t": {info.t + (k // len(rec)) * period:.6f}, '
                     f'"light": "{info.light}", "stage": {info.stage.tolist()}, '
                     f'"file": "{name}"}}')
    (out / "frames.jsonl").write_text("\n".join(lines) + "\n")
    src = RecordingSource(out)
    s = TeachingSession(src)
    tracemalloc.start()
    s.start()
    marks = {}
    while s.alive:
        n = s.snapshot().frames
        for m in (200, 850):
            if n >= m and m not in marks:
                marks[m] = tracemalloc.get_traced_memory()[0]
        time.sleep(0.01)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    st = s.snapshot()
    assert st.state == "done" and st.frames == 900
    # the path data grow (raw points, one detection per LED frame: ~10 kB a frame), the
    # images do not accumulate (each is 1.9 MB: the 650 frames between the marks would be
    # 1.2 GB)
    assert marks[850] - marks[200] < 650 * 20_000
    assert peak < 300e6
    print(f"900-frame replay: {st.fps:.1f} frames/s")


def test_a_camera_source_steers_a_stage_through_the_stage_protocol(sample_dir):
    from core.sim.stage import SimStage

    frames, cal = _sample_frames(sample_dir)

    class OneFrame:
        name = "one frame"

        def grab(self, timeout_s):
            return Grabbed(frames[0].image, None, 1.0, "led")

        def close(self):
            pass

    stage = SimStage(position=(1.0, 2.0))
    src = CameraSource(OneFrame(), cal, stage=stage, speed_mm_min=600.0)
    assert src.closed_loop
    f = src.read()
    assert f.light == "led" and np.allclose(f.stage, [1.0, 2.0])  # from the encoders
    src.command_velocity(3.0)
    assert [a.command for a in stage.axes] == [3.0, -10.0]  # y at the teaching speed
    stage.advance(0.1)
    assert not src.at_limit()
    src.close()
    assert [a.command for a in stage.axes] == [0.0, 0.0]


class _Watched(ListSource):
    """A list source that notes, before handing over each frame, which LED frames
    already have published points (the snapshot a watcher would read)."""

    def __init__(self, frames, calibration) -> None:
        super().__init__(frames, calibration)
        self.session: TeachingSession | None = None
        self.first_seen: dict[int, int] = {}  # LED frame index → frames handed before it
        self.handed = 0

    def read(self):
        if self.session is not None:
            for chunk in self.session.snapshot().raw:
                self.first_seen.setdefault(int(chunk.frame[0]), self.handed)
        self.handed += 1
        return super().read()


def test_an_led_frames_point_is_published_with_that_frame_and_refined_later(
        camera_recording):
    """Causal publishing: an LED frame's point is out before the next frame is read
    (fused with the laser frames already received) or, with none before it, when the
    next laser frame arrives — not after the 3.5-period window; when the window closes
    the point is replaced by the window's fusion, so the final points are exactly the
    window mode's (a replay: the same stage positions either way)."""
    frames, cal = _sample_frames(camera_recording)
    led = {f.index: k for k, f in enumerate(frames) if f.light == "led"}
    runs = {}
    for publish in ("causal", "window"):
        src = _Watched([f for f in frames], cal)
        session = TeachingSession(src, TeachParams(publish=publish))
        src.session = session
        runs[publish] = (session.run(), src.first_seen)
    causal, seen = runs["causal"]
    window, seen_window = runs["window"]
    assert causal.state == window.state == "done"
    published = [i for i in seen if i in led]
    assert len(published) > 30
    # frames handed before the point showed: the LED frame itself (k + 1), or the laser
    # frame after it too (k + 2) when no laser frame came before it
    lag = [seen[i] - led[i] for i in published]
    assert max(lag) <= 2 and np.mean(np.array(lag) == 1) > 0.9, lag
    # the window mode waits: the same frames show 3.5 periods later at the soonest
    assert min(seen_window[i] - led[i] for i in seen_window if i in led) >= 4
    a, b = causal.raw_points, window.raw_points
    order_a, order_b = np.lexsort((a.p[:, 0], a.frame)), np.lexsort((b.p[:, 0], b.frame))
    assert np.array_equal(a.frame[order_a], b.frame[order_b])
    assert np.allclose(a.p[order_a], b.p[order_b], atol=1e-12)
    assert np.allclose(a.n[order_a], b.n[order_b], atol=1e-12)


def test_a_replay_decodes_ahead_and_hands_the_frames_over_in_order(camera_recording,
                                                                    tmp_path):
    """The replay's thread pool decodes ahead: the frames come in their order with the
    same images as reading each one when asked; a broken file is that frame's error,
    not the session's end; closing stops the pool."""
    import cv2

    plain = RecordingSource(camera_recording, prefetch=0)
    ahead = RecordingSource(camera_recording, prefetch=4, workers=2)
    n = 0
    while (a := plain.read()) is not None:
        b = ahead.read()
        assert b is not None and b.index == a.index and b.light == a.light
        assert np.array_equal(a.image, b.image) and np.array_equal(a.stage, b.stage)
        n += 1
    assert ahead.read() is None and n == len(plain)
    broken = tmp_path / "broken"
    shutil.copytree(camera_recording, broken)
    rec = Recording.open(broken)
    bad = broken / rec.frames[3].file
    bad.write_bytes(bad.read_bytes()[:40] + b"\0" * 64)  # the header whole, no image
    src = RecordingSource(broken, prefetch=4)
    frames = [src.read() for _ in range(6)]
    assert frames[3].image is None and frames[3].error
    assert all(f.image is not None for k, f in enumerate(frames) if k != 3)
    src.close()
    assert src.read() is None and src._pool._shutdown
    assert cv2.imread(str(broken / rec.frames[4].file)) is not None
    assert cv2.imread(str(bad)) is None
