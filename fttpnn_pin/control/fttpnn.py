"""FTTP-NN: control law (37) with adaptive laws (42)-(44), driven by the funnel's eps (17).

Resolved conventions (docs/controller.md derives them):

    e = x_d - x                      (the sign (27)-(28) need; (16), (26) flip it)
    eps = Z(e / beta)                (17)-(19), the transformed error
    dx_r = dx_d + Lambda eps         (27) with eps in place of the raw error
    ddx_r = ddx_d + Lambda deps/dt,  deps/dt = (1 + eps^2)/a (de - z dbeta)/beta
    r = dx_r - dx = de + Lambda eps  (28)
    tau_x = H^ ddx_r + C^ dx_r + g^ + K r + Es sgn(r)   (37),  tau = J^T tau_x

No acceleration is measured: de = dx_d - J dq. A bounded r keeps e inside the funnel, since
de = r - Lambda eps and eps -> +-infinity at the funnel's edges while they move at a
bounded rate. Weights are stepped once per period (explicit Euler), after the torque.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .base import Reference
from .funnel import Funnel, FunnelParams
from .gains import FttpnnGains
from .rbf import adapt, basis, estimates, new_weights, node_centres

__all__ = ["EPS_LIMIT", "PARAM_SLOTS", "FttpnnController"]

EPS_LIMIT = 1.0e6
"""|eps| is saturated here when a sample finds e on or past the funnel's edge, where (19) is
undefined; a continuous loop never gets there, a sampled one can, and the run logs it."""

# Slots of the packed parameter vector the compiled step takes (one float64 array, so that a
# call passes one argument for all of them); numba reads these globals as constants.
P_K = 0  # K of K r [N s/m]
P_ES = 1  # Es of Es sgn(r) [N]
P_LAMBDA = 2  # Lambda of (27)-(28) [1/s]
P_A = 3  # adaptation gain A of (42)
P_B = 4  # adaptation gain B of (43)
P_C = 5  # adaptation gain C of (44)
P_WIDTH = 6  # basis width b of (8)
P_DT = 7  # control period Ts [s]
P_FUNNEL_A = 8  # a of psi(eps) = a atan(eps) + c (18)
P_FUNNEL_C = 9  # c of the same
P_TRANSFORM = 10  # 1.0: eps = Z(e / beta) drives the loop; 0.0: the raw e
P_EPS_LIMIT = 11  # EPS_LIMIT
P_LEAKAGE = 12  # sigma of the optional sigma-modification [1/s]
PARAM_SLOTS = 13
"""Length of the packed parameter vector (the ``P_*`` constants index it)."""


@njit(cache=True)
def _step(
    q: np.ndarray,
    dq: np.ndarray,
    dx: np.ndarray,
    J: np.ndarray,
    x: np.ndarray,
    xd: np.ndarray,
    dxd: np.ndarray,
    ddxd: np.ndarray,
    beta: float,
    beta_dot: float,
    theta: np.ndarray,
    n_w: np.ndarray,
    m_w: np.ndarray,
    centres: np.ndarray,
    par: np.ndarray,
    eps_out: np.ndarray,
    hx_out: np.ndarray,
    cx_out: np.ndarray,
    gx_out: np.ndarray,
) -> np.ndarray:  # pragma: no cover
    gain_k, es, lam = par[P_K], par[P_ES], par[P_LAMBDA]
    ga, gb, gc, width, dt = par[P_A], par[P_B], par[P_C], par[P_WIDTH], par[P_DT]
    a, c, transform, eps_lim = par[P_FUNNEL_A], par[P_FUNNEL_C], par[P_TRANSFORM], par[P_EPS_LIMIT]
    m = x.shape[0]
    n = q.shape[0]
    dxr = np.empty(m)
    ddxr = np.empty(m)
    r = np.empty(m)
    zmax = 0.5 * np.pi - math.atan(1.0 / eps_lim)  # |(z - c)/a| where |eps| = eps_lim
    for i in range(m):
        e = xd[i] - x[i]
        de = dxd[i] - dx[i]
        if transform > 0.5:
            z = e / beta
            arg = (z - c) / a
            arg = min(max(arg, -zmax), zmax)
            eps = math.tan(arg)
            deps = (1.0 + eps * eps) / a * (de - z * beta_dot) / beta
        else:
            eps = e
            deps = de
        eps_out[i] = eps
        dxr[i] = dxd[i] + lam * eps
        ddxr[i] = ddxd[i] + lam * deps
        r[i] = de + lam * eps
    big = np.empty(2 * n)
    big[:n] = q
    big[n:] = dq
    s_phi = basis(q, centres, width)
    s_big = basis(big, centres, width)
    hx, cx, gx = estimates(theta, n_w, m_w, s_phi, s_big)
    hx_out[:, :] = hx
    cx_out[:, :] = cx
    gx_out[:] = gx
    tau_x = np.empty(m)
    for k in range(m):
        acc = gx[k] + gain_k * r[k] + es * np.sign(r[k])
        for j in range(m):
            acc += hx[k, j] * ddxr[j] + cx[k, j] * dxr[j]
        tau_x[k] = acc
    adapt(theta, n_w, m_w, s_phi, s_big, r, dxr, ddxr, ga, gb, gc, dt, par[P_LEAKAGE])
    tau = np.zeros(n)
    for jnt in range(n):
        acc = 0.0
        for k in range(m):
            acc += J[k, jnt] * tau_x[k]
        tau[jnt] = acc
    return tau


class FttpnnController:
    """The paper's controller, for n joints and m = n workspace coordinates.

    Args:
        gains: law, adaptation and network parameters (defaults: the paper's).
        funnel: performance funnel (12)-(13) whose transformed error drives the loop (the
            run's own :class:`Funnel`, or its parameters).
    """

    name = "fttpnn"

    def __init__(self, gains: FttpnnGains, funnel: Funnel | FunnelParams) -> None:
        self.gains = gains
        self.funnel = funnel if isinstance(funnel, Funnel) else Funnel(funnel)
        self.centres = node_centres(gains.nodes, gains.centre_min, gains.centre_max)
        self._ref: Reference | None = None

    def start(self, reference: Reference, q0: np.ndarray) -> None:
        """Zero the weights (Section 4) and bind the reference."""
        g, f = self.gains, self.funnel
        m = reference.xd.shape[1]
        self._ref = reference
        self.theta, self.n_w, self.m_w = new_weights(m, g.nodes)
        par = np.empty(PARAM_SLOTS)
        par[P_K], par[P_ES], par[P_LAMBDA] = g.K, g.Es, g.Lambda
        par[P_A], par[P_B], par[P_C], par[P_WIDTH] = g.A, g.B, g.C, g.width
        par[P_DT] = reference.control_period
        par[P_FUNNEL_A], par[P_FUNNEL_C] = f.a, f.c
        par[P_TRANSFORM] = 1.0 if g.transform else 0.0
        par[P_EPS_LIMIT], par[P_LEAKAGE] = EPS_LIMIT, g.leakage
        self._par = par
        self._eps = np.zeros(m)
        self._hx, self._cx, self._gx = np.zeros((m, m)), np.zeros((m, m)), np.zeros(m)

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
        """Law (37) at t_k, then one step of (42)-(44)."""
        ref = self._ref
        assert ref is not None, "call start() first"
        return _step(
            q,
            dq,
            dx,
            J,
            x,
            ref.xd[k],
            ref.dxd[k],
            ref.ddxd[k],
            ref.beta[k],
            ref.beta_dot[k],
            self.theta,
            self.n_w,
            self.m_w,
            self.centres,
            self._par,
            self._eps,
            self._hx,
            self._cx,
            self._gx,
        )

    def estimates(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """H_x^, C_x^, g_x^ used by the latest torque."""
        return self._hx.copy(), self._cx.copy(), self._gx.copy()

    def transformed_error(self) -> np.ndarray:
        """eps at the latest step (the raw e when gains.transform is False).

        The controller's own buffer, overwritten by the next step: copy it to keep it.
        """
        return self._eps
