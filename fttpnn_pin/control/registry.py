"""The one list of controllers: name -> class, label, colour, and how to build each.

Simulation (which class to build), the command line (``--controller`` choices, the order
``compare`` runs them in), the reproduction (its runs and their labels), the figures (colour
and legend) and the claims (which controllers the paper compares) all read this table.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..model.arm import Arm
from .base import Controller
from .baselines import ComputedTorqueController, PidController, RobustController
from .fttpnn import FttpnnController
from .funnel import Funnel

__all__ = [
    "COMPARED",
    "CONTROLLERS",
    "PAPER_CONTROLLERS",
    "REGISTRY",
    "ControllerInfo",
    "build_controller",
    "controller_info",
]

Factory = Callable[[Any, Funnel, Arm, np.ndarray], Controller]


@dataclass(frozen=True)
class ControllerInfo:
    """What the package knows about one controller.

    Attributes:
        name: the key in scenarios (its gains section), on the command line and in files.
        cls: the controller class.
        label: its name in legends and tables.
        colour: its colour in every figure.
        compared: one of the controllers the paper's Section 4 compares (CTC is not: it is
            a reference that uses the plant's true model).
        make: builds it from its gains section, the scenario's funnel, the arm and the
            actuator's torque limits [N m] (inf: none; only a saturation-aware law reads them:
            a designer knows the motors' ratings).
        section: the scenario section holding its gains.
        estimates: whether it has networks whose estimates a run logs.
    """

    name: str
    cls: type
    label: str
    colour: str
    compared: bool
    make: Factory
    section: str
    estimates: bool = False


REGISTRY: dict[str, ControllerInfo] = {
    info.name: info
    for info in (
        ControllerInfo(
            "fttpnn",
            FttpnnController,
            "FTTP-NN",
            "#1f77b4",
            True,
            lambda gains, funnel, arm, limits: FttpnnController(gains, funnel),
            "fttpnn",
            estimates=True,
        ),
        ControllerInfo(
            "pid",
            PidController,
            "PID",
            "#ff7f0e",
            True,
            lambda gains, funnel, arm, limits: PidController(gains),
            "pid",
        ),
        ControllerInfo(
            "robust",
            RobustController,
            "robust",
            "#2ca02c",
            True,
            lambda gains, funnel, arm, limits: RobustController(gains),
            "robust",
        ),
        ControllerInfo(
            "ctc",
            ComputedTorqueController,
            "CTC (true model, reference)",
            "#7f7f7f",
            False,
            lambda gains, funnel, arm, limits: ComputedTorqueController(gains, arm),
            "ctc",
        ),
        ControllerInfo(
            "fttpnn_aw",
            FttpnnController,
            "FTTP-NN + adaptation freeze (ours)",
            "#9467bd",
            False,
            lambda gains, funnel, arm, limits: FttpnnController(gains, funnel, limits),
            "fttpnn",
            estimates=True,
        ),
    )
}

CONTROLLERS: tuple[str, ...] = tuple(REGISTRY)
"""Names accepted by ``simulate --controller``, in the order ``compare`` runs them."""

COMPARED: tuple[str, ...] = tuple(name for name, info in REGISTRY.items() if info.compared)
PAPER_CONTROLLERS: tuple[str, ...] = ("fttpnn", "pid", "robust", "ctc")
"""The paper's controller, its two comparisons and the computed-torque reference (what
``compare`` runs by default; ``fttpnn_aw`` is ours and runs when asked for)."""
"""The controllers the paper compares (FTTP-NN, PID, robust)."""


def controller_info(name: str) -> ControllerInfo:
    """The registry entry of ``name``.

    Raises:
        ConfigError: an unknown name (the message lists the known ones).
    """
    try:
        return REGISTRY[name]
    except KeyError:
        raise ConfigError(
            f"unknown controller '{name}'; choose one of {', '.join(CONTROLLERS)}",
            key="controller",
        ) from None


def build_controller(
    name: str, gains: Any, funnel: Funnel, arm: Arm, torque_limit: np.ndarray | None = None
) -> Controller:
    """The controller called ``name`` with its gains section, the run's funnel and arm, and
    the actuator's torque limits [N m] (None or inf: unlimited)."""
    limits = np.full(arm.n, np.inf) if torque_limit is None else np.asarray(torque_limit)
    return controller_info(name).make(gains, funnel, arm, limits)
