"""The claims code on synthetic summaries (one set that holds, one that fails) and runs."""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
import pytest

from fttpnn_pin.paper import ESTIMATE_TOL, evaluate_claims
from fttpnn_pin.sim.results import Run
from fttpnn_pin.study import TORQUE_FACTOR, VERDICTS, Claim, reduce_run

ETA = ((0.75, "eta0.75"), (1.0, "fttpnn"), (1.5, "eta1.5"))
TS = ((0.5, "T0.5"), (1.0, "fttpnn"), (2.0, "T2"))


def _summary(**changes: Any) -> dict[str, Any]:
    base: dict[str, Any] = {
        "controller": "fttpnn",
        "duration": 10.0,
        "preset_time": 1.0,
        "diverged": None,
        "settling_time": 0.25,
        "max_abs_error_after_T": 1e-3,
        "max_error_norm_after_T": 1.2e-3,
        "rms_error_after_T": 5e-4,
        "iae": 0.06,
        "funnel_violations": 0,
        "first_violation_time": None,
        "peak_torque": 5e4,
        "estimate_errors_after_T": {"Hx": 0.05, "Cx": 0.08, "gx": 0.02},
        "extra": {
            "velocity_rms_error_after_T": 0.01,
            "torque_fall_time": 0.3,
            "torque_crest_after_T": 3.0,
            "torque_peak_time": 0.004,
            "bound_at_first_violation": None,
            "fraction_outside_after_T": 0.0,
        },
    }
    extra = changes.pop("extra", {})
    base.update(changes)
    base["extra"] = {**base["extra"], **extra}
    return base


def _baseline(name: str, first: float | None, **changes: Any) -> dict[str, Any]:
    return _summary(
        controller=name,
        settling_time=1.3,
        max_abs_error_after_T=0.05,
        max_error_norm_after_T=0.06,
        rms_error_after_T=0.01,
        first_violation_time=first,
        funnel_violations=0 if first is None else 100,
        estimate_errors_after_T=None,
        extra={
            "velocity_rms_error_after_T": 0.08,
            "bound_at_first_violation": None if first is None else 0.05,
            "fraction_outside_after_T": 0.1,
        },
        **changes,
    )


def good() -> dict[str, dict[str, Any]]:
    """Every claim holds: the sweeps move settling time and IAE monotonically."""
    runs = {
        "fttpnn": _summary(),
        "pid": _baseline("pid", 0.76),
        "robust": _baseline("robust", 0.73),
    }
    runs["eta0.75"] = _summary(settling_time=0.2, iae=0.05)
    runs["eta1.5"] = _summary(settling_time=0.3, iae=0.07)
    runs["T0.5"] = _summary(preset_time=0.5, settling_time=0.15, iae=0.04)
    runs["T2"] = _summary(preset_time=2.0, settling_time=0.6, iae=0.09)
    return runs


def bad() -> dict[str, dict[str, Any]]:
    """Every claim fails."""
    runs = good()
    runs["fttpnn"] = _summary(
        settling_time=None,
        max_abs_error_after_T=0.08,
        max_error_norm_after_T=0.09,
        rms_error_after_T=0.05,
        iae=0.06,
        funnel_violations=12,
        first_violation_time=0.5,
        estimate_errors_after_T={"Hx": 3.5, "Cx": 2.0, "gx": 0.4},
        extra={
            "velocity_rms_error_after_T": 0.2,
            "torque_fall_time": 1.0,
            "torque_crest_after_T": 40.0,
        },
    )
    runs["pid"] = _baseline("pid", None)
    runs["robust"] = _baseline("robust", 2.5)
    for name in ("eta0.75", "eta1.5", "T0.5", "T2"):
        runs[name]["settling_time"] = runs["fttpnn"]["settling_time"]
        runs[name]["iae"] = 0.06  # no spread at all
    return runs


def _by_start(claims: list[Claim]) -> dict[str, Claim]:
    return {c.claim.split(" ")[0] + " " + c.where: c for c in claims}


