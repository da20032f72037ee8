"""Workspace dynamics (50)-(53), Properties 1-2, for Pinocchio and the paper's model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fttpnn_pin import load_arm
from fttpnn_pin.model import analytic as an
from fttpnn_pin.model.analytic import PAPER_PARAMS as P
from fttpnn_pin.model.workspace import (
    analytic_workspace_dynamics,
    joint_torque,
    pinocchio_workspace_dynamics,
    workspace_dynamics,
    workspace_force,
)

MAX_COND = 100.0  # away from singularities, where (51)-(53) lose digits like cond(J)^3
FD_STEP = 1e-5


@pytest.fixture(scope="module")
def arm():
    return load_arm()


def regular_states(n, seed=7, params=P):
    """Random (q, dq, tau) with cond(J) <= MAX_COND."""
    rng = np.random.default_rng(seed)
    found = 0
    while found < n:
        q, dq = rng.uniform(-math.pi, math.pi, 2), rng.uniform(-3.0, 3.0, 2)
        tau = rng.uniform(-50.0, 50.0, 2)
        if np.linalg.cond(an.jacobian(q, params)) <= MAX_COND:
            found += 1
            yield q, dq, tau


def explicit(H, C, g, J, Jdot):
    """(51)-(53) written with inverses, as printed in the paper."""
    Ji = np.linalg.inv(J)
    return Ji.T @ H @ Ji, Ji.T @ (C - H @ Ji @ Jdot) @ Ji, Ji.T @ g


def rate_of_hx(model, q, dq, h=FD_STEP):
    """dHx/dt along q + t dq: Hx depends on q only. Fourth-order central stencil."""
    at = [model(q + k * h * dq, dq)[0] for k in (-2, -1, 1, 2)]
    return (at[0] - 8 * at[1] + 8 * at[2] - at[3]) / (12 * h)


@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_workspace_dynamics_equals_the_printed_formulas_for_any_n(n):
    rng = np.random.default_rng(n)
    for _ in range(20):
        A = rng.normal(size=(n, n))
        H = A @ A.T + n * np.eye(n)
        C, J, Jdot = rng.normal(size=(n, n)), rng.normal(size=(n, n)), rng.normal(size=(n, n))
        g = rng.normal(size=n)
        J += 3 * np.eye(n)  # keep it well conditioned
        for ours, theirs in zip(
            workspace_dynamics(H, C, g, J, Jdot), explicit(H, C, g, J, Jdot), strict=True
        ):
            np.testing.assert_allclose(ours, theirs, rtol=1e-10, atol=1e-12)


def test_torque_maps_are_inverse_transposes():
    rng = np.random.default_rng(3)
    J = rng.normal(size=(3, 3)) + 3 * np.eye(3)
    tau_x = rng.normal(size=3)
    np.testing.assert_allclose(joint_torque(J, tau_x), J.T @ tau_x)
    np.testing.assert_allclose(workspace_force(J, joint_torque(J, tau_x)), tau_x)


def test_singular_jacobian_raises():
    J = np.array([[1.0, 2.0], [2.0, 4.0]])
    with pytest.raises(np.linalg.LinAlgError):
        workspace_dynamics(np.eye(2), np.zeros((2, 2)), np.zeros(2), J, np.zeros((2, 2)))


def test_pinocchio_truth_matches_the_paper_model(arm):
    data = arm.new_data()
    for q, dq, _tau in regular_states(200):
        truth = pinocchio_workspace_dynamics(arm, data, q, dq)
        model = analytic_workspace_dynamics(q, dq, P)
        for a, b in zip(model, truth, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * np.max(np.abs(b)))


@pytest.mark.parametrize("source", ["analytic", "pinocchio"])
def test_property_1_hx_symmetric_positive_definite(arm, source):
    data = arm.new_data()
    for q, dq, _tau in regular_states(200):
        if source == "analytic":
            Hx = analytic_workspace_dynamics(q, dq, P)[0]
        else:
            Hx = pinocchio_workspace_dynamics(arm, data, q, dq)[0]
        np.testing.assert_allclose(Hx, Hx.T, rtol=0, atol=1e-9 * np.max(np.abs(Hx)))
        assert np.linalg.eigvalsh(Hx)[0] > 0.0


@pytest.mark.parametrize("source", ["analytic", "pinocchio"])
def test_property_2_dhx_minus_2cx_is_skew(arm, source):
    data = arm.new_data()
    if source == "analytic":
        model = lambda q, dq: analytic_workspace_dynamics(q, dq, P)  # noqa: E731
    else:
        model = lambda q, dq: pinocchio_workspace_dynamics(arm, data, q, dq)  # noqa: E731
    for q, dq, _tau in regular_states(100):
        dHx = rate_of_hx(model, q, dq)
        N = dHx - 2 * model(q, dq)[1]
        scale = max(np.max(np.abs(dHx)), np.max(np.abs(N)))
        np.testing.assert_allclose(N + N.T, 0.0, atol=1e-6 * scale)


def test_property_2_fails_for_a_non_christoffel_coriolis_matrix():
    """The check has teeth: C + S with S dq = 0 gives the same forces but not Property 2."""
    for q, dq, _tau in regular_states(20):
        S = np.array([[dq[1], -dq[0]], [0.0, 0.0]])
        assert np.allclose(S @ dq, 0.0)

        def model(qq, v, S=S):
            C = an.coriolis_matrix(qq, v, P) + S
            return workspace_dynamics(
                an.mass_matrix(qq, P),
                C,
                an.gravity_vector(qq, P),
                an.jacobian(qq, P),
                an.jacobian_dot(qq, v, P),
            )

        dHx = rate_of_hx(model, q, dq)
        N = dHx - 2 * model(q, dq)[1]
        scale = max(np.max(np.abs(dHx)), np.max(np.abs(N)))
        assert np.max(np.abs(N + N.T)) > 1e-3 * scale


def test_eq_50_holds_on_pinocchio_motion(arm):
    """ddq from aba, ddx = J ddq + Jdot dq; then Hx ddx + Cx dx + gx = J^-T tau."""
    data = arm.new_data()
    for q, dq, tau in regular_states(200):
        ddq = np.array(arm.forward_dynamics(data, q, dq, tau))
        _x, dx, J, Jdot = arm.kinematics(data, q, dq)
        ddx = J @ ddq + Jdot @ dq
        for Hx, Cx, gx in (
            pinocchio_workspace_dynamics(arm, data, q, dq),
            analytic_workspace_dynamics(q, dq, P),
        ):
            lhs = Hx @ ddx + Cx @ dx + gx
            rhs = workspace_force(J, tau)
            scale = max(np.max(np.abs(lhs)), np.max(np.abs(rhs)), np.max(np.abs(gx)))
            np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-9 * scale)


def test_three_joint_arm_workspace_dynamics(spatial_3r_urdf):
    """(50)-(53) and Properties 1-2 for n = 3 on a spatial arm (no closed form needed)."""
    arm3 = load_arm(spatial_3r_urdf)
    assert arm3.n == arm3.m == 3
    data = arm3.new_data()
    model = lambda q, dq: pinocchio_workspace_dynamics(arm3, data, q, dq)  # noqa: E731
    rng = np.random.default_rng(11)
    checked = 0
    while checked < 50:
        q, dq, tau = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3), rng.uniform(-20, 20, 3)
        _x, dx, J, Jdot = arm3.kinematics(data, q, dq)
        if np.linalg.cond(J) > 30:
            continue
        checked += 1
        Hx, Cx, gx = model(q, dq)
        assert np.linalg.eigvalsh(0.5 * (Hx + Hx.T))[0] > 0
        np.testing.assert_allclose(Hx, Hx.T, atol=1e-9 * np.max(np.abs(Hx)))
        dHx = rate_of_hx(model, q, dq)
        N = dHx - 2 * Cx
        np.testing.assert_allclose(N + N.T, 0.0, atol=1e-6 * np.max(np.abs(N)))
        ddq = np.array(arm3.forward_dynamics(data, q, dq, tau))
        _x, dx, J, Jdot = arm3.kinematics(data, q, dq)
        lhs = Hx @ (J @ ddq + Jdot @ dq) + Cx @ dx + gx
        np.testing.assert_allclose(lhs, workspace_force(J, tau), atol=1e-8 * np.max(np.abs(lhs)))
