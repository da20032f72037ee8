"""Tables of the reproduction report, built from run summaries (rendered as Markdown and HTML
by :mod:`fttpnn_pin.study.render`).

Every number in a table is formatted from a summary (``summary.json``) or a comparison of
two runs, never typed in; cells use four significant digits (``{:.4g}``) so a reader, or a
test, can parse them back.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..sim.metric_defs import any_limited, label
from ..sim.metrics import BAND
from ..sim.outcome import feasibility_text
from ..study.measure import Claim, Summary, status, usable
from ..study.render import Table

__all__ = [
    "Comparison",
    "claims_table",
    "compare_metrics",
    "convergence_table",
    "fmt",
    "metrics_table",
    "period_table",
    "scalar_metrics",
]


@dataclass(frozen=True)
class Comparison:
    """Two runs of one controller that differ in one numerical setting.

    Attributes:
        controller: controller name.
        what: what differs, e.g. "plant substeps 2 vs 1".
        run: the varied run's name; reference: the reference run's name.
        max_dq: max |q_run - q_ref| over the common instants [rad]; None if one diverged.
        changes: metric -> relative change |a - b| / |b| [-] (see :func:`compare_metrics`).
        limits: (max |dq| [rad], max relative change [-]) the pair must meet, or None when
            the comparison only reports how the metrics move.
        dq_threshold: the |dq| [rad] whose first crossing is reported.
        exceeds_from: first instant with |dq| > dq_threshold [s]; None if never.
    """

    controller: str
    what: str
    run: str
    reference: str
    max_dq: float | None
    changes: dict[str, float] = field(default_factory=dict)
    limits: tuple[float, float] | None = None
    dq_threshold: float = 1e-6
    exceeds_from: float | None = None


def fmt(value: Any, never: str = "-") -> str:
    """One cell: 4 significant digits; None as ``never``; ints as ints."""
    if value is None:
        return never
    if isinstance(value, (bool, int)):
        return str(int(value))
    return f"{float(value):.4g}"


def scalar_metrics(summary: Summary) -> dict[str, float | None]:
    """The summary's metrics as flat scalars (per-joint lists become ``..._j1``, ``..._j2``).

    Funnel violations appear as ``time_outside`` = samples x Ts [s]: a sample count doubles
    when the period is halved although the error does the same.
    """
    out: dict[str, float | None] = {}
    for key in (
        "settling_time",
        "max_abs_error_after_T",
        "max_error_norm_after_T",
        "rms_error",
        "rms_error_after_T",
        "iae",
        "peak_torque",
        "peak_torque_cmd",
    ):
        out[key] = summary.get(key)
    out["time_outside"] = summary["funnel_violations"] * summary["control_period"]
    for key in ("peak_torque_per_joint", "rms_torque_per_joint"):
        for j, v in enumerate(summary.get(key) or []):
            out[f"{key.removesuffix('_per_joint')}_j{j + 1}"] = v
    return out


def compare_metrics(run: Summary, reference: Summary) -> dict[str, float]:
    """Relative change of every scalar metric of ``run`` against ``reference`` [-].

    |a - b| / |b|; 0 when both are equal (both None, i.e. never settled, included); inf when
    exactly one is None or the reference is 0 and the run is not.
    """
    a_all, b_all = scalar_metrics(run), scalar_metrics(reference)
    out = {}
    for key, b in b_all.items():
        a = a_all.get(key)
        if a == b:
            out[key] = 0.0
        elif a is None or b is None or b == 0:
            out[key] = math.inf
        else:
            out[key] = abs(a - b) / abs(b)
    return out


_METRIC_COLUMNS = ("settling_time", "max_error_norm_after_T", "rms_error",
                   "rms_error_after_T", "iae", "peak_torque_cmd", "peak_torque",
                   "rms_torque_j1", "rms_torque_j2", "funnel_violations")  # fmt: skip
"""The metrics table's columns: summary keys (``saturated_fraction`` joins after the applied
peak when a row's actuator is limited) and :func:`scalar_metrics`' per-joint ones."""


def _label(key: str) -> str:
    """A column's header: :func:`~fttpnn_pin.sim.metric_defs.label`, a per-joint column's
    with its joint's number (``rms_torque_j1``: ``RMS tau_1 [N m]``)."""
    if key.startswith("rms_torque_j"):
        return label("rms_torque_per_joint").replace("_j", "_" + key.removeprefix("rms_torque_j"))
    if key == "time_outside":
        return label("time_outside_funnel")
    return label(key)