def test_every_claim_holds_on_the_good_set() -> None:
    claims = evaluate_claims(good(), ETA, TS)
    assert len(claims) == 10
    assert [c.verdict for c in claims] == ["holds"] * 10, [(c.claim, c.measured) for c in claims]


def test_every_claim_fails_on_the_bad_set() -> None:
    claims = evaluate_claims(bad(), ETA, TS)
    assert [c.verdict for c in claims] == ["does not hold"] * 10, [
        (c.claim, c.verdict, c.measured) for c in claims
    ]


def test_measured_text_carries_the_numbers() -> None:
    claims = evaluate_claims(good(), ETA, TS)
    settle, steady, _inside, _better, _vel, exceed, torque, est, eta, _T = claims
    assert "0.25 s" in settle.measured and "T = 1 s" in settle.measured
    assert "0.001 m" in steady.measured
    assert "0.76 s" in exceed.measured and "0.73 s" in exceed.measured
    assert f"{TORQUE_FACTOR:g} x steady RMS from t = 0.3 s" in torque.measured
    assert "Hx 5 %" in est.measured and "gx 2 %" in est.measured
    assert "settle [s] [0.2, 0.25, 0.3] (monotone" in eta.measured
    assert "max ||e|| t>=T [m] [0.0012, 0.0012, 0.0012]" in eta.measured


def test_mixed_results_are_partly() -> None:
    runs = good()
    runs["pid"] = _baseline("pid", None)  # PID never leaves, robust does
    runs["fttpnn"]["estimate_errors_after_T"] = {"Hx": 2.0, "Cx": 1.0, "gx": ESTIMATE_TOL / 2}
    runs["fttpnn"]["extra"]["torque_crest_after_T"] = 2 * TORQUE_FACTOR  # quick, not stable
    runs["T2"]["funnel_violations"] = 3  # a sweep member leaves, the paper run does not
    claims = _by_start(evaluate_claims(runs, ETA, TS))
    assert claims["PID Sec. 4 (Fig. 3)"].verdict == "partly"
    assert claims["The Sec. 4, Fig. 6"].verdict == "partly"
    assert claims["FTTP-NN Sec. 4, Fig. 8"].verdict == "partly"
    assert claims["FTTP-NN Sec. 3.1 (3), Sec. 4, Fig. 9"].verdict == "partly"


def test_a_diverged_sweep_member_caps_the_trend_at_partly() -> None:
    runs = good()
    runs["eta2"] = _summary(settling_time=0.35, iae=0.08)
    runs["eta0.75"] = {
        "diverged": {"time": 0.0017, "step": 34, "reason": "|tau| too big"},
        "duration": 10.0,
        "preset_time": 1.0,
    }
    sweep = (*ETA, (2.0, "eta2"))
    eta = evaluate_claims(runs, sweep, TS)[8]
    assert eta.verdict == "partly"
    assert "eta = 0.75: diverged at t = 0.0017 s" in eta.measured
    # With only two members left there is no trend to judge.
    assert evaluate_claims(runs, ETA, TS)[8].verdict == "not measured"


def test_a_diverged_paper_run_fails_what_depends_on_it() -> None:
    runs = good()
    runs["fttpnn"] = {
        "diverged": {"time": 0.76, "step": 7600, "reason": "x"},
        "duration": 10.0,
        "preset_time": 1.0,
    }
    verdicts = [c.verdict for c in evaluate_claims(runs, ETA, TS)]
    assert verdicts[:5] == ["does not hold"] * 5
    assert all(v in VERDICTS for v in verdicts)


def test_runs_shorter_than_T_are_not_measured() -> None:
    runs = copy.deepcopy(good())
    for s in runs.values():
        s["duration"] = 0.3
        s["first_violation_time"] = None
    verdicts = [c.verdict for c in evaluate_claims(runs, ETA, TS)]
    # Only "inside the bounds at all times" can be judged on a short run.
    assert verdicts.count("not measured") == 9 and verdicts[2] == "holds"


