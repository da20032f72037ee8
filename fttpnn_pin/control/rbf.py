"""Gaussian RBF networks in GL-matrix form, eqs. (7)-(11), (30)-(36), and their laws (42)-(44).

One network per element of H_x (m x m), C_x (m x m) and g_x (m): element (k, j) of H_x is
theta_kj^T xi(phi), of C_x is n_kj^T zeta(Phi) with Phi = [phi; dphi] (11), and g_x[k] is
m_k^T xi(phi). Every element uses the same basis vector, because every node's centre is
the same number on every input (Section 4: c = [-1.5 ... 1.5], b = 10):

    s_j(Xi) = exp(-||Xi - c_j 1||^2 / b^2),  j = 1..l   (8)

so the GL products {Theta}^T . {Xi(phi)} reduce to contractions Theta[k, j, :] . s(phi).

The functions are compiled with numba: the controller calls them 20 000 times a simulated
second, where numpy's per-call overhead on 2 x 2 arrays would dominate (bench/run.py).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["adapt", "basis", "estimates", "new_weights", "node_centres"]


def node_centres(nodes: int, centre_min: float, centre_max: float) -> np.ndarray:
    """Node centres c_j [input units], evenly spaced, shape (l,)."""
    return np.linspace(centre_min, centre_max, nodes)


def new_weights(m: int, nodes: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Zero initial weights (Section 4): Theta (m, m, l), N (m, m, l), M (m, l)."""
    return np.zeros((m, m, nodes)), np.zeros((m, m, nodes)), np.zeros((m, nodes))


@njit(cache=True)
def basis(inputs: np.ndarray, centres: np.ndarray, width: float) -> np.ndarray:  # pragma: no cover
    """Gaussian basis vector s(Xi), eq. (8), shape (l,).

    Args:
        inputs: network input Xi (phi [rad] or Phi = [phi; dphi]).
        centres: node centres c_j, the same on every input, shape (l,).
        width: b, so that s_j = exp(-||Xi - c_j||^2 / b^2).
    """
    out = np.empty(centres.shape[0])
    inv_b2 = 1.0 / (width * width)
    for j in range(centres.shape[0]):
        acc = 0.0
        for i in range(inputs.shape[0]):
            d = inputs[i] - centres[j]
            acc += d * d
        out[j] = np.exp(-acc * inv_b2)
    return out


@njit(cache=True)
def estimates(
    theta: np.ndarray, n_w: np.ndarray, m_w: np.ndarray, s_phi: np.ndarray, s_big: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover
    """Network outputs H_x^, C_x^, g_x^ (33)-(35) without the modelling errors E.

    Args:
        theta: H_x weights, (m, m, l).
        n_w: C_x weights, (m, m, l).
        m_w: g_x weights, (m, l).
        s_phi: basis at phi, (l,).
        s_big: basis at Phi = [phi; dphi], (l,).
    """
    m = m_w.shape[0]
    nodes = s_phi.shape[0]
    hx = np.zeros((m, m))
    cx = np.zeros((m, m))
    gx = np.zeros(m)
    for k in range(m):
        for j in range(m):
            h = 0.0
            c = 0.0
            for q in range(nodes):
                h += theta[k, j, q] * s_phi[q]
                c += n_w[k, j, q] * s_big[q]
            hx[k, j] = h
            cx[k, j] = c
        g = 0.0
        for q in range(nodes):
            g += m_w[k, q] * s_phi[q]
        gx[k] = g
    return hx, cx, gx


@njit(cache=True)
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
) -> None:  # pragma: no cover
    """One explicit-Euler step of the adaptive laws (42)-(44), in place.

    d theta_kj/dt = A xi(phi) ddxr_j r_k (42), d n_kj/dt = B zeta(Phi) dxr_j r_k (43),
    d m_k/dt = C xi(phi) r_k (44): the signs that make (48) collapse to (49). With
    ``leakage`` sigma > 0 each law gets the term -sigma W (sigma-modification, not in the
    paper), which bounds the weights without persistent excitation.

    Args:
        r: filtered error r = dxr - dx [m/s], (m,).
        dxr: reference velocity [m/s], (m,).
        ddxr: reference acceleration [m/s^2], (m,).
        gain_a, gain_b, gain_c: A, B, C (scalar multiples of the identity).
        dt: control period [s].
        leakage: sigma [1/s]; 0 for the paper's laws.
    """
    m = m_w.shape[0]
    nodes = s_phi.shape[0]
    if leakage != 0.0:
        keep = 1.0 - leakage * dt
        theta *= keep
        n_w *= keep
        m_w *= keep
    for k in range(m):
        rk = r[k] * dt
        for j in range(m):
            fa = gain_a * rk * ddxr[j]
            fb = gain_b * rk * dxr[j]
            for q in range(nodes):
                theta[k, j, q] += fa * s_phi[q]
                n_w[k, j, q] += fb * s_big[q]
        fc = gain_c * rk
        for q in range(nodes):
            m_w[k, q] += fc * s_phi[q]
