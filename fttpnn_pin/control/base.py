"""What every controller shares: the reference it tracks and the step it takes.

A controller sees only what a real one has: the time index (hence t, x_d and its
derivatives, and the funnel's beta), the measured joint state (q, dq) and the arm's
kinematics at it (x, dx, J, Jdot). The plant's H, C, g are not passed; only the ideal
computed-torque reference reads them, through its own Arm.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

__all__ = ["Controller", "Reference"]


@dataclass(frozen=True, eq=False)
class Reference:
    """The timeline a run follows, precomputed once: rows are control instants t_k = k Ts.

    Attributes:
        t: control instants [s], (N,).
        xd: desired position [m], (N, m).
        dxd: desired velocity [m/s], (N, m).
        ddxd: desired acceleration [m/s^2], (N, m).
        beta: funnel beta(t_k) (12) [m], (N,).
        beta_dot: d beta/dt at t_k [m/s], (N,).
        control_period: Ts [s].
    """

    t: np.ndarray
    xd: np.ndarray
    dxd: np.ndarray
    ddxd: np.ndarray
    beta: np.ndarray
    beta_dot: np.ndarray
    control_period: float


class Controller(Protocol):
    """A sampled-data workspace controller: one call per control period."""

    name: str

    def start(self, reference: Reference, q0: np.ndarray) -> None:
        """Reset internal state (weights, integrators) before a run."""

    def torque(
        self,
        k: int,
        q: np.ndarray,
        dq: np.ndarray,
        x: np.ndarray,
        dx: np.ndarray,
        J: np.ndarray,
        Jdot: np.ndarray,
    ) -> np.ndarray:
        """Joint torque [N m] to hold over [t_k, t_k + Ts), then advance internal state."""
        ...

    def estimates(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The latest (H_x^, C_x^, g_x^) estimates, or None for a controller without them."""
        ...

    def transformed_error(self) -> np.ndarray | None:
        """The latest transformed error eps driving the loop, or None."""
        ...
