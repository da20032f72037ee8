"""The gain-scaling rule and the shipped scenarios that use it."""

from __future__ import annotations

import dataclasses
from importlib import resources

import numpy as np
import pytest

from fttpnn_pin import load_scenario, paper_scenario
from fttpnn_pin.errors import ConfigError
from fttpnn_pin.scenario.resolve import arm_for
from fttpnn_pin.scenario.scaling import scale_scenario, workspace_inertia_scale


def _shipped(name: str):
    return load_scenario(str(resources.files("fttpnn_pin.scenario") / "scenarios" / f"{name}.toml"))


def test_unit_scale_is_identity() -> None:
    s = paper_scenario()
    assert scale_scenario(s, 1.0, 1.0) == s


def test_loop_stiffness_is_invariant() -> None:
    """Lambda pi / (2 eta beta_inf), the gain the transformation puts on a small error."""
    s = paper_scenario()
    t = scale_scenario(s, 0.1, 0.3)
    stiff = lambda x: x.fttpnn.Lambda / (x.funnel.eta_hi * x.funnel.beta_inf)  # noqa: E731
    assert stiff(t) == pytest.approx(stiff(s))
    assert t.evaluation.band == pytest.approx(0.003)
    assert pytest.approx(2.0 * 0.3 / 0.01) == t.fttpnn.A


@pytest.mark.parametrize(
    ("name", "length", "mass"), [("double_pendulum", 0.1, 0.138), ("ur5_3dof", 0.2, 5.0)]
)
def test_shipped_scenarios_follow_the_rule(name: str, length: float, mass: float) -> None:
    shipped = _shipped(name)
    scaled = scale_scenario(
        dataclasses.replace(
            shipped,
            fttpnn=paper_scenario().fttpnn,
            funnel=paper_scenario().funnel,
            evaluation=paper_scenario().evaluation,
            pid=paper_scenario().pid,
            robust=paper_scenario().robust,
        ),
        length,
        mass,
    )
    for section in ("fttpnn", "funnel", "evaluation", "pid", "robust"):
        a, b = (
            dataclasses.asdict(getattr(shipped, section)),
            dataclasses.asdict(getattr(scaled, section)),
        )
        for key, value in a.items():
            if isinstance(value, float):
                assert value == pytest.approx(b[key], rel=0.01), f"{name}: {section}.{key}"


def test_inertia_scale_is_near_the_mass_ratio_used() -> None:
    paper = arm_for(paper_scenario())
    q_paper = np.array([0.0, np.pi / 2])
    assert workspace_inertia_scale(paper, q_paper, paper, q_paper) == pytest.approx(1.0)
    ur5 = _shipped("ur5_3dof")
    from fttpnn_pin.model.ik import solve_position

    arm = arm_for(ur5)
    q = solve_position(arm, np.array(ur5.initial.x0), np.array(ur5.initial.q_guess))
    assert 3.0 < workspace_inertia_scale(arm, q, paper, q_paper) < 7.0


def test_bad_scale() -> None:
    with pytest.raises(ConfigError):
        scale_scenario(paper_scenario(), 0.0, 1.0)
