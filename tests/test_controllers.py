"""Controllers: law (37) at a known state, the baselines, and the ideal computed torque."""

from __future__ import annotations

import numpy as np
import pytest

from fttpnn_pin.control import (
    EPS_LIMIT,
    ComputedTorqueController,
    FttpnnController,
    PidController,
    RobustController,
)
from fttpnn_pin.control.base import Measurement
from fttpnn_pin.control.funnel import Funnel
from fttpnn_pin.control.measurement import ReferenceRows, measure
from fttpnn_pin.model.arm import load_arm
from fttpnn_pin.scenario import apply_overrides, paper_scenario
from fttpnn_pin.sim.setup import make_reference


@pytest.fixture(scope="module")
def setup():
    scenario = apply_overrides(paper_scenario(), ["timing.duration=0.01"])
    arm = load_arm()
    ref = make_reference(scenario)
    rng = np.random.default_rng(11)
    q = np.array([0.1, 1.4]) + rng.normal(scale=0.05, size=2)
    dq = rng.normal(scale=0.3, size=2)
    x, dx, J, Jdot = arm.kinematics(arm.new_data(), q, dq)
    return scenario, arm, ref, q, dq, x, dx, J, Jdot


def _at(setup, k: int, x_shift: np.ndarray | None = None) -> Measurement:
    """The measurement record at instant k of the fixture's state (tip moved by x_shift)."""
    _scenario, arm, ref, q, dq, *_ = setup
    s = measure(arm, arm.new_data(), float(ref.t[k]), q, dq, ReferenceRows(ref).at(k))
    if x_shift is None:
        return s
    import dataclasses

    x = s.x + x_shift
    return dataclasses.replace(s, x=x, e=s.xd - x)


def test_first_fttpnn_step_is_K_r_plus_robust_term(setup) -> None:
    scenario, _arm, ref, q, _dq, x, dx, J, _Jdot = setup
    ctrl = FttpnnController(scenario.fttpnn, scenario.funnel)
    ctrl.start(ref, q)
    k = 3
    tau = ctrl.torque(_at(setup, k))
    g, f = scenario.fttpnn, Funnel(scenario.funnel)
    e, de = ref.xd[k] - x, ref.dxd[k] - dx
    eps = f.transform(e, ref.beta[k])
    r = de + g.Lambda * eps
    # zero initial weights: the network terms of (37) vanish on the first step
    assert np.allclose(tau, J.T @ (g.K * r + g.Es * np.sign(r)), rtol=1e-12)
    assert np.allclose(ctrl.transformed_error(), eps)
    hx, cx, gx = ctrl.estimates()
    assert not hx.any() and not cx.any() and not gx.any()
    # ...and the weights moved, so the second step's estimates do not vanish
    ctrl.torque(_at(setup, k + 1))
    assert np.abs(ctrl.estimates()[2]).max() > 0


def _filtered(g, f, ref, k, x, dx):
    """(dx_r, ddx_r, r) of (27)-(28) with eps driving the loop, from the reference at k."""
    e, de = ref.xd[k] - x, ref.dxd[k] - dx
    eps = f.transform(e, ref.beta[k])
    deps = f.transform_rate(eps, e, de, ref.beta[k], ref.beta_dot[k])
    dxr, ddxr = ref.dxd[k] + g.Lambda * eps, ref.ddxd[k] + g.Lambda * deps
    return dxr, ddxr, dxr - dx


