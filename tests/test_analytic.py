"""The paper's closed forms (1)-(5), (54)-(58) against Pinocchio and finite differences."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fttpnn_pin import ConfigError, UnreachableError, load_arm
from fttpnn_pin.model import analytic as an
from fttpnn_pin.model.analytic import PAPER_PARAMS, PaperParams

P = PAPER_PARAMS
RNG_SEED = 20240607
H_STEP = 1e-6  # central differences: error ~ h^2 ~ 1e-12 plus rounding ~ 1e-16 / h ~ 1e-10


@pytest.fixture(scope="module")
def arm():
    return load_arm()


def states(n: int, seed: int = RNG_SEED):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield rng.uniform(-math.pi, math.pi, 2), rng.uniform(-3.0, 3.0, 2)


def along(f, q, v, h=H_STEP):
    """d/dt f(q + t v) at t = 0, by central difference."""
    return (f(q + h * v) - f(q - h * v)) / (2.0 * h)


def columns(f, q):
    """The Jacobian of f at q, column by column."""
    return np.column_stack([along(f, q, e) for e in np.eye(len(q))])


def test_paper_params_values():
    assert P.p == (2.90, 0.76, 0.87, 3.04, 0.87)
    assert (P.l1, P.l2, P.g) == (1.0, 1.0, 9.8)
    # p3 / p5 = l1 is what ties P to l1 = 1 m
    assert P.p[2] / P.p[4] == pytest.approx(P.l1)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"l1": 0.0},
        {"l2": -1.0},
        {"l1": math.inf},
        {"g": math.nan},
        {"p": (1.0, 2.0, 3.0, 4.0)},
        {"p": (1.0, 2.0, math.nan, 4.0, 5.0)},
    ],
)
def test_paper_params_rejects_bad_values(kwargs):
    base = {"p": P.p, "l1": 1.0, "l2": 1.0, "g": 9.8}
    with pytest.raises(ConfigError):
        PaperParams(**{**base, **kwargs})


def test_paper_params_is_frozen():
    with pytest.raises(AttributeError):
        P.l1 = 2.0  # type: ignore[misc]


def test_closed_forms_match_pinocchio_at_random_states(arm):
    data = arm.new_data()
    for q, dq in states(300):
        H, C, g = arm.joint_dynamics(data, q, dq)
        x, _dx, J, Jdot = arm.kinematics(data, q, dq)
        np.testing.assert_allclose(an.forward_kinematics(q, P), x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(an.jacobian(q, P), J, rtol=0, atol=1e-12)
        np.testing.assert_allclose(an.jacobian_dot(q, dq, P), Jdot, rtol=0, atol=1e-12)
        np.testing.assert_allclose(an.mass_matrix(q, P), H, rtol=0, atol=1e-12)
        np.testing.assert_allclose(an.coriolis_matrix(q, dq, P), C, rtol=0, atol=1e-12)
        np.testing.assert_allclose(an.gravity_vector(q, P), g, rtol=0, atol=1e-11)


def test_jacobians_match_finite_differences_of_the_tip(arm):
    data = arm.new_data()
    for q, dq in states(50):
        fd = columns(lambda z: an.forward_kinematics(z, P), q)
        np.testing.assert_allclose(an.jacobian(q, P), fd, atol=1e-8)
        fd_pin = columns(lambda z: arm.tip_position(data, z), q)
        np.testing.assert_allclose(arm.kinematics(data, q, dq)[2], fd_pin, atol=1e-8)


def test_jacobian_dot_is_the_time_derivative_along_the_motion(arm):
    """Jdot = d/dt J(q + t dq) at t = 0, for (58) and for Pinocchio's LOCAL_WORLD_ALIGNED
    time variation (which must be the classical derivative, not a spatial-velocity one)."""
    data = arm.new_data()
    still = np.zeros(2)
    for q, dq in states(50):
        fd = along(lambda z: an.jacobian(z, P), q, dq)
        np.testing.assert_allclose(an.jacobian_dot(q, dq, P), fd, atol=1e-8)
        fd_pin = along(lambda z: arm.kinematics(data, z, still)[2], q, dq)
        np.testing.assert_allclose(arm.kinematics(data, q, dq)[3], fd_pin, atol=1e-8)


def test_coriolis_is_christoffel_consistent():
    """dH/dt = C + C^T along the motion, which is what makes Property 2 hold."""
    for q, dq in states(50):
        dH = along(lambda z: an.mass_matrix(z, P), q, dq)
        C = an.coriolis_matrix(q, dq, P)
        np.testing.assert_allclose(C + C.T, dH, atol=1e-8)


def test_coriolis_vector_is_the_euler_lagrange_one():
    """C dq = dH/dt dq - 1/2 d/dq (dq^T H dq): the velocity terms of Lagrange's equations."""
    for q, dq in states(50):
        dH = along(lambda z: an.mass_matrix(z, P), q, dq)
        grad = columns(lambda z, v=dq: np.atleast_1d(v @ an.mass_matrix(z, P) @ v), q)[0]
        expected = dH @ dq - 0.5 * grad
        np.testing.assert_allclose(an.coriolis_matrix(q, dq, P) @ dq, expected, atol=1e-7)


