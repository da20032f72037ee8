"""The sampled-data loop: funnel held, run file re-integrates, determinism, divergence."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from fttpnn_pin.errors import ConfigError, FunnelViolationError, SimulationDiverged
from fttpnn_pin.scenario import apply_overrides, paper_scenario
from fttpnn_pin.sim.metrics import summarize
from fttpnn_pin.sim.results import load_run
from fttpnn_pin.sim.run import simulate


@pytest.fixture(scope="module")
def short_run():
    scenario = apply_overrides(paper_scenario(), ["timing.duration=0.4"])
    return simulate(scenario, "fttpnn")


def test_fttpnn_holds_the_funnel_and_converges(short_run) -> None:
    run = short_run
    e = run.e
    assert np.all((e > run.bound_lo) & (e < run.bound_hi))
    assert np.all(np.isfinite(run.eps))
    err = np.abs(e).max(axis=1)
    assert err[0] == pytest.approx(0.5)
    # claim 1 in miniature: into the 0.03 band well before T = 1 s
    s = summarize(run, preset_time=0.3)
    assert s["settling_time"] is not None and s["settling_time"] < 0.4
    assert s["funnel_violations"] == 0


def test_run_file_reintegrates(short_run, tmp_path) -> None:
    """Someone with only Pinocchio and run.npz lands on the next recorded state."""
    short_run.save(tmp_path)
    run = load_run(tmp_path / "run.npz")
    meta = run.meta
    assert meta["plant_integrator"] == "rk4"
    model = pin.buildModelFromUrdf(meta["urdf"])
    model.gravity.linear = np.array(meta["gravity"])
    data = model.createData()
    h = meta["control_period"] / meta["plant_substeps"]
    f = lambda q, v, tau: pin.aba(model, data, q, v, tau)  # noqa: E731
    for k in (0, 1, 17, 400, run.t.size - 2):
        q, v, tau = run.q[k], run.dq[k], run.tau[k]
        for _ in range(meta["plant_substeps"]):
            k1q, k1v = v, f(q, v, tau)
            k2q, k2v = v + h / 2 * k1v, f(q + h / 2 * k1q, v + h / 2 * k1v, tau)
            k3q, k3v = v + h / 2 * k2v, f(q + h / 2 * k2q, v + h / 2 * k2v, tau)
            k4q, k4v = v + h * k3v, f(q + h * k3q, v + h * k3v, tau)
            q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
            v = v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        assert np.allclose(q, run.q[k + 1], rtol=0, atol=1e-12)
        assert np.allclose(v, run.dq[k + 1], rtol=0, atol=1e-10)
    assert run.t[1] - run.t[0] == pytest.approx(meta["control_period"])


def test_meta_names_everything(short_run) -> None:
    meta = short_run.meta
    for key in (
        "controller",
        "control_period",
        "plant_substeps",
        "plant_integrator",
        "urdf",
        "tip_frame",
        "gravity",
        "workspace_rows",
        "scenario",
        "version",
    ):
        assert key in meta
    assert meta["gravity"] == [0.0, -9.8, 0.0]
    assert meta["workspace_rows"] == [0, 1]
    assert meta["scenario"]["fttpnn"]["K"] == 30.0


def test_same_scenario_same_bytes(tmp_path) -> None:
    scenario = apply_overrides(paper_scenario(), ["timing.duration=0.05"])
    a = simulate(scenario, "fttpnn").save(tmp_path / "a", {"x": 1})
    b = simulate(scenario, "fttpnn").save(tmp_path / "b", {"x": 1})
    assert a.read_bytes() == b.read_bytes()


def test_same_bytes_from_fresh_processes(tmp_path) -> None:
    """Two interpreters (different hash seeds, cold imports) write the same run and summary."""
    import os
    import subprocess
    import sys

    outs = []
    for seed in ("1", "2"):
        out = tmp_path / f"run{seed}"
        env = {**os.environ, "PYTHONHASHSEED": seed}
        command = [sys.executable, "-m", "fttpnn_pin", "compare", "--duration", "0.05"]
        proc = subprocess.run(
            [*command, "--out", str(out)], env=env, capture_output=True, text=True, timeout=600
        )
        assert proc.returncode == 0, proc.stderr
        outs.append(out)
    for name in ("fttpnn", "pid", "robust", "ctc"):
        for file in ("run.npz", "summary.json"):
            a, b = (o / name / file for o in outs)
            assert a.read_bytes() == b.read_bytes(), (name, file)


def test_plant_integration_is_converged() -> None:
    scenario = apply_overrides(paper_scenario(), ["timing.duration=0.3"])
    one = simulate(scenario, "fttpnn")
    two = simulate(apply_overrides(scenario, ["timing.plant_substeps=2"]), "fttpnn")
    assert np.max(np.abs(one.q - two.q)) < 1e-6


def test_divergence_stops_with_the_time(tmp_path) -> None:
    # 1 ms is far too slow a rate for the paper's stiff loop (measured.md)
    scenario = apply_overrides(
        paper_scenario(), ["timing.duration=1.0", "timing.control_period=1e-3"]
    )
    with pytest.raises(SimulationDiverged) as info:
        simulate(scenario, "fttpnn")
    assert 0 < info.value.time < 1.0
    assert "diverged at t =" in str(info.value)


def test_initial_error_outside_funnel_is_refused() -> None:
    scenario = apply_overrides(paper_scenario(), ["funnel.beta0=0.45", "funnel.beta_inf=0.03"])
    with pytest.raises(FunnelViolationError, match=r"beta0 > 0\.5"):
        simulate(scenario, "fttpnn")


def test_unknown_controller() -> None:
    with pytest.raises(ConfigError, match="unknown controller"):
        simulate(apply_overrides(paper_scenario(), ["timing.duration=0.01"]), "lqr")


@pytest.mark.parametrize("name", ["pid", "robust", "ctc"])
def test_baselines_run_on_the_same_scenario(name: str) -> None:
    run = simulate(apply_overrides(paper_scenario(), ["timing.duration=0.2"]), name)
    assert run.controller == name
    assert "Hx_hat" not in run
    assert run.Hx_true.shape[1:] == (2, 2)
    # the scenario's funnel is logged for every controller, for comparison
    assert np.all(run.bound_hi[:, 0] > 0)
    # each takes e(0) = 0.5 m down to 0.08-0.10 m in 0.2 s (measured); a sign error, a lost
    # gain or no torque at all leaves it at 0.5 m or more
    assert np.abs(run.e[0]).max() == pytest.approx(0.5)
    assert np.abs(run.e[-1]).max() < 0.15


def test_ctc_tracks_with_the_true_model() -> None:
    run = simulate(apply_overrides(paper_scenario(), ["timing.duration=1.0"]), "ctc")
    s = summarize(run, preset_time=0.8)
    assert s["max_abs_error_after_T"] < 1e-3


def test_payload_lands_on_the_plant_only() -> None:
    from fttpnn_pin.scenario.resolve import arm_for
    from fttpnn_pin.sim.plant import with_tip_mass

    scenario = apply_overrides(
        paper_scenario(), ["timing.duration=0.4", "payload.mass=0.5", "payload.time=0.2"]
    )
    run = simulate(scenario, "fttpnn")
    assert run.meta["plant_payload"] == {"mass": 0.5, "time": pytest.approx(0.2)}
    from fttpnn_pin.model.workspace import pinocchio_workspace_dynamics

    nominal = arm_for(scenario)
    rows = np.searchsorted(run.t, run.t_model)
    gx_nominal = np.array(
        [
            pinocchio_workspace_dynamics(nominal, nominal.new_data(), run.q[k], run.dq[k])[2]
            for k in rows
        ]
    )
    # a point mass at the tip adds exactly its weight, (0, 0.5 * 9.8) N, to g_x (52)
    added = run.gx_true - gx_nominal
    after = run.t_model >= 0.2 - 1e-12
    assert np.allclose(added[~after], 0.0, atol=1e-9)
    assert np.allclose(added[after], [0.0, 4.9], atol=1e-9)
    # re-integration after the payload needs the loaded model
    heavy = with_tip_mass(arm_for(scenario), 0.5)
    data = heavy.new_data()
    k = int(np.searchsorted(run.t, 0.3))
    q, v, tau = run.q[k], run.dq[k], run.tau[k]
    h = run.meta["control_period"]
    f = lambda q, v: pin.aba(heavy.model, data, q, v, tau)  # noqa: E731
    k1 = f(q, v)
    k2 = f(q + h / 2 * v, v + h / 2 * k1)
    k3 = f(q + h / 2 * (v + h / 2 * k1), v + h / 2 * k2)
    k4 = f(q + h * (v + h / 2 * k2), v + h * k3)
    assert np.allclose(v + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), run.dq[k + 1], atol=1e-10)
    assert (
        simulate(apply_overrides(scenario, ["payload.mass=0"]), "pid").meta["plant_payload"] is None
    )
