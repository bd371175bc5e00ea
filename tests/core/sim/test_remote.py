"""The simulated sensor in its own process teaches exactly what the in-thread one does."""

from __future__ import annotations

import numpy as np
import pytest

from core.sim.remote import RemoteSimulatedSource
from core.teach.session import TeachingSession
from tests.conftest import HELD_OUT_SEED, closed_loop_run


def test_remote_sensor_gives_the_same_closed_loop_run():
    wp, local, _ = closed_loop_run("corner")
    src = RemoteSimulatedSource(wp, seed=HELD_OUT_SEED)  # (the local run's noise)
    remote = TeachingSession(src).run()
    assert remote.state == "done" and remote.frames == local.frames
    assert np.array_equal(remote.raw_points.p, local.raw_points.p)
    assert np.array_equal(remote.path.p, local.path.p)
    assert not src._proc.is_alive()  # the session closed the source: the process ended


def test_remote_sensor_stops_on_close_and_reports_a_dead_child():
    wp, _, _ = closed_loop_run("flat")
    src = RemoteSimulatedSource(wp)
    first = src.read()
    assert first.index == 0 and first.light == "led" and first.image.shape == (1200, 1600)
    src._proc.kill()
    src._proc.join(5)
    src.command_velocity(1.0)  # no exception: the next read reports it
    with pytest.raises(RuntimeError, match="ended unexpectedly"):
        src.read()
    src.close()


def test_a_spare_process_prepares_the_expected_twin_and_serves_it_unchanged():
    """Prepared ahead with the twin the next session is expected to ask for, an open with
    the same arguments takes it (and its frames are exactly a fresh one's); an open with
    other arguments builds its own."""
    from core.sim.remote import SensorProcess
    from core.sim.workpieces import make_workpiece

    kwargs = {"fps": 30.0, "speed_mm_min": 2300.0, "seed": 5}
    frames = {}
    for case, expected in (("hit", kwargs), ("fresh", None),
                           ("miss", {**kwargs, "seed": 6})):
        process = SensorProcess()
        if expected is not None:
            process.prepare(make_workpiece("flat", seed=5), **expected)
        src = RemoteSimulatedSource(make_workpiece("flat", seed=5), process=process, **kwargs)
        assert src.prepared is (case == "hit"), case
        frames[case] = [src.read() for _ in range(3)]
        src.close()
    for a, b in zip(frames["hit"], frames["fresh"], strict=True):
        assert a.index == b.index and np.array_equal(a.image, b.image)
    assert all(np.array_equal(a.image, b.image) for a, b in zip(frames["miss"], frames["fresh"],
                                                                 strict=True))


def test_a_spare_asked_again_builds_the_newest_twin_and_reuses_the_texture_of_its_part():
    """The operator changes the part, then the speed, before starting: the spare builds
    the newest twin asked for (ready only once it has), and a speed change on the same part
    reuses the part's texture — its frames are exactly those of a twin built afresh."""
    from core.sim.remote import SensorProcess
    from core.sim.workpieces import make_workpiece

    flat, saddle = make_workpiece("flat", seed=5), make_workpiece("saddle", seed=5)
    slow = {"fps": 30.0, "speed_mm_min": 600.0, "seed": 5}
    process = SensorProcess()
    process.prepare(saddle, **slow)
    process.prepare(flat, fps=30.0, speed_mm_min=2300.0, seed=5)
    assert process.wait_ready(120.0)
    process.prepare(flat, **slow)  # the speed changed: the same texture
    assert process.wait_ready(120.0)
    src = RemoteSimulatedSource(flat, process=process, **slow)
    assert src.prepared is True
    reused = [src.read() for _ in range(4)]
    src.close()
    fresh_src = RemoteSimulatedSource(flat, **slow)
    fresh = [fresh_src.read() for _ in range(4)]
    fresh_src.close()
    for a, b in zip(reused, fresh, strict=True):
        assert a.index == b.index and a.light == b.light
        assert np.array_equal(a.stage, b.stage) and np.array_equal(a.image, b.image)
    assert reused[2].stage[1] - reused[0].stage[1] == pytest.approx(-600.0 / 60 * 2 / 30, abs=1e-3)
