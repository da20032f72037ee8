"""fttpnn-pin: the FTTP-NN workspace controller of the paper, on Pinocchio forward dynamics."""

from __future__ import annotations

__version__ = "0.1.0"

from .arm import PAPER_GRAVITY, Arm, load_arm, paper_urdf, robot_data_dir
from .controllers import (
    CONTROLLERS,
    ComputedTorqueController,
    Controller,
    FttpnnController,
    PidController,
    Reference,
    RobustController,
)
from .errors import (
    ConfigError,
    FttpnnError,
    FunnelViolationError,
    ModelError,
    RunFileError,
    SimulationDiverged,
    UnreachableError,
)
from .funnel import Funnel, FunnelParams
from .gains import CtcGains, FttpnnGains, PidGains, RobustGains
from .metrics import summarize
from .results import Run, load_run
from .scenario import (
    Scenario,
    apply_overrides,
    load_scenario,
    paper_scenario,
    scenario_from_dict,
    scenario_to_dict,
)
from .simulate import simulate
from .trajectory import Circle

__all__ = [
    "CONTROLLERS",
    "PAPER_GRAVITY",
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
    "Scenario",
    "SimulationDiverged",
    "UnreachableError",
    "__version__",
    "apply_overrides",
    "load_arm",
    "load_run",
    "load_scenario",
    "paper_scenario",
    "paper_urdf",
    "robot_data_dir",
    "scenario_from_dict",
    "scenario_to_dict",
    "simulate",
    "summarize",
]
