"""Metrics on synthetic runs with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from fttpnn_pin.sim.metrics import settling_time, summarize
from fttpnn_pin.sim.results import REQUIRED_ARRAYS, Run


def _run(e: np.ndarray, ts: float = 0.01, bound: float = 0.1) -> Run:
    n = e.shape[0]
    arrays = {k: np.zeros((n, 2)) for k in REQUIRED_ARRAYS}
    arrays.update(
        t=np.arange(n) * ts,
        e=e,
        bound_lo=-bound * np.ones((n, 2)),
        bound_hi=bound * np.ones((n, 2)),
    )
    arrays["tau"] = np.column_stack([np.arange(n, dtype=float), -2.0 * np.ones(n)])
    meta = {"controller": "x", "control_period": ts, "scenario": {"funnel": {"T": 0.5}}}
    return Run(arrays, meta)


def test_settling_time() -> None:
    t = np.arange(5.0)
    assert settling_time(t, np.array([1, 0.01, 1, 0.01, 0.01]), 0.03) == 3.0
    assert settling_time(t, np.array([0.01] * 5), 0.03) == 0.0
    assert settling_time(t, np.array([0.01, 0.01, 0.01, 0.01, 0.05]), 0.03) is None


def test_summary_numbers() -> None:
    e = np.zeros((101, 2))
    e[:20, 0] = 0.2  # outside the 0.1 funnel for 20 samples, from t = 0
    e[60, 1] = -0.05  # inside the funnel, outside the 0.03 band, after T = 0.5 s
    s = summarize(_run(e))
    assert s["settling_time"] == pytest.approx(0.61)
    assert s["max_abs_error_after_T"] == pytest.approx(0.05)
    assert s["funnel_violations"] == 20 and s["first_violation_time"] == 0.0
    assert s["time_outside_funnel"] == pytest.approx(0.2)
    assert s["iae"] == pytest.approx((20 * 0.2 + 0.05) * 0.01)
    assert s["peak_torque"] == 100.0 and s["peak_torque_per_joint"] == [100.0, 2.0]
    assert s["rms_torque_per_joint"][1] == pytest.approx(2.0)
    assert s["estimate_errors_after_T"] is None
    assert s["rms_error"] == pytest.approx(np.sqrt((20 * 0.04 + 0.0025) / 101))


def test_estimate_errors() -> None:
    run = _run(np.zeros((11, 2)))
    tm = np.linspace(0, 0.1, 11)
    true = np.ones((11, 2, 2))
    arrays = dict(
        run.arrays,
        t_model=tm,
        Hx_true=true,
        Hx_hat=1.1 * true,
        Cx_true=true,
        Cx_hat=true,
        gx_true=np.ones((11, 2)),
        gx_hat=np.zeros((11, 2)),
    )
    s = summarize(Run(arrays, run.meta), preset_time=0.05)
    assert s["estimate_errors_after_T"] == pytest.approx({"Hx": 0.1, "Cx": 0.0, "gx": 1.0})


def test_summary_carries_feasibility_of_a_run_without_limits() -> None:
    # the synthetic run: joint 1's torque ramps 0..100 N m (never a sign change), joint 2
    # holds -2 N m, dq = 0, and the meta names no URDF limits (as the paper's arm)
    s = summarize(_run(np.zeros((101, 2))))
    assert s["chatter_hz"] == 0.0 and s["energy"] == 0.0
    assert s["torque_rate_peak"] == pytest.approx(1.0 / 0.01)  # 1 N m per 10 ms period
    assert s["feasible"] is True and s["infeasible"] == []


def test_max_and_rms_of_the_error_norm_against_the_per_axis_max() -> None:
    """e = (0.03, 0.04) at one sample after T: ||e|| = 0.05, max_i |e_i| = 0.04."""
    e = np.zeros((101, 2))
    e[70] = (0.03, -0.04)
    e[10] = (0.036, 0.048)  # before T = 0.5 s: in the whole run's max only; ||.|| = 0.06
    s = summarize(_run(e))
    assert s["max_abs_error_after_T"] == pytest.approx(0.04)
    assert s["max_error_norm_after_T"] == pytest.approx(0.05)
    assert s["max_abs_error"] == pytest.approx(0.048)
    assert s["max_error_norm"] == pytest.approx(0.06)
    assert s["rms_error_after_T"] == pytest.approx(0.05 / np.sqrt(51))  # 51 samples t >= T
    assert s["actuator_limits"] == []  # the synthetic run names no actuator


def test_on_a_real_run_the_rms_is_below_the_max_of_the_same_norm() -> None:
    """Both Euclidean, so RMS <= max over any window; the per-axis max is at most the norm's
    and at least 1/sqrt(m) of it; the max is the run file's."""
    from fttpnn_pin import apply_overrides, paper_scenario, simulate

    sets = ["timing.duration=0.3", "actuator.torque_limit=1000"]
    run = simulate(apply_overrides(paper_scenario(), sets), "fttpnn")
    s = summarize(run, preset_time=0.1)
    norm = np.linalg.norm(run.e, axis=1)
    after = run.t >= 0.1
    assert s["max_error_norm"] == pytest.approx(norm.max(), rel=1e-14)
    assert s["max_error_norm_after_T"] == pytest.approx(norm[after].max(), rel=1e-14)
    for window in ("", "_after_T"):
        rms, top = s[f"rms_error{window}"], s[f"max_error_norm{window}"]
        assert rms <= top
        assert top / np.sqrt(2) <= s[f"max_abs_error{window}"] <= top
    assert s["actuator_limits"] == ["torque_limit"]


