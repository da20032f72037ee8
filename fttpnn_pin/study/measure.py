"""What the claims are made of: the :class:`Claim` row and its verdict words, the numbers a
run is reduced to beyond :func:`fttpnn_pin.sim.metrics.summarize` (:func:`reduce_run`, saved as
the summary's ``extra``), and reading a summary back.

A summary is ``summary.json`` of one run. It may be missing (None) or carry ``diverged`` =
{time, step, reason} instead of metrics; :func:`usable` and :func:`status` say which, for the
claims (:mod:`fttpnn_pin.paper.claims`), the report's tables and the progress lines alike.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, TypeGuard

import numpy as np

from ..sim.metrics import across, rms_per_joint
from ..sim.results import Run

__all__ = [
    "TORQUE_FACTOR",
    "VERDICTS",
    "Claim",
    "Summary",
    "combine_verdicts",
    "ends_before_T",
    "format_number",
    "metric",
    "named_status",
    "precheck",
    "reduce_run",
    "status",
    "usable",
]

TORQUE_FACTOR = 10.0
"""A torque within an order of magnitude of its steady RMS counts as steady [-]."""

VERDICTS = ("holds", "partly", "does not hold", "not measured")

Summary = Mapping[str, Any]


@dataclass(frozen=True)
class Claim:
    """One row of the claims table.

    Attributes:
        claim: the paper's words (paraphrased where long).
        where: section or figure of the paper.
        measured: what was measured, with numbers.
        verdict: one of :data:`VERDICTS`.
    """

    claim: str
    where: str
    measured: str
    verdict: str


def _estimate_growth(run: Run) -> float | None:
    """max_t |H_hat(t)|_F / max_t |H(t)|_F: how far the inertia network's output (its weights)
    grows; None for a controller without estimates."""
    if "Hx_hat" not in run.arrays:
        return None
    hat = np.linalg.norm(run.arrays["Hx_hat"], axis=(1, 2))
    true = np.linalg.norm(run.arrays["Hx_true"], axis=(1, 2))
    return float(np.nanmax(hat) / np.nanmax(true))


def _tail(mask: np.ndarray) -> slice | np.ndarray:
    """``mask`` as the slice of its rows when they are the tail of the run (the same rows, a
    view instead of a copy), else ``mask`` itself."""
    start = int(np.argmax(mask)) if mask.size else 0
    if mask.size and mask[start] and mask[start:].all():
        return slice(start, None)
    return mask


def reduce_run(run: Run) -> dict[str, Any]:
    """Numbers from a run's arrays that the claims need beyond :func:`metrics.summarize`.

    Returns:
        ``torque_fall_time`` [s], ``torque_crest_after_T`` [-], ``torque_peak_time`` [s],
        ``velocity_rms_error_after_T`` and ``velocity_max_error_after_T`` [m/s],
        ``bound_at_first_violation`` [m], ``fraction_outside_after_T`` [-]; None where the
        run does not reach T; ``estimate_growth`` [-] (:func:`_estimate_growth`).
    """
    t, tau = run.t, np.abs(run.tau)
    T = float(run.meta["scenario"]["funnel"]["T"])
    after = t >= T
    # the rows after T as a slice when they are the run's tail (t runs forwards: Run checks
    # it): a boolean row mask copies an (N, n) log row by row (0.3 ms a 1 s run)
    rows = _tail(after)
    # across: numpy's any and max along the rows of an (N, m) log pay per row (0.4 ms each)
    outside = across(np.logical_or, (run.e <= run.bound_lo) | (run.e >= run.bound_hi))
    first = int(np.argmax(outside)) if outside.any() else None
    out: dict[str, Any] = dict.fromkeys(
        (
            "torque_fall_time",
            "torque_crest_after_T",
            "velocity_rms_error_after_T",
            "velocity_max_error_after_T",
            "fraction_outside_after_T",
        )
    )
    out["torque_peak_time"] = float(t[np.argmax(across(np.maximum, tau))])
    out["estimate_growth"] = _estimate_growth(run)
    out["bound_at_first_violation"] = None if first is None else float(run.bound_hi[first].max())
    if not after.any():
        return out
    # sqrt(mean(tau**2, axis=0)) over the rows after T, to the bit (rms_per_joint)
    steady = rms_per_joint(np.ascontiguousarray(run.tau[rows]))
    threshold = TORQUE_FACTOR * steady
    # a column at a time over the whole run, then the rows before T: the rows of
    # tau[~after] above the threshold, without copying them out (an (N, n) row mask pays per
    # row, an (N,) one does not); an (N, n) log against an (n,) row pays per row too
    above = np.zeros(tau.shape[0], dtype=bool)
    for j, limit in enumerate(threshold):
        above |= tau[:, j] > limit
    high = np.flatnonzero(above[~after])
    # Last sample above the threshold before T; the next one starts the steady stretch.
    out["torque_fall_time"] = float(t[0]) if high.size == 0 else float(t[high[-1] + 1])
    out["torque_crest_after_T"] = float(np.max(tau[rows].max(axis=0) / steady))
    dv = run.dxd[rows] - run.dx[rows]
    out["velocity_rms_error_after_T"] = float(np.sqrt(np.mean(np.sum(dv**2, axis=1))))
    out["velocity_max_error_after_T"] = float(np.abs(dv).max())
    out["fraction_outside_after_T"] = float(outside[rows].mean())
    return out


def usable(s: Summary | None) -> TypeGuard[Summary]:
    """Whether the summary exists and its run went through (did not diverge)."""
    return s is not None and not s.get("diverged")


def status(summary: Summary | None) -> str:
    """``ok``, ``missing`` or ``diverged at t = ... s (reason)``."""
    if summary is None:
        return "missing"
    div = summary.get("diverged")
    if not div:
        return "ok"
    return f"diverged at t = {div['time']:.4g} s ({div['reason']})"


def named_status(name: str, s: Summary | None) -> str:
    """``name: missing`` or ``name: diverged at t = ... s``, for an unusable summary."""
    if s is None:
        return f"{name}: missing"
    return f"{name}: diverged at t = {s['diverged']['time']:.4g} s"


def format_number(value: float | None, spec: str = ".3g") -> str:
    return "never" if value is None or math.isinf(value) else f"{value:{spec}}"


def ends_before_T(s: Summary) -> bool:
    """Whether the run ended before its preset time T (nothing after T to measure)."""
    return not s["duration"] > s["preset_time"]


def metric(s: Summary | None, key: str, section: str | None = None) -> float:
    """A metric (in ``s[section]`` if given), with never / diverged / missing as +inf."""
    if not usable(s):
        return math.inf
    source = (s.get(section) or {}) if section else s
    value = source.get(key)
    return math.inf if value is None else float(value)


def combine_verdicts(flags: Sequence[bool]) -> str:
    """``holds`` if every check passed, ``partly`` if some did, ``not measured`` if none ran."""
    if not flags:
        return "not measured"
    return "holds" if all(flags) else "partly" if any(flags) else "does not hold"


def precheck(words: str, where: str, s: Summary | None, name: str = "fttpnn") -> Claim | Summary:
    """The head run's summary when a claim can be measured on it; else the row to return at
    once (the run is missing, diverged or too short)."""
    if not usable(s):
        return Claim(words, where, named_status(name, s), "does not hold")
    if ends_before_T(s):
        return Claim(words, where, "run shorter than T", "not measured")
    return s
