"""The actuator chain (rate limit, saturation, speed-torque envelope, lag) and the joints'
physics (armature, Coulomb and viscous friction): each stage against its formula on
constructed inputs, the plant against closed forms, both engines against each other, a saved
run re-integrated with Pinocchio alone, and the bad inputs refused."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

from fttpnn_pin import apply_overrides, paper_scenario, simulate
from fttpnn_pin.errors import ConfigError
from fttpnn_pin.scenario import arm_for
from fttpnn_pin.scenario.faults import FRICTION_VELOCITY
from fttpnn_pin.sim.engine import actuate, native_module
from fttpnn_pin.sim.metrics import chatter_limit
from fttpnn_pin.sim.plant import rk4_step, stage_torque
from fttpnn_pin.sim.real_arm import Friction, RealArm, plant_model, realise
from fttpnn_pin.sim.results import Run, load_run

native, _why = native_module()
ENGINES = ["python", "compiled"] if native is not None else ["python"]
TS = 5e-5

# every stage and every plant model on, sized so that each binds in a 0.1 s PID run of the
# paper arm (checked in test_every_stage_binds_in_the_full_chain_run)
FULL = [
    "timing.duration=0.1",
    "actuator.rate_limit=[4e4, 3e4]",
    "actuator.torque_limit=[150, 180]",
    "actuator.stall_torque=[160, 200]",
    "actuator.no_load_speed=[3, 4]",
    "actuator.bandwidth=800",
    "actuator.armature=[0.3, 0.1]",
    "actuator.friction=[4, 2]",
    "actuator.friction_velocity=0.05",
    "actuator.viscous=[1.5, 0.5]",
]


def _real(**changes: Any) -> RealArm:
    """The paper arm's ideal actuator with some fields replaced."""
    scenario = apply_overrides(paper_scenario(), ["timing.duration=0.01"])
    return dataclasses.replace(realise(scenario, arm_for(scenario)), **changes)


# --- each stage against its formula ------------------------------------------------------


def test_the_lag_is_a_first_order_step_response() -> None:
    scenario = apply_overrides(paper_scenario(), ["timing.duration=0.01", "actuator.bandwidth=200"])
    real = realise(scenario, arm_for(scenario))
    a = 1.0 - math.exp(-2 * math.pi * 200 * TS)
    assert real.lag == pytest.approx(a, rel=1e-14) and real.bandwidth == 200
    tau = np.zeros(2)  # the torque before the first sample
    for k in range(200):
        tau = actuate(np.array([1.0, -3.0]), tau, k, real, TS, np.zeros(2))
        want = 1.0 - (1.0 - a) ** (k + 1)
        assert tau == pytest.approx([want, -3.0 * want], rel=1e-12, abs=1e-15), k
    # after one time constant 1 / (2 pi 200) s the response has risen by 1 - 1/e
    tc = round(1 / (2 * math.pi * 200) / TS)
    assert 1.0 - (1.0 - a) ** tc == pytest.approx(1.0 - math.exp(-1.0), abs=0.01)


@pytest.mark.parametrize(
    ("dq", "tau_cmd", "want"),
    [
        (0.0, 25.0, 10.0),  # at rest: the stall torque either way
        (0.0, -25.0, -10.0),
        (2.5, 25.0, 5.0),  # driving at half the no-load speed: half the stall torque
        (2.5, 4.0, 4.0),  # inside the envelope: untouched
        (2.5, -25.0, -10.0),  # braking: the stall torque
        (-2.5, -25.0, -5.0),
        (-1.0, -25.0, -8.0),
        (5.0, 25.0, 0.0),  # at the no-load speed a motor drives nothing
        (7.0, 25.0, 0.0),  # beyond it neither (max(0, ...))
        (7.0, -25.0, -10.0),
    ],
)
def test_the_envelope_bounds_the_torque_by_the_speed(
    dq: float, tau_cmd: float, want: float
) -> None:
    real = _real(stall_torque=np.array([10.0, np.inf]), no_load_speed=np.array([5.0, np.inf]))
    tau = actuate(np.array([tau_cmd, tau_cmd]), np.zeros(2), 3, real, TS, np.array([dq, dq]))
    assert tau[0] == pytest.approx(want, abs=1e-15)
    assert tau[1] == tau_cmd  # the second joint has no envelope


