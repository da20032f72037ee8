"""fit_scenario: the paper's scenario fitted to another arm (the circle, mu, the limits)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fttpnn_pin import ConfigError, load_arm, paper_scenario, simulate
from fttpnn_pin.model.ik import solve_position
from fttpnn_pin.scenario.fit import PAPER_RADIUS, fit_scenario
from fttpnn_pin.scenario.parts import ArmConfig
from fttpnn_pin.scenario.path_check import joint_path
from fttpnn_pin.scenario.resolve import arm_for
from fttpnn_pin.scenario.scaling import scale_scenario, workspace_inertia_scale

ASR = ArmConfig(
    urdf="package://example-robot-data/robots/asr_twodof_description/urdf/TwoDofs.urdf",
    tip_frame="EE",
)


@pytest.fixture(scope="module")
def asr():
    return fit_scenario(ASR, on_path=True)


def test_the_chosen_circle_keeps_inside_the_urdf_joint_limits(asr) -> None:
    scenario = asr.scenario
    arm = arm_for(scenario)
    circle = scenario.trajectory
    q, dq = joint_path(arm, circle, np.array(scenario.initial.q_guess), 4.0)
    assert np.all(np.abs(q) <= 3.14 - 0.2)
    assert np.all(np.abs(dq) <= 0.5 * 1.0 + 1e-9)  # half the URDF's 1 rad/s
    assert asr.chosen and asr.effort == (30.0, 30.0)
    assert scenario.actuator.torque_limit == "urdf"
    assert scenario.initial.on_path is True


def test_gains_are_the_scaling_rule_with_mu_measured_at_the_start(asr) -> None:
    scenario = asr.scenario
    arm = arm_for(scenario)
    paper_arm = load_arm()
    paper = paper_scenario()
    q_paper = solve_position(
        paper_arm, np.asarray(paper.initial.x0), np.asarray(paper.initial.q_guess)
    )
    mu = workspace_inertia_scale(arm, np.array(scenario.initial.q_guess), paper_arm, q_paper)
    assert asr.mass == pytest.approx(mu, rel=1e-6)
    assert asr.length == pytest.approx(scenario.trajectory.radius / PAPER_RADIUS)
    rescaled = scale_scenario(paper, asr.length, asr.mass)
    assert scenario.fttpnn == rescaled.fttpnn and scenario.funnel == rescaled.funnel
    assert scenario.pid == rescaled.pid and scenario.robust == rescaled.robust


def test_the_fitted_scenario_runs_within_the_limits_from_the_path(asr) -> None:
    import dataclasses

    short = dataclasses.replace(
        asr.scenario, timing=dataclasses.replace(asr.scenario.timing, duration=0.5)
    )
    run = simulate(short, "fttpnn")
    assert np.all(np.abs(run.arrays["tau_cmd"]) < 30.0)
    assert np.all(np.abs(run.e) < run.bound_hi)


def test_a_given_centre_is_used_and_checked() -> None:
    fit = fit_scenario(ASR, centre=(0.07, 0.1), radius=0.01, torque_limit=12.0, name="mine")
    assert fit.scenario.trajectory.centre == (0.07, 0.1) and not fit.chosen
    assert fit.scenario.actuator.torque_limit == 12.0 and fit.scenario.name == "mine"
    with pytest.raises(ConfigError, match="--centre has 3 numbers"):
        fit_scenario(ASR, centre=(0.1, 0.1, 0.0))
    with pytest.raises(ConfigError, match=r"is not reachable by TwoDofs\.urdf"):
        fit_scenario(ASR, centre=(5.0, 5.0), radius=0.01)


def test_auto_torque_limit_needs_limits_for_every_joint() -> None:
    paper = fit_scenario(ArmConfig(), torque_limit="auto")
    assert paper.scenario.actuator.torque_limit == "urdf"  # the paper's URDF rates 1e5 N m
    none = fit_scenario(ASR, torque_limit="none")
    assert none.scenario.actuator.torque_limit is None
    with pytest.raises(ConfigError, match="expected auto, urdf, none or a number"):
        fit_scenario(ASR, torque_limit="max")


def test_an_impossible_radius_is_refused_with_the_fix() -> None:
    with pytest.raises(ConfigError, match="give --centre and --radius"):
        fit_scenario(ASR, radius=0.5)
    assert math.isfinite(fit_scenario(ASR, radius=0.005).mass)
