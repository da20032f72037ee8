"""The one list of controllers: name -> class, label, colour, and how to build each.

Simulation (which class to build), the command line (``--controller`` choices, the order
``compare`` runs them in), the reproduction (its runs and their labels), the figures (colour
and legend) and the claims (which controllers the paper compares) all read this table.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..errors import ConfigError
from ..model.arm import Arm
from .base import Controller
from .baselines import ComputedTorqueController, PidController, RobustController
from .fttpnn import FttpnnController
from .funnel import Funnel

__all__ = [
    "COMPARED",
    "CONTROLLERS",
    "REGISTRY",
    "ControllerInfo",
    "build_controller",
    "controller_info",
]

Factory = Callable[[Any, Funnel, Arm], Controller]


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
        make: builds it from its gains section, the scenario's funnel and the arm.
    """

    name: str
    cls: type
    label: str
    colour: str
    compared: bool
    make: Factory


REGISTRY: dict[str, ControllerInfo] = {
    info.name: info
    for info in (
        ControllerInfo(
            "fttpnn",
            FttpnnController,
            "FTTP-NN",
            "#1f77b4",
            True,
            lambda gains, funnel, arm: FttpnnController(gains, funnel),
        ),
        ControllerInfo(
            "pid", PidController, "PID", "#ff7f0e", True, lambda g, f, a: PidController(g)
        ),
        ControllerInfo(
            "robust",
            RobustController,
            "robust",
            "#2ca02c",
            True,
            lambda gains, funnel, arm: RobustController(gains),
        ),
        ControllerInfo(
            "ctc",
            ComputedTorqueController,
            "CTC (true model, reference)",
            "#7f7f7f",
            False,
            lambda gains, funnel, arm: ComputedTorqueController(gains, arm),
        ),
    )
}

CONTROLLERS: tuple[str, ...] = tuple(REGISTRY)
"""Names accepted by ``simulate --controller``, in the order ``compare`` runs them."""

COMPARED: tuple[str, ...] = tuple(name for name, info in REGISTRY.items() if info.compared)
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


def build_controller(name: str, gains: Any, funnel: Funnel, arm: Arm) -> Controller:
    """The controller called ``name`` with its gains section, the run's funnel and arm."""
    return controller_info(name).make(gains, funnel, arm)
