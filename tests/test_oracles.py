"""An oracle of its own for every real-arm model (issue 22), on both engines.

Each ``[actuator]``, ``[sensor]``, ``[disturbance]``, ``[plant]`` and ``[payload]`` model is
checked against an expectation written out here by hand from its definition in
docs/robustness.md (a closed form, or the one-step rule applied to the recorded series), not
against the other engine:

- the sensor: a PID run with ``ki = 0`` is memoryless, so its command at t_k is the law
  J(qm)^T (kp (xd - x(qm)) + kd (dxd - J(qm) dqm)) of the measurement alone; the law is
  evaluated here with Pinocchio on the measurement the sensor's definition gives (the true
  state ``delay`` periods ago, rounded to the nearest encoder step, plus the seeded noise of
  the reading instant);
- the actuator chain: the recorded applied torque against the stage's formula applied to the
  recorded command (the rate limit also against its closed-form ramp);
- the plant's models and the disturbance: the recorded motion against one RK4 period of
  Pinocchio's ABA on a model and a torque built here (friction -F_c tanh(dq / v_s) - b dq,
  the armature, mass scale s as the nominal arm driven by tau / s, the payload as a point
  mass at the tip from its landing instant ceil(t_p / Ts) on, the disturbance's closed form).

Each test was seen to fail, on both engines, on a mutant of its model made in both (then
reverted): the rate limit moving the torque away from the command, the delay one period
short, the encoder rounding down, the dq noise drawn from q's stream, the saturation without
its lower bound, driving and braking swapped in the envelope, the lag bypassing the
saturation, the payload landing a period late, the disturbance's sign or its next period's
value, the friction's or the viscous term's sign; and on mutants of what both engines share
(:func:`fttpnn_pin.sim.real_arm.realise`): the lag's a as 2 pi B Ts / (1 + 2 pi B Ts), the
mass scale leaving the rotational inertia, the onset t > time, the noise's variance
a / (2 + a), q's and dq's noise streams swapped.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pinocchio as pin
import pytest

from fttpnn_pin import apply_overrides, paper_scenario, simulate
from fttpnn_pin.scenario import arm_for
from fttpnn_pin.sim.engine import native_module
from fttpnn_pin.sim.results import Run

ENGINES = ["python", "compiled"] if native_module()[0] is not None else ["python"]
TS = 5e-5  # the paper's control period [s]
KP, KD = 450.0, 30.0  # the paper's PID gains (ki = 0 below: a memoryless law)
# A memoryless PID from the paper's start off the circle (x0 = (1, 1)): 400 periods whose
# commands span -225 .. 80 N m.
BASE = ["timing.duration=0.02", "pid.ki=0"]


def _simulate(settings: list[str], engine: str) -> Run:
    scenario = apply_overrides(paper_scenario(), [*BASE, *settings])
    return simulate(scenario, "pid", engine=engine)


def _nominal() -> pin.Model:
    """The paper arm's Pinocchio model as the URDF gives it (the controllers' model)."""
    return arm_for(paper_scenario()).model


# --- the sensor ---------------------------------------------------------------------------


def _law(run: Run, qm: np.ndarray, dqm: np.ndarray) -> np.ndarray:
    """The memoryless PID's command at every instant for the measurements (qm, dqm) [N m]:
    tau = J^T (kp (xd - x) + kd (dxd - J dqm)), x and J of the tip in the world's x-y."""
    model = _nominal()
    data, frame = model.createData(), model.getFrameId(run.meta["tip_frame"])
    rows = run.meta["workspace_rows"]
    xd, dxd = run.arrays["xd"], run.arrays["dxd"]
    out = np.empty_like(qm)
    for k in range(qm.shape[0]):
        pin.forwardKinematics(model, data, qm[k])
        pin.updateFramePlacements(model, data)
        J = pin.computeFrameJacobian(model, data, qm[k], frame, pin.LOCAL_WORLD_ALIGNED)[rows]
        x = data.oMf[frame].translation[rows]
        out[k] = J.T @ (KP * (xd[k] - x) + KD * (dxd[k] - J @ dqm[k]))
    return out


