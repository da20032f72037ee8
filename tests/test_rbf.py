"""RBF networks (8), (30)-(35) and adaptive laws (42)-(44), for general n."""

from __future__ import annotations

import numpy as np
import pytest

from fttpnn_pin.control.rbf import adapt, basis, estimates, new_weights, node_centres


def test_paper_centres() -> None:
    assert node_centres(7, -1.5, 1.5).tolist() == [-1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5]


@pytest.mark.parametrize("dim", [2, 3, 4, 6])
def test_basis_is_equation_8(dim: int) -> None:
    rng = np.random.default_rng(dim)
    c = node_centres(7, -1.5, 1.5)
    for _ in range(20):
        x = rng.uniform(-3, 3, dim)
        want = np.exp(-np.sum((x[None, :] - c[:, None]) ** 2, axis=1) / 10.0**2)
        assert np.allclose(basis(x, c, 10.0), want, rtol=1e-14, atol=0)


@pytest.mark.parametrize("m", [1, 2, 3])
def test_estimates_are_the_gl_products(m: int) -> None:
    rng = np.random.default_rng(m)
    theta, n_w, m_w = (rng.normal(size=s.shape) for s in new_weights(m, 7))
    s1, s2 = rng.uniform(0, 1, 7), rng.uniform(0, 1, 7)
    hx, cx, gx = estimates(theta, n_w, m_w, s1, s2)
    assert hx.shape == (m, m) and cx.shape == (m, m) and gx.shape == (m,)
    assert np.allclose(hx, np.einsum("kjl,l->kj", theta, s1))
    assert np.allclose(cx, np.einsum("kjl,l->kj", n_w, s2))
    assert np.allclose(gx, m_w @ s1)


def test_adapt_is_laws_42_to_44() -> None:
    rng = np.random.default_rng(7)
    m = 3
    theta, n_w, m_w = (rng.normal(size=s.shape) for s in new_weights(m, 5))
    t0, n0, m0 = theta.copy(), n_w.copy(), m_w.copy()
    s1, s2 = rng.uniform(0, 1, 5), rng.uniform(0, 1, 5)
    r, dxr, ddxr = rng.normal(size=m), rng.normal(size=m), rng.normal(size=m)
    dt = 1e-3
    adapt(theta, n_w, m_w, s1, s2, r, dxr, ddxr, 2.0, 0.1, 5.0, dt)
    assert np.allclose(theta - t0, dt * 2.0 * np.einsum("k,j,l->kjl", r, ddxr, s1))
    assert np.allclose(n_w - n0, dt * 0.1 * np.einsum("k,j,l->kjl", r, dxr, s2))
    assert np.allclose(m_w - m0, dt * 5.0 * np.einsum("k,l->kl", r, s1))


def test_laws_reduce_a_known_model_error() -> None:
    """With r equal to the model's force error, (42) and (44) shrink that error.

    This is the mechanism of (48)-(49): the weight change moves each estimate along the
    basis so that the residual r loses energy. A sign error in a law makes it grow.
    """
    rng = np.random.default_rng(3)
    m, nodes = 2, 7
    c = node_centres(nodes, -1.5, 1.5)
    phi = np.array([0.2, 1.1])
    s1 = basis(phi, c, 10.0)
    h_true = np.array([[3.0, 0.5], [0.5, 1.0]])
    g_true = np.array([12.0, -4.0])
    ddxr = rng.normal(size=m)
    theta, n_w, m_w = new_weights(m, nodes)
    zero = np.zeros(m)
    residuals = []
    for _ in range(400):
        hx, _cx, gx = estimates(theta, n_w, m_w, s1, s1)
        r = (h_true - hx) @ ddxr + (g_true - gx)
        residuals.append(np.linalg.norm(r))
        adapt(theta, n_w, m_w, s1, s1, r, zero, ddxr, 2.0, 0.0, 5.0, 0.01)
    assert residuals[0] > 10
    assert np.all(np.diff(residuals[:60]) < 0)  # later it sits at rounding level
    assert residuals[-1] < 1e-9 * residuals[0]


def test_leakage_decays_weights_without_error() -> None:
    rng = np.random.default_rng(5)
    theta, n_w, m_w = (rng.normal(size=s.shape) for s in new_weights(2, 7))
    before = [w.copy() for w in (theta, n_w, m_w)]
    s = np.ones(7)
    zero = np.zeros(2)
    adapt(theta, n_w, m_w, s, s, zero, zero, zero, 2.0, 0.1, 5.0, 1e-3, 0.5)
    for w, w0 in zip((theta, n_w, m_w), before, strict=True):
        assert np.allclose(w, (1 - 0.5e-3) * w0, rtol=1e-15)
    adapt(theta, n_w, m_w, s, s, zero, zero, zero, 2.0, 0.1, 5.0, 1e-3, 0.0)  # paper: no decay
    assert np.array_equal(m_w, (1 - 0.5e-3) * before[2])
