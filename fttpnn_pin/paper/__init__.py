"""The paper's reproduction (``fttpnn-pin reproduce``): its plan of runs, the paper's claims
measured by code, the convergence comparisons, the robustness and whole-arm cases, the
report's tables and page. The runs go through the general study runner
(:mod:`fttpnn_pin.study`); this package holds only what is the paper's."""

from __future__ import annotations

from .claims import ESTIMATE_TOL, evaluate_claims
from .convergence import DQ_LIMIT, METRIC_LIMIT, comparisons, joint_difference, sweep_note
from .page import render
from .plan import (
    CONTINUOUS,
    ETA_VALUES,
    PAYLOAD,
    PERIOD_CONTROLLERS,
    PERIODS,
    T_VALUES,
    Plan,
    paper_plan,
)
from .report import (
    Comparison,
    claims_table,
    compare_metrics,
    convergence_table,
    fmt,
    metrics_table,
    period_table,
    scalar_metrics,
)
from .reproduction import reproduce
from .robustness import RobustCase, robustness_cases, robustness_table
from .sweep import SWEEP_SPREAD, sweep_claim
from .whole_arms import WholeArmCase, whole_arm_cases, whole_arm_table

__all__ = [
    "CONTINUOUS",
    "DQ_LIMIT",
    "ESTIMATE_TOL",
    "ETA_VALUES",
    "METRIC_LIMIT",
    "PAYLOAD",
    "PERIODS",
    "PERIOD_CONTROLLERS",
    "SWEEP_SPREAD",
    "T_VALUES",
    "Comparison",
    "Plan",
    "RobustCase",
    "WholeArmCase",
    "claims_table",
    "compare_metrics",
    "comparisons",
    "convergence_table",
    "evaluate_claims",
    "fmt",
    "joint_difference",
    "metrics_table",
    "paper_plan",
    "period_table",
    "render",
    "reproduce",
    "robustness_cases",
    "robustness_table",
    "scalar_metrics",
    "sweep_claim",
    "sweep_note",
    "whole_arm_cases",
    "whole_arm_table",
]