def _delayed(values: np.ndarray, delay: int) -> np.ndarray:
    """values[max(k - delay, 0)] for every k: the state ``delay`` periods ago (the initial
    state before the first ``delay`` periods)."""
    return values[np.maximum(np.arange(values.shape[0]) - delay, 0)]


def _noise(seed: int, stream: int, shape: tuple[int, int], sd: float) -> np.ndarray:
    """The seeded noise of docs/robustness.md: stream 0 (q), 1 (dq), 2 (disturbance) of
    SeedSequence(seed).spawn(3), standard normal, one row per control instant."""
    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[stream])
    return rng.standard_normal(shape) * sd


def _assert_commands(run: Run, qm: np.ndarray, dqm: np.ndarray) -> None:
    cmd = run.arrays["tau_cmd"]
    want = _law(run, qm, dqm)
    assert np.allclose(cmd, want, rtol=0, atol=1e-9 * np.abs(want).max())


@pytest.mark.parametrize("engine", ENGINES)
def test_the_oracle_law_is_the_clean_runs_command(engine: str) -> None:
    """The law above is the PID's: with a perfect sensor it gives the command of the truth."""
    run = _simulate([], engine)
    _assert_commands(run, run.q, run.dq)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("delay", [1, 3])
def test_the_delay_is_exactly_that_many_periods(engine: str, delay: int) -> None:
    run = _simulate([f"sensor.delay={delay}"], engine)
    _assert_commands(run, _delayed(run.q, delay), _delayed(run.dq, delay))
    # a period short is another command: the check above can tell them apart
    short = _law(run, _delayed(run.q, delay - 1), _delayed(run.dq, delay - 1))
    assert np.abs(short - run.arrays["tau_cmd"]).max() > 1e-3


@pytest.mark.parametrize("engine", ENGINES)
def test_the_encoder_rounds_q_to_the_nearest_step(engine: str) -> None:
    counts = 4096
    step = 2 * math.pi / counts
    run = _simulate([f"sensor.counts_per_rev={counts}"], engine)
    nearest = np.round(run.q / step) * step  # dq is not quantised
    _assert_commands(run, nearest, run.dq)
    # the run visits angles that round up and angles that round down
    fraction = run.q / step - np.floor(run.q / step)
    assert np.any(fraction > 0.5) and np.any(fraction < 0.5)


@pytest.mark.parametrize("engine", ENGINES)
def test_the_noise_is_the_seeded_streams_at_the_reading_instant(engine: str) -> None:
    run = _simulate(["seed=11", "sensor.q_noise=[1e-3, 2e-3]", "sensor.dq_noise=0.05"], engine)
    shape = run.q.shape
    q_noise = _noise(11, 0, shape, 1.0) * np.array([1e-3, 2e-3])
    _assert_commands(run, run.q + q_noise, run.dq + _noise(11, 1, shape, 0.05))


@pytest.mark.parametrize("engine", ENGINES)
def test_delay_quantisation_and_noise_compose_in_their_order(engine: str) -> None:
    """The delayed true state is quantised, then the noise of the reading instant k (not of
    the instant the state was taken) is added."""
    counts, delay = 2048, 2
    step = 2 * math.pi / counts
    run = _simulate(
        ["seed=5", f"sensor.delay={delay}", f"sensor.counts_per_rev={counts}",
         "sensor.q_noise=4e-4", "sensor.dq_noise=0.02"],
        engine,
    )  # fmt: skip
    shape = run.q.shape
    qm = np.round(_delayed(run.q, delay) / step) * step + _noise(5, 0, shape, 4e-4)
    _assert_commands(run, qm, _delayed(run.dq, delay) + _noise(5, 1, shape, 0.02))


