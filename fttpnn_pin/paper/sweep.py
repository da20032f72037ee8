"""The sweep claims (Figures 10-11): the preset boundary eta, or the preset time T, adjusts
FTTP-NN's convergence speed and accuracy.

The rule (see :mod:`fttpnn_pin.paper.claims`): over the sweep members that ran through, at least
3, the settling time (speed) and the IAE over the whole run (accuracy) are strictly monotone
in the parameter and spread by at least :data:`SWEEP_SPREAD`; a member that diverged makes
the claim "partly" at best.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from ..sim.metric_defs import label
from ..study.measure import (
    Claim,
    Summary,
    combine_verdicts,
    ends_before_T,
    format_number,
    metric,
    named_status,
    usable,
)

__all__ = ["SWEEP_SPREAD", "sweep_claim"]

SWEEP_SPREAD = 0.05
"""Smallest relative spread (max/min - 1) of a metric that counts as adjusted [-]."""


def _trend(values: Sequence[float]) -> tuple[bool, float]:
    """(strictly monotone, relative spread max/min - 1); a non-finite value breaks both."""
    if len(values) < 2 or not all(math.isfinite(v) and v > 0 for v in values):
        return False, math.nan
    d = np.diff(values)
    return bool(np.all(d > 0) or np.all(d < 0)), max(values) / min(values) - 1.0


def sweep_claim(
    symbol: str, where: str, sweep: Sequence[tuple[float, str]], runs: Mapping[str, Summary | None]
) -> Claim:
    """The claim that the preset ``symbol`` adjusts speed and accuracy, judged on ``sweep``.

    Args:
        symbol: the parameter as the claim names it, e.g. ``boundary eta``.
        where: section or figure of the paper.
        sweep: (parameter value, run name) of each member.
        runs: run name -> summary (None: missing).

    Returns:
        the row; trends over the members that ran through, a diverged member caps it at
        partly, fewer than 3 members that ran through or runs shorter than T: not measured.
    """
    words = f"The preset {symbol} adjusts convergence speed and accuracy"
    members = sorted(sweep)
    failed = [
        f"{symbol} = {v:g}: {named_status(n, runs.get(n)).split(': ', 1)[1]}"
        for v, n in members
        if not usable(runs.get(n))
    ]
    stable = [(v, s) for v, n in members if usable(s := runs.get(n))]
    if len(stable) < 3:
        text = f"{len(stable)} of {len(members)} values of {symbol} ran through; need 3"
        return Claim(words, where, "; ".join([text, *failed]), "not measured")
    if any(ends_before_T(s) for _, s in stable):
        return Claim(words, where, "runs shorter than T", "not measured")
    parts, moved = [f"{symbol} = [{', '.join(f'{v:g}' for v, _ in stable)}]"], []
    # Speed: settling time; accuracy: IAE, whose window (the whole run) is the same for every
    # member. max ||e|| after T is listed too, but its window moves with T.
    for key, judged in (
        ("settling_time", True),
        ("iae", True),
        ("max_error_norm_after_T", False),
    ):
        vals = [metric(s, key) for _, s in stable]
        text = f"{label(key)} [{', '.join(format_number(v) for v in vals)}]"
        if judged:
            mono, spread = _trend(vals)
            moved.append(mono and spread >= SWEEP_SPREAD)
            text += f" ({'monotone' if mono else 'not monotone'}, spread {100 * spread:.3g} %)"
        parts.append(text)
    verdict = combine_verdicts(moved)
    if failed and verdict == "holds":
        verdict = "partly"
    return Claim(words, where, "; ".join(parts + failed), verdict)
