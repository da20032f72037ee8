"""``validate``'s checks: the paper's closed forms against Pinocchio, the properties any arm's
model must have (in the operational-space form for an arm with more joints than task
coordinates), their tolerances, one seeded session and its report."""

from __future__ import annotations

from .closed_forms import CLOSED_FORMS, WORKSPACE_FORMS, ClosedFormChecks
from .operational import NON_IDENTITIES, POSE_UNITS, NonIdentity, OperationalSpaceProperties
from .properties import (
    FD_JDOT_STEP,
    FD_Q_STEP,
    FD_T_STEP,
    KinematicsFiniteDifferences,
    WorkspaceModel,
    WorkspaceProperties,
    central_difference,
)
from .report import format_report
from .session import (
    ABOUT_CLOSED_FORMS,
    ABOUT_MODEL,
    DQ_RANGE,
    EXIT_CODES,
    MAX_COND,
    MAX_SAMPLES,
    Q_RANGE,
    TAU_RANGE,
    ParamRow,
    ValidationReport,
    validate_arm,
)
from .tolerances import ATOL, FD_ATOL, FD_RTOL, RTOL, CheckRow, Worst, amax, finite_or_none

__all__ = [
    "ABOUT_CLOSED_FORMS",
    "ABOUT_MODEL",
    "ATOL",
    "CLOSED_FORMS",
    "DQ_RANGE",
    "EXIT_CODES",
    "FD_ATOL",
    "FD_JDOT_STEP",
    "FD_Q_STEP",
    "FD_RTOL",
    "FD_T_STEP",
    "MAX_COND",
    "MAX_SAMPLES",
    "NON_IDENTITIES",
    "POSE_UNITS",
    "Q_RANGE",
    "RTOL",
    "TAU_RANGE",
    "WORKSPACE_FORMS",
    "CheckRow",
    "ClosedFormChecks",
    "KinematicsFiniteDifferences",
    "NonIdentity",
    "OperationalSpaceProperties",
    "ParamRow",
    "ValidationReport",
    "WorkspaceModel",
    "WorkspaceProperties",
    "Worst",
    "amax",
    "central_difference",
    "finite_or_none",
    "format_report",
    "validate_arm",
]
