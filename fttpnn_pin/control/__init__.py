"""Control: the funnel (12)-(19), the RBF networks (7)-(11), (30)-(44), the gains, FTTP-NN (37)
and the baselines, on one :class:`Controller` protocol; :data:`REGISTRY` lists them."""

from __future__ import annotations

from .base import Controller, Measurement, Reference, RefPoint
from .baselines import ComputedTorqueController, PidController, RobustController
from .fttpnn import EPS_LIMIT, FttpnnController, FttpnnTerms
from .funnel import Funnel, FunnelParams
from .gains import CtcGains, FttpnnGains, PidGains, RobustGains
from .measurement import ReferenceRows, measure
from .nullspace import Nullspace, NullSpaceTerm, damped_pinv, nullspace_projector
from .registry import (
    COMPARED,
    CONTROLLERS,
    REGISTRY,
    ControllerInfo,
    build_controller,
    controller_info,
)

__all__ = [
    "COMPARED",
    "CONTROLLERS",
    "EPS_LIMIT",
    "REGISTRY",
    "ComputedTorqueController",
    "Controller",
    "ControllerInfo",
    "CtcGains",
    "FttpnnController",
    "FttpnnGains",
    "FttpnnTerms",
    "Funnel",
    "FunnelParams",
    "Measurement",
    "NullSpaceTerm",
    "Nullspace",
    "PidController",
    "PidGains",
    "RefPoint",
    "Reference",
    "ReferenceRows",
    "RobustController",
    "RobustGains",
    "build_controller",
    "controller_info",
    "damped_pinv",
    "measure",
    "nullspace_projector",
]
