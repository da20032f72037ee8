"""What a run's summary says of its outcome — ended, diverged or failed; funnel held — and
the interval of a rate of such outcomes over many runs (studies, their tables and figures)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

__all__ = ["WILSON_Z", "funnel_held", "row_status", "wilson_interval"]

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
