"""fttpnn-pin: the FTTP-NN workspace controller of the paper, on Pinocchio forward dynamics.

The layers, each a subpackage that imports only from the ones before it:
:mod:`~fttpnn_pin.model` (the arm), :mod:`~fttpnn_pin.control` (funnel, networks,
controllers), :mod:`~fttpnn_pin.scenario`, :mod:`~fttpnn_pin.sim` (the loop and its
results), :mod:`~fttpnn_pin.validate`, :mod:`~fttpnn_pin.viz`, :mod:`~fttpnn_pin.study` and
:mod:`~fttpnn_pin.cli`. The names most scripts need are re-exported here.
"""

from __future__ import annotations

from . import _cache  # noqa: F401  (first: points numba's cache away from site-packages)
from ._version import __version__
from .control import (
    COMPARED,
    CONTROLLERS,
    REGISTRY,
    ComputedTorqueController,
    Controller,
    CtcGains,
    FttpnnController,
    FttpnnGains,
    Funnel,
    FunnelParams,
    PidController,
    PidGains,
    Reference,
    RobustController,
    RobustGains,
)
from .errors import (
    ConfigError,
    FttpnnError,
    FunnelViolationError,
    ModelError,
    RunFileError,
    SimulationDiverged,
    UnreachableError,
    ViewerError,
)
from .model import PAPER_GRAVITY, Arm, load_arm, paper_urdf, robot_data_dir
from .scenario import (
    Circle,
    Scenario,
    apply_overrides,
    arm_for,
    load_scenario,
    paper_scenario,
    scale_scenario,
    scenario_from_dict,
    scenario_to_dict,
    shipped_scenarios,
)
from .sim import Run, RunSummary, load_run, simulate, summarize

__all__ = [
    "COMPARED",
    "CONTROLLERS",
    "PAPER_GRAVITY",
    "REGISTRY",
    "Arm",
    "Circle",
    "ComputedTorqueController",
    "ConfigError",
    "Controller",
    "CtcGains",
    "FttpnnController",
    "FttpnnError",
    "FttpnnGains",
    "Funnel",
    "FunnelParams",
    "FunnelViolationError",
    "ModelError",
    "PidController",
    "PidGains",
    "Reference",
    "RobustController",
    "RobustGains",
    "Run",
    "RunFileError",
    "RunSummary",
    "Scenario",
    "SimulationDiverged",
    "UnreachableError",
    "ViewerError",
    "__version__",
    "apply_overrides",
    "arm_for",
    "load_arm",
    "load_run",
    "load_scenario",
    "paper_scenario",
    "paper_urdf",
    "robot_data_dir",
    "scale_scenario",
    "scenario_from_dict",
    "scenario_to_dict",
    "shipped_scenarios",
    "simulate",
    "summarize",
]
