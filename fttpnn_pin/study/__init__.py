"""Many runs and what they show: the reproduction's plan, its parallel execution, the
paper's claims measured by code, convergence comparisons, and the report."""

from __future__ import annotations

from .claims import ESTIMATE_TOL, evaluate_claims
from .convergence import DQ_LIMIT, METRIC_LIMIT, comparisons, joint_difference, sweep_note
from .execute import RunFailedError, RunSpec, execute
from .measure import (
    TORQUE_FACTOR,
    VERDICTS,
    Claim,
    Summary,
    combine_verdicts,
    ends_before_T,
    format_number,
    metric,
    named_status,
    precheck,
    reduce_run,
    status,
    usable,
)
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
from .progress import RunProgress
from .render import (
    BEGIN,
    END,
    Table,
    generated_block,
    render,
    splice_generated,
    to_html,
    to_markdown,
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
from .sweep import SWEEP_SPREAD, sweep_claim

__all__ = [
    "BEGIN",
    "CONTINUOUS",
    "DQ_LIMIT",
    "END",
    "ESTIMATE_TOL",
    "ETA_VALUES",
    "METRIC_LIMIT",
    "PAYLOAD",
    "PERIODS",
    "PERIOD_CONTROLLERS",
    "SWEEP_SPREAD",
    "TORQUE_FACTOR",
    "T_VALUES",
    "VERDICTS",
    "Claim",
    "Comparison",
    "Plan",
    "RunFailedError",
    "RunProgress",
    "RunSpec",
    "Summary",
    "Table",
    "claims_table",
    "combine_verdicts",
    "compare_metrics",
    "comparisons",
    "convergence_table",
    "ends_before_T",
    "evaluate_claims",
    "execute",
    "fmt",
    "format_number",
    "generated_block",
    "joint_difference",
    "metric",
    "metrics_table",
    "named_status",
    "paper_plan",
    "period_table",
    "precheck",
    "reduce_run",
    "render",
    "reproduce",
    "scalar_metrics",
    "splice_generated",
    "status",
    "sweep_claim",
    "sweep_note",
    "to_html",
    "to_markdown",
    "usable",
]