def test_a_flat_envelope_without_a_no_load_speed_is_the_stall_torque() -> None:
    scenario = apply_overrides(paper_scenario(), ["actuator.stall_torque=7"])
    real = realise(scenario, arm_for(scenario))
    assert real.no_load_speed.tolist() == [math.inf, math.inf]
    tau = actuate(np.array([20.0, -20.0]), np.zeros(2), 1, real, TS, np.array([50.0, -50.0]))
    assert tau.tolist() == [7.0, -7.0]


def test_the_rate_limit_moves_toward_the_command_from_the_applied_torque() -> None:
    real = _real(rate_limit=np.array([2e4, 2e4]))  # 1 N m per 50 us period
    prev = np.array([3.0, 3.0])
    assert actuate(np.array([100.0, -100.0]), prev, 1, real, TS).tolist() == [4.0, 2.0]
    assert actuate(np.array([3.5, 2.25]), prev, 1, real, TS).tolist() == [3.5, 2.25]
    # the first instant has no previous torque: the command passes
    assert actuate(np.array([100.0, -100.0]), prev, 0, real, TS).tolist() == [100.0, -100.0]


def test_the_stages_act_in_their_order() -> None:
    """Interval clamps commute while their intervals overlap: the previous torques here lie
    outside the later bounds, so every other order gives another torque."""
    a = 0.5
    real = _real(
        rate_limit=np.array([1e5, 4e4]),  # 5 and 2 N m per period
        torque_limit=np.array([3.0, 100.0]),
        stall_torque=np.array([100.0, 10.0]),
        no_load_speed=np.array([1.0, 10.0]),
        lag=a,
    )
    prev = np.array([10.0, 5.0])
    dq = np.array([0.0, 9.0])  # joint 2 driving at 0.9 of its no-load speed: bound 1 N m
    tau = actuate(np.array([100.0, 0.0]), prev, 1, real, TS, dq)
    # joint 1: rate 10 -> 15, saturation -> 3, envelope (at rest: 100) -> 3, lag 10 + a (3 - 10)
    # (saturation first: 3, rate -> 5, lag 7.5; the lag first: 55 -> 15 -> 3 -> 3)
    assert tau[0] == pytest.approx(10.0 + a * (3.0 - 10.0), rel=1e-15)
    # joint 2: rate 5 -> 3, envelope (3 * 9 > 0: driving) -> 1, lag 5 + a (1 - 5) = 3
    # (the envelope first: 0, rate -> 3, lag 4; the lag first: 2.5 -> 3 -> 1 -> 1)
    assert tau[1] == pytest.approx(5.0 + a * (1.0 - 5.0), rel=1e-15)


def test_friction_is_minus_coulomb_tanh_minus_viscous_at_each_stage() -> None:
    friction = Friction(np.array([2.0, 0.5]), 0.01, np.array([0.3, 0.0]))
    damping = np.array([0.1, 0.2])
    tau = np.array([1.0, -1.0])
    for v in (np.array([0.0, 0.0]), np.array([0.005, -0.02]), np.array([3.0, -4.0])):
        want = tau - damping * v - np.array([2.0, 0.5]) * np.tanh(v / 0.01) - [0.3, 0.0] * v
        assert stage_torque(tau, v, damping, friction) == pytest.approx(want, rel=1e-15)
    # far beyond v_s the whole Coulomb torque acts, against the motion
    fast = stage_torque(np.zeros(2), np.array([1.0, -1.0]), np.zeros(2), friction)
    assert fast == pytest.approx([-2.0 - 0.3, 0.5], rel=1e-15)
    assert FRICTION_VELOCITY == 0.01