def test_a_pose_task_splits_the_norms_into_position_and_orientation() -> None:
    n = 11
    e = np.zeros((n, 6))
    e[8, :3] = (0.01, 0.02, 0.02)  # ||.|| = 0.03
    e[9, 3:] = (0.0, 0.3, 0.4)  # ||.|| = 0.5 rad
    arrays = {k: np.zeros((n, 6)) for k in REQUIRED_ARRAYS}
    arrays.update(t=np.arange(n) * 0.1, e=e, bound_lo=-np.ones((n, 6)), bound_hi=np.ones((n, 6)),
                  tau=np.ones((n, 6)))  # fmt: skip
    meta = {"controller": "x", "control_period": 0.1, "task": "pose",
            "scenario": {"funnel": {"T": 0.5}, "actuator": {"rate_limit": 5.0}}}  # fmt: skip
    s = summarize(Run(arrays, meta))
    assert s["max_error_norm_after_T"] == pytest.approx(0.03)
    assert s["max_abs_error_after_T"] == pytest.approx(0.02)
    assert s["max_rot_error_norm_after_T"] == pytest.approx(0.5)
    assert s["max_abs_rot_error_after_T"] == pytest.approx(0.4)
    assert s["rms_rot_error_after_T"] == pytest.approx(0.5 / np.sqrt(6))
    assert s["actuator_limits"] == ["rate_limit"]


@pytest.mark.parametrize(
    ("actuator", "listed"),
    [
        ({"torque_limit": "urdf", "armature": 0.1}, ["torque_limit"]),
        ({"stall_torque": 2.0, "no_load_speed": 5.0}, ["stall_torque"]),
        ({"bandwidth": 50.0, "rate_limit": 1e3}, ["rate_limit", "bandwidth"]),
        ({"friction": 0.1, "viscous": 0.2, "armature": 0.1}, []),  # the plant, not the torque
    ],
)
def test_actuator_limits_name_the_stages_that_can_change_the_torque(actuator, listed) -> None:
    run = _run(np.zeros((11, 2)))
    meta = {**run.meta, "scenario": {**run.meta["scenario"], "actuator": actuator}}
    assert summarize(Run(run.arrays, meta))["actuator_limits"] == listed


@pytest.mark.parametrize("rows", [1, 2, 8193, 20001])
@pytest.mark.parametrize("joints", [1, 2, 6])
def test_rms_per_joint_is_numpy_s_own_mean_to_the_bit(rows: int, joints: int) -> None:
    """Issue 34: the summary's RMS torque by a running sum down the rows is numpy's
    ``sqrt(mean(tau**2, axis=0))`` bit for bit, C-ordered or not, one joint or many."""
    from fttpnn_pin.sim.metrics import rms_per_joint

    rng = np.random.default_rng(rows * 10 + joints)
    tau = rng.standard_normal((rows, joints)) * 10.0 ** rng.uniform(-6, 6, joints)
    for layout in (tau, np.asfortranarray(tau), tau[::-1]):
        assert rms_per_joint(layout).tobytes() == np.sqrt(np.mean(layout**2, axis=0)).tobytes()
