"""A study's results as a table: one row per run (``results.csv``), and rates with intervals.

Every cell is written from a run's ``summary.json`` in a fixed form (``repr`` of floats, empty
for None), rows in the study's order: the same study gives the same bytes, whichever executor
ran it and in whatever order the runs finished — except the ``wall_time`` column.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from typing import Any

from .expand import StudyRun

__all__ = ["METRICS", "funnel_held", "results_csv", "row_status", "wilson_interval"]

METRICS = (
    "settling_time",
    "max_abs_error",
    "max_abs_error_after_T",
    "rms_error",
    "rms_error_after_T",
    "iae",
    "peak_torque",
    "peak_torque_cmd",
    "saturated_fraction",
    "funnel_violations",
    "time_outside_funnel",
    "first_violation_time",
    "velocity_limit_violations",
    "worst_velocity_ratio",
    "position_limit_violations",
    "worst_position_excess",
)
"""The summary's numbers in every row."""
WILSON_Z = 1.959963984540054
"""The standard normal's 97.5 % quantile: 95 % two-sided intervals."""


def row_status(summary: Mapping[str, Any]) -> str:
    """``ok``, ``diverged`` or ``failed``."""
    if summary.get("failed"):
        return "failed"
    return "diverged" if summary.get("diverged") else "ok"


def funnel_held(summary: Mapping[str, Any]) -> bool:
    """Whether the run ended and its error never left the funnel (13)."""
    return row_status(summary) == "ok" and summary.get("time_outside_funnel") == 0


def wilson_interval(successes: int, trials: int, z: float = WILSON_Z) -> tuple[float, float]:
    """Wilson's score interval for a binomial rate (95 % by default); (0, 1) for no trials."""
    if trials == 0:
        return 0.0, 1.0
    p = successes / trials
    centre = (p + z * z / (2 * trials)) / (1 + z * z / trials)
    half = z / (1 + z * z / trials) * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials**2))
    return max(0.0, centre - half), min(1.0, centre + half)


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def results_csv(
    runs: Sequence[StudyRun],
    summaries: Mapping[str, Mapping[str, Any]],
    walls: Mapping[str, float | None],
) -> str:
    """``results.csv``: run id, controller, every swept and drawn key, the repetition and the
    scenario seed, the status, whether the funnel held, every metric, the divergence and the
    failure, and the wall time [s]."""
    grid = [k for k, _ in runs[0].point] if runs else []
    drawn = [k for k, _ in runs[0].drawn] if runs else []
    head = ["run_id", "controller", *grid, "repetition", "seed", *drawn, "status",
            "funnel_held", *METRICS, "diverged_time", "diverged_reason", "failed_reason",
            "wall_time"]  # fmt: skip
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(head)
    for run in runs:
        s = summaries[run.id]
        diverged = s.get("diverged") or {}
        writer.writerow(
            [
                run.id,
                run.controller,
                *(_cell(v) for _, v in run.point),
                run.repetition,
                run.scenario.seed,
                *(_cell(v) for _, v in run.drawn),
                row_status(s),
                _cell(funnel_held(s)),
                *(_cell(s.get(m)) for m in METRICS),
                _cell(diverged.get("time")),
                diverged.get("reason", ""),
                s.get("failed") or "",
                _cell(walls.get(run.id)),
            ]
        )
    return out.getvalue()
