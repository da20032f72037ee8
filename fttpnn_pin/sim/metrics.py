"""Metrics of a run, the numbers behind the paper's claims (Sections 3.1 and 4).

All errors are e = x_d - x at the control instants. ``band`` is the paper's 0.03 (claim 2),
``T`` the funnel's preset time (claim 1).
"""

from __future__ import annotations

import math
from typing import Any, TypedDict

import numpy as np

from ..errors import SimulationDiverged
from ..scenario.core import Scenario
from .results import Run

__all__ = [
    "BAND",
    "Divergence",
    "EstimateErrors",
    "RunSummary",
    "limit_metrics",
    "scenario_divergence",
    "settling_time",
    "summarize",
]

BAND = 0.03
"""The steady-state error bound of Section 3.1, condition (2) [m]."""


class EstimateErrors(TypedDict):
    """Relative RMS error of each network estimate after T, ||hat - true|| / ||true|| [-]."""

    Hx: float
    Cx: float
    gx: float


class LimitMetrics(TypedDict):
    """The limit part of :class:`RunSummary` (:func:`limit_metrics`)."""

    peak_torque_cmd: float
    saturated_fraction: float
    velocity_limit_violations: int
    worst_velocity_ratio: float | None
    position_limit_violations: int
    worst_position_excess: float
    worst_torque_ratio: float | None


class RunSummary(LimitMetrics):
    """What ``summary.json`` holds for a finished run (see :func:`summarize`); the limit
    metrics come from :class:`LimitMetrics`."""

    controller: str
    band: float
    preset_time: float
    duration: float
    control_period: float
    settling_time: float | None
    max_abs_error: float
    max_abs_error_after_T: float | None
    rms_error: float
    rms_error_after_T: float | None
    iae: float
    peak_torque: float
    peak_torque_per_joint: list[float]
    rms_torque_per_joint: list[float]
    funnel_violations: int
    time_outside_funnel: float
    first_violation_time: float | None
    estimate_errors_after_T: EstimateErrors | None


def _limit(meta: dict[str, Any], key: str, n: int) -> np.ndarray:
    """A per-joint limit vector from a run's meta (inf where there is none, or none saved)."""
    values = (meta.get("joint_limits") or {}).get(key)
    if not values:
        return np.full(n, np.inf if key != "lower" else -np.inf)
    absent = -np.inf if key == "lower" else np.inf
    return np.array([absent if v is None else float(v) for v in values])


def limit_metrics(run: Run) -> LimitMetrics:
    """The actuator's and the URDF's joint limits against the run (docs/robustness.md).

    Returns:
        ``peak_torque_cmd`` [N m]; ``saturated_fraction``: of the instants at which the plant
        got another torque than commanded [-]; ``velocity_limit_violations`` and
        ``position_limit_violations``: instants with some joint past its URDF limit;
        ``worst_velocity_ratio``: max |dq_i| / limit_i (None without limits); the
        ``worst_position_excess`` past a limit [rad]; ``worst_torque_ratio``: the largest
        commanded |tau_i| over the URDF effort limit (None without limits).
    """
    n = run.q.shape[1]
    tau = run.tau
    cmd = run.arrays.get("tau_cmd", tau)
    meta = run.meta
    velocity, effort = _limit(meta, "velocity", n), _limit(meta, "effort", n)
    lower, upper = _limit(meta, "lower", n), _limit(meta, "upper", n)
    speed = np.abs(run.dq)
    excess = np.maximum(run.q - upper, lower - run.q)
    finite_v, finite_e = np.isfinite(velocity), np.isfinite(effort)
    return LimitMetrics(
        peak_torque_cmd=float(np.abs(cmd).max()),
        saturated_fraction=float(np.mean(np.any(cmd != tau, axis=1))),
        velocity_limit_violations=int(np.sum(np.any(speed > velocity, axis=1))),
        worst_velocity_ratio=float((speed[:, finite_v] / velocity[finite_v]).max())
        if finite_v.any()
        else None,
        position_limit_violations=int(np.sum(np.any(excess > 0, axis=1))),
        worst_position_excess=float(max(excess.max(), 0.0)),
        worst_torque_ratio=float((np.abs(cmd[:, finite_e]) / effort[finite_e]).max())
        if finite_e.any()
        else None,
    )


class Divergence(TypedDict):
    """Where and why a run stopped (see :class:`~fttpnn_pin.errors.SimulationDiverged`)."""

    time: float
    step: int
    reason: str
    hint: str


