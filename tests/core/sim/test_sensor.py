import numpy as np
import pytest

from core.sim.sensor import SimSensor
from core.sim.stage import SimStage
from core.sim.workpieces import make_workpiece

WP = make_workpiece("flat")


def _sensor(seed: int = 0, phase: int = 0) -> SimSensor:
    stage = SimStage(position=(0.0, 40.0))
    sensor = SimSensor(WP, stage, seed=seed, phase=phase, fps=30.0)
    stage.command_velocity(0.0, -2300.0 / 60.0)
    return sensor


def test_lights_alternate_with_the_configured_phase() -> None:
    s0, s1 = _sensor(), _sensor(phase=1)
    assert [s0.light_of(k) for k in range(4)] == ["led", "laser", "led", "laser"]
    assert [s1.light_of(k) for k in range(4)] == ["laser", "led", "laser", "led"]
    frames = [s0.grab() for _ in range(4)]
    assert [f.light for f in frames] == ["led", "laser", "led", "laser"]
    led, laser = frames[0].image, frames[1].image
    assert np.percentile(led, 50) > 150 and np.percentile(led, 99.5) >= 245  # near saturation
    assert np.percentile(laser, 50) < 15 and laser.max() == 255  # dark, saturated stripes


def test_frames_carry_time_stage_and_exposure() -> None:
    sensor = _sensor()
    frames = [sensor.grab() for _ in range(5)]
    assert [f.t for f in frames] == pytest.approx([k / 30 for k in range(5)])
    for f in frames:
        assert np.abs(f.stage - f.stage_true).max() <= 0.00025 + 1e-12  # encoder counts
        assert f.exposure == (0.3e-3 if f.light == "led" else 0.6e-3)
        assert f.image.shape == (1200, 1600) and f.image.dtype == np.uint8
    # after the ramp the stage moves 38.33 mm/s · 1/30 s = 1.278 mm per frame
    dy = np.diff([f.stage_true[1] for f in frames])
    assert dy[-1] == pytest.approx(-2300 / 60 / 30, abs=1e-9)
    assert frames[-1].stage_true[0] == 0.0


def test_deterministic_from_the_seed() -> None:
    a, b, c = _sensor(seed=4), _sensor(seed=4), _sensor(seed=5)
    for _ in range(2):
        fa, fb, fc = a.grab(), b.grab(), c.grab()
        assert np.array_equal(fa.image, fb.image)
        assert not np.array_equal(fa.image, fc.image)


def test_the_live_twin_renders_only_while_watched():
    """On a clock the test drives (how fast the machine renders is not the question):
    watched, it renders; once the watch has run out it pauses and renders nothing."""
    import time

    from core.sim.live import LiveSimulation
    from core.sim.workpieces import make_workpiece

    now = [100.0]
    live = LiveSimulation(make_workpiece("flat"), fps=30.0, clock=lambda: now[0])
    live.start()
    try:
        deadline = time.monotonic() + 60
        while live.pauses == 0 and time.monotonic() < deadline:  # nobody watches: it sleeps
            time.sleep(0.02)
        idle = live.latest.get().frames
        assert live.pauses == 1 and idle <= 1  # at most the frame rendered ahead
        live.watch(2.0)  # (the clock stands still: watched until the test moves it)
        while live.latest.get().frames < idle + 5 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert live.latest.get().frames >= idle + 5
        now[0] += 3.0  # the watch has run out
        while live.pauses < 2 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert live.pauses == 2
        paused = live.latest.get().frames
        time.sleep(0.5)
        assert live.latest.get().frames == paused  # asleep: nothing rendered
    finally:
        live.stop()
