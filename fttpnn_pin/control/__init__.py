"""Control: the funnel (12)-(19), the RBF networks (7)-(11), (30)-(44), the gains, FTTP-NN (37)
and the baselines, on one :class:`Controller` protocol; :data:`REGISTRY` lists them. Your own
controller: :class:`PluginController`, :func:`register_controller` (docs/your-controller.md)."""

from __future__ import annotations

from .base import Controller, Measurement, Reference, RefPoint
from .baselines import ComputedTorqueController, PidController, RobustController
from .fttpnn import EPS_LIMIT, FttpnnController, FttpnnTerms
from .funnel import Funnel, FunnelParams
from .gains import CtcGains, FttpnnGains, PidGains, RobustGains
from .measurement import ReferenceRows, measure
from .nullspace import Nullspace, NullSpaceTerm, damped_pinv, nullspace_projector
from .plugins import PluginAdapter, PluginController, PluginError, PluginSource, Setup
from .registry import (
    COMPARED,
    CONTROLLERS,
    ENTRY_POINT_GROUP,
    REGISTRY,
    ControllerInfo,
    build_controller,
    controller_info,
    known_controllers,
    register_controller,
)

__all__ = [
    "COMPARED",
    "CONTROLLERS",
    "ENTRY_POINT_GROUP",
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
    "PluginAdapter",
    "PluginController",
    "PluginError",
    "PluginSource",
    "RefPoint",
    "Reference",
    "ReferenceRows",
    "RobustController",
    "RobustGains",
    "Setup",
    "build_controller",
    "controller_info",
    "damped_pinv",
    "known_controllers",
    "measure",
    "nullspace_projector",
    "register_controller",
]
