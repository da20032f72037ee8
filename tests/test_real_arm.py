"""The real arm: saturation, rate limit, sensors, disturbances and plant error, each checked
against what it must do to the recorded run (and the recorded run against Pinocchio)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from fttpnn_pin import apply_overrides, load_scenario, paper_scenario, simulate
from fttpnn_pin.errors import ConfigError
from fttpnn_pin.scenario import arm_for
from fttpnn_pin.sim.engine import native_module
from fttpnn_pin.sim.metrics import summarize
from fttpnn_pin.sim.real_arm import joint_limits, plant_model, realise
from fttpnn_pin.sim.results import Run, load_run

ENGINES = ["python", "compiled"] if native_module()[0] is not None else ["python"]


def _rk4(model: pin.Model, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float):
    data = model.createData()
    f = lambda q, v: pin.aba(model, data, q, v, tau)  # noqa: E731
    k1q, k1v = v, f(q, v)
    k2q, k2v = v + h / 2 * k1v, f(q + h / 2 * k1q, v + h / 2 * k1v)
    k3q, k3v = v + h / 2 * k2v, f(q + h / 2 * k2q, v + h / 2 * k2v)
    k4q, k4v = v + h * k3v, f(q + h * k3q, v + h * k3v)
    return q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q), v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)


def _reintegrates(run: Run, model: pin.Model, steps: list[int]) -> None:
    """The recorded motion is Pinocchio's response to the applied (+ external) torque."""
    h = run.meta["control_period"]
    assert run.meta["plant_substeps"] == 1
    ext = run.arrays.get("tau_ext")
    for k in steps:
        tau = run.tau[k] + (0.0 if ext is None else ext[k])
        q, v = _rk4(model, run.q[k], run.dq[k], tau, h)
        assert np.allclose(q, run.q[k + 1], rtol=0, atol=1e-12), k
        assert np.allclose(v, run.dq[k + 1], rtol=0, atol=1e-9), k


def _urdf_model(run: Run) -> pin.Model:
    model = pin.buildModelFromUrdf(run.meta["urdf"])
    model.gravity.linear = np.array(run.meta["gravity"])
    return model


@pytest.fixture(scope="module")
def saturated(tmp_path_factory) -> tuple[Run, dict, str]:
    """The "Must show" run: asr_twodof from the circle's centre with its URDF's 30 N m."""
    out = tmp_path_factory.mktemp("saturated")
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "fttpnn_pin",
            "simulate",
            "--config",
            "asr_twodof",
            "--set",
            'actuator.torque_limit="urdf"',
            "--set",
            "initial.on_path=false",
            "--duration",
            "0.5",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    return load_run(out / "run.npz"), summary, result.stderr


def test_applied_torque_never_exceeds_the_urdf_effort_limit(saturated) -> None:
    run, summary, _ = saturated
    effort = np.array(run.meta["joint_limits"]["effort"])
    assert effort.tolist() == [30.0, 30.0]
    assert np.all(np.abs(run.tau) <= effort)
    cmd = run.arrays["tau_cmd"]
    assert np.abs(cmd).max() > 30.0  # the command asked for more: the limit did something
    clipped = np.clip(cmd, -effort, effort)
    assert np.array_equal(run.tau, clipped)
    assert summary["peak_torque"] == pytest.approx(30.0)
    assert summary["peak_torque_cmd"] == pytest.approx(np.abs(cmd).max())
    assert summary["saturated_fraction"] == pytest.approx(np.mean(np.any(cmd != run.tau, axis=1)))
    assert 0 < summary["saturated_fraction"] < 1


def test_the_saturated_motion_is_pinocchios_response_to_the_applied_torque(saturated) -> None:
    run, _, _ = saturated
    cmd = run.arrays["tau_cmd"]
    steps = [int(k) for k in np.flatnonzero(np.any(cmd != run.tau, axis=1))[:3]] + [0, 5000]
    _reintegrates(run, _urdf_model(run), steps)
    # and not the response to the command
    k = steps[0]
    _, v = _rk4(_urdf_model(run), run.q[k], run.dq[k], cmd[k], run.meta["control_period"])
    assert not np.allclose(v, run.dq[k + 1], rtol=0, atol=1e-9)


