"""Plugin controllers in the compiled plant loop (issue 23's second half).

The engine keeps ABA, RK4, the sensor, the actuator chain, the null-space term, the guards and
the recording in C++, and calls a Python plugin once per control period with the same
Measurement record the Python loop builds. Held here: the two loops give the same run (the
example plugins, every real-arm fault, whole arms with the null-space term and the pose
task); a plugin that is the built-in PID gives the built-in compiled PID's run; the record's
arrays are fresh every period and equal to what the Python loop would have built; every way a
plugin fails is the same error on both loops.
"""

from __future__ import annotations

import os
import runpy
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pytest
from whole_arm_helpers import PANDA_Q, whole_arm_scenario

from fttpnn_pin.control import REGISTRY, Measurement, register_controller
from fttpnn_pin.control.measurement import ReferenceRows, measure
from fttpnn_pin.control.plugins import PluginError
from fttpnn_pin.errors import ConfigError
from fttpnn_pin.scenario.core import apply_overrides, paper_scenario
from fttpnn_pin.scenario.resolve import arm_for
from fttpnn_pin.sim.engine import native_module
from fttpnn_pin.sim.run import simulate
from fttpnn_pin.sim.setup import prepare

native, why = native_module()
pytestmark = pytest.mark.skipif(
    native is None and not os.environ.get("FTTPNN_REQUIRE_NATIVE"),
    reason=f"compiled engine not installed: {why}",
)

ROOT = Path(__file__).resolve().parents[1]
PLUGIN = ROOT / "examples" / "plugin"
PAPER_PID = paper_scenario().pid


class PidClone:
    """The built-in PID (control/baselines.py) written as a plugin: kp e + ki int e + kd de
    through J^T, the integral advanced by the rectangle rule after the torque."""

    name = "pid_clone"

    def __init__(self, params: dict[str, Any]) -> None:
        self.kp, self.ki, self.kd = PAPER_PID.kp, PAPER_PID.ki, PAPER_PID.kd

    def start(self, setup: Any) -> None:
        self.integral, self.dt = np.zeros(setup.m), setup.control_period

    def torque(self, m: Measurement) -> np.ndarray:
        tau_x = self.kp * m.e + self.ki * self.integral + self.kd * m.de
        self.integral = self.integral + self.dt * m.e
        return m.J.T @ tau_x


class Keeper:
    """Keeps every record it is given, and returns a list (the adapter converts it)."""

    name = "keeper"
    kept: ClassVar[list[Measurement]] = []

    def __init__(self, params: dict[str, Any]) -> None:
        pass

    def start(self, setup: Any) -> None:
        Keeper.kept = []

    def torque(self, m: Measurement) -> list[float]:
        Keeper.kept.append(m)
        return (m.J.T @ (300.0 * m.e + 20.0 * m.de)).tolist()


@pytest.fixture
def plugins() -> Iterator[None]:
    """The example plugins, the PID clone and the keeper registered, then removed."""
    sys.path.insert(0, str(PLUGIN / "src"))
    try:
        from fttpnn_ge_nn import GeHangWoon

        scope = runpy.run_path(str(PLUGIN / "workspace_pd.py"), run_name="workspace_pd")
        for factory in (GeHangWoon, scope["WorkspacePD"], PidClone, Keeper):
            register_controller(factory)
        yield
    finally:
        sys.path.remove(str(PLUGIN / "src"))
        for name in ("ge_nn", "mypd", "pid_clone", "keeper"):
            REGISTRY.pop(name, None)


def _agree(a: Any, b: Any, keys: tuple[str, ...], tol: float, what: str) -> None:
    for key in keys:
        scale = max(float(np.abs(a[key]).max()), 1e-300)
        worst = float(np.abs(a[key] - b[key]).max()) / scale
        assert worst <= tol, (what, key, worst)


STATE = ("q", "dq", "tau", "tau_cmd", "x", "e")


@pytest.mark.parametrize("name", ["ge_nn", "mypd", "pid_clone"])
def test_both_loops_give_the_same_plugin_run(plugins: None, name: str) -> None:
    """0.3 s of the paper scenario, as tests/test_native.py holds the built-in laws."""
    scenario = apply_overrides(paper_scenario(), ["timing.duration=0.3"])
    a, b = simulate(scenario, name, engine="python"), simulate(scenario, name, engine="compiled")
    assert a.meta["engine"] == "python" and b.meta["engine"] == "compiled"
    assert set(a.arrays) == set(b.arrays)
    _agree(a, b, tuple(k for k in a.arrays if a[k].dtype.kind == "f"), 1e-12, name)
    assert simulate(scenario, name).meta["engine"] == "compiled"  # what auto picks


