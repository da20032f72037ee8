"""Controllers sharing the :class:`~fttpnn_pin.controllers.base.Controller` protocol."""

from __future__ import annotations

from .base import Controller, Reference
from .baselines import ComputedTorqueController, PidController, RobustController
from .fttpnn import EPS_LIMIT, FttpnnController

__all__ = [
    "CONTROLLERS",
    "EPS_LIMIT",
    "ComputedTorqueController",
    "Controller",
    "FttpnnController",
    "PidController",
    "Reference",
    "RobustController",
]

CONTROLLERS: tuple[str, ...] = ("fttpnn", "pid", "robust", "ctc")
"""Names accepted by ``simulate --controller``, in the order ``compare`` runs them."""
