"""Workspace (task-space) dynamics, eqs. (50)-(53), from Pinocchio or the paper's model.

Hx ddx + Cx dx + gx = tau_x  (50), with

    Hx = J^-T H J^-1                        (51)
    gx = J^-T g                             (52)
    Cx = J^-T (C - H J^-1 Jdot) J^-1        (53)

and the joint torque tau = J^T tau_x. J must be square (n workspace coordinates for n
joints) and not singular; near a singularity Hx, Cx, gx grow like 1/sigma_min(J)^k and the
results lose about log10(cond(J)^3) digits, which callers must keep in mind.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from . import analytic
from .analytic import PaperParams
from .arm import Arm

__all__ = [
    "analytic_workspace_dynamics",
    "joint_torque",
    "pinocchio_workspace_dynamics",
    "workspace_dynamics",
    "workspace_force",
]


def workspace_dynamics(
    H: np.ndarray, C: np.ndarray, g: np.ndarray, J: np.ndarray, Jdot: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Map joint-space dynamics to the workspace, eqs. (51)-(53).

    Two linear solves with J^T (one factorisation each, no explicit inverse): the first
    gives J^-T H^T, J^-T C^T, J^-T Jdot^T = (Jdot J^-1)^T and gx together; the second turns
    H J^-1 and C J^-1 into Hx and J^-T C J^-1. Then Cx = J^-T C J^-1 - Hx Jdot J^-1,
    which is (53) expanded. Hx is not symmetrised, so its asymmetry measures the rounding.

    Args:
        H: joint inertia [kg m^2], (n, n), symmetric.
        C: Coriolis matrix [kg m^2/s], (n, n).
        g: gravity torques [N m], (n,).
        J: workspace Jacobian [m/rad], (n, n), non-singular.
        Jdot: its time derivative [m/(rad s)], (n, n).

    A redundant arm's J (m, n) with m < n gets the operational-space form (Khatib): with
    Lambda = (J H^-1 J^T)^-1 and the dynamically consistent inverse Jbar = H^-1 J^T Lambda,
    Hx = Lambda, Cx = Lambda (J H^-1 C - Jdot) Jbar, gx = Jbar^T g, which are (51)-(53) when
    J is square. Cx dx is then the Coriolis force of a motion without null-space velocity:
    logged for plots against the estimates, not used by any controller.

    Returns:
        Hx [kg] (m, m), Cx [kg/s] (m, m), gx [N] (m,).

    Raises:
        numpy.linalg.LinAlgError: J is exactly singular (of rank < m).
    """
    m, n = J.shape
    if m != n:
        hinv_jt = np.linalg.solve(H, J.T)  # H^-1 J^T, (n, m)
        lam = np.linalg.inv(J @ hinv_jt)
        lam = 0.5 * (lam + lam.T)
        jbar = hinv_jt @ lam
        hinv_c = np.linalg.solve(H, C)
        return lam, lam @ (J @ hinv_c - Jdot) @ jbar, jbar.T @ g
    Jt = J.T
    first = np.linalg.solve(Jt, np.column_stack((H.T, C.T, Jdot.T, g)))
    jinvt_ht, jinvt_ct, jdot_jinv_t = first[:, :n], first[:, n : 2 * n], first[:, 2 * n : 3 * n]
    gx = first[:, 3 * n]
    second = np.linalg.solve(Jt, np.column_stack((jinvt_ht.T, jinvt_ct.T)))
    Hx, jinvt_c_jinv = second[:, :n], second[:, n:]
    Cx = jinvt_c_jinv - Hx @ jdot_jinv_t.T
    return Hx, Cx, gx


def joint_torque(J: np.ndarray, tau_x: np.ndarray) -> np.ndarray:
    """Joint torques [N m] producing the workspace force tau_x [N]: tau = J^T tau_x."""
    return J.T @ tau_x


def workspace_force(J: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Workspace force [N] equivalent to joint torques tau [N m]: tau_x = J^-T tau."""
    return np.linalg.solve(J.T, tau)


def pinocchio_workspace_dynamics(
    arm: Arm, data: pin.Data, q: np.ndarray, dq: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The plant's true Hx, Cx, gx at (q, dq), from Pinocchio (for logs and plots).

    Args:
        arm: an arm with as many workspace coordinates as joints.
        data: Pinocchio data to compute in (overwritten).
        q: joint angles [rad], (n,).
        dq: joint velocities [rad/s], (n,).

    Returns:
        Hx [kg], Cx [kg/s], gx [N], as :func:`workspace_dynamics`.
    """
    H, C, g = arm.joint_dynamics(data, q, dq)
    _x, _dx, J, Jdot = arm.kinematics(data, q, dq)
    return workspace_dynamics(H, C, g, J, Jdot)


def analytic_workspace_dynamics(
    phi: np.ndarray, dphi: np.ndarray, params: PaperParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The paper's Hx, Cx, gx at (phi, dphi): eqs. (54)-(58) put through (51)-(53).

    Args:
        phi: joint angles [rad], (2,).
        dphi: joint velocities [rad/s], (2,).
        params: the paper's lumped parameters.

    Returns:
        Hx [kg], Cx [kg/s], gx [N], as :func:`workspace_dynamics`.
    """
    return workspace_dynamics(
        analytic.mass_matrix(phi, params),
        analytic.coriolis_matrix(phi, dphi, params),
        analytic.gravity_vector(phi, params),
        analytic.jacobian(phi, params),
        analytic.jacobian_dot(phi, dphi, params),
    )
