"""fttpnn-pin: the FTTP-NN workspace controller of the paper, on Pinocchio forward dynamics."""

from __future__ import annotations

__version__ = "0.1.0"

from .arm import PAPER_GRAVITY, Arm, load_arm, paper_urdf, robot_data_dir
from .errors import (
    ConfigError,
    FttpnnError,
    FunnelViolationError,
    ModelError,
    RunFileError,
    SimulationDiverged,
    UnreachableError,
)

__all__ = [
    "PAPER_GRAVITY",
    "Arm",
    "ConfigError",
    "FttpnnError",
    "FunnelViolationError",
    "ModelError",
    "RunFileError",
    "SimulationDiverged",
    "UnreachableError",
    "__version__",
    "load_arm",
    "paper_urdf",
    "robot_data_dir",
]