# --- the actuator chain -------------------------------------------------------------------


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize(("start", "sign"), [("[1.0, 1.0]", -1.0), ("[1.6, 0.3]", 1.0)])
def test_the_saturation_clips_the_command_both_ways(engine: str, start: str, sign: float) -> None:
    """From (1, 1) the commands are negative, from (1.6, 0.3) positive: each side binds."""
    limit = np.array([60.0, 15.0])
    run = _simulate(["actuator.torque_limit=[60, 15]", f"initial.x0={start}"], engine)
    cmd = run.arrays["tau_cmd"]
    assert np.array_equal(run.tau, np.clip(cmd, -limit, limit))
    assert np.all((sign * cmd > limit).any(axis=0))


@pytest.mark.parametrize("engine", ENGINES)
def test_the_rate_limit_moves_the_torque_toward_the_command(engine: str) -> None:
    """400 and 200 N m/s: 0.02 and 0.01 N m per period, less than the command moves by (0.1
    and 0.04 N m per period), so the limit binds at every instant after the first."""
    step = np.array([400.0, 200.0]) * TS
    run = _simulate(["actuator.rate_limit=[400, 200]"], engine)
    cmd, tau = run.arrays["tau_cmd"], run.tau
    assert np.array_equal(tau[0], cmd[0])  # the first instant has no previous torque
    prev, asked = tau[:-1], cmd[1:] - tau[:-1]
    want = prev + np.clip(asked, -step, step)
    assert np.allclose(tau[1:], want, rtol=0, atol=1e-12 * np.abs(tau).max())
    # the torque moves by the whole step toward the command, never away
    assert np.all(np.abs(asked) > step)
    assert np.array_equal(np.sign(tau[1:] - prev), np.sign(asked))
    # the closed form: a ramp of slope rate from the first command toward the later ones
    # (here they rise: tau[k] = cmd[0] + k rate Ts)
    assert np.all(asked > 0)
    k = np.arange(run.t.size)[:, None]
    ramp = cmd[0] + k * step
    assert np.allclose(tau, ramp, rtol=0, atol=1e-12 * np.abs(ramp).max())


@pytest.mark.parametrize("engine", ENGINES)
def test_the_envelope_bounds_driving_by_the_speed_and_braking_by_the_stall(engine: str) -> None:
    """Started moving (dq0 = (1, -1) rad/s) against the first joint's command and with the
    second's, both regimes bind."""
    stall, no_load = np.array([150.0, 100.0]), np.array([1.0, 8.0])
    run = _simulate(
        ["actuator.stall_torque=[150, 100]", "actuator.no_load_speed=[1, 8]",
         "initial.dx0=[0.0, 1.0]"],
        engine,
    )  # fmt: skip
    cmd, dq = run.arrays["tau_cmd"], run.dq  # dq: the plant's true velocity at t_k
    driving = cmd * dq > 0
    bound = np.where(driving, stall * np.maximum(0.0, 1.0 - np.abs(dq) / no_load), stall)
    assert np.array_equal(run.tau, np.clip(cmd, -bound, bound))
    binds = np.abs(cmd) > bound
    assert (binds & driving).sum() > 50 and (binds & ~driving & (dq != 0)).sum() > 50


def _lagged(u: np.ndarray, a: float) -> np.ndarray:
    """tau[k] = tau[k-1] + a (u[k] - tau[k-1]), tau[-1] = 0."""
    out, prev = np.empty_like(u), np.zeros(u.shape[1])
    for k in range(u.shape[0]):
        prev = prev + a * (u[k] - prev)
        out[k] = prev
    return out


@pytest.mark.parametrize("engine", ENGINES)
def test_the_lag_is_first_order_at_its_bandwidth(engine: str) -> None:
    a = 1.0 - math.exp(-2 * math.pi * 200 * TS)  # 0.0609 per period
    run = _simulate(["actuator.bandwidth=200"], engine)
    cmd = run.arrays["tau_cmd"]
    assert run.tau[0] == pytest.approx(a * cmd[0], rel=1e-13)  # from rest: a of the command
    assert np.allclose(run.tau, _lagged(cmd, a), rtol=0, atol=1e-12 * np.abs(cmd).max())