def metrics_table(entries: Sequence[tuple[str, str, Summary | None]]) -> Table:
    """Metrics of every run: rows of (run name, description, summary); the errors are the
    Euclidean norm's (docs/metrics.md), the torques the commanded and the applied peaks,
    ``saturated [%]`` when some row's actuator is limited (:func:`any_limited`); the last
    column says whether a real arm could have performed the run
    (:func:`fttpnn_pin.sim.metrics.feasibility`)."""
    keys: tuple[str, ...] = _METRIC_COLUMNS
    if any_limited(s for _, _, s in entries):
        at = keys.index("peak_torque") + 1
        keys = (*keys[:at], "saturated_fraction", *keys[at:])
    headers = (
        "run", "what", "status", *(_label(k) for k in keys), label("first_violation_time"),
        label("feasible"),
    )  # fmt: skip
    rows = []
    for name, what, s in entries:
        if not usable(s):
            rows.append((name, what, status(s), *("-" for _ in keys), "-", "-"))
            continue
        flat = {
            **scalar_metrics(s),
            "funnel_violations": s["funnel_violations"],
            "saturated_fraction": 100 * s["saturated_fraction"],
        }
        cells = [fmt(flat.get(k), "never" if k == "settling_time" else "-") for k in keys]
        rows.append(
            (name, what, "ok", *cells, fmt(s.get("first_violation_time")), feasibility_text(s))
        )
    note = (
        f"settle: first instant after which max_i |e_i| < {BAND:g} m for the rest of the run; "
        "||e||: the Euclidean norm of the error (docs/metrics.md); t>=T: from the preset time "
        "T on; tau_cmd: the controller's command, tau: the torque applied after the actuator; "
        "violations: samples with e outside (13); feasible: "
        "within the URDF's limits and no torque chatter (no: the reasons, worst values; "
        "?: a summary from before the verdict)."
    )
    return Table("Metrics of every run", headers, tuple(rows), note)


def period_table(
    cases: Sequence[tuple[str, str, float, int, str]], summaries: Mapping[str, Summary | None]
) -> Table:
    """Control-period study: rows (run, controller, Ts [s], substeps, reference run); every
    metric with its relative change against the reference in parentheses."""
    keys = (
        "settling_time",
        "max_error_norm_after_T",
        "rms_error_after_T",
        "iae",
        "peak_torque_cmd",
        "peak_torque",
        "time_outside",
    )
    headers = ("run", "controller", "Ts [ms]", "substeps", "status", *(_label(k) for k in keys))
    rows = []
    for name, controller, ts, substeps, reference in cases:
        s, ref = summaries.get(name), summaries.get(reference)
        head = (name, controller, fmt(ts * 1e3), str(substeps), status(s))
        if not usable(s):
            rows.append((*head, *("-" for _ in keys)))
            continue
        flat = scalar_metrics(s)
        change = compare_metrics(s, ref) if usable(ref) else {}
        cells = []
        for k in keys:
            cell = fmt(flat[k], "never" if k == "settling_time" else "-")
            if name != reference and k in change:
                cell += f" ({_percent(change[k])})"
            cells.append(cell)
        rows.append((*head, *cells))
    note = "In parentheses: relative change against the same controller at Ts = 0.05 ms, 1 substep."
    return Table("Control period and plant integration", headers, tuple(rows), note)


def _percent(change: float) -> str:
    return "inf" if math.isinf(change) else f"{100 * change:.3g} %"


def convergence_table(comparisons: Sequence[Comparison]) -> Table:
    """Convergence checks: max |dq| and the largest relative metric change of each pair."""
    threshold = comparisons[0].dq_threshold if comparisons else 1e-6
    headers = (
        "controller",
        "comparison",
        "max|dq| [rad]",
        f"first |dq| > {threshold:g} at [s]",
        "largest metric change",
        "criterion",
        "verdict",
    )
    rows = []
    for c in comparisons:
        if c.max_dq is None or not c.changes:
            rows.append(
                (c.controller, c.what, "-", "-", "-", _criterion(c), "not measured (diverged)")
            )
            continue
        worst = max(c.changes, key=lambda k: c.changes[k])
        verdict = "reported"
        if c.limits is not None:
            ok = c.max_dq < c.limits[0] and c.changes[worst] < c.limits[1]
            verdict = "converged" if ok else "NOT converged"
        rows.append(
            (
                c.controller,
                c.what,
                fmt(c.max_dq),
                fmt(c.exceeds_from, "never"),
                f"{_percent(c.changes[worst])} ({worst})",
                _criterion(c),
                verdict,
            )
        )
    return Table(
        "Convergence of the recorded trajectory",
        headers,
        tuple(rows),
        "max|dq|: largest joint-angle difference over the instants both runs share; "
        "metric change: the largest relative change of any metric of the summary.",
    )


def _criterion(c: Comparison) -> str:
    if c.limits is None:
        return "-"
    return f"max|dq| < {c.limits[0]:g} rad, change < {100 * c.limits[1]:g} %"


def claims_table(claims: Sequence[Claim], continuous: Sequence[Claim] | None = None) -> Table:
    """The claims table: claim, where in the paper, what was measured, verdict — for the
    sampled 20 kHz loop and, given ``continuous``, for the paper's continuous-time setting."""
    rows: tuple[tuple[str, ...], ...]
    if continuous is None:
        rows = tuple((c.claim, c.where, c.measured, c.verdict) for c in claims)
        head: tuple[str, ...] = ("claim", "paper", "measured", "verdict")
    else:
        rows = tuple(
            (c.claim, c.where, c.measured, c.verdict, k.measured, k.verdict)
            for c, k in zip(claims, continuous, strict=True)
        )
        head = (
            "claim", "paper", "measured (sampled, 20 kHz)", "verdict (sampled)",
            "measured (continuous time)", "verdict (continuous)",
        )  # fmt: skip
    return Table(
        "The paper's claims, as measured",
        head,
        rows,
        "Rules (initial phase, torque fall time, tolerances): see fttpnn_pin/paper/claims.py. "
        "Continuous time: the same laws as one ODE (timing.mode = continuous, DOPRI5).",
    )
