"""The comparison machinery of ``fttpnn-pin validate``: tolerances, running worst cases, rows.

A check compares a value with a reference at many states and passes when, at every state,
error <= rtol * scale + atol, with scale the reference's largest |entry|. :class:`Worst`
keeps the worst error of one such check; :class:`CheckRow` is what the report shows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "ATOL",
    "FD_ATOL",
    "FD_RTOL",
    "RTOL",
    "CheckRow",
    "Worst",
    "amax",
    "finite_or_none",
]

# Closed forms against Pinocchio: both evaluate the same smooth functions in double
# precision (they agree to ~1e-15 relative), so RTOL = 1e-9 leaves six orders of room for
# rounding yet catches any real parameter change (a URDF's digits are ~1e-4). ATOL covers
# entries that vanish (C at dq = 0, g with no in-plane gravity).
RTOL = 1e-9
ATOL = 1e-12
# Finite-difference checks use fourth-order central stencils (fttpnn_pin.validate.properties):
# Property 2's dHx along q + t dq, whose truncation error grows like cond(J)^5 h^4 and
# rounding like 1e-16 / h (at h = 1e-5 s both stay near 1e-9 relative over cond(J) <= 100),
# and, for an arm with no closed form, J = dx/dq and Jdot. Measured at 3000 seeded states
# (seed 0): Property 2 worst 1.5e-9 on the paper's arm, 4.8e-9 on UR5's first three
# joints; J 5.3e-13, Jdot 6.6e-11. Whole arms (3000 states, seed 0, n > m in the
# operational-space form): Property 2 worst 5.9e-10 Panda position, 3.9e-9 Panda pose,
# 1.0e-9 UR5 position, 6.3e-10 UR5 pose (n = m = 6); J 7.9e-13 (a pose's angular rows by
# log3: 3.5e-13), Jdot 1.2e-11. FD_RTOL = 1e-6 keeps a factor 200 or more, while a Cx
# off by a fraction of a percent, or a Jacobian of the wrong frame or rows, fails.
FD_RTOL = 1e-6
FD_ATOL = 1e-9


@dataclass(frozen=True)
class CheckRow:
    """One checked quantity: worst errors over the states it was checked at.

    Attributes:
        quantity: what was compared, with its equation number.
        max_abs: largest absolute error (units of the quantity); NaN when not applicable.
        max_rel: largest error relative to the reference's largest entry.
        rtol: relative tolerance.
        atol: absolute floor of the tolerance.
        passed: every state within rtol * scale + atol.
        note: extra facts (e.g. the smallest eigenvalue).
        about: ``model`` (a check of Pinocchio's own model) or ``closed forms`` (of the
            paper's), the verdict the row counts for.
    """

    quantity: str
    max_abs: float
    max_rel: float
    rtol: float
    atol: float
    passed: bool
    note: str = ""
    about: str = "model"


class Worst:
    """Running worst case of one comparison; passes only if every state did.

    Args:
        quantity: what is compared (the report's row name).
        rtol: relative tolerance.
        atol: absolute floor of the tolerance (units of the quantity).
    """

    def __init__(self, quantity: str, rtol: float = RTOL, atol: float = ATOL) -> None:
        self.quantity, self.rtol, self.atol = quantity, rtol, atol
        self.max_abs = self.max_rel = 0.0
        self.passed = True
        self.count = 0

    def add(self, err: float, scale: float) -> None:
        """Record one state's error ``err`` against the reference size ``scale``."""
        self.count += 1
        self.max_abs = max(self.max_abs, err)
        self.max_rel = max(
            self.max_rel, err / scale if scale > 0 else (0.0 if err == 0 else math.inf)
        )
        self.passed = self.passed and err <= self.rtol * scale + self.atol

    def compare(self, value: np.ndarray, reference: np.ndarray) -> None:
        """Record max |value - reference| against max |reference|."""
        self.add(amax(value - reference), amax(reference))

    def row(self, note: str = "") -> CheckRow:
        """The report row; a check that saw no state does not pass."""
        return CheckRow(
            self.quantity,
            self.max_abs,
            self.max_rel,
            self.rtol,
            self.atol,
            self.passed and self.count > 0,
            note,
        )


def amax(a: np.ndarray) -> float:
    """Largest absolute entry of ``a``."""
    return float(np.max(np.abs(a)))


def finite_or_none(v: object) -> object:
    """``v``, or None for a non-finite float (JSON has no NaN or infinity)."""
    return None if isinstance(v, float) and not math.isfinite(v) else v