def test_joint_limits_are_monitored_and_warned_about(saturated) -> None:
    run, summary, stderr = saturated
    velocity = np.array(run.meta["joint_limits"]["velocity"])
    over = np.any(np.abs(run.dq) > velocity, axis=1)
    assert summary["velocity_limit_violations"] == int(over.sum()) > 0
    assert summary["worst_velocity_ratio"] == pytest.approx(np.max(np.abs(run.dq) / velocity))
    lines = [line for line in stderr.splitlines() if line.startswith("warning:")]
    assert len(lines) == 1 and "fttpnn went past the URDF's joint limits" in lines[0]


def test_an_unlimited_run_records_the_command_as_the_torque() -> None:
    run = simulate(apply_overrides(paper_scenario(), ["timing.duration=0.05"]), "pid")
    assert np.array_equal(run.arrays["tau_cmd"], run.tau)
    s = summarize(run)
    assert s["saturated_fraction"] == 0.0 and s["peak_torque_cmd"] == s["peak_torque"]
    # the paper's URDF rates its joints at 1e5 N m
    assert s["worst_torque_ratio"] == pytest.approx(np.abs(run.tau).max(axis=0).max() / 1e5)


@pytest.mark.parametrize("engine", ENGINES)
def test_the_rate_limit_bounds_every_change_of_torque(engine: str) -> None:
    scenario = apply_overrides(
        paper_scenario(), ["timing.duration=0.05", "actuator.rate_limit=[6000, 9000]"]
    )
    run = simulate(scenario, "pid", engine=engine)
    step = np.abs(np.diff(run.tau, axis=0)) / run.meta["control_period"]
    assert np.all(step <= np.array([6000, 9000]) * (1 + 1e-9))
    limited = np.any(run.arrays["tau_cmd"] != run.tau, axis=1)
    assert 0 < limited.mean() < 1
    # where the limit did not bind the plant got the command itself, to the bit
    free = simulate(apply_overrides(scenario, ["actuator.rate_limit=1e9"]), "pid", engine=engine)
    assert np.array_equal(free.arrays["tau_cmd"], free.tau)
    _reintegrates(run, _urdf_model(run), [3, 50, 700])


@pytest.mark.parametrize("engine", ENGINES)
def test_sensor_noise_is_seeded_and_reaches_only_the_controller(engine: str) -> None:
    base = apply_overrides(paper_scenario(), ["timing.duration=0.05", "sensor.q_noise=1e-4"])
    a = simulate(base, "pid", engine=engine)
    b = simulate(base, "pid", engine=engine)
    c = simulate(apply_overrides(base, ["seed=7"]), "pid", engine=engine)
    clean = simulate(apply_overrides(base, ["sensor.q_noise=0"]), "pid", engine=engine)
    assert np.array_equal(a.tau, b.tau) and np.array_equal(a.q, b.q)
    assert not np.array_equal(a.tau, c.tau)
    assert not np.array_equal(a.tau, clean.tau)
    # the recorded q is the plant's true state: Pinocchio's response to the applied torque
    _reintegrates(a, _urdf_model(a), [0, 10, 900])


def test_the_noise_has_the_asked_statistics() -> None:
    scenario = apply_overrides(
        paper_scenario(),
        ["timing.duration=2", "sensor.q_noise=[1e-3, 2e-3]", "sensor.dq_noise=0.05"],
    )
    real = realise(scenario, arm_for(scenario))
    assert real.q_noise is not None and real.dq_noise is not None
    assert real.q_noise.shape == (scenario.timing.steps + 1, 2)
    assert np.allclose(real.q_noise.std(axis=0), [1e-3, 2e-3], rtol=0.02)
    assert np.allclose(real.dq_noise.std(axis=0), 0.05, rtol=0.02)
    assert abs(np.corrcoef(real.q_noise[:, 0], real.dq_noise[:, 0])[0, 1]) < 0.01


