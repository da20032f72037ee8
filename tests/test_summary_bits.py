"""The summary's and reduce_run's faster forms give the numbers of their plain numpy forms to
the bit: each test holds the plain form (as it was written before the faster one) and
compares reprs (a float's repr is its bits) on synthetic and simulated runs."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from fttpnn_pin import apply_overrides, paper_scenario, simulate
from fttpnn_pin.sim import metrics
from fttpnn_pin.sim.results import Run
from fttpnn_pin.study.measure import TORQUE_FACTOR, _estimate_growth, reduce_run


def _plain_reduce_run(run: Run) -> dict[str, Any]:
    """reduce_run in plain numpy (boolean row masks, numpy's own reductions)."""
    t, tau = run.t, np.abs(run.tau)
    T = float(run.meta["scenario"]["funnel"]["T"])
    after = t >= T
    outside = np.any((run.e <= run.bound_lo) | (run.e >= run.bound_hi), axis=1)
    first = int(np.argmax(outside)) if outside.any() else None
    out: dict[str, Any] = dict.fromkeys(
        ("torque_fall_time", "torque_crest_after_T", "velocity_rms_error_after_T",
         "velocity_max_error_after_T", "fraction_outside_after_T")
    )  # fmt: skip
    out["torque_peak_time"] = float(t[np.argmax(tau.max(axis=1))])
    out["estimate_growth"] = _estimate_growth(run)
    out["bound_at_first_violation"] = None if first is None else float(run.bound_hi[first].max())
    if not after.any():
        return out
    steady = np.sqrt(np.mean(run.tau[after] ** 2, axis=0))
    before, threshold = tau[~after], TORQUE_FACTOR * steady
    high = np.flatnonzero(np.any(before > threshold, axis=1))
    out["torque_fall_time"] = float(t[0]) if high.size == 0 else float(t[high[-1] + 1])
    out["torque_crest_after_T"] = float(np.max(tau[after].max(axis=0) / steady))
    dv = run.dxd[after] - run.dx[after]
    out["velocity_rms_error_after_T"] = float(np.sqrt(np.mean(np.sum(dv**2, axis=1))))
    out["velocity_max_error_after_T"] = float(np.abs(dv).max())
    out["fraction_outside_after_T"] = float(outside[after].mean())
    return out


def _synthetic(rows: int, joints: int, T: float, seed: int) -> Run:
    rng = np.random.default_rng(seed)
    t = np.arange(rows) * 1e-3
    big = rng.choice([1e-9, 1.0, 1e4], (rows, joints))
    arrays = {
        name: rng.normal(size=(rows, joints)) * big
        for name in ("q", "dq", "tau", "x", "dx", "xd", "dxd", "e", "eps")
    }
    arrays["tau"][: rows // 5] *= 100.0  # a high start, then a fall
    beta = np.abs(rng.normal(size=(rows, 1))) * 2.0
    arrays.update(t=t, bound_lo=-np.repeat(beta, joints, 1), bound_hi=np.repeat(beta, joints, 1))
    meta = {"controller": "x", "control_period": 1e-3, "scenario": {"funnel": {"T": T}}}
    return Run(arrays, meta)


@pytest.mark.parametrize("joints", [1, 2, 3, 6, 7, 9])
@pytest.mark.parametrize("share", [0.0, 0.3, 0.999, 1.0, 2.0])
def test_reduce_run_equals_its_plain_form_on_synthetic_runs(joints: int, share: float) -> None:
    rows = 4001
    run = _synthetic(rows, joints, share * (rows - 1) * 1e-3, seed=joints)
    assert repr(reduce_run(run)) == repr(_plain_reduce_run(run))


@pytest.mark.parametrize("controller", ["fttpnn", "pid"])
def test_reduce_run_equals_its_plain_form_on_simulated_runs(controller: str) -> None:
    scenario = apply_overrides(
        paper_scenario(),
        ["timing.duration=1.3", "actuator.torque_limit=60", "sensor.q_noise=5e-5"],
    )
    run = simulate(scenario, controller)
    out = reduce_run(run)
    assert out["velocity_rms_error_after_T"] is not None  # the run reaches past T
    assert repr(out) == repr(_plain_reduce_run(run))


# --- the summary's limit and feasibility pieces -------------------------------------------


def _plain_limit_metrics(run: Run) -> dict[str, Any]:
    """limit_metrics in plain numpy: the (N, n) log against the (n,) limits."""
    n = run.dq.shape[1]
    tau = run.tau
    cmd = run.arrays.get("tau_cmd", tau)
    meta = run.meta
    velocity, effort = metrics._limit(meta, "velocity", n), metrics._limit(meta, "effort", n)
    lower, upper = metrics._limit(meta, "lower", n), metrics._limit(meta, "upper", n)
    finite_v, finite_e = np.isfinite(velocity), np.isfinite(effort)
    bounded = np.isfinite(lower) | np.isfinite(upper)
    speed = np.abs(run.dq[:, finite_v])
    velocity = velocity[finite_v]
    q = run.joint_angles[:, bounded]
    excess = np.maximum(q - upper[bounded], lower[bounded] - q)
    actuator = (meta.get("scenario") or {}).get("actuator") or {}
    return {
        "peak_torque_cmd": float(np.abs(cmd).max()),
        "saturated_fraction": 0.0 if cmd is tau else float(np.mean(np.any(cmd != tau, axis=1))),
        "actuator_limits": [k for k in metrics.ACTUATOR_LIMITS if actuator.get(k) is not None],
        "velocity_limit_violations": int(np.sum(np.any(speed > velocity, axis=1))),
        "worst_velocity_ratio": float((speed / velocity).max()) if finite_v.any() else None,
        "position_limit_violations": int(np.sum(np.any(excess > 0, axis=1))),
        "worst_position_excess": float(max(excess.max(), 0.0)) if bounded.any() else 0.0,
        "worst_torque_ratio": float((np.abs(cmd[:, finite_e]) / effort[finite_e]).max())
        if finite_e.any()
        else None,
    }


def _plain_worst_applied(run: Run) -> float | None:
    effort = metrics._limit(run.meta, "effort", run.dq.shape[1])
    finite = np.isfinite(effort)
    if not finite.any():
        return None
    return float((np.abs(run.tau[:, finite]) / effort[finite]).max())


def _plain_command_excess(
    tau_cmd: np.ndarray, limit: np.ndarray, ts: float, ratio_max: float
) -> tuple[float | None, float, bool]:
    finite_rows = np.all(np.isfinite(tau_cmd), axis=1)
    nonfinite = not bool(finite_rows.all())
    bounded = np.isfinite(limit)
    over = ~finite_rows
    ratio: float | None = None
    if bounded.any():
        relative = np.abs(tau_cmd[:, bounded]) / limit[bounded]
        over = over | np.any(relative > ratio_max, axis=1)
        ratio = math.inf if nonfinite else float(relative.max())
    elif nonfinite:
        ratio = math.inf
    return ratio, float(np.count_nonzero(over) * ts), nonfinite


def _plain_chatter_amplitude(tau: np.ndarray, ts: float, cutoff: float) -> np.ndarray:
    rows, joints = tau.shape
    if rows < 3 or not cutoff < 0.5 / ts:
        return np.zeros(joints)
    period = rows - 1
    ramp = np.arange(period) / period
    detrended = tau[:-1] - tau[0] - np.outer(ramp, tau[-1] - tau[0])
    power = np.abs(np.fft.rfft(detrended, axis=0)) ** 2
    freq = np.fft.rfftfreq(period, ts)
    weight = np.where(freq > cutoff, 2.0, 0.0)
    if period % 2 == 0:
        weight[-1] *= 0.5
    return np.sqrt(weight @ power) / period


def _limited_run(rows: int, joints: int, seed: int, actuator: bool) -> Run:
    """A run of random q, dq, tau (and a command the chain changed at some instants) with
    URDF limits that some samples pass, one joint without each limit, one of effort 0."""
    rng = np.random.default_rng(seed)
    arrays = {
        name: rng.normal(size=(rows, joints)) * rng.choice([1e-3, 1.0, 30.0], joints)
        for name in ("q", "dq", "tau", "x", "dx", "xd", "dxd", "e", "eps")
    }
    arrays["q"][rows // 3] = 0.0
    if actuator:
        cmd = arrays["tau"].copy()
        changed = rng.random(rows) < 0.2
        cmd[changed] *= 1.5
        arrays["tau_cmd"] = cmd
    arrays.update(t=np.arange(rows) * 1e-3, bound_lo=-np.ones((rows, joints)),
                  bound_hi=np.ones((rows, joints)))  # fmt: skip
    limit = [float(v) for v in rng.uniform(0.5, 40.0, joints)]
    none: list[float | None] = [None]
    limits = {
        "lower": [-v for v in limit[:-1]] + none,
        "upper": none + limit[1:],
        "velocity": none * (joints > 1) + limit[joints > 1 :],
        "effort": [0.0, *limit[1:]],
    }
    meta = {"controller": "x", "control_period": 1e-3, "joint_limits": limits,
            "scenario": {"funnel": {"T": 0.5}, "actuator": {"torque_limit": 5.0}}}  # fmt: skip
    return Run(arrays, meta)


def _same_peaks(run: Run) -> None:
    """The summary's peak torques, its feasibility's and the worst applied ratio from the
    shared per-joint peaks, as numpy's max of |tau| has them."""
    tau = run.tau
    summary = metrics.summarize(run)
    assert repr(summary["peak_torque"]) == repr(float(np.abs(tau).max()))
    plain = [float(np.abs(column).max()) for column in tau.T]
    assert repr(summary["peak_torque_per_joint"]) == repr(plain)
    peaks = metrics._torque_peaks(tau)
    alone = metrics._worst_applied_torque_ratio(run, peaks)
    assert repr(alone) == repr(_plain_worst_applied(run))
    assert repr(metrics.feasibility(run)) == repr(
        {k: summary[k] for k in metrics.FeasibilityMetrics.__annotations__}  # type: ignore[literal-required]
    )


@pytest.mark.parametrize("joints", [1, 2, 3, 4, 6, 7, 9])
@pytest.mark.parametrize("actuator", [False, True])
@pytest.mark.filterwarnings("ignore:divide by zero")  # the effort 0: as numpy divides
def test_limit_pieces_equal_their_plain_forms(joints: int, actuator: bool) -> None:
    run = _limited_run(3001, joints, joints + 10 * actuator, actuator)
    assert repr(metrics.limit_metrics(run)) == repr(_plain_limit_metrics(run))
    assert repr(metrics._worst_applied_torque_ratio(run)) == repr(_plain_worst_applied(run))
    _same_peaks(run)
    cmd = run.arrays.get("tau_cmd", run.tau)
    for limit in (np.full(joints, np.inf), np.linspace(0.1, 3.0, joints)):
        limit[0] = np.inf
        got = metrics.command_excess(cmd, limit, 1e-3, 2.0)
        assert repr(got) == repr(_plain_command_excess(cmd, limit, 1e-3, 2.0))
    for rows in (3001, 3002, 2):
        tau = run.tau[:rows]
        got = metrics.chatter_amplitude(tau, 1e-3, 100.0).tobytes()
        assert got == _plain_chatter_amplitude(tau, 1e-3, 100.0).tobytes()


@pytest.mark.parametrize("joints", [1, 2, 3, 4, 5, 8])
def test_across_equals_numpys_row_reduction(joints: int) -> None:
    rng = np.random.default_rng(joints)
    flags = rng.random((1001, joints)) < 0.1
    for ufunc in (np.logical_or, np.logical_and):
        assert metrics.across(ufunc, flags).tobytes() == ufunc.reduce(flags, axis=1).tobytes()
    strided = np.asfortranarray(flags)
    assert metrics.across(np.logical_or, strided).tobytes() == np.any(flags, axis=1).tobytes()


def test_the_limit_pieces_equal_their_plain_forms_on_simulated_runs() -> None:
    scenario = apply_overrides(
        paper_scenario(), ["timing.duration=0.3", "actuator.torque_limit=60"]
    )
    for controller in ("fttpnn", "pid"):
        run = simulate(scenario, controller)
        assert "tau_cmd" in run.arrays and run.meta["joint_limits"]["velocity"]
        assert repr(metrics.limit_metrics(run)) == repr(_plain_limit_metrics(run))
        assert repr(metrics._worst_applied_torque_ratio(run)) == repr(_plain_worst_applied(run))
        _same_peaks(run)
        got = metrics.chatter_amplitude(run.tau, run.control_period, 1000.0).tobytes()
        assert got == _plain_chatter_amplitude(run.tau, run.control_period, 1000.0).tobytes()


def _plain_chatter_hz(tau: np.ndarray, duration: float, deadband: Any = 0.0) -> float:
    if duration <= 0:
        return 0.0
    worst = 0
    limits = np.broadcast_to(np.asarray(deadband, dtype=float), tau.shape[1:])
    for column, limit in zip(tau.T, limits, strict=True):
        signs = np.sign(column[~(np.abs(column) <= limit)])
        signs = signs[signs != 0]
        worst = max(worst, int(np.count_nonzero(signs[1:] != signs[:-1])))
    return worst / duration


@pytest.mark.parametrize("joints", [1, 2, 3, 7])
def test_chatter_hz_equals_its_plain_form(joints: int) -> None:
    """Zeros, -0.0, values at the deadband, NaN, per-joint and negative deadbands."""
    rng = np.random.default_rng(joints)
    tau = rng.normal(size=(2001, joints)) * rng.choice([1e-12, 1e-3, 1.0], (2001, joints))
    tau[::5] = 0.0
    tau[1::7] = -0.0
    tau[2::11] = 1e-3
    tau[3::13] = -1e-3
    with_nan = tau.copy()
    with_nan[100, 0] = np.nan
    deadbands = (0.0, 1e-3, -1.0, np.linspace(0.0, 2e-3, joints), np.full(joints, np.nan))
    for values in (tau, with_nan):
        for deadband in deadbands:
            got = metrics.chatter_hz(values, 2.0, deadband)
            assert repr(got) == repr(_plain_chatter_hz(values, 2.0, deadband))
