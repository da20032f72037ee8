"""Numerical IK used for the initial state."""

from __future__ import annotations

import numpy as np
import pytest

from fttpnn_pin.errors import ConfigError
from fttpnn_pin.model.arm import load_arm
from fttpnn_pin.model.ik import solve_position


def test_paper_initial_point_on_the_positive_elbow() -> None:
    arm = load_arm()
    q = solve_position(arm, np.array([1.0, 1.0]), np.array([0.0, 1.0]))
    assert np.allclose(q, [0.0, np.pi / 2], atol=1e-10)
    q = solve_position(arm, np.array([1.0, 1.0]), np.array([1.5, -1.0]))
    assert np.allclose(q, [np.pi / 2, -np.pi / 2], atol=1e-10)


def test_unreachable() -> None:
    with pytest.raises(ConfigError, match="not reachable"):
        solve_position(load_arm(), np.array([2.5, 0.0]), np.array([0.0, 1.0]))
    with pytest.raises(ConfigError, match="q_guess needs 2"):
        solve_position(load_arm(), np.array([1.0, 1.0]), np.array([0.0]))