def test_second_step_uses_the_learnt_terms(setup) -> None:
    """Law (37) at step 1 with weights from one Euler step of (42)-(44), all by hand."""
    scenario, _arm, ref, q, dq, x, dx, J, _Jdot = setup
    ctrl = FttpnnController(scenario.fttpnn, scenario.funnel)
    ctrl.start(ref, q)
    ctrl.torque(_at(setup, 0))
    tau = ctrl.torque(_at(setup, 1))
    g, f, dt = scenario.fttpnn, Funnel(scenario.funnel), ref.control_period
    centres = np.linspace(g.centre_min, g.centre_max, g.nodes)
    # (8): one basis per input vector, the same centre on every input
    s_phi = np.exp(-(((q[None, :] - centres[:, None]) ** 2).sum(axis=1)) / g.width**2)
    big = np.concatenate([q, dq])
    s_big = np.exp(-(((big[None, :] - centres[:, None]) ** 2).sum(axis=1)) / g.width**2)
    dxr0, ddxr0, r0 = _filtered(g, f, ref, 0, x, dx)
    theta = g.A * dt * r0[:, None, None] * ddxr0[None, :, None] * s_phi  # (42), from zero
    n_w = g.B * dt * r0[:, None, None] * dxr0[None, :, None] * s_big  # (43)
    m_w = g.C * dt * r0[:, None] * s_phi  # (44)
    hx, cx, gx = theta @ s_phi, n_w @ s_big, m_w @ s_phi  # (33)-(35)
    assert np.abs(hx).max() > 0 and np.abs(gx).max() > 0
    for mine, theirs in zip((hx, cx, gx), ctrl.estimates(), strict=True):
        np.testing.assert_allclose(theirs, mine, rtol=1e-12, atol=1e-300)
    dxr, ddxr, r = _filtered(g, f, ref, 1, x, dx)
    want = J.T @ (hx @ ddxr + cx @ dxr + gx + g.K * r + g.Es * np.sign(r))
    np.testing.assert_allclose(tau, want, rtol=1e-10)


def test_raw_error_variant_and_saturation(setup) -> None:
    import dataclasses

    scenario, _arm, ref, q, _dq, x, _dx, _J, _Jdot = setup
    raw = FttpnnController(dataclasses.replace(scenario.fttpnn, transform=False), scenario.funnel)
    raw.start(ref, q)
    raw.torque(_at(setup, 0))
    assert np.allclose(raw.transformed_error(), ref.xd[0] - x)
    # a tip 2 m off the target is far outside the funnel: eps saturates, stays finite
    ctrl = FttpnnController(scenario.fttpnn, scenario.funnel)
    ctrl.start(ref, q)
    tau = ctrl.torque(_at(setup, 0, np.array([2.0, -2.0])))
    eps = ctrl.transformed_error()
    assert np.all(np.isfinite(tau))
    assert np.allclose(np.abs(eps), EPS_LIMIT, rtol=1e-6)
    assert np.sign(eps).tolist() == [-1.0, 1.0]


def test_pid_integrates_after_each_torque(setup) -> None:
    scenario, _arm, ref, q, _dq, x, dx, J, _Jdot = setup
    ctrl = PidController(scenario.pid)
    ctrl.start(ref, q)
    g = scenario.pid
    e0, de0 = ref.xd[0] - x, ref.dxd[0] - dx
    assert np.allclose(ctrl.torque(_at(setup, 0)), J.T @ (g.kp * e0 + g.kd * de0))
    e1, de1 = ref.xd[1] - x, ref.dxd[1] - dx
    integral = ref.control_period * e0
    assert np.allclose(ctrl.torque(_at(setup, 1)), J.T @ (g.kp * e1 + g.ki * integral + g.kd * de1))
    assert ctrl.estimates() is None and ctrl.transformed_error() is None


def test_robust_is_K_r_plus_sign(setup) -> None:
    scenario, _arm, ref, q, _dq, x, dx, J, _Jdot = setup
    ctrl = RobustController(scenario.robust)
    ctrl.start(ref, q)
    g = scenario.robust
    r = ref.dxd[2] - dx + g.Lambda * (ref.xd[2] - x)
    assert np.allclose(ctrl.torque(_at(setup, 2)), J.T @ (g.K * r + g.Es * np.sign(r)))


def test_computed_torque_imposes_the_commanded_acceleration(setup) -> None:
    scenario, arm, ref, q, dq, x, dx, J, Jdot = setup
    ctrl = ComputedTorqueController(scenario.ctc, arm)
    ctrl.start(ref, q)
    tau = ctrl.torque(_at(setup, 0))
    ddq = arm.forward_dynamics(arm.new_data(), q, dq, tau)
    g = scenario.ctc
    want = ref.ddxd[0] + g.kd * (ref.dxd[0] - dx) + g.kp * (ref.xd[0] - x)
    assert np.allclose(J @ ddq + Jdot @ dq, want, rtol=1e-9, atol=1e-9)
