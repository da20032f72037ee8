"""Scenario sections validate their values on construction."""

from __future__ import annotations

import pytest

from fttpnn_pin.errors import ConfigError
from fttpnn_pin.scenario.parts import ArmConfig, Evaluation, Guard, InitialState, Timing


def test_timing_steps() -> None:
    assert Timing(duration=1.0, control_period=1e-3).steps == 1000
    assert Timing(duration=10.0, control_period=5e-5).steps == 200000


@pytest.mark.parametrize(
    ("build", "key"),
    [
        (lambda: Timing(duration=0.0), "timing.duration"),
        (lambda: Timing(duration=1.0, control_period=2.0), "timing.control_period"),
        (lambda: Timing(plant_substeps=0), "timing.plant_substeps"),
        (lambda: ArmConfig(gravity=(0.0, 1.0)), "arm.gravity"),
        (lambda: InitialState(x0=(1.0, 1.0), dx0=(0.0,)), "initial.dx0"),
        (lambda: Evaluation(band=0.0), "evaluation.band"),
        (lambda: Guard(max_torque=-1.0), "guard.max_torque"),
    ],
)
def test_invalid_sections(build, key: str) -> None:
    with pytest.raises(ConfigError) as info:
        build()
    assert info.value.key == key


@pytest.mark.parametrize(
    ("control_period", "model_log_period", "every"),
    [(5e-5, 1e-3, 20), (5e-5, 1e-5, 1), (1e-4, 2.5e-4, 2), (3e-5, 1e-4, 3)],
)
def test_model_every_is_the_log_period_in_whole_control_periods(
    control_period: float, model_log_period: float, every: int
) -> None:
    timing = Timing(control_period=control_period, model_log_period=model_log_period)
    assert timing.model_every == every
