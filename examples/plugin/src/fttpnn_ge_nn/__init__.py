"""Ge, Hang & Woon's task-space adaptive neural-network controller, as an fttpnn-pin plugin.

S. S. Ge, C. C. Hang, L. C. Woon, "Adaptive neural network control of robot manipulators in
task space", IEEE Trans. Industrial Electronics 44(6), 746-752, 1997: Gaussian RBF networks
in GL-matrix form estimate the task-space inertia H_x, Coriolis C_x and gravity g_x, and a
sliding variable on the raw task error drives the law and the weights' adaptation. It is the
ancestor of FTTP-NN's laws (30)-(44) (/work/shared/paper/fttpnn-paper.md): the same networks
(fttpnn_pin.control.rbf, the package's public functions) without the funnel, so that
``fttpnn-pin compare`` shows what the fixed-time funnel adds.

What this file implements (and nothing more):

    e = x_d - x,  de = dx_d - dx          (the measurement record's e, de)
    s = de + Lambda e                     the sliding variable (r in FTTP-NN's (28))
    dx_r = dx_d + Lambda e,  ddx_r = ddx_d + Lambda de
    tau = J^T (H^ ddx_r + C^ dx_r + g^ + K s + k_s sgn(s))
    dTheta_kj/dt = A xi(q) ddx_r,j s_k - sigma Theta_kj       (the H_x network)
    dN_kj/dt     = B zeta(q, dq) dx_r,j s_k - sigma N_kj      (the C_x network)
    dM_k/dt      = C xi(q) s_k - sigma M_k                    (the g_x network)

stepped once per control period (explicit Euler, after the torque), the weights starting at
zero. The sigma-modification (leakage) keeps the weights bounded without persistent
excitation. This is FTTP-NN's law (37) and laws (42)-(44) with eps replaced by the raw error
e: the networks' inputs (q, and [q; dq]), node centres and width are FTTP-NN's, not
necessarily the 1997 paper's choice of inputs, and the gains are FTTP-NN's paper defaults
(``[controllers.ge_nn]`` sets any of them). Check the original before quoting it as theirs.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fttpnn_pin.control.rbf import adapt, basis, estimates, new_weights, node_centres

__all__ = ["GeHangWoon"]
__version__ = "0.1.0"

_DEFAULTS = {
    "K": 30.0,
    "ks": 0.5,
    "Lambda": 15.0,
    "A": 2.0,
    "B": 0.10,
    "C": 5.0,
    "sigma": 0.01,
    "nodes": 7,
    "centre_min": -1.5,
    "centre_max": 1.5,
    "width": 10.0,
}
"""The parameters [controllers.ge_nn] takes: FTTP-NN's paper gains (K [N s/m], ks [N],
Lambda [1/s], A, B, C, the networks' nodes, centres [rad, rad/s] and width b of (8)) and the
leakage sigma [1/s]."""


class GeHangWoon:
    """Task-space adaptive NN control (Ge, Hang & Woon 1997), the plugin protocol's form.

    Args:
        params: the scenario's ``[controllers.ge_nn]`` table (keys of ``_DEFAULTS``).

    Raises:
        ValueError: an unknown key, or a value that is not a number (a gain: or negative).
    """

    name = "ge_nn"
    label = "adaptive NN, no funnel (Ge, Hang & Woon 1997)"

    def __init__(self, params: dict[str, Any]) -> None:
        unknown = sorted(set(params) - set(_DEFAULTS))
        if unknown:
            raise ValueError(f"unknown key '{unknown[0]}'; known: {', '.join(_DEFAULTS)}")
        p = {**_DEFAULTS, **params}
        for key, value in p.items():
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"{key} = {value!r}: expected a number")
            if value < 0 and not key.startswith("centre"):
                raise ValueError(f"{key} = {value!r}: expected a number >= 0")
        self.K, self.ks, self.Lambda = float(p["K"]), float(p["ks"]), float(p["Lambda"])
        self.A, self.B, self.C, self.sigma = (float(p[k]) for k in ("A", "B", "C", "sigma"))
        self.width, self.nodes = float(p["width"]), int(p["nodes"])
        self.centres = node_centres(self.nodes, float(p["centre_min"]), float(p["centre_max"]))

    def start(self, setup: Any) -> None:
        """Zero the weights; keep the control period (the Euler step of the laws)."""
        self.dt = setup.control_period
        self.theta, self.n_w, self.m_w = new_weights(setup.m, self.nodes)
        self._s = np.zeros(setup.m)
        self._g = np.zeros(setup.m)

    def torque(self, m: Any) -> np.ndarray:
        """The law at t_k, then one Euler step of the three adaptive laws [N m]."""
        e, de = m.e, m.de
        s = de + self.Lambda * e
        dxr = m.dxd + self.Lambda * e
        ddxr = m.ddxd + self.Lambda * de
        s_phi = basis(m.q, self.centres, self.width)
        s_big = basis(np.concatenate([m.q, m.dq]), self.centres, self.width)
        hx, cx, gx = estimates(self.theta, self.n_w, self.m_w, s_phi, s_big)
        tau_x = hx @ ddxr + cx @ dxr + gx + self.K * s + self.ks * np.sign(s)
        adapt(self.theta, self.n_w, self.m_w, s_phi, s_big, s, dxr, ddxr,
              self.A, self.B, self.C, self.dt, self.sigma)  # fmt: skip
        self._s, self._g = s, gx
        return np.asarray(m.J.T @ tau_x)

    def signals(self) -> dict[str, Any]:
        """Logged into run.npz each period: the sliding variable s and the estimate g_x^."""
        return {"s": self._s, "gx_hat": self._g}