@pytest.mark.parametrize("engine", ENGINES)
def test_the_lag_follows_the_saturated_torque_not_the_command(engine: str) -> None:
    a, limit = 1.0 - math.exp(-2 * math.pi * 500 * TS), np.array([60.0, 15.0])
    run = _simulate(["actuator.bandwidth=500", "actuator.torque_limit=[60, 15]"], engine)
    cmd = run.arrays["tau_cmd"]
    want = _lagged(np.clip(cmd, -limit, limit), a)
    assert np.allclose(run.tau, want, rtol=0, atol=1e-12 * np.abs(want).max())
    assert np.all(np.abs(run.tau) <= limit)


# --- the plant's models and the disturbance -----------------------------------------------


Torque = Callable[[int, np.ndarray], np.ndarray]


def _rk4(
    model: pin.Model, q: np.ndarray, v: np.ndarray, torque: Callable[[np.ndarray], np.ndarray]
):
    """One control period of RK4 on Pinocchio's ABA, the torque a function of the stage's v."""
    data = model.createData()

    def f(q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return pin.aba(model, data, q, v, torque(v))

    h = TS
    k1q, k1v = v, f(q, v)
    k2q, k2v = v + h / 2 * k1v, f(q + h / 2 * k1q, v + h / 2 * k1v)
    k3q, k3v = v + h / 2 * k2v, f(q + h / 2 * k2q, v + h / 2 * k2v)
    k4q, k4v = v + h * k3v, f(q + h * k3q, v + h * k3v)
    return q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q), v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)


def _assert_motion(run: Run, model_at: Callable[[int], pin.Model], torque: Torque) -> None:
    """Every recorded period is the response of ``model_at(k)`` to ``torque(k, v)``."""
    assert run.meta["plant_substeps"] == 1 and run.meta["control_period"] == TS
    worst_q = worst_v = 0.0
    for k in range(run.t.size - 1):
        q, v = _rk4(model_at(k), run.q[k], run.dq[k], lambda v, k=k: torque(k, v))
        worst_q = max(worst_q, float(np.abs(q - run.q[k + 1]).max()))
        worst_v = max(worst_v, float(np.abs(v - run.dq[k + 1]).max()))
    assert worst_q <= 1e-12 and worst_v <= 1e-9, (worst_q, worst_v)


def _with(**fields: object) -> pin.Model:
    model = pin.Model(_nominal())
    for name, value in fields.items():
        setattr(model, name, value)
    return model


@pytest.mark.parametrize("engine", ENGINES)
def test_coulomb_friction_opposes_the_motion(engine: str) -> None:
    fc, vs = np.array([4.0, 2.0]), 0.05
    run = _simulate(["actuator.friction=[4, 2]", "actuator.friction_velocity=0.05"], engine)
    model = _nominal()
    _assert_motion(run, lambda k: model, lambda k, v: run.tau[k] - fc * np.tanh(v / vs))
    assert np.abs(run.dq).max() > 3 * vs  # the full Coulomb torque acted


@pytest.mark.parametrize("engine", ENGINES)
def test_viscous_friction_opposes_the_motion(engine: str) -> None:
    b = np.array([1.5, 0.5])
    run = _simulate(["actuator.viscous=[1.5, 0.5]"], engine)
    model = _nominal()
    _assert_motion(run, lambda k: model, lambda k, v: run.tau[k] - b * v)


@pytest.mark.parametrize("engine", ENGINES)
def test_the_armature_adds_to_each_joints_inertia(engine: str) -> None:
    run = _simulate(["actuator.armature=[0.3, 0.1]"], engine)
    model = _with(armature=np.array([0.3, 0.1]))
    _assert_motion(run, lambda k: model, lambda k, v: run.tau[k])


@pytest.mark.parametrize("engine", ENGINES)
def test_a_heavier_plant_moves_as_the_nominal_one_under_tau_over_s(engine: str) -> None:
    """Mass and rotational inertia scaled by s scale H, C and g by s (the URDF has no
    damping): the scaled plant's ddq = ABA_nominal(q, dq, tau / s)."""
    s = 1.3
    run = _simulate([f"plant.mass_scale={s}"], engine)
    assert not run.meta["plant_joint_damping"]
    model = _nominal()
    _assert_motion(run, lambda k: model, lambda k, v: run.tau[k] / s)