def test_quantisation_and_delay_change_what_the_controller_sees() -> None:
    base = apply_overrides(paper_scenario(), ["timing.duration=0.05"])
    clean = simulate(base, "pid")
    coarse = simulate(apply_overrides(base, ["sensor.counts_per_rev=4096"]), "pid")
    late = simulate(apply_overrides(base, ["sensor.delay=3"]), "pid")
    assert not np.array_equal(clean.tau, coarse.tau)
    # with a 3-period delay the first commands see only the initial state, as the clean run's
    # first command did
    assert np.array_equal(late.arrays["tau_cmd"][0], clean.arrays["tau_cmd"][0])
    assert not np.array_equal(late.tau[1:4], clean.tau[1:4])
    assert realise(
        apply_overrides(base, ["sensor.counts_per_rev=4096"]), arm_for(base)
    ).q_quantum == (pytest.approx(2 * np.pi / 4096))


@pytest.mark.parametrize(
    ("settings", "expect"),
    [
        (["disturbance.kind='constant'", "disturbance.amplitude=[3, -2]", "disturbance.time=0.01"],
         lambda t: np.where(t[:, None] >= 0.01, [3.0, -2.0], 0.0)),
        (["disturbance.kind='sinusoid'", "disturbance.amplitude=2", "disturbance.frequency=5"],
         lambda t: 2 * np.sin(2 * np.pi * 5 * t)[:, None] * np.ones(2)),
    ],
)  # fmt: skip
def test_a_disturbance_is_the_asked_torque_on_the_plant(settings, expect) -> None:
    scenario = apply_overrides(paper_scenario(), ["timing.duration=0.05", *settings])
    run = simulate(scenario, "pid")
    assert np.allclose(run.arrays["tau_ext"], expect(run.t), rtol=0, atol=1e-12)
    _reintegrates(run, _urdf_model(run), [0, 150, 900])


def test_noise_disturbance_is_band_limited_and_of_the_asked_size() -> None:
    scenario = apply_overrides(
        paper_scenario(),
        ["timing.duration=20", "disturbance.kind='noise'", "disturbance.amplitude=4",
         "disturbance.bandwidth=5"],
    )  # fmt: skip
    d = realise(scenario, arm_for(scenario)).disturbance
    assert d is not None
    assert np.allclose(d.std(axis=0), 4.0, rtol=0.1)
    # a first-order low-pass at 5 Hz: neighbouring samples (50 us apart) nearly equal
    assert np.corrcoef(d[:-1, 0], d[1:, 0])[0, 1] > 0.99


def test_mass_scale_scales_the_plants_mass_matrix_and_nothing_else() -> None:
    scenario = apply_overrides(paper_scenario(), ["plant.mass_scale=1.3"])
    arm = arm_for(scenario)
    plant = plant_model(arm, scenario)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(-3, 3, arm.n)
        nominal = pin.crba(arm.model, arm.model.createData(), q)
        scaled = pin.crba(plant, plant.createData(), q)
        assert np.allclose(np.triu(scaled), 1.3 * np.triu(nominal), rtol=1e-12, atol=0)
    assert plant.inertias[1].mass == pytest.approx(1.3 * 2.6)
    assert arm.model.inertias[1].mass == pytest.approx(2.6)  # the nominal arm is untouched


def test_a_com_shift_is_the_urdf_with_the_inertial_origin_moved(paper_variant) -> None:
    shift = [0.05, 0.0, 0.0, -0.1, 0.02, 0.0]
    scenario = apply_overrides(paper_scenario(), [f"plant.com_shift={shift}"])
    arm = arm_for(scenario)
    plant = plant_model(arm, scenario)
    levers = [np.array(arm.model.inertias[j].lever) for j in (1, 2)]
    moved = [levers[0] + shift[:3], levers[1] + shift[3:]]
    edits = tuple(
        (f'<link name="{link}"', '<origin xyz="0.5 0 0"', '<origin xyz="{} {} {}"'.format(*m))
        for link, m in zip(("link1", "link2"), moved, strict=True)
    )
    reference = pin.buildModelFromUrdf(str(paper_variant(*edits)))
    q, v = np.array([0.3, -1.1]), np.array([0.4, 0.7])
    tau = np.array([1.0, -2.0])
    for model in (plant, reference):
        model.gravity.linear = np.array([0.0, -9.8, 0.0])
    assert np.allclose(
        pin.aba(plant, plant.createData(), q, v, tau),
        pin.aba(reference, reference.createData(), q, v, tau),
        rtol=1e-12,
        atol=1e-12,
    )


