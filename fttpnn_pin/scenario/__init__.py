"""A scenario: frozen, validated dataclasses read from TOML (arm, reference, initial state,
timing, funnel, gains, guard, evaluation, payload), the gain-scaling rule, and the arm a
scenario or saved run names."""

from __future__ import annotations

from .core import (
    SECTIONS,
    Scenario,
    apply_overrides,
    load_scenario,
    paper_scenario,
    scenario_from_dict,
    scenario_to_dict,
    shipped_scenarios,
)
from .parts import ArmConfig, Evaluation, Guard, InitialState, Payload, Timing
from .resolve import arm_for, arm_from_meta, load_arm_config
from .scaling import scale_scenario, workspace_inertia_scale
from .trajectory import Circle

__all__ = [
    "SECTIONS",
    "ArmConfig",
    "Circle",
    "Evaluation",
    "Guard",
    "InitialState",
    "Payload",
    "Scenario",
    "Timing",
    "apply_overrides",
    "arm_for",
    "arm_from_meta",
    "load_arm_config",
    "load_scenario",
    "paper_scenario",
    "scale_scenario",
    "scenario_from_dict",
    "scenario_to_dict",
    "shipped_scenarios",
    "workspace_inertia_scale",
]