def test_a_plugin_that_is_the_builtin_pid_gives_its_compiled_run(plugins: None) -> None:
    """The record the engine builds is what its own laws read: the clone's run is the
    built-in PID's, both compiled, to rounding (Eigen's J^T tau_x against numpy's)."""
    scenario = apply_overrides(paper_scenario(), ["timing.duration=0.3"])
    clone = simulate(scenario, "pid_clone", engine="compiled")
    builtin = simulate(scenario, "pid", engine="compiled")
    _agree(clone, builtin, STATE, 1e-12, "pid")


FAULTS = {
    "saturation": ["actuator.torque_limit=[50, 40]"],
    "rate limit": ["actuator.rate_limit=[6000, 9000]"],
    "motor": ["actuator.bandwidth=200", "actuator.stall_torque=[120, 60]",
              "actuator.no_load_speed=[30, 40]", "actuator.friction=[0.5, 0.3]",
              "actuator.armature=[0.01, 0.005]"],
    "sensor": ["sensor.q_noise=1e-4", "sensor.dq_noise=[1e-3, 2e-3]", "sensor.counts_per_rev=8192",
               "sensor.delay=2"],
    "disturbance": ["disturbance.kind='noise'", "disturbance.amplitude=[2, 1]",
                    "disturbance.time=0.02"],
    "plant": ["plant.mass_scale=[1.2, 0.9]", "plant.com_shift=[0.02, 0, 0, -0.05, 0.01, 0]"],
    "payload": ["payload.mass=0.5", "payload.time=0.05"],
}  # fmt: skip


@pytest.mark.parametrize("fault", list(FAULTS))
def test_every_real_arm_model_runs_a_plugin_alike(plugins: None, fault: str) -> None:
    """0.1 s of each fault (a saturated loop is chaotic later, tests/test_native.py)."""
    scenario = apply_overrides(paper_scenario(), ["timing.duration=0.1", *FAULTS[fault]])
    a = simulate(scenario, "ge_nn", engine="python")
    b = simulate(scenario, "ge_nn", engine="compiled")
    _agree(a, b, (*STATE, "signal_s"), 1e-11, fault)
    if fault == "saturation":
        assert np.any(a.arrays["tau_cmd"] != a.tau)


@pytest.mark.parametrize("task", ["position", "pose"])
def test_a_redundant_arm_runs_a_plugin_alike(plugins: None, task: str) -> None:
    """The 7-joint Panda, n > m, the null-space term added after the plugin's torque."""
    scenario = whole_arm_scenario("panda", task, PANDA_Q, 0.05, "nullspace.kp=40",
                                  "nullspace.kd=3", "timing.duration=0.03")  # fmt: skip
    a = simulate(scenario, "mypd", engine="python")
    b = simulate(scenario, "mypd", engine="compiled")
    assert a.meta["n"] == 7 and b.meta["m"] == (6 if task == "pose" else 3)
    _agree(a, b, STATE, 1e-11, task)
    assert np.abs(a.tau - a.tau_cmd).max() == 0  # no actuator: the command is applied
    assert float(np.abs(a.arrays["nullspace_drift"]).max()) > 0


def test_the_record_is_fresh_every_period_and_the_python_loops(plugins: None) -> None:
    """Kept records stay as they were (nothing writes into their arrays again), share no
    memory, and hold what measure() builds from the logged state."""
    scenario = apply_overrides(paper_scenario(), ["timing.duration=0.01"])
    run = simulate(scenario, "keeper", engine="compiled")
    kept = Keeper.kept
    assert len(kept) == run.t.size and all(type(m) is Measurement for m in kept)
    arm, rows = arm_for(scenario), ReferenceRows(prepare(scenario, "pid").reference)
    data = arm.new_data()
    fields = ("q", "dq", "x", "dx", "J", "Jdot", "e", "de")
    for k in (0, 1, 77, run.t.size - 1):
        m = kept[k]
        want = measure(arm, data, run.t[k], run.q[k], run.dq[k], rows.at(k))
        assert m.t == want.t and type(m.t) is type(want.t)
        for name in ("xd", "dxd", "ddxd", "beta", "beta_dot"):
            np.testing.assert_array_equal(getattr(m, name), getattr(want, name), err_msg=name)
        for name in fields:
            got, ref = getattr(m, name), getattr(want, name)
            assert got.dtype == np.float64 and got.shape == ref.shape, name
            assert got.flags.c_contiguous and got.flags.writeable, name
            np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-13, err_msg=name)
        np.testing.assert_array_equal(m.dJ, m.Jdot)
    arrays = [getattr(m, name) for m in kept[:50] for name in fields]
    assert not any(np.shares_memory(a, b) for i, a in enumerate(arrays) for b in arrays[i + 1 :])