def _synthetic_run(T: float = 1.0) -> Run:
    t = np.arange(0, 2.0 + 1e-9, 1e-3)
    n = t.size
    steady = np.column_stack([20 + 5 * np.sin(t), 3 * np.cos(t)])
    tau = steady.copy()
    tau[t < 0.3] = 5000.0  # the initial peak, gone at 0.3 s
    beta = np.where(t < T, 1.0 - 0.97 * t / T, 0.03)
    e = np.column_stack([0.5 * np.exp(-5 * t), np.zeros(n)])
    e[t >= 1.5, 0] = 0.04  # leaves the funnel at 1.5 s
    dxd = np.column_stack([np.cos(t), np.sin(t)])
    dx = dxd - 0.01
    arrays = {
        "t": t,
        "q": np.zeros((n, 2)),
        "dq": np.zeros((n, 2)),
        "tau": tau,
        "x": np.zeros((n, 2)),
        "dx": dx,
        "xd": np.zeros((n, 2)),
        "dxd": dxd,
        "e": e,
        "bound_lo": -np.repeat(beta[:, None], 2, 1),
        "bound_hi": np.repeat(beta[:, None], 2, 1),
        "eps": np.zeros((n, 2)),
    }
    return Run(
        arrays=arrays,
        meta={"controller": "fttpnn", "control_period": 1e-3, "scenario": {"funnel": {"T": T}}},
    )


def test_reduce_run_measures_fall_time_crest_velocity_and_exit() -> None:
    out = reduce_run(_synthetic_run())
    assert out["torque_fall_time"] == pytest.approx(0.3, abs=1.5e-3)
    assert out["torque_peak_time"] == 0.0
    # After T = 1 s: joint 1 is 20 + 5 sin t, joint 2 is 3 cos t (it crosses zero: the larger
    # crest factor).
    s = np.linspace(1.0, 2.0, 1001)
    j2 = 3 * np.cos(s)
    assert out["torque_crest_after_T"] == pytest.approx(np.abs(j2).max() / np.sqrt(np.mean(j2**2)))
    assert out["velocity_rms_error_after_T"] == pytest.approx(math.sqrt(2) * 0.01)
    assert out["velocity_max_error_after_T"] == pytest.approx(0.01)
    assert out["bound_at_first_violation"] == pytest.approx(0.03)
    assert out["fraction_outside_after_T"] == pytest.approx(0.5, abs=2e-3)


def test_reduce_run_of_a_run_shorter_than_T_leaves_after_T_numbers_empty() -> None:
    out = reduce_run(_synthetic_run(T=5.0))
    assert out["torque_fall_time"] is None and out["velocity_rms_error_after_T"] is None
    assert out["torque_peak_time"] == 0.0


# --- each rule's threshold, approached from both sides ----------------------------------


def _verdict(runs: dict[str, dict[str, Any]], start: str) -> str:
    (claim,) = [c for c in evaluate_claims(runs, ETA, TS) if c.claim.startswith(start)]
    return claim.verdict


@pytest.mark.parametrize(
    ("settle", "verdict"), [(0.999, "holds"), (1.0, "does not hold"), (1.001, "does not hold")]
)
def test_settling_threshold_is_strictly_below_T(settle: float, verdict: str) -> None:
    runs = good()
    runs["fttpnn"]["settling_time"] = settle
    assert _verdict(runs, "Settling time") == verdict


def test_accuracy_is_judged_by_the_norm_the_band_per_axis() -> None:
    """'More accurately' compares max ||e|| (the tables' Euclidean max); the band of
    Sec. 3.1 (2) bounds each axis: a norm above 0.03 with every axis below still holds."""
    runs = good()
    runs["fttpnn"]["max_error_norm_after_T"] = 0.07  # above the baselines' 0.06
    runs["fttpnn"]["max_abs_error_after_T"] = 0.029  # below the band, below theirs
    better = _verdict(runs, "FTTP-NN tracks faster")
    assert better == "partly" and _verdict(runs, "Steady-state tracking error") == "holds"
    text = next(c.measured for c in evaluate_claims(runs, ETA, TS) if c.claim.startswith("Set"))
    assert text.startswith("into max_i |e_i| < 0.03 m")


