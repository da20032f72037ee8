"""The summary's and reduce_run's faster forms give the numbers of their plain numpy forms to
the bit: each test holds the plain form (as it was written before the faster one) and
compares reprs (a float's repr is its bits) on synthetic and simulated runs."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from fttpnn_pin import apply_overrides, paper_scenario, simulate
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
