"""The comparison controllers of Section 4 and an ideal reference, on the same interface.

- :class:`PidController`: workspace PID, tau_x = kp e + ki int e dt + kd de.
- :class:`RobustController`: the paper's "robust control", K r + Es sgn(r) with
  r = de + Lambda e: FTTP-NN's law (37) with the networks and the funnel removed.
- :class:`ComputedTorqueController`: ideal computed torque with the plant's *true* H, C, g
  from Pinocchio. It is not a competitor, it shows what perfect model knowledge buys.

All use e = x_d - x and return tau = J^T tau_x (except computed torque, which is joint-space).
"""

from __future__ import annotations

import numpy as np

from ..model.arm import Arm
from .base import Reference
from .gains import CtcGains, PidGains, RobustGains

__all__ = ["ComputedTorqueController", "PidController", "RobustController"]


class _Baseline:
    def estimates(self) -> None:
        """Baselines have no model estimates."""
        return None

    def transformed_error(self) -> None:
        """Baselines are not driven by a transformed error."""
        return None

    def start(self, reference: Reference, q0: np.ndarray) -> None:
        """Bind the reference (baselines without internal state need nothing else)."""
        self._ref = reference


class PidController(_Baseline):
    """Workspace PID with a rectangle-rule integral, updated after each torque."""

    name = "pid"

    def __init__(self, gains: PidGains) -> None:
        self.gains = gains

    def start(self, reference: Reference, q0: np.ndarray) -> None:
        """Bind the reference and zero the integrator."""
        super().start(reference, q0)
        self._integral = np.zeros(reference.xd.shape[1])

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
        """Joint torque [N m] at t_k (see :class:`~fttpnn_pin.control.base.Controller`)."""
        ref, g = self._ref, self.gains
        e = ref.xd[k] - x
        de = ref.dxd[k] - dx
        tau_x = g.kp * e + g.ki * self._integral + g.kd * de
        self._integral += ref.control_period * e
        return J.T @ tau_x


class RobustController(_Baseline):
    """K r + Es sgn(r), r = de + Lambda e, on the raw error."""

    name = "robust"

    def __init__(self, gains: RobustGains) -> None:
        self.gains = gains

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
        """Joint torque [N m] at t_k (see :class:`~fttpnn_pin.control.base.Controller`)."""
        ref, g = self._ref, self.gains
        r = (ref.dxd[k] - dx) + g.Lambda * (ref.xd[k] - x)
        return J.T @ (g.K * r + g.Es * np.sign(r))


class ComputedTorqueController(_Baseline):
    """Ideal computed torque on the plant's true model (Pinocchio's H, C, g, the URDF's damping)."""

    name = "ctc"

    def __init__(self, gains: CtcGains, arm: Arm) -> None:
        self.gains = gains
        self.arm = arm
        self._data = arm.new_data()
        self._damping = np.array(arm.model.damping, dtype=float)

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
        """Joint torque [N m] at t_k (see :class:`~fttpnn_pin.control.base.Controller`)."""
        ref, g = self._ref, self.gains
        ddx_cmd = ref.ddxd[k] + g.kd * (ref.dxd[k] - dx) + g.kp * (ref.xd[k] - x)
        ddq = np.linalg.solve(J, ddx_cmd - Jdot @ dq)
        H, C, grav = self.arm.joint_dynamics(self._data, q, dq)
        # the plant's joint damping is part of the true model the reference may use
        return H @ ddq + C @ dq + grav + self._damping * dq