def _one_joint(inertia: float, armature: float) -> pin.Model:
    """A single free revolute joint about z carrying a body of that inertia, no gravity."""
    model = pin.Model()
    body = pin.Inertia(1.0, np.zeros(3), np.diag([0.1, 0.1, inertia]))
    j = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "j")
    model.appendBodyToJoint(j, body, pin.SE3.Identity())
    model.gravity.linear = np.zeros(3)
    model.armature = np.array([armature])
    return model


def test_armature_adds_to_the_joints_inertia_in_pinocchios_aba() -> None:
    model = _one_joint(0.2, 0.05)
    ddq = pin.aba(model, model.createData(), np.zeros(1), np.zeros(1), np.array([1.5]))
    assert ddq[0] == pytest.approx(1.5 / (0.2 + 0.05), rel=1e-14)  # q'' = tau / (I + armature)
    if native is not None:  # and in the compiled engine's Pinocchio
        spec, js = native.ArmSpec(), native.JointSpec()
        js.parent, js.type, js.mass, js.armature = 0, 2, 1.0, 0.05
        js.rotation, js.translation = np.eye(3), np.zeros(3)
        js.lever, js.inertia = np.zeros(3), np.diag([0.1, 0.1, 0.2])
        spec.joints, spec.tip_parent, spec.rows = [js], 1, [0]
        spec.tip_rotation, spec.tip_translation = np.eye(3), np.array([0.5, 0.0, 0.0])
        spec.gravity = np.zeros(3)
        mine = native.Arm(spec)
        assert mine.aba(np.zeros(1), np.zeros(1), np.array([1.5]))[0] == pytest.approx(
            1.5 / 0.25, rel=1e-14
        )


def test_the_plant_model_carries_the_armature_and_the_controllers_do_not() -> None:
    scenario = apply_overrides(paper_scenario(), ["actuator.armature=[0.3, 0.1]"])
    arm = arm_for(scenario)
    plant = plant_model(arm, scenario)
    assert np.array(plant.armature).tolist() == [0.3, 0.1]
    assert not np.any(arm.model.armature)
    q = np.array([0.4, -1.0])
    nominal = pin.crba(arm.model, arm.model.createData(), q)
    heavy = pin.crba(plant, plant.createData(), q)
    assert np.allclose(np.triu(heavy - nominal), np.diag([0.3, 0.1]), rtol=0, atol=1e-14)


def test_the_plant_decays_to_the_friction_balanced_speed() -> None:
    """One joint under constant torque with Coulomb (v >> v_s: the full F_c) and viscous
    friction: (I + armature) v' = tau - F_c - b v, v(t) = v_ss + (v0 - v_ss) exp(-b t / J)."""
    inertia, armature, tau, fc, b = 0.2, 0.05, 3.0, 1.0, 0.4
    model = _one_joint(inertia, armature)
    fake = SimpleNamespace(model=model)
    friction = Friction(np.array([fc]), FRICTION_VELOCITY, np.array([b]))
    q, v = np.zeros(1), np.array([1.0])
    data, h, steps = model.createData(), 1e-3, 2000
    for _ in range(steps):
        q, v = rk4_step(fake, data, q, v, np.array([tau]), h, None, friction)  # type: ignore[arg-type]
    j, v_ss = inertia + armature, (tau - fc) / b
    t = steps * h
    want_v = v_ss + (1.0 - v_ss) * math.exp(-b * t / j)
    want_q = v_ss * t + (1.0 - v_ss) * j / b * (1.0 - math.exp(-b * t / j))
    assert v[0] == pytest.approx(want_v, rel=1e-10)
    assert q[0] == pytest.approx(want_q, rel=1e-10)


# --- whole runs ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def full_runs() -> dict[str, Run]:
    scenario = apply_overrides(paper_scenario(), FULL)
    return {engine: simulate(scenario, "pid", engine=engine) for engine in ENGINES}


