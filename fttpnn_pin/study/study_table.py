"""A study's results as a table: one row per run (``results.csv``).

Every cell is written from a run's ``summary.json`` in a fixed form (``repr`` of floats, empty
for None), rows in the study's order: the same study gives the same bytes, whichever executor
ran it and in whatever order the runs finished — except the ``wall_time`` column.

``feasible`` (1/0) says whether a real arm could have performed the run
(:func:`fttpnn_pin.sim.metrics.feasibility`), beside ``funnel_held``; it is empty for a run
that did not end and for a summary written before the verdict existed.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping, Sequence
from typing import Any

from ..sim.outcome import feasible, funnel_held, row_status
from .expand import StudyRun

__all__ = ["METRICS", "results_csv"]

METRICS = (
    "settling_time",
    "max_abs_error",
    "max_abs_error_after_T",
    "max_error_norm",
    "max_error_norm_after_T",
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
    "chatter_hz",
    "torque_rate_peak",
    "energy",
)
"""The summary's numbers in every row (each one's definition: docs/metrics.md)."""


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
    scenario seed, the status, whether the funnel held and whether the run was feasible,
    every metric, the divergence and the failure, and the wall time [s]."""
    grid = [k for k, _ in runs[0].point] if runs else []
    drawn = [k for k, _ in runs[0].drawn] if runs else []
    head = ["run_id", "controller", *grid, "repetition", "seed", *drawn, "status",
            "funnel_held", "feasible", *METRICS, "diverged_time", "diverged_reason",
            "failed_reason", "wall_time"]  # fmt: skip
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
                run.seed,
                *(_cell(v) for _, v in run.drawn),
                row_status(s),
                _cell(funnel_held(s)),
                _cell(feasible(s)),
                *(_cell(s.get(m)) for m in METRICS),
                _cell(diverged.get("time")),
                diverged.get("reason", ""),
                s.get("failed") or "",
                _cell(walls.get(run.id)),
            ]
        )
    return out.getvalue()
