"""The compiled engine against the Python reference: every Pinocchio call and every law on
random states, whole runs in both timing modes, and the fallback when it is missing."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from fttpnn_pin import apply_overrides, load_arm, load_scenario, paper_scenario, simulate
from fttpnn_pin.control import (
    ComputedTorqueController,
    FttpnnController,
    PidController,
    ReferenceRows,
    RefPoint,
    RobustController,
    measure,
)
from fttpnn_pin.model.workspace import workspace_dynamics
from fttpnn_pin.scenario import arm_for
from fttpnn_pin.sim.engine import control_spec, native_arm, native_module
from fttpnn_pin.sim.setup import make_reference

native, why = native_module()
pytestmark = pytest.mark.skipif(
    native is None and not os.environ.get("FTTPNN_REQUIRE_NATIVE"),
    reason=f"compiled engine not installed: {why}",
)

OBLIQUE = """<?xml version="1.0"?>
<robot name="oblique"><link name="base"/>
<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/>
  <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="50" velocity="5"/></joint>
<link name="l1"><inertial><origin xyz="0.1 0.02 0.15"/><mass value="1.3"/>
  <inertia ixx="0.03" ixy="0.001" ixz="0" iyy="0.025" iyz="0.002" izz="0.02"/></inertial></link>
<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
  <origin xyz="0 0 0.3" rpy="0.2 0.1 0"/><axis xyz="0 0.6 0.8"/>
  <limit lower="-3" upper="3" effort="50" velocity="5"/></joint>
<link name="l2"><inertial><origin xyz="0.2 0 0"/><mass value="0.9"/>
  <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial></link>
<joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0.4 0 0"/>
  <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="50" velocity="5"/></joint>
<link name="l3"><inertial><origin xyz="0.15 0 0"/><mass value="0.5"/>
  <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
