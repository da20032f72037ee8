"""Gaussian RBF networks in GL-matrix form, eqs. (7)-(11), (30)-(36), and their laws (42)-(44).

One network per element of H_x (m x m), C_x (m x m) and g_x (m): element (k, j) of H_x is
theta_kj^T xi(phi), of C_x is n_kj^T zeta(Phi) with Phi = [phi; dphi] (11), and g_x[k] is
m_k^T xi(phi). Every element uses the same basis vector, because every node's centre is
the same number on every input (Section 4: c = [-1.5 ... 1.5], b = 10):

    s_j(Xi) = exp(-||Xi - c_j 1||^2 / b^2),  j = 1..l   (8)

so the GL products {Theta}^T . {Xi(phi)} reduce to contractions Theta[k, j, :] . s(phi).

These numpy functions are the reference: the compiled engine (src/native/control.cpp) runs
the same sums in C++, and tests/test_native.py pins the two together.
"""

from __future__ import annotations

import numpy as np

__all__ = ["adapt", "basis", "estimates", "new_weights", "node_centres", "rates"]


def node_centres(nodes: int, centre_min: float, centre_max: float) -> np.ndarray:
    """Node centres c_j [input units], evenly spaced, shape (l,)."""
    return np.linspace(centre_min, centre_max, nodes)


def new_weights(m: int, nodes: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Zero initial weights (Section 4): Theta (m, m, l), N (m, m, l), M (m, l)."""
    return np.zeros((m, m, nodes)), np.zeros((m, m, nodes)), np.zeros((m, nodes))


def basis(inputs: np.ndarray, centres: np.ndarray, width: float) -> np.ndarray:
    """Gaussian basis vector s(Xi), eq. (8), shape (l,).

    Args:
        inputs: network input Xi (phi [rad] or Phi = [phi; dphi]).
        centres: node centres c_j, the same on every input, shape (l,).
        width: b, so that s_j = exp(-||Xi - c_j||^2 / b^2).
    """
    d = np.asarray(inputs)[None, :] - centres[:, None]
    return np.exp(-(d * d).sum(axis=1) * (1.0 / (width * width)))


def estimates(
    theta: np.ndarray, n_w: np.ndarray, m_w: np.ndarray, s_phi: np.ndarray, s_big: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Network outputs H_x^, C_x^, g_x^ (33)-(35) without the modelling errors E.

    Args:
        theta: H_x weights, (m, m, l).
        n_w: C_x weights, (m, m, l).
        m_w: g_x weights, (m, l).
        s_phi: basis at phi, (l,).
        s_big: basis at Phi = [phi; dphi], (l,).
    """
    return theta @ s_phi, n_w @ s_big, m_w @ s_phi


def rates(
    theta: np.ndarray,
    n_w: np.ndarray,
    m_w: np.ndarray,
    s_phi: np.ndarray,
    s_big: np.ndarray,
    r: np.ndarray,
    dxr: np.ndarray,
    ddxr: np.ndarray,
    gain_a: float,
    gain_b: float,
    gain_c: float,
    leakage: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The adaptive laws (42)-(44): d theta_kj/dt = A xi(phi) ddxr_j r_k (42),
    d n_kj/dt = B zeta(Phi) dxr_j r_k (43), d m_k/dt = C xi(phi) r_k (44) — the signs that
    make (48) collapse to (49) — and -sigma W with the optional leakage (not in the paper).

    Args:
        r: filtered error r = dxr - dx [m/s], (m,).
        dxr: reference velocity [m/s], (m,).
        ddxr: reference acceleration [m/s^2], (m,).
        gain_a, gain_b, gain_c: A, B, C (scalar multiples of the identity).
        leakage: sigma [1/s]; 0 for the paper's laws.
    """
    fa = gain_a * r[:, None] * ddxr[None, :]
    fb = gain_b * r[:, None] * dxr[None, :]
    d_theta = fa[:, :, None] * s_phi - leakage * theta
    d_n = fb[:, :, None] * s_big - leakage * n_w
    d_m = (gain_c * r)[:, None] * s_phi - leakage * m_w
    return d_theta, d_n, d_m


def adapt(
    theta: np.ndarray,
    n_w: np.ndarray,
    m_w: np.ndarray,
    s_phi: np.ndarray,
    s_big: np.ndarray,
    r: np.ndarray,
    dxr: np.ndarray,
    ddxr: np.ndarray,
    gain_a: float,
    gain_b: float,
    gain_c: float,
    dt: float,
    leakage: float = 0.0,
) -> None:
    """One explicit-Euler step [dt in s] of the laws (42)-(44) (:func:`rates`), in place.

    The leakage acts first, as the factor 1 - sigma dt on every weight.
    """
    if leakage != 0.0:
        keep = 1.0 - leakage * dt
        theta *= keep
        n_w *= keep
        m_w *= keep
    rk = r * dt
    fa = gain_a * rk[:, None] * ddxr[None, :]
    fb = gain_b * rk[:, None] * dxr[None, :]
    theta += fa[:, :, None] * s_phi
    n_w += fb[:, :, None] * s_big
    m_w += (gain_c * rk)[:, None] * s_phi