def test_a_plant_error_run_reintegrates_with_the_erred_plant() -> None:
    scenario = apply_overrides(
        paper_scenario(), ["timing.duration=0.05", "plant.mass_scale=[1.2, 0.8]"]
    )
    run = simulate(scenario, "ctc")
    assert run.meta["plant_model_error"] is True
    _reintegrates(run, plant_model(arm_for(scenario), scenario), [0, 300, 900])
    # the computed-torque reference kept the nominal model: it is off, and knows nothing
    nominal = simulate(apply_overrides(scenario, ["plant.mass_scale=1"]), "ctc")
    assert np.abs(run.e - nominal.e).max() > 1e-4


@pytest.mark.parametrize(
    ("setting", "fix"),
    [
        ("sensor.q_noise=0.001", "[sensor] noise"),
        ("actuator.rate_limit=100", "actuator.rate_limit"),
        ("disturbance.amplitude=1", "a [disturbance]"),
    ],
)
def test_continuous_mode_refuses_sampled_only_models(setting: str, fix: str) -> None:
    base = ["timing.mode='continuous'", "disturbance.kind='constant'"]
    scenario = apply_overrides(paper_scenario(), [*base, setting])
    with pytest.raises(ConfigError, match=r"timing\.mode") as info:
        realise(scenario, arm_for(scenario))
    assert fix in str(info.value)


def test_urdf_effort_limits_asked_of_an_arm_without_them_is_refused(paper_variant) -> None:
    urdf = paper_variant(('<joint name="joint2"', 'effort="100000"', 'effort="0"'))
    scenario = apply_overrides(
        paper_scenario(), [f"arm.urdf='{urdf}'", "actuator.torque_limit='urdf'"]
    )
    with pytest.raises(ConfigError, match=r"gives no effort limit for joint\(s\) joint2") as info:
        realise(scenario, arm_for(scenario))
    assert info.value.key == "actuator.torque_limit"


def test_joint_limits_read_from_the_urdf() -> None:
    arm = arm_for(load_scenario("asr_twodof"))
    limits = joint_limits(arm)
    assert limits.effort.tolist() == [30.0, 30.0]
    assert limits.velocity.tolist() == [1.0, 1.0]
    assert limits.lower.tolist() == [-3.14, -3.14] and limits.upper.tolist() == [3.14, 3.14]
    paper = joint_limits(arm_for(paper_scenario()))
    assert paper.effort.tolist() == [1e5, 1e5]


def test_the_saturation_aware_variant_stops_adapting_while_saturated() -> None:
    scenario = apply_overrides(
        load_scenario("asr_twodof"), ["initial.on_path=false", "timing.duration=0.05"]
    )
    plain = simulate(scenario, "fttpnn")
    frozen = simulate(scenario, "fttpnn_aw")
    # identical until the first saturated command, then different
    first = int(np.flatnonzero(np.any(plain.arrays["tau_cmd"] != plain.tau, axis=1))[0])
    assert np.array_equal(plain.tau[: first + 1], frozen.tau[: first + 1])
    assert not np.array_equal(plain.tau, frozen.tau)


def test_same_scenario_and_seed_same_bytes_with_every_model(tmp_path: Path) -> None:
    settings = [
        "timing.duration=0.05",
        "sensor.q_noise=1e-4",
        "sensor.dq_noise=1e-3",
        "disturbance.kind='noise'",
        "disturbance.amplitude=1",
        "actuator.torque_limit=500",
        "plant.mass_scale=1.1",
        "seed=3",
    ]
    scenario = apply_overrides(paper_scenario(), settings)
    for name in ("a", "b"):
        simulate(scenario, "fttpnn").save(tmp_path / name)
    assert (tmp_path / "a" / "run.npz").read_bytes() == (tmp_path / "b" / "run.npz").read_bytes()