def _chain(run: Run, without: str = "") -> np.ndarray:
    """The applied torque recomputed from the saved command and the saved (true) dq with the
    formulas of docs/robustness.md and the values of meta["actuator"] only (``without`` one
    of its keys)."""
    act, ts = dict(run.meta["actuator"]), run.meta["control_period"]
    act.pop(without, None)
    if without == "stall_torque":  # the whole envelope
        act.pop("no_load_speed", None)
    none = np.full(run.meta["n"], np.inf)

    def vec(key: str) -> np.ndarray:
        values = act.get(key)
        return none if values is None else np.array([np.inf if v is None else v for v in values])

    rate, limit = vec("rate_limit"), vec("torque_limit")
    stall, no_load = vec("stall_torque"), vec("no_load_speed")
    bandwidth = act.get("bandwidth")
    a = 0.0 if bandwidth is None else 1.0 - math.exp(-2 * math.pi * bandwidth * ts)
    cmd, dq = run.arrays["tau_cmd"], run.dq
    out, prev = np.empty_like(cmd), np.zeros(cmd.shape[1])
    for k in range(cmd.shape[0]):
        u = cmd[k].copy()
        if k > 0:
            u = np.clip(u, prev - rate * ts, prev + rate * ts)
        u = np.clip(u, -limit, limit)
        driving = u * dq[k] > 0
        bound = np.where(driving, stall * np.maximum(0.0, 1.0 - np.abs(dq[k]) / no_load), stall)
        u = np.clip(u, -bound, bound)
        prev = prev + a * (u - prev) if a > 0 else u
        out[k] = prev
    return out


@pytest.mark.parametrize(
    "stage", ["rate_limit", "torque_limit", "stall_torque", "no_load_speed", "bandwidth"]
)
def test_every_stage_binds_in_the_full_chain_run(full_runs: dict[str, Run], stage: str) -> None:
    """Leaving any one stage out of the recomputed chain changes the torque, on each joint
    (so the agreement tests below test every stage)."""
    run = full_runs["python"]
    moved = np.abs(_chain(run, without=stage) - run.tau).max(axis=0)
    assert np.all(moved > 1e-3), (stage, moved)
    ts = run.meta["control_period"]
    assert np.all(np.abs(np.diff(run.tau, axis=0)) / ts <= np.array([4e4, 3e4]) * (1 + 1e-9))


@pytest.mark.parametrize("engine", ENGINES)
def test_the_applied_torque_is_the_chain_of_the_command(full_runs, engine: str) -> None:
    run = full_runs[engine]
    assert np.allclose(_chain(run), run.tau, rtol=0, atol=1e-9 * np.abs(run.tau).max())


@pytest.mark.skipif(native is None, reason="compiled engine not installed")
def test_both_engines_agree_with_every_stage_on(full_runs: dict[str, Run]) -> None:
    a, b = full_runs["python"], full_runs["compiled"]
    assert a.meta["actuator"] == b.meta["actuator"]
    for key in ("q", "dq", "tau", "tau_cmd", "x", "e"):
        scale = max(float(np.abs(a[key]).max()), 1e-300)
        assert float(np.abs(a[key] - b[key]).max()) <= 1e-12 * scale, key


@pytest.mark.skipif(native is None, reason="compiled engine not installed")
def test_both_engines_agree_in_continuous_mode_with_friction_and_armature() -> None:
    scenario = apply_overrides(
        paper_scenario(),
        ["timing.duration=0.1", 'timing.mode="continuous"', "actuator.armature=[0.3, 0.1]",
         "actuator.friction=[4, 2]", "actuator.viscous=0.5", "actuator.torque_limit=500"],
    )  # fmt: skip
    a, b = simulate(scenario, "pid", engine="python"), simulate(scenario, "pid", engine="compiled")
    assert a.meta["evaluations"] == b.meta["evaluations"]
    for key in ("q", "dq", "tau"):
        scale = float(np.abs(a[key]).max())
        assert float(np.abs(a[key] - b[key]).max()) <= 1e-9 * scale, key
    plain = simulate(apply_overrides(scenario, ["actuator.friction=none"]), "pid")
    assert np.abs(plain.q - b.q).max() > 1e-6  # the friction did something


