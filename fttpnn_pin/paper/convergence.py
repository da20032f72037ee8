"""What ``fttpnn-pin reproduce`` computes across runs once they are saved: the convergence
comparisons of the control-period study, and which sweep members are missing from a figure.

A comparison pairs a run with the same controller's reference run (the paper's period and
substeps): the largest joint-angle difference over the instants both share, and every
metric's relative change (:func:`fttpnn_pin.paper.report.compare_metrics`). Twice the plant
substeps at the same period is judged against :data:`DQ_LIMIT` and :data:`METRIC_LIMIT`; a
different control period is a different discrete-time controller, so it is only reported.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..sim.results import load_run
from .plan import Plan
from .report import Comparison, compare_metrics

__all__ = ["DQ_LIMIT", "METRIC_LIMIT", "comparisons", "joint_difference", "sweep_note"]

DQ_LIMIT = 1e-6
"""Plant integration counts as converged when twice the substeps move q by less [rad] ..."""
METRIC_LIMIT = 0.01
"""... and every metric by less than this relative change [-]."""

Summaries = dict[str, dict[str, Any]]


def joint_difference(
    path_a: Path, ts_a: float, path_b: Path, ts_b: float
) -> tuple[float, float | None]:
    """Compare the joint angles of two saved runs.

    Args:
        path_a, path_b: their ``run.npz``.
        ts_a, ts_b: their control periods [s]; one is a multiple of the other.

    Returns:
        (max |q_a - q_b| [rad], first instant it exceeds :data:`DQ_LIMIT` [s] or None) over
        the instants both runs share.
    """
    fine_path, coarse_path = (path_a, path_b) if ts_a <= ts_b else (path_b, path_a)
    ratio = round(max(ts_a, ts_b) / min(ts_a, ts_b))
    # load_run: a v2 file keeps q and rebuilds t from its start and period
    fine, coarse = load_run(fine_path), load_run(coarse_path)
    q_fine, q_coarse, t = fine.q[::ratio], coarse.q, coarse.t
    n = min(len(q_fine), len(q_coarse))
    d = np.abs(q_fine[:n] - q_coarse[:n]).max(axis=1)
    over = np.flatnonzero(d > DQ_LIMIT)
    return float(d.max()), (float(t[over[0]]) if over.size else None)


def comparisons(plan: Plan, summaries: Summaries, runs_dir: Path) -> list[Comparison]:
    """One :class:`~fttpnn_pin.paper.report.Comparison` per non-reference period case.

    Args:
        plan: the runs and their period cases.
        summaries: run name -> summary.
        runs_dir: the folder holding ``<name>/run.npz``.

    Returns:
        the comparisons in the plan's order; a pair with a diverged run has no numbers.
    """
    out = []
    for name, controller, ts, sub, reference in plan.period_cases:
        if name == reference:
            continue
        ref = next(c for c in plan.period_cases if c[0] == reference)
        same_ts = ts == ref[2]
        what = (
            f"plant substeps {sub} vs {ref[3]} (Ts = {ts * 1e3:g} ms)"
            if same_ts
            else f"Ts = {ts * 1e3:g} ms vs {ref[2] * 1e3:g} ms"
        )
        s, r = summaries[name], summaries[reference]
        limits = (DQ_LIMIT, METRIC_LIMIT) if same_ts else None
        if s.get("diverged") or r.get("diverged"):
            out.append(Comparison(controller, what, name, reference, None, {}, limits, DQ_LIMIT))
            continue
        dq, exceeds = joint_difference(
            runs_dir / name / "run.npz", ts, runs_dir / reference / "run.npz", ref[2]
        )
        change = compare_metrics(s, r)
        out.append(
            Comparison(controller, what, name, reference, dq, change, limits, DQ_LIMIT, exceeds)
        )
    return out


def sweep_note(sweep: tuple[tuple[float, str], ...], symbol: str, summaries: Summaries) -> str:
    """Which sweep members diverged (and so are not drawn); empty when none did."""
    gone = [
        f"{symbol} = {v:g} diverged at t = {summaries[n]['diverged']['time']:.3g} s"
        for v, n in sweep
        if summaries[n]["diverged"]
    ]
    return "; ".join(gone) + " (not drawn)" if gone else ""