def scenario_divergence(
    scenario: Scenario, controller: str, exc: SimulationDiverged
) -> dict[str, Any]:
    """The ``summary.json`` of a run that diverged: what it was, and ``diverged``.

    A divergence is a result: in ``compare``, ``reproduce`` and studies the run's folder holds
    this summary (and no ``run.npz``); every metric is absent.
    """
    timing = scenario.timing
    return {
        "controller": controller,
        "control_period": timing.control_period,
        "plant_substeps": timing.plant_substeps,
        "duration": timing.duration,
        "preset_time": scenario.funnel.T,
        "diverged": Divergence(time=exc.time, step=exc.step, reason=exc.reason, hint=exc.hint),
    }


def settling_time(t: np.ndarray, err_inf: np.ndarray, band: float) -> float | None:
    """First instant after which max_i |e_i| stays below ``band`` for the rest of the run.

    Args:
        t: instants [s].
        err_inf: max_i |e_i(t_k)| [m].
        band: the band [m].

    Returns:
        the settling time [s], or None when the last sample is still outside the band.
    """
    outside = np.flatnonzero(~(err_inf < band))
    if outside.size == 0:
        return float(t[0])
    last = outside[-1]
    return None if last + 1 >= t.size else float(t[last + 1])


def _estimate_errors(run: Run, after: float) -> EstimateErrors | None:
    if "Hx_hat" not in run:
        return None
    sel = run["t_model"] >= after
    if not np.any(sel):
        return None
    out: dict[str, float] = {}
    for name in ("Hx", "Cx", "gx"):
        est, true = run[f"{name}_hat"][sel], run[f"{name}_true"][sel]
        axes = tuple(range(1, est.ndim))
        num = np.sqrt(np.mean(np.sum((est - true) ** 2, axis=axes)))
        den = np.sqrt(np.mean(np.sum(true**2, axis=axes)))
        out[name] = float(num / den) if den > 0 else math.nan
    return EstimateErrors(Hx=out["Hx"], Cx=out["Cx"], gx=out["gx"])


def summarize(run: Run, band: float | None = None, preset_time: float | None = None) -> RunSummary:
    """The summary written as ``summary.json``.

    Args:
        run: a finished run.
        band: steady-state band [m]; default: the scenario's ``evaluation.band`` (0.03).
        preset_time: T [s]; default: the run's funnel T.

    Returns:
        settling time into ``band`` [s] (None if never), max |e| after T [m], RMS of ||e||
        over the run and after T [m], IAE = int sum_i |e_i| dt [m s], peak and RMS torque per
        joint [N m], funnel violations (samples with e outside (13): count, first time [s],
        and count x Ts [s], which does not depend on the period), and the networks'
        relative RMS estimate errors after T (FTTP-NN only).
    """
    t, e, tau = run.t, run.e, run.tau
    scenario = run.meta["scenario"]
    T = float(scenario["funnel"]["T"]) if preset_time is None else preset_time
    if band is None:
        band = float(scenario.get("evaluation", {}).get("band", BAND))
    ts = run.control_period
    err_inf = np.max(np.abs(e), axis=1)
    after = t >= T
    norm2 = np.sum(e**2, axis=1)
    outside = np.any((e <= run.bound_lo) | (e >= run.bound_hi), axis=1)
    first = float(t[np.argmax(outside)]) if outside.any() else None
    return RunSummary(
        controller=run.controller,
        band=band,
        preset_time=T,
        duration=float(t[-1]),
        control_period=ts,
        settling_time=settling_time(t, err_inf, band),
        max_abs_error=float(err_inf.max()),
        max_abs_error_after_T=float(err_inf[after].max()) if after.any() else None,
        rms_error=float(np.sqrt(norm2.mean())),
        rms_error_after_T=float(np.sqrt(norm2[after].mean())) if after.any() else None,
        iae=float(np.sum(np.abs(e[:-1])) * ts),
        peak_torque=float(np.abs(tau).max()),  # the applied torque (after the actuator)
        peak_torque_per_joint=np.abs(tau).max(axis=0).tolist(),
        rms_torque_per_joint=np.sqrt(np.mean(tau**2, axis=0)).tolist(),
        funnel_violations=int(outside.sum()),
        time_outside_funnel=float(outside.sum() * ts),
        first_violation_time=first,
        estimate_errors_after_T=_estimate_errors(run, T),
        **limit_metrics(run),
    )
