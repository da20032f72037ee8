"""Funnel (12)-(19): values, analytic derivatives vs finite differences, transformation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fttpnn_pin.control.funnel import Funnel, FunnelParams
from fttpnn_pin.errors import ConfigError, FunnelViolationError

PARAMS = st.builds(
    FunnelParams,
    T=st.floats(0.2, 3.0),
    beta0=st.floats(0.5, 2.0),
    beta_inf=st.floats(0.005, 0.2),
    L1=st.floats(0.45, 0.6),
    L2=st.floats(0.2, 0.35),
    eta_lo=st.floats(0.3, 2.0),
    eta_hi=st.floats(0.3, 2.0),
)


def test_beta_endpoints_and_monotone() -> None:
    f = Funnel(FunnelParams())
    assert f.beta(0.0) == pytest.approx(1.0, abs=1e-15)
    assert f.beta(1.0) == 0.03
    assert f.beta(5.0) == 0.03
    t = np.linspace(0, 1, 2001)
    beta, beta_dot = f.schedule(t)
    assert np.all(np.diff(beta) <= 0)
    assert np.all(beta_dot <= 0)
    assert beta[-1] == pytest.approx(0.03)


@settings(max_examples=60, derandomize=True, deadline=None)
@given(params=PARAMS, frac=st.floats(0.0, 0.995))
def test_beta_dot_matches_finite_difference(params: FunnelParams, frac: float) -> None:
    f = Funnel(params)
    t = frac * params.T
    h = 1e-7 * params.T
    lo = max(t - h, 0.0)
    fd = (f.beta(t + h) - f.beta(lo)) / (t + h - lo)
    scale = (params.beta0 - params.beta_inf) / params.T
    assert f.beta_dot(t) == pytest.approx(fd, rel=1e-5, abs=1e-6 * scale)


@settings(max_examples=30, derandomize=True, deadline=None)
@given(params=PARAMS)
def test_beta_dot_is_continuous_at_T(params: FunnelParams) -> None:
    # rho(T) > 1/2 makes the exponent > 1, so dbeta/dt -> 0 as t -> T (no kink for dx_r).
    f = Funnel(params)
    assert (
        abs(f.beta_dot(params.T * (1 - 1e-6))) < 1e-3 * (params.beta0 - params.beta_inf) / params.T
    )


def test_schedule_equals_scalar_functions() -> None:
    f = Funnel(FunnelParams(T=0.7, L1=0.55, L2=0.25))
    t = np.linspace(-0.1, 1.5, 333)
    beta, beta_dot = f.schedule(t)
    assert np.allclose(beta, [f.beta(s) for s in t], rtol=1e-14, atol=0)
    assert np.allclose(beta_dot, [f.beta_dot(s) for s in t], rtol=1e-12, atol=1e-15)


def test_symmetric_transform_is_the_papers_tangent() -> None:
    f = Funnel(FunnelParams(eta_lo=0.8, eta_hi=0.8))
    e, beta = np.array([0.3, -0.1, 0.0]), 0.5
    assert np.allclose(f.transform(e, beta), np.tan(np.pi * e / (2 * 0.8 * beta)))


@settings(max_examples=60, derandomize=True, deadline=None)
@given(params=PARAMS, u=st.floats(-0.999, 0.999), beta=st.floats(0.01, 2.0))
def test_transform_round_trip(params: FunnelParams, u: float, beta: float) -> None:
    f = Funnel(params)
    # a point strictly inside (-eta_lo beta, eta_hi beta)
    e = beta * (u * (params.eta_hi if u > 0 else params.eta_lo))
    eps = f.transform(np.array([e]), beta)
    assert np.isfinite(eps).all()
    assert f.untransform(eps, beta)[0] == pytest.approx(e, rel=1e-9, abs=1e-12 * beta)
    lo, hi = f.bounds(beta)
    assert lo < e < hi


def test_transform_is_nan_outside_and_increasing_inside() -> None:
    f = Funnel(FunnelParams(eta_lo=0.5, eta_hi=1.5))
    beta = 0.25  # bounds -0.125 and 0.375, exact in binary: the edges themselves are outside
    assert np.isnan(f.transform(np.array([0.38, -0.13, 0.375, -0.125]), beta)).all()
    e = np.linspace(-0.1249, 0.3749, 200)
    assert np.all(np.diff(f.transform(e, beta)) > 0)


@settings(max_examples=40, derandomize=True, deadline=None)
@given(params=PARAMS, t0=st.floats(0.0, 0.9), amp=st.floats(0.05, 0.9), w=st.floats(0.5, 5.0))
def test_transform_rate_matches_finite_difference(
    params: FunnelParams, t0: float, amp: float, w: float
) -> None:
    f = Funnel(params)
    T = params.T
    t = t0 * T

    # e(t) = amp * beta(t) * eta_hi * sin(w t) stays inside the funnel
    def e_of(s: float) -> float:
        return amp * f.beta(s) * min(params.eta_hi, params.eta_lo) * math.sin(w * s + 0.3)

    h = 1e-6 * T
    lo = max(t - h, 0.0)
    de = (e_of(t + h) - e_of(lo)) / (t + h - lo)
    eps_of = lambda s: f.transform(np.array([e_of(s)]), f.beta(s))[0]  # noqa: E731
    fd = (eps_of(t + h) - eps_of(lo)) / (t + h - lo)
    eps = eps_of(t)
    rate = f.transform_rate(
        np.array([eps]), np.array([e_of(t)]), np.array([de]), f.beta(t), f.beta_dot(t)
    )[0]
    assert rate == pytest.approx(fd, rel=1e-4, abs=1e-6)


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"T": 0.0}, "funnel.T"),
        ({"beta0": 0.03, "beta_inf": 0.03}, "funnel.beta0"),
        ({"beta_inf": -0.1}, "funnel.beta0"),
        ({"L1": 0.2, "L2": 0.3}, "funnel.L1"),
        ({"L1": 0.8, "L2": 0.3}, "funnel.L1"),
        ({"L1": 0.3, "L2": 0.1}, "funnel.L2"),
        ({"eta_lo": 0.0}, "funnel.eta_lo"),
        ({"T": math.nan}, "funnel.T"),
    ],
)
def test_invalid_parameters_are_rejected(kwargs: dict, key: str) -> None:
    with pytest.raises(ConfigError) as info:
        FunnelParams(**kwargs)
    assert info.value.key == key
    assert "\n" not in str(info.value)


def test_initial_condition_14_reports_the_fix() -> None:
    f = Funnel(FunnelParams(beta0=0.4, eta_hi=1.0, eta_lo=2.0))
    with pytest.raises(FunnelViolationError) as info:
        f.check_initial(np.array([0.5, 0.0]))
    err = info.value
    assert err.axis == 0 and err.error == 0.5
    assert err.smallest_beta0 == pytest.approx(0.5)
    assert err.smallest_eta == pytest.approx(1.25)
    # the suggested values (a hair above) satisfy (14)
    Funnel(FunnelParams(beta0=0.5001, eta_hi=1.0, eta_lo=2.0)).check_initial(np.array([0.5, 0.0]))
    Funnel(FunnelParams(beta0=0.4, eta_hi=1.2501, eta_lo=2.0)).check_initial(np.array([0.5, 0.0]))
    # the lower side uses eta_lo: -0.7 is inside -2 * 0.4
    f.check_initial(np.array([0.0, -0.7]))
    with pytest.raises(FunnelViolationError, match="lower"):
        f.check_initial(np.array([0.0, -0.81]))


def test_a_denormal_eta_suggests_no_infinite_beta0(recwarn: pytest.WarningsRecorder) -> None:
    """eta = 1e-320 (hypothesis found it): 0.5 / eta overflows; the message suggests only the
    eta that would do, and nothing is warned (a warning on stderr broke the one-line error)."""
    f = Funnel(FunnelParams(beta0=1.0, eta_hi=1e-320, eta_lo=1.0))
    with pytest.raises(FunnelViolationError) as info:
        f.check_initial(np.array([0.5, 0.0]))
    assert str(info.value).endswith("(condition (14)); use eta (upper) > 0.5")
    assert info.value.smallest_beta0 == float("inf")
    assert not recwarn.list