@pytest.mark.parametrize(
    ("error", "verdict"), [(0.0299, "holds"), (0.03, "does not hold"), (0.0301, "does not hold")]
)
def test_steady_error_threshold_is_strictly_below_the_band(error: float, verdict: str) -> None:
    runs = good()
    runs["fttpnn"]["max_abs_error_after_T"] = error
    assert _verdict(runs, "Steady-state tracking error") == verdict


@pytest.mark.parametrize(("violations", "verdict"), [(0, "holds"), (1, "does not hold")])
def test_one_sample_outside_the_funnel_breaks_the_bounds_claim(
    violations: int, verdict: str
) -> None:
    runs = good()
    runs["fttpnn"]["funnel_violations"] = violations
    runs["fttpnn"]["first_violation_time"] = None if violations == 0 else 0.5
    assert _verdict(runs, "FTTP-NN keeps the error inside") == verdict


@pytest.mark.parametrize(
    ("first", "verdict"), [(0.999, "holds"), (1.0, "partly"), (None, "partly")]
)
def test_baselines_must_leave_strictly_before_T(first: float | None, verdict: str) -> None:
    runs = good()
    runs["robust"] = _baseline("robust", first)
    assert _verdict(runs, "PID and robust control exceed") == verdict


@pytest.mark.parametrize(
    ("crest", "fall", "verdict"),
    [
        (TORQUE_FACTOR, 0.999, "holds"),
        (TORQUE_FACTOR * 1.0001, 0.999, "partly"),
        (TORQUE_FACTOR, 1.0, "partly"),
        (TORQUE_FACTOR * 2, 1.5, "does not hold"),
    ],
)
def test_torque_rule_boundaries(crest: float, fall: float, verdict: str) -> None:
    runs = good()
    runs["fttpnn"]["extra"].update(torque_crest_after_T=crest, torque_fall_time=fall)
    assert _verdict(runs, "FTTP-NN quickly reduces") == verdict


@pytest.mark.parametrize(
    ("worst", "verdict"),
    [(ESTIMATE_TOL * 0.999, "holds"), (ESTIMATE_TOL, "partly"), (ESTIMATE_TOL * 1.1, "partly")],
)
def test_estimate_tolerance_boundary(worst: float, verdict: str) -> None:
    runs = good()
    runs["fttpnn"]["estimate_errors_after_T"] = {"Hx": worst, "Cx": 0.01, "gx": 0.01}
    assert _verdict(runs, "The networks' estimates") == verdict


def _sweep_runs(settle: tuple[float, float, float], iae: tuple[float, float, float]) -> dict:
    runs = good()
    for (_, name), s, a in zip(ETA, settle, iae, strict=True):
        runs[name] = _summary(settling_time=s, iae=a)
    return runs


def test_monotone_sweep_under_the_spread_does_not_count_as_adjusted() -> None:
    # strictly monotone in both metrics, but by 4 % and 3 %: under SWEEP_SPREAD = 5 %
    runs = _sweep_runs((0.25, 0.255, 0.26), (0.060, 0.0605, 0.0618))
    assert _verdict(runs, "The preset boundary eta") == "does not hold"


@pytest.mark.parametrize(("top", "verdict"), [(0.25 * 1.0499, "partly"), (0.25 * 1.0501, "holds")])
def test_sweep_spread_boundary(top: float, verdict: str) -> None:
    # IAE moves by 20 % monotonically; settling time by just under / just over 5 %
    runs = _sweep_runs((0.25, 0.251, top), (0.05, 0.055, 0.06))
    assert _verdict(runs, "The preset boundary eta") == verdict


def test_a_spread_sweep_that_is_not_monotone_does_not_count() -> None:
    runs = _sweep_runs((0.25, 0.40, 0.30), (0.05, 0.09, 0.06))
    assert _verdict(runs, "The preset boundary eta") == "does not hold"
