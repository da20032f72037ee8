"""What every controller shares: the reference it tracks, what it measures, the step it takes.

A controller sees only what a real one has, in one record (:class:`Measurement`): the time,
the measured joint state (q, dq), the arm's kinematics at it (x, dx, J, Jdot), the reference
(x_d and its derivatives) and the funnel's bounds, and the task error e, de they make. The
plant's H, C, g are not in it; only the ideal computed-torque reference reads them, through
its own Arm.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

__all__ = ["Controller", "Measurement", "RefPoint", "Reference"]


@dataclass(frozen=True, eq=False)
class Reference:
    """The timeline a run follows, precomputed once: rows are control instants t_k = k Ts.

    Attributes:
        t: control instants [s], (N,).
        xd: desired task coordinates [m, rad], (N, m).
        dxd: their rates [m/s, rad/s], (N, m).
        ddxd: their second derivatives [m/s^2, rad/s^2], (N, m).
        beta: funnel beta(t_k) (12) of the position coordinates [m], (N,).
        beta_dot: d beta/dt at t_k [m/s], (N,).
        control_period: Ts [s].
        beta_rot: the rotational funnel's beta(t_k) [rad] (a pose task's orientation
            coordinates; ``funnel.beta_0_rot``, ``funnel.beta_inf_rot``), or None.
        beta_rot_dot: its rate [rad/s], or None.
    """

    t: np.ndarray
    xd: np.ndarray
    dxd: np.ndarray
    ddxd: np.ndarray
    beta: np.ndarray
    beta_dot: np.ndarray
    control_period: float
    beta_rot: np.ndarray | None = None
    beta_rot_dot: np.ndarray | None = None

    def axes(self) -> tuple[np.ndarray, np.ndarray]:
        """beta and d beta/dt per task coordinate, (N, m) each: the position funnel's on
        the position coordinates, the rotational funnel's on a pose's orientation ones."""
        m = self.xd.shape[1]
        rot = 0 if self.beta_rot is None or self.beta_rot_dot is None else 3

        def spread(position: np.ndarray, rotation: np.ndarray | None) -> np.ndarray:
            columns = np.repeat(position[:, None], m - rot, axis=1)  # C-ordered (N, m - rot)
            if not (rot and rotation is not None):
                return columns  # column_stack of one block would copy it row by row
            return np.column_stack([columns, np.repeat(rotation[:, None], rot, axis=1)])

        return spread(self.beta, self.beta_rot), spread(self.beta_dot, self.beta_rot_dot)


@dataclass(frozen=True, eq=False)
class RefPoint:
    """The reference at one instant: x_d and its derivatives, the funnel's bounds.

    Attributes:
        xd: desired task coordinates [m, rad], (m,).
        dxd: their rates [m/s, rad/s], (m,).
        ddxd: their second derivatives, (m,).
        beta: funnel beta(t) (12) per coordinate [m, rad], (m,).
        beta_dot: d beta/dt per coordinate, (m,).
    """

    xd: np.ndarray
    dxd: np.ndarray
    ddxd: np.ndarray
    beta: np.ndarray
    beta_dot: np.ndarray


@dataclass(frozen=True, eq=False)
class Measurement:
    """Everything a controller knows at one instant: one record, the same for every law.

    Attributes:
        t: time [s].
        q: measured joint angles [rad], (n,): Pinocchio's configuration, (nq,), whose
            continuous joints are (cos, sin) (:mod:`fttpnn_pin.model.configuration`).
        dq: measured joint velocities [rad/s], (n,).
        x: task coordinates at q [m, rad], (m,) (a pose's orientation as log3(R)).
        dx: their rates J dq [m/s, rad/s], (m,).
        J: task Jacobian [m/rad, -], (m, n).
        Jdot: its time variation, (m, n); also :attr:`dJ`.
        xd, dxd, ddxd: the reference, (m,) each.
        beta, beta_dot: the funnel's beta (12) and its rate per coordinate, (m,) each.
        e: the task error (x_d - x; a pose's orientation rows log3(R_d R^T)), (m,).
        de: its rate dx_d - dx (a pose's orientation rows omega_d - omega), (m,).
    """

    t: float
    q: np.ndarray
    dq: np.ndarray
    x: np.ndarray
    dx: np.ndarray
    J: np.ndarray
    Jdot: np.ndarray
    xd: np.ndarray
    dxd: np.ndarray
    ddxd: np.ndarray
    beta: np.ndarray
    beta_dot: np.ndarray
    e: np.ndarray
    de: np.ndarray

    @property
    def dJ(self) -> np.ndarray:
        """:attr:`Jdot` under the name a plugin controller reads (docs/your-controller.md)."""
        return self.Jdot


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

    def torque(self, s: Measurement) -> np.ndarray:
        """Joint torque [N m] to hold over [t_k, t_k + Ts), then advance internal state."""
        ...

    def state_size(self) -> int:
        """Length of the controller's own state vector (0 for a stateless law)."""
        ...

    def continuous(self, s: Measurement, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint torque [N m] at a state, and the time derivative of the controller's state."""
        ...

    def estimates(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The latest (H_x^, C_x^, g_x^) estimates, or None for a controller without them."""
        ...

    def transformed_error(self) -> np.ndarray | None:
        """The latest transformed error eps driving the loop, or None."""
        ...
