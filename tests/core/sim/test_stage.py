import numpy as np
import pytest

from core.sim.stage import SimStage


def test_velocity_ramps_at_the_acceleration_limit() -> None:
    stage = SimStage(accel_limit=(1000.0, 500.0))
    stage.command_velocity(50.0, -40.0)
    stage.advance(0.02)  # x needs 0.05 s to reach 50 mm/s, y 0.08 s
    assert np.allclose(stage.velocity, [20.0, -10.0])
    assert np.allclose(stage.true_position, [0.5 * 1000 * 0.02**2, -0.5 * 500 * 0.02**2])
    stage.advance(0.1)
    assert np.allclose(stage.velocity, [50.0, -40.0])


def test_exact_integration_matches_fine_steps() -> None:
    coarse, fine = SimStage(), SimStage()
    rng = np.random.default_rng(0)
    for _ in range(30):
        cmd = rng.uniform(-80, 80, 2)
        coarse.command_velocity(*cmd)
        fine.command_velocity(*cmd)
        coarse.advance(1 / 30)
        for _ in range(1000):
            fine.advance(1 / 30000)
    assert np.allclose(coarse.true_position, fine.true_position, atol=1e-6)
    assert coarse.time == pytest.approx(1.0)


def test_speed_and_travel_limits_and_encoder() -> None:
    stage = SimStage(position=(0.0, 0.0), speed_limit=(10.0, 10.0),
                     travel=((-1.0, 1.0), (-5.0, 5.0)), encoder_resolution=0.001)
    stage.command_velocity(1000.0, 0.0)
    stage.advance(0.05)
    assert stage.velocity[0] <= 10.0
    stage.advance(1.0)
    assert stage.true_position[0] == 1.0 and stage.at_limit[0] and stage.velocity[0] == 0.0
    stage.axes[1].position = 0.0012345
    assert stage.read_encoders()[1] == pytest.approx(0.001)
    with pytest.raises(ValueError, match="outside travel"):
        SimStage(position=(2.0, 0.0), travel=((-1.0, 1.0), (-5.0, 5.0)))
    with pytest.raises(ValueError, match="finite"):
        stage.command_velocity(float("nan"), 0.0)