def test_gravity_is_the_gradient_of_pinocchios_potential_energy(arm):
    data = arm.new_data()
    for q, _dq in states(30):
        grad = columns(lambda z: np.atleast_1d(pin.computePotentialEnergy(arm.model, data, z)), q)[
            0
        ]
        np.testing.assert_allclose(an.gravity_vector(q, P), grad, atol=1e-7)


QUADRANTS = [(1.2, 0.7), (-1.2, 0.7), (-1.2, -0.7), (1.2, -0.7)]


@pytest.mark.parametrize("point", QUADRANTS)
@pytest.mark.parametrize("elbow", [1, -1])
def test_inverse_kinematics_every_quadrant_and_elbow(point, elbow):
    x = np.array(point)
    phi = an.inverse_kinematics(x, P, elbow)
    np.testing.assert_allclose(an.forward_kinematics(phi, P), x, atol=1e-12)
    assert np.sign(phi[1]) == elbow  # the branch is the sign of phi2 (docstring)
    assert -math.pi < phi[0] <= math.pi


@pytest.mark.parametrize("phi1", [0.3, 1.9, -2.5, -0.8])
@pytest.mark.parametrize("phi2", [1.1, -1.1, 2.8, -0.2])
def test_inverse_kinematics_recovers_the_joint_state(phi1, phi2):
    phi = np.array([phi1, phi2])
    back = an.inverse_kinematics(an.forward_kinematics(phi, P), P, 1 if phi2 > 0 else -1)
    np.testing.assert_allclose(back, phi, atol=1e-12)


def test_inverse_kinematics_follows_the_branch_rule_of_eq_5():
    """In the first quadrant, where arctan(x2/x1) is right, (5) as printed gives phi1."""
    x1, x2 = 1.1, 0.6
    r = math.hypot(x1, x2)
    q1 = math.atan(x2 / x1)
    q2 = math.acos((r**2 + P.l1**2 - P.l2**2) / (2 * P.l1 * r))
    phi2 = math.acos((r**2 - P.l1**2 - P.l2**2) / (2 * P.l1 * P.l2))
    np.testing.assert_allclose(an.inverse_kinematics([x1, x2], P, 1), [q1 - q2, phi2])
    np.testing.assert_allclose(an.inverse_kinematics([x1, x2], P, -1), [q1 + q2, -phi2])


def test_inverse_kinematics_on_the_boundaries():
    for phi in ([0.4, 0.0], [2.0, math.pi]):
        x = an.forward_kinematics(np.array(phi), P)
        for elbow in (1, -1):
            back = an.inverse_kinematics(x, P, elbow)
            np.testing.assert_allclose(an.forward_kinematics(back, P), x, atol=1e-12)


@pytest.mark.parametrize("point", [(2.0001, 0.0), (0.0, -3.0), (1.5, 1.5)])
def test_unreachable_outer(point):
    with pytest.raises(UnreachableError) as err:
        an.inverse_kinematics(np.array(point), P)
    assert err.value.annulus == (0.0, 2.0)
    assert err.value.radius == pytest.approx(math.hypot(*point))


def test_unreachable_inner():
    params = PaperParams(p=P.p, l1=1.0, l2=0.6, g=9.8)
    with pytest.raises(UnreachableError) as err:
        an.inverse_kinematics(np.array([0.1, -0.2]), params)
    assert err.value.annulus == pytest.approx((0.4, 1.6))
    assert "annulus [0.4, 1.6]" in str(err.value)


def test_unreachable_non_finite():
    with pytest.raises(UnreachableError):
        an.inverse_kinematics(np.array([math.nan, 0.0]), P)


def test_bad_elbow():
    with pytest.raises(ConfigError):
        an.inverse_kinematics(np.array([1.0, 1.0]), P, elbow=0)


@settings(derandomize=True, max_examples=150, deadline=None)
@given(
    l1=st.floats(0.2, 2.0),
    l2=st.floats(0.2, 2.0),
    frac=st.floats(0.0, 1.0),
    angle=st.floats(-math.pi, math.pi),
    elbow=st.sampled_from([1, -1]),
)
def test_fk_of_ik_over_random_reachable_points(l1, l2, frac, angle, elbow):
    params = PaperParams(p=P.p, l1=l1, l2=l2, g=9.8)
    inner, outer = an.reachable_annulus(params)
    r = inner + frac * (outer - inner)
    x = np.array([r * math.cos(angle), r * math.sin(angle)])
    phi = an.inverse_kinematics(x, params, elbow)
    np.testing.assert_allclose(an.forward_kinematics(phi, params), x, atol=1e-9 * outer)
    assert elbow * phi[1] >= 0.0


@settings(derandomize=True, max_examples=150, deadline=None)
@given(
    phi1=st.floats(-math.pi, math.pi, exclude_min=True),
    phi2=st.floats(0.05, math.pi - 0.05),
    negative=st.booleans(),
)
def test_ik_of_fk_returns_the_angles(phi1, phi2, negative):
    phi = np.array([phi1, -phi2 if negative else phi2])
    back = an.inverse_kinematics(an.forward_kinematics(phi, P), P, -1 if negative else 1)
    wrapped = np.angle(np.exp(1j * (back - phi)))
    np.testing.assert_allclose(wrapped, 0.0, atol=1e-9)