@pytest.mark.parametrize("engine", ENGINES)
def test_the_payload_is_a_tip_point_mass_from_its_landing_instant(engine: str) -> None:
    mass, landing = 2.0, 20  # lands at t = 1 ms: ceil(1e-3 / 5e-5) = instant 20
    run = _simulate([f"payload.mass={mass}", "payload.time=0.001"], engine)
    nominal = _nominal()
    loaded = pin.Model(nominal)
    tip = loaded.frames[loaded.getFrameId(run.meta["tip_frame"])]
    point = pin.Inertia(mass, tip.placement.translation, np.zeros((3, 3)))
    loaded.inertias[tip.parentJoint] = loaded.inertias[tip.parentJoint] + point
    _assert_motion(run, lambda k: loaded if k >= landing else nominal, lambda k, v: run.tau[k])


def _disturbed(run: Run, d: np.ndarray) -> None:
    """The run's recorded external torque is ``d`` and the plant moved under tau + d."""
    assert np.allclose(run.arrays["tau_ext"], d, rtol=0, atol=1e-12 * np.abs(d).max())
    model = _nominal()
    _assert_motion(run, lambda k: model, lambda k, v: run.tau[k] + d[k])


@pytest.mark.parametrize("engine", ENGINES)
def test_a_constant_disturbance_acts_from_its_onset_on(engine: str) -> None:
    run = _simulate(["disturbance.kind='constant'", "disturbance.amplitude=[30, -20]"], engine)
    _disturbed(run, np.tile([30.0, -20.0], (run.t.size, 1)))  # time = 0: from t_0 on


@pytest.mark.parametrize("engine", ENGINES)
def test_a_step_disturbance_is_zero_before_its_time(engine: str) -> None:
    run = _simulate(
        ["disturbance.kind='step'", "disturbance.amplitude=25", "disturbance.time=0.0051"], engine
    )
    on = np.arange(run.t.size) >= 102  # 0.0051 s / 50 us = 102: the first instant at or after
    _disturbed(run, np.where(on[:, None], 25.0, 0.0) * np.ones(2))


@pytest.mark.parametrize("engine", ENGINES)
def test_a_sinusoid_disturbance_is_its_closed_form_held_per_period(engine: str) -> None:
    run = _simulate(
        ["disturbance.kind='sinusoid'", "disturbance.amplitude=[40, 10]",
         "disturbance.frequency=60"],
        engine,
    )  # fmt: skip
    t = np.arange(run.t.size) * TS
    _disturbed(run, np.sin(2 * np.pi * 60 * t)[:, None] * np.array([40.0, 10.0]))


@pytest.mark.parametrize("engine", ENGINES)
def test_a_noise_disturbance_is_the_seeded_white_noise_low_passed(engine: str) -> None:
    """y[k] = a sum_j (1 - a)^(k - j) w[j] (the first-order low-pass of the white stream w,
    a = 1 - exp(-2 pi B Ts)), scaled to unit variance by its stationary variance a / (2 - a),
    times the amplitude."""
    amplitude, bandwidth, seed = 4.0, 200.0, 3
    run = _simulate(
        [f"seed={seed}", "disturbance.kind='noise'", f"disturbance.amplitude={amplitude}",
         f"disturbance.bandwidth={bandwidth}"],
        engine,
    )  # fmt: skip
    a = 1.0 - math.exp(-2 * math.pi * bandwidth * TS)
    w = _noise(seed, 2, run.q.shape, 1.0)
    k = np.arange(run.t.size)
    weights = np.where(k[:, None] >= k[None, :], a * (1 - a) ** (k[:, None] - k[None, :]), 0.0)
    y = weights @ w
    _disturbed(run, amplitude * y / math.sqrt(a / (2 - a)))
