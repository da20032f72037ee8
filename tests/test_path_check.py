"""Reference paths that leave the workspace or approach a singularity are refused up front."""

from __future__ import annotations

import numpy as np
import pytest

from fttpnn_pin import apply_overrides, paper_scenario, simulate
from fttpnn_pin.errors import ConfigError
from fttpnn_pin.scenario.path_check import check_path
from fttpnn_pin.scenario.resolve import arm_for
from fttpnn_pin.scenario.trajectory import Circle


def test_paper_path_is_fine() -> None:
    arm = arm_for(paper_scenario())
    worst = check_path(arm, Circle(), np.array([0.0, np.pi / 2]), 4.0)
    assert 0.05 < worst < 1.0


def test_leaving_the_annulus_names_time_and_point() -> None:
    arm = arm_for(paper_scenario())
    # centre (1, 1), radius 0.7: at t = 0 the point (1.7, 1) has |x| = 1.97 < 2, reachable,
    # and moving away from the base: |x_d| passes 2 m (the outer radius) at t = 0.06 s.
    with pytest.raises(ConfigError, match=r"leaves the reachable workspace at t = 0\.0[4-8]"):
        check_path(arm, Circle(radius=0.7), np.array([0.0, np.pi / 2]), 4.0, min_condition=0.0)
    # with the singularity guard on, the stretched arm on the way out is caught first
    with pytest.raises(ConfigError, match=r"near a singularity at t = 0\.0"):
        check_path(arm, Circle(radius=0.7), np.array([0.0, np.pi / 2]), 4.0)


def test_near_singularity_is_refused() -> None:
    arm = arm_for(paper_scenario())
    # a circle through (1.99, 0): the arm is almost stretched there (det J -> 0)
    circle = Circle(centre=(1.49, 0.0), radius=0.5, phase=0.0)
    with pytest.raises(ConfigError, match="near a singularity"):
        check_path(arm, circle, np.array([-0.6, 1.2]), 4.0)


def test_simulate_checks_the_path_before_running() -> None:
    scenario = apply_overrides(
        paper_scenario(), ["trajectory.radius=1.2", "initial.x0=[1.0, 1.0]", "timing.duration=0.01"]
    )
    with pytest.raises(ConfigError, match="reachable workspace at t = 0 s"):
        simulate(scenario, "pid")