def test_meta_records_every_resolved_value(full_runs: dict[str, Run]) -> None:
    act = full_runs["python"].meta["actuator"]
    assert act == {
        "torque_limit": [150.0, 180.0],
        "rate_limit": [4e4, 3e4],
        "stall_torque": [160.0, 200.0],
        "no_load_speed": [3.0, 4.0],
        "bandwidth": 800.0,
        "armature": [0.3, 0.1],
        "friction": [4.0, 2.0],
        "friction_velocity": 0.05,
        "viscous": [1.5, 0.5],
    }
    ideal = simulate(apply_overrides(paper_scenario(), ["timing.duration=0.005"]), "pid")
    assert ideal.meta["actuator"] == {"torque_limit": [None, None], "rate_limit": [None, None]}
    lagged = simulate(
        apply_overrides(paper_scenario(), ["timing.duration=0.005", "actuator.bandwidth=300"]),
        "pid",
    )
    assert lagged.meta["actuator"]["armature"] is None
    assert lagged.meta["actuator"]["friction_velocity"] is None
    assert lagged.meta["actuator"]["stall_torque"] is None
    # the chatter ceiling follows the torque loop's bandwidth: a square wave at 300 Hz
    assert chatter_limit(lagged.meta["scenario"]) == 600.0
    assert lagged.summary()["chatter_hz_max"] == 600.0


def _outside_rk4(meta: dict[str, Any], q: np.ndarray, v: np.ndarray, tau: np.ndarray):
    """One period of the plant from run.npz's meta with Pinocchio alone."""
    model = pin.buildModelFromUrdf(meta["urdf"])
    model.gravity.linear = np.array(meta["gravity"])
    act, n = meta["actuator"], meta["n"]
    if act.get("armature") is not None:
        model.armature = np.array(act["armature"])
    data = model.createData()
    zero = np.zeros(n)
    d = np.array(meta["plant_joint_damping"]) if meta["plant_joint_damping"] else zero
    b = zero if act.get("viscous") is None else np.array(act["viscous"])
    fc = zero if act.get("friction") is None else np.array(act["friction"])
    vs = act.get("friction_velocity") or 1.0

    def f(q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return pin.aba(model, data, q, v, tau - d * v - b * v - fc * np.tanh(v / vs))

    h = meta["control_period"] / meta["plant_substeps"]
    for _ in range(meta["plant_substeps"]):
        k1q, k1v = v, f(q, v)
        k2q, k2v = v + h / 2 * k1v, f(q + h / 2 * k1q, v + h / 2 * k1v)
        k3q, k3v = v + h / 2 * k2v, f(q + h / 2 * k2q, v + h / 2 * k2v)
        k4q, k4v = v + h * k3v, f(q + h * k3q, v + h * k3v)
        q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        v = v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return q, v


@pytest.mark.parametrize("engine", ENGINES)
def test_a_saved_full_chain_run_reintegrates_outside_the_package(
    full_runs, engine: str, tmp_path: Path
) -> None:
    full_runs[engine].save(tmp_path)
    run = load_run(tmp_path / "run.npz")
    for k in (0, 1, 40, 700, 1500, run.t.size - 2):
        q, v = _outside_rk4(run.meta, run.q[k], run.dq[k], run.tau[k])
        assert np.allclose(q, run.q[k + 1], rtol=0, atol=1e-8), k
        assert np.allclose(v, run.dq[k + 1], rtol=0, atol=1e-8), k
    # without the armature and friction the motion is another one
    bare = {**run.meta, "actuator": {"torque_limit": [None, None]}}
    _, v = _outside_rk4(bare, run.q[700], run.dq[700], run.tau[700])
    assert not np.allclose(v, run.dq[701], rtol=0, atol=1e-8)


def test_urdf_friction_is_read_from_the_urdfs_dynamics(paper_variant) -> None:
    axis = '<axis xyz="0 0 1"/>'
    urdf = paper_variant(
        ('<joint name="joint1"', axis, axis + '<dynamics friction="0.7"/>'),
        ('<joint name="joint2"', axis, axis + '<dynamics friction="0.2"/>'),
    )
    scenario = apply_overrides(
        paper_scenario(), [f"arm.urdf='{urdf}'", "actuator.friction='urdf'", "timing.duration=0.01"]
    )
    real = realise(scenario, arm_for(scenario))
    assert real.friction is not None and real.friction.coulomb is not None
    assert real.friction.coulomb.tolist() == [0.7, 0.2]
    assert real.friction.velocity == FRICTION_VELOCITY and real.friction.viscous is None
    run = simulate(scenario, "pid")
    assert run.meta["actuator"]["friction"] == [0.7, 0.2]
    assert run.meta["actuator"]["friction_velocity"] == FRICTION_VELOCITY


# --- bad input -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("setting", "key"),
    [
        ("actuator.armature=-0.1", "actuator.armature"),
        ("actuator.friction=[1, -1]", "actuator.friction"),
        ("actuator.viscous=-0.5", "actuator.viscous"),
        ("actuator.bandwidth=0", "actuator.bandwidth"),
        ("actuator.stall_torque=-3", "actuator.stall_torque"),
        ("actuator.no_load_speed=0", "actuator.no_load_speed"),
        ("actuator.friction_velocity=0", "actuator.friction_velocity"),
        ("actuator.armature=inf", "actuator.armature"),
        ("actuator.friction='lots'", "actuator.friction"),
    ],
)
def test_bad_values_are_refused_naming_the_key(setting: str, key: str) -> None:
    with pytest.raises(ConfigError) as info:
        apply_overrides(paper_scenario(), [setting])
    assert info.value.key == key and key in str(info.value)