def _bad(name: str, torque: Any) -> type:
    def start(self: Any, setup: Any) -> None:
        self.n = setup.n

    return type(name, (), {"name": name, "__init__": lambda self, p: None, "start": start,
                           "torque": torque})  # fmt: skip


def _raise(exc: Any) -> Any:
    # a new exception every call: one kept in the class would hold its last traceback's
    # frames (the loop's, the compiled stepper in them) past the test, to nanobind's exit check
    def torque(self: Any, m: Measurement) -> np.ndarray:
        raise exc()

    return torque


@pytest.fixture
def bad() -> Iterator[None]:
    makers = {
        "shape": lambda self, m: np.zeros(self.n + 1),
        "nan": lambda self, m: np.full(self.n, np.nan) if m.t > 0.001 else np.zeros(self.n),
        "text": lambda self, m: "fast",
        "ints": lambda self, m: np.zeros(self.n, dtype=int),
        "column": lambda self, m: np.zeros((self.n, 1)),
        "raises": _raise(lambda: RuntimeError("my bug")),
        "ours": _raise(lambda: ConfigError("a package error, passed through", key="x")),
        "interrupt": _raise(KeyboardInterrupt),
    }
    for name, torque in makers.items():
        register_controller(_bad(name, torque))
    yield
    for name in makers:
        REGISTRY.pop(name, None)


@pytest.mark.parametrize(
    ("name", "error", "message"),
    [
        ("shape", PluginError, "controller plugin 'shape': torque() at t = 0 s returned shape "
         "(3,); the arm has 2 joints: return shape (2,)"),
        ("column", PluginError, "controller plugin 'column': torque() at t = 0 s returned shape "
         "(2, 1); the arm has 2 joints: return shape (2,)"),
        ("nan", PluginError, "controller plugin 'nan': torque() at t = 0.00105 s returned a "
         "non-finite torque [nan, nan]"),
        ("text", PluginError, "controller plugin 'text': torque() at t = 0 s returned str, not 2 "
         "numbers; return a numpy array of shape (2,)"),
        ("raises", PluginError, "controller plugin 'raises': torque() at t = 0 s raised "
         "RuntimeError: my bug"),
        ("ours", ConfigError, "a package error, passed through"),
        ("interrupt", KeyboardInterrupt, ""),
    ],
)  # fmt: skip
def test_a_failing_plugin_fails_alike_on_both_loops(
    bad: None, name: str, error: type[BaseException], message: str
) -> None:
    scenario = apply_overrides(paper_scenario(), ["timing.duration=0.01"])
    for engine in ("python", "compiled"):
        with pytest.raises(error) as caught:
            simulate(scenario, name, engine=engine)
        assert str(caught.value) == message, engine
        if name == "raises":  # the plugin's own exception, with its frame, is the cause
            cause = caught.value.__cause__
            assert isinstance(cause, RuntimeError) and cause.__traceback__ is not None


def test_an_integer_torque_is_converted_on_both_loops(bad: None) -> None:
    scenario = apply_overrides(paper_scenario(), ["timing.duration=0.01"])
    for engine in ("python", "compiled"):
        run = simulate(scenario, "ints", engine=engine)
        assert run.tau_cmd.dtype == np.float64 and not run.tau_cmd.any()


def test_a_plugin_in_continuous_mode_is_refused_on_the_compiled_engine(plugins: None) -> None:
    scenario = apply_overrides(paper_scenario(), ["timing.duration=0.01",
                                                  "timing.mode='continuous'"])  # fmt: skip
    with pytest.raises(ConfigError, match="the compiled continuous loop runs the package's own"):
        simulate(scenario, "mypd", engine="compiled")
