"""Reference circle: the paper's formula and derivatives vs finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from fttpnn_pin.errors import ConfigError
from fttpnn_pin.scenario.trajectory import Circle


def test_paper_circle() -> None:
    t = np.linspace(0, 10, 101)
    xd, _, _ = Circle().evaluate(t)
    assert np.allclose(xd[:, 0], 0.5 * np.cos(0.5 * np.pi * t) + 1.0)
    assert np.allclose(xd[:, 1], 0.5 * np.sin(0.5 * np.pi * t) + 1.0)


@pytest.mark.parametrize(
    "circle",
    [
        Circle(),
        Circle(
            centre=(0.1, 0.2, 0.3),
            radius=0.1,
            angular_rate=2.0,
            phase=0.4,
            u=(0.0, 1.0, 0.0),
            v=(0.0, 0.0, 1.0),
        ),
    ],
)
def test_derivatives(circle: Circle) -> None:
    t = np.linspace(0, 3, 31)
    h = 1e-5
    xd, dxd, ddxd = circle.evaluate(t)
    xp, dp, _ = circle.evaluate(t + h)
    xm, dm, _ = circle.evaluate(t - h)
    assert np.allclose(dxd, (xp - xm) / (2 * h), atol=1e-8)
    assert np.allclose(ddxd, (dp - dm) / (2 * h), atol=1e-7)
    assert np.allclose(np.linalg.norm(xd - np.array(circle.centre), axis=1), circle.radius)


def test_invalid() -> None:
    with pytest.raises(ConfigError, match="orthonormal"):
        Circle(centre=(0, 0, 0), u=(1, 0, 0), v=(1, 0, 0))
    with pytest.raises(ConfigError, match="radius"):
        Circle(radius=0)
