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
