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

__all__ = ["Controller", "RefPoint", "Reference"]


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


@dataclass(frozen=True, eq=False)
class RefPoint:
    """The reference at one instant: x_d and its derivatives, the funnel's beta and its rate.

    Attributes:
        xd: desired position [m], (m,).
        dxd: desired velocity [m/s], (m,).
        ddxd: desired acceleration [m/s^2], (m,).
        beta: funnel beta(t) (12) [m].
        beta_dot: d beta/dt [m/s].
    """

    xd: np.ndarray
    dxd: np.ndarray
    ddxd: np.ndarray
    beta: float
    beta_dot: float

    @classmethod
    def at(cls, reference: Reference, k: int) -> RefPoint:
        """Row k of a precomputed :class:`Reference`."""
        return cls(
            reference.xd[k], reference.dxd[k], reference.ddxd[k],
            float(reference.beta[k]), float(reference.beta_dot[k]),
        )  # fmt: skip


class Controller(Protocol):
    """A workspace controller: one sampled call per control period, or a continuous law.

    The sampled form (:meth:`torque`) is what a digital controller computes at t_k; the
    continuous form (:meth:`continuous`) gives the torque and the time derivative of the
    controller's own state (network weights, an integrator) at any state, for the
    continuous-time loop (``timing.mode = "continuous"``).
    """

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

    def state_size(self) -> int:
        """Length of the controller's own state vector (0 for a stateless law)."""
        ...

    def continuous(
        self,
        point: RefPoint,
        q: np.ndarray,
        dq: np.ndarray,
        x: np.ndarray,
        dx: np.ndarray,
        J: np.ndarray,
        Jdot: np.ndarray,
        state: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Joint torque [N m] at a state, and the time derivative of the controller's state."""
        ...

    def estimates(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The latest (H_x^, C_x^, g_x^) estimates, or None for a controller without them."""
        ...

    def transformed_error(self) -> np.ndarray | None:
        """The latest transformed error eps driving the loop, or None."""
        ...