<joint name="tj" type="fixed"><parent link="l3"/><child link="tip"/><origin xyz="0.3 0 0"/></joint>
<link name="tip"/></robot>
"""


def _arms(tmp_path: Path) -> dict[str, object]:
    urdf = tmp_path / "oblique.urdf"
    urdf.write_text(OBLIQUE)
    oblique = load_arm(urdf, gravity=(0.0, 0.0, -9.81))
    assert any(oblique.model.joints[j].shortname() == "JointModelRevoluteUnaligned"
               for j in range(1, oblique.model.njoints))  # fmt: skip
    oblique.model.armature[1] = 0.05  # rotor inertia is part of ABA
    return {
        "paper": load_arm(),
        "double pendulum": arm_for(load_scenario("double_pendulum")),
        "ur5 3-dof": arm_for(load_scenario("ur5_3dof")),
        "oblique + armature": oblique,
    }


def test_every_pinocchio_call_matches_on_random_states(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    for name, arm in _arms(tmp_path).items():
        mine = native_arm(native, arm)
        data = arm.new_data()
        assert (mine.n, mine.m) == (arm.n, arm.m), name
        for _ in range(40):
            q, dq = rng.uniform(-np.pi, np.pi, arm.n), rng.uniform(-3, 3, arm.n)
            tau = rng.uniform(-20, 20, arm.n)
            for a, b in zip(mine.kinematics(q, dq), arm.kinematics(data, q, dq), strict=True):
                np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-13, err_msg=name)
            np.testing.assert_allclose(
                mine.aba(q, dq, tau), pin.aba(arm.model, data, q, dq, tau), rtol=1e-12,
                atol=1e-11, err_msg=name,
            )  # fmt: skip
            for a, b in zip(
                mine.joint_dynamics(q, dq), arm.joint_dynamics(data, q, dq), strict=True
            ):
                np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12, err_msg=name)


def test_workspace_dynamics_match() -> None:
    arm, rng = load_arm(), np.random.default_rng(4)
    data = arm.new_data()
    for _ in range(30):
        q, dq = np.array([0.3, 1.2]) + rng.normal(0, 0.3, 2), rng.uniform(-2, 2, 2)
        H, C, g = arm.joint_dynamics(data, q, dq)
        _x, _dx, J, Jdot = arm.kinematics(data, q, dq)
        for a, b in zip(native.workspace_dynamics(H, C, g, J, Jdot),
                        workspace_dynamics(H, C, g, J, Jdot), strict=True):  # fmt: skip
            np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-11)


def _random_point(rng: np.random.Generator, m: int) -> RefPoint:
    return RefPoint(rng.normal(1, 0.3, m), rng.normal(0, 0.5, m), rng.normal(0, 1, m),
                    np.full(m, rng.uniform(0.05, 1.0)), np.full(m, rng.uniform(-2, 0)))  # fmt: skip


def _controllers(scenario, arm):  # type: ignore[no-untyped-def]
    return {
        "fttpnn": FttpnnController(scenario.fttpnn, scenario.funnel),
        "pid": PidController(scenario.pid),
        "robust": RobustController(scenario.robust),
        "ctc": ComputedTorqueController(scenario.ctc, arm),
    }


@pytest.mark.parametrize("name", ["fttpnn", "pid", "robust", "ctc"])
def test_every_law_matches_on_random_states(name: str) -> None:
    scenario = apply_overrides(paper_scenario(), ["timing.duration=0.01", "fttpnn.leakage=0.2"])
    arm, rng = load_arm(), np.random.default_rng(5)
    data, ref = arm.new_data(), make_reference(scenario)
    ctrl = _controllers(scenario, arm)[name]
    ctrl.start(ref, np.zeros(2))
    theirs = native.Controller(
        control_spec(native, name, scenario, arm), 2, 2, native_arm(native, arm)
    )
    for k in range(25):
        q, dq = np.array([0.3, 1.3]) + rng.normal(0, 0.4, 2), rng.uniform(-2, 2, 2)
        x, dx, J, Jdot = arm.kinematics(data, q, dq)
        # continuous form at a random controller state
        state = rng.normal(0, 1, ctrl.state_size())
        point = _random_point(rng, 2)
        tau, dstate = ctrl.continuous(measure(arm, data, 0.0, q, dq, point), state)
        t2, d2 = theirs.continuous(point.xd, point.dxd, point.ddxd, float(point.beta[0]),
                                   float(point.beta_dot[0]), q, dq, x, dx, J, Jdot,
                                   state.tolist())  # fmt: skip
        np.testing.assert_allclose(t2, tau, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(d2, dstate, rtol=1e-12, atol=1e-12)
        # sampled form at the reference's row k: the torque and the state one period on
        row = ReferenceRows(ref).at(k)
        tau = ctrl.torque(measure(arm, data, float(ref.t[k]), q, dq, row))
        t2 = theirs.sampled(row.xd, row.dxd, row.ddxd, float(row.beta[0]),
                            float(row.beta_dot[0]), q, dq, x, dx, J, Jdot,
                            ref.control_period)  # fmt: skip
        np.testing.assert_allclose(t2, tau, rtol=1e-12, atol=1e-12)
        if name == "fttpnn":
            weights = np.concatenate([ctrl.theta.ravel(), ctrl.n_w.ravel(), ctrl.m_w.ravel()])
            np.testing.assert_allclose(theirs.state, weights, rtol=1e-12, atol=1e-300)
            np.testing.assert_allclose(theirs.eps, ctrl.transformed_error(), rtol=1e-12)
            for a, b in zip(theirs.estimates, ctrl.estimates(), strict=True):
                np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-300)
        elif name == "pid":
            np.testing.assert_allclose(theirs.state, ctrl._integral, rtol=1e-12, atol=1e-300)


def test_the_reference_as_functions_of_time() -> None:
    from fttpnn_pin.control.funnel import Funnel

    scenario = paper_scenario()
    r = native.CircleFunnel()
    circle, funnel = scenario.trajectory, scenario.funnel
    u, v = circle.directions()
    r.centre, r.u, r.v = list(circle.centre), u.tolist(), v.tolist()
    r.radius, r.rate, r.phase = circle.radius, circle.angular_rate, circle.phase
    r.T, r.beta0, r.beta_inf, r.L1, r.L2 = (
        funnel.T,
        funnel.beta0,
        funnel.beta_inf,
        funnel.L1,
        funnel.L2,
    )
    f = Funnel(funnel)
    for t in np.random.default_rng(6).uniform(0, 3, 50):
        xd, dxd, ddxd, beta, beta_dot = r.at(float(t))
        want = circle.evaluate(np.array([t]))
        for a, b in zip((xd, dxd, ddxd), want, strict=True):
            np.testing.assert_allclose(a, b[0], rtol=1e-13, atol=1e-13)
        assert beta == pytest.approx(f.beta(t), rel=1e-13)
        assert beta_dot == pytest.approx(f.beta_dot(t), rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("name", ["fttpnn", "pid", "robust", "ctc"])
def test_a_sampled_run_agrees_with_the_python_loop(name: str) -> None:
    """0.3 s of the paper scenario: the stiff FTTP-NN loop amplifies rounding, and still the
    recorded state agrees to 1e-12 of its size (the networks' estimates to 1e-11)."""
    scenario = apply_overrides(paper_scenario(), ["timing.duration=0.3"])
    a, b = simulate(scenario, name, engine="python"), simulate(scenario, name, engine="compiled")
    assert a.meta["engine"] == "python" and b.meta["engine"] == "compiled"
    for key in a.arrays:
        if a[key].dtype.kind != "f":
            continue
        scale = max(float(np.nanmax(np.abs(a[key]))), 1e-300)
        worst = float(np.nanmax(np.abs(a[key] - b[key]))) / scale
        assert worst <= (1e-11 if key.endswith("_hat") else 1e-12), (key, worst)


FAULTS = {
    "saturation": ["actuator.torque_limit=[50, 40]"],
    "rate limit": ["actuator.rate_limit=[6000, 9000]"],
    "sensor": ["sensor.q_noise=1e-4", "sensor.dq_noise=[1e-3, 2e-3]", "sensor.counts_per_rev=8192",
               "sensor.delay=2"],
    "disturbance": ["disturbance.kind='noise'", "disturbance.amplitude=[2, 1]",
                    "disturbance.time=0.02"],
    "plant": ["plant.mass_scale=[1.2, 0.9]", "plant.com_shift=[0.02, 0, 0, -0.05, 0.01, 0]"],
}  # fmt: skip


@pytest.mark.parametrize("name", ["fttpnn", "fttpnn_aw", "pid", "ctc"])
@pytest.mark.parametrize("fault", list(FAULTS))
def test_every_real_arm_model_agrees_with_the_python_loop(fault: str, name: str) -> None:
    """0.1 s: a saturated FTTP-NN loop is chaotic (a 1e-16 difference grows to the run's
    size within 0.2 s), so the engines are held to each other before that."""
    scenario = apply_overrides(paper_scenario(), ["timing.duration=0.1", *FAULTS[fault]])
    a, b = simulate(scenario, name, engine="python"), simulate(scenario, name, engine="compiled")
    for key in ("q", "dq", "tau", "tau_cmd", "x", "e"):
        scale = max(float(np.abs(a[key]).max()), 1e-300)
        assert float(np.abs(a[key] - b[key]).max()) <= 1e-11 * scale, (key, fault)
    if fault == "saturation":
        assert np.any(a.arrays["tau_cmd"] != a.tau)


def test_a_payload_lands_in_the_compiled_plant_too() -> None:
    scenario = apply_overrides(paper_scenario(), ["timing.duration=0.25", "payload.mass=0.5",
                                                  "payload.time=0.1"])  # fmt: skip
    a, b = simulate(scenario, "ctc", engine="python"), simulate(scenario, "ctc", engine="compiled")
    np.testing.assert_allclose(b.q, a.q, rtol=0, atol=1e-12)
    scale = float(np.abs(a.gx_true).max())  # the heavier plant's gravity term, logged as truth
    np.testing.assert_allclose(b.gx_true, a.gx_true, rtol=0, atol=1e-12 * scale)
    assert not np.allclose(a.gx_true[-1], simulate(apply_overrides(scenario, ["payload.mass=0"]),
                                                   "ctc").gx_true[-1])  # fmt: skip
    assert a.meta["plant_payload"] == b.meta["plant_payload"]


def test_a_continuous_run_agrees_with_scipy_rk45() -> None:
    """The compiled Dormand-Prince integrator takes scipy RK45's steps: the same number of
    right-hand-side evaluations, and the same run to rounding."""
    scenario = apply_overrides(
        paper_scenario(), ["timing.duration=0.3", 'timing.mode="continuous"']
    )
    a, b = (
        simulate(scenario, "fttpnn", engine="python"),
        simulate(scenario, "fttpnn", engine="compiled"),
    )
    assert a.meta["mode"] == b.meta["mode"] == "continuous"
    assert a.meta["evaluations"] == b.meta["evaluations"]
    assert b.meta["steps_accepted"] > 0 and "Dormand-Prince" in b.meta["method"]
    for key in ("q", "dq", "x", "tau"):
        scale = float(np.abs(a[key]).max())
        assert float(np.abs(a[key] - b[key]).max()) <= 1e-9 * scale, key


def test_without_the_compiled_engine_the_python_loop_runs_and_says_so(tmp_path: Path) -> None:
    env = {**os.environ, "FTTPNN_PIN_ENGINE": "python"}
    code = (
        "from fttpnn_pin import apply_overrides, paper_scenario, simulate\n"
        "s = apply_overrides(paper_scenario(), ['timing.duration=0.005'])\n"
        "for _ in range(3):\n"
        "    r = simulate(s, 'pid')\n"
        "print(r.meta['engine'])\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          timeout=300, cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "python"
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Python reference loop" in lines[0]  # once, not per run


def test_asking_for_the_compiled_engine_when_absent_is_a_clear_error(monkeypatch) -> None:
    from fttpnn_pin import ConfigError

    monkeypatch.setenv("FTTPNN_PIN_ENGINE", "python")
    with pytest.raises(ConfigError, match="engine 'compiled' is not available"):
        simulate(apply_overrides(paper_scenario(), ["timing.duration=0.005"]), "pid",
                 engine="compiled")  # fmt: skip


def test_the_engines_own_laws_run_without_the_gil(monkeypatch) -> None:
    """advance() releases the GIL for the engine's own laws (a plugin's keeps it: it calls
    Python every period): another Python thread counts meanwhile. The run is one advance()
    call over all its steps; with the GIL held the counting thread would get at most a
    switch interval (0.1 ms here) of it, against a tenth of the call asserted."""
    import threading
    import time

    real = native.SampledRun
    during: list[tuple[int, float]] = []
    count = [0]

    class OneCall:
        def __init__(self, **kwargs: object) -> None:
            self.run = real(**kwargs)

        def advance(self, until: int) -> tuple:
            before, started = count[0], time.perf_counter()
            status = self.run.advance(10**12)  # every step in one call
            during.append((count[0] - before, time.perf_counter() - started))
            return status

    stop = threading.Event()

    def counting() -> None:
        while not stop.is_set():
            count[0] += 1

    monkeypatch.setattr(native, "SampledRun", OneCall)
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-4)
    counter = threading.Thread(target=counting, daemon=True)
    counter.start()
    try:
        before, started = count[0], time.perf_counter()
        time.sleep(0.05)  # the counting rate, the GIL free
        rate = (count[0] - before) / (time.perf_counter() - started)
        simulate(apply_overrides(paper_scenario(), ["timing.duration=5.0"]), "pid",
                 engine="compiled")  # fmt: skip
    finally:
        stop.set()
        counter.join()
        sys.setswitchinterval(interval)
    ((counted, took),) = during
    assert took > 0.02, took  # 100,000 steps: long beside the switch interval
    assert counted > 0.1 * rate * took, (counted, rate, took)