def test_a_no_load_speed_without_a_stall_torque_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"actuator\.stall_torque beside it") as info:
        apply_overrides(paper_scenario(), ["actuator.no_load_speed=3"])
    assert info.value.key == "actuator.no_load_speed"


@pytest.mark.parametrize(
    "key", ["armature", "friction", "viscous", "stall_torque", "no_load_speed"]
)
def test_a_list_of_the_wrong_length_is_refused(key: str) -> None:
    settings = [f"actuator.{key}=[1, 2, 3]"]
    if key == "no_load_speed":
        settings.append("actuator.stall_torque=5")
    scenario = apply_overrides(paper_scenario(), settings)
    with pytest.raises(ConfigError, match="one number per joint") as info:
        realise(scenario, arm_for(scenario))
    assert info.value.key == f"actuator.{key}"


def test_urdf_friction_asked_of_an_arm_without_it_is_refused() -> None:
    scenario = apply_overrides(paper_scenario(), ["actuator.friction='urdf'"])
    with pytest.raises(ConfigError, match="gives no <dynamics friction>") as info:
        realise(scenario, arm_for(scenario))
    assert info.value.key == "actuator.friction"


@pytest.mark.parametrize(
    ("setting", "fix"),
    [("actuator.stall_torque=100", "actuator.stall_torque"),
     ("actuator.bandwidth=500", "actuator.bandwidth")],
)  # fmt: skip
def test_continuous_mode_refuses_the_envelope_and_the_lag(setting: str, fix: str) -> None:
    scenario = apply_overrides(paper_scenario(), ["timing.mode='continuous'", setting])
    with pytest.raises(ConfigError, match=r"timing\.mode") as info:
        realise(scenario, arm_for(scenario))
    assert fix in str(info.value) and "\n" not in str(info.value)


def test_the_command_line_refuses_a_bad_value_in_one_line(tmp_path: Path) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "fttpnn_pin", "simulate", "--set", "actuator.armature=-1",
         "--out", str(tmp_path / "out")],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "actuator.armature" in lines[0] and ">= 0" in lines[0]
    assert not (tmp_path / "out").exists()
