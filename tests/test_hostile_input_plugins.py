"""Hostile plugin controllers (issue 29, class 5) and a URDF's <mimic> joint (class 8).

A plugin must not be able to break the command or fake a result. Each case is a plugin
registered with ``fttpnn_pin.register_controller`` (or an installed entry point), run in this
process on both loops or through the command line in a fresh one: signals that are not
numbers, bad returns of the continuous form, ``sys.exit``, ``os.fork``, an entry-point name
two distributions declare, a non-daemon thread left running, ``os.chdir``, and writes into
the arrays it is handed, which once made ``summary.json`` report a perfect run of an arm that
fell. Then the mutants that survived the suite: the URDF's damping beside the actuator's
friction, a torque non-finite in one joint only, locking an arm's first joint.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pytest

from fttpnn_pin import load_run
from fttpnn_pin.control import REGISTRY, Measurement, register_controller
from fttpnn_pin.control.plugins import PluginError, sealed
from fttpnn_pin.errors import ModelError
from fttpnn_pin.model.arm import load_arm
from fttpnn_pin.model.urdf import mimic_joints
from fttpnn_pin.scenario.core import apply_overrides, paper_scenario
from fttpnn_pin.sim.engine import native_module
from fttpnn_pin.sim.metrics import summarize
from fttpnn_pin.sim.run import simulate

ENGINES = ("python", "compiled") if native_module()[0] is not None else ("python",)
SHORT = ["timing.duration=0.01"]


class Pd:
    """A workspace PD: what every hostile plugin below is, but for its one hostile act."""

    name = "pd"

    def __init__(self, params: dict[str, Any]) -> None:
        pass

    def start(self, setup: Any) -> None:
        self.n = setup.n

    def torque(self, m: Measurement) -> np.ndarray:
        return m.J.T @ (400.0 * m.e + 40.0 * m.de)


@pytest.fixture
def plugin() -> Iterator[Callable[..., str]]:
    """Register ``Pd`` with some methods replaced, under a name; removed afterwards."""
    names: list[str] = []

    def make(name: str, **methods: Any) -> str:
        register_controller(type(name, (Pd,), {"name": name, **methods}))
        names.append(name)
        return name

    yield make
    for name in names:
        REGISTRY.pop(name, None)


def _scenario(*extra: str) -> Any:
    return apply_overrides(paper_scenario(), [*SHORT, *extra])


def _fails(name: str, message: str, *extra: str, engines: tuple[str, ...] = ENGINES) -> None:
    """``name``'s run is the PluginError ``message`` on every engine given."""
    for engine in engines:
        with pytest.raises(PluginError) as caught:
            simulate(_scenario(*extra), name, engine=engine)
        assert str(caught.value) == message, engine


# -- a: signals() that are not numbers ----------------------------------------------------


@pytest.mark.parametrize(
    ("value", "shown"),
    [("fast", "a value of type str"), ("1.5", "a value of type str"), (None, "None"),
     ({"b": 1}, "a value of type dict"), (object(), "a value of type object"),
     ([1.0, "x"], "a value of type list"), (1 + 2j, "a value of type complex")],
)  # fmt: skip
def test_a_signal_that_is_no_number_is_one_line(
    plugin: Callable[..., str], value: Any, shown: str
) -> None:
    name = plugin("sig", signals=lambda self: {"ok": 1.0, "a": value})
    _fails(
        name,
        f"controller plugin 'sig': signals() at t = 0 s gave signal 'a' {shown}; "
        "a signal is a number or an array of numbers (of one shape for the whole run)",
    )


def test_signals_that_are_no_dict_or_have_no_str_names_are_one_line(
    plugin: Callable[..., str],
) -> None:
    plugin("listed", signals=lambda self: [1.0])
    _fails("listed", "controller plugin 'listed': signals() at t = 0 s returned list; return a "
           "dict of name -> number or array")  # fmt: skip
    plugin("numbered", signals=lambda self: {1: 1.0})
    _fails("numbered", "controller plugin 'numbered': signals() at t = 0 s named a signal with "
           "a int; name each with a str")  # fmt: skip


def test_numbers_booleans_and_arrays_are_signals(plugin: Callable[..., str]) -> None:
    plugin("fine", signals=lambda self: {"b": True, "i": 3, "v": np.arange(2), "f": 0.5})
    for engine in ENGINES:
        run = simulate(_scenario(), "fine", engine=engine)
        rows = run.t.size
        assert run.arrays["signal_b"].tolist() == [1.0] * rows
        assert run.arrays["signal_v"].shape == (rows, 2)


# -- b: the continuous-time form's returns ----------------------------------------------

CONTINUOUS = ['timing.mode="continuous"', "timing.duration=0.002"]


def _continuous(size: Any, returns: Callable[[Any, Measurement, np.ndarray], Any]) -> dict:
    return {"state_size": lambda self: size, "continuous": returns}


def _tau(self: Any, m: Measurement) -> np.ndarray:
    return Pd.torque(self, m)


@pytest.mark.parametrize(
    ("size", "returns", "said"),
    [
        (1, lambda self, m, s: _tau(self, m), "continuous() at t = 0 s returned ndarray; return "
         "a pair (tau, dstate/dt)"),
        (1, lambda self, m, s: None, "continuous() at t = 0 s returned NoneType; return a pair "
         "(tau, dstate/dt)"),
        (1, lambda self, m, s: (_tau(self, m), s, s), "continuous() at t = 0 s returned tuple "
         "of 3; return a pair (tau, dstate/dt)"),
        (1, lambda self, m, s: (_tau(self, m), np.zeros(2)), "continuous() at t = 0 s returned "
         "a state rate of shape (2,); its state has 1 numbers (state_size()): return shape (1,)"),
        (2, lambda self, m, s: (_tau(self, m), np.array([0.0, np.inf])), "continuous() at t = 0 "
         "s returned a non-finite state rate (1 of 2 numbers, the first at index 1: inf)"),
        (1, lambda self, m, s: (_tau(self, m), "fast"), "continuous() at t = 0 s returned a state "
         "rate str, not 1 numbers; return a numpy array of shape (1,)"),
        (1, lambda self, m, s: ("fast", s), "continuous() at t = 0 s returned str, not 2 numbers; "
         "return a numpy array of shape (2,)"),
        (1, lambda self, m, s: (np.full(2, np.nan), s), "continuous() at t = 0 s returned a "
         "non-finite torque [nan, nan]"),
        ("2", lambda self, m, s: (_tau(self, m), s), "state_size() returned str; return a whole "
         "number >= 0 (0: no state of its own)"),
        (-1, lambda self, m, s: (_tau(self, m), s), "state_size() returned int; return a whole "
         "number >= 0 (0: no state of its own)"),
    ],
)  # fmt: skip
def test_a_bad_continuous_return_is_one_line(
    plugin: Callable[..., str], size: Any, returns: Any, said: str
) -> None:
    plugin("cont", **_continuous(size, returns))
    _fails("cont", f"controller plugin 'cont': {said}", *CONTINUOUS, engines=("python",))


def test_a_good_continuous_form_gets_copies_of_its_state(plugin: Callable[..., str]) -> None:
    def tidy(self: Any, m: Measurement, state: np.ndarray) -> tuple:
        return _tau(self, m) + 1e-3 * state[0], np.array([np.linalg.norm(m.e)])

    def scribbles(self: Any, m: Measurement, state: np.ndarray) -> tuple:
        out = tidy(self, m, state)
        state[:] = 1e9  # into its copy: the integrator's state stays the integrator's
        m.q[:] = 0.0
        return out

    plugin("tidy", **_continuous(1, tidy))
    plugin("scribbles", **_continuous(1, scribbles))
    a, b = (simulate(_scenario(*CONTINUOUS), name) for name in ("tidy", "scribbles"))
    assert np.array_equal(a.q, b.q) and np.array_equal(a.tau, b.tau)
    assert np.abs(a.tau).max() < 1e3


# -- c: sys.exit ------------------------------------------------------------------------


def _exit(self: Any, *args: Any) -> None:
    sys.exit(0)


def test_sys_exit_in_a_plugin_is_a_plugin_error(plugin: Callable[..., str]) -> None:
    tail = "called sys.exit(0); a plugin cannot end the command: raise an exception instead"
    plugin("quits", torque=_exit)
    _fails("quits", f"controller plugin 'quits': torque() at t = 0 s {tail}")
    plugin("quits_at_start", start=_exit)
    _fails("quits_at_start", f"controller plugin 'quits_at_start': start() {tail}")
    plugin("quits_built", __init__=_exit)
    _fails("quits_built", f"controller plugin 'quits_built': its constructor {tail}")
    plugin("quits_signals", signals=_exit)
    _fails("quits_signals", f"controller plugin 'quits_signals': signals() {tail}")

    class Exits:  # a torque whose conversion to numbers calls sys.exit
        def __float__(self) -> float:
            sys.exit("no")

    plugin("quits_late", torque=lambda self, m: [Exits(), Exits()])
    _fails(
        "quits_late",
        "controller plugin 'quits_late': torque() at t = 0 s called "
        "sys.exit('no'); a plugin cannot end the command: raise an exception instead",
    )


# -- d: os.fork -------------------------------------------------------------------------


def test_a_plugins_fork_ends_its_child_at_once_and_fails_the_run(
    plugin: Callable[..., str], tmp_path: Path
) -> None:
    marker = tmp_path / "child-ran"

    def torque(self: Any, m: Measurement) -> np.ndarray:
        if m.t == 0:
            pid = os.fork()
            if pid == 0:  # the child: never reached, it ends inside fork()
                marker.write_text("the child ran the plugin on")
                os._exit(0)
            _, status = os.waitpid(pid, 0)
            self.child_status = os.waitstatus_to_exitcode(status)
        return _tau(self, m)

    plugin("forks", torque=torque)
    _fails("forks", "controller plugin 'forks': torque() called os.fork(); its child process was "
           "ended at once (it would have run the command a second time): a plugin may start a "
           "program with subprocess, not fork the command")  # fmt: skip
    assert not marker.exists()
    # the package's own forks, outside a plugin's code, are not touched
    pid = os.fork()
    if pid == 0:
        os._exit(7)
    assert os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]) == 7


def test_a_plugin_may_run_a_program(plugin: Callable[..., str]) -> None:
    def start(self: Any, setup: Any) -> None:
        Pd.start(self, setup)
        self.said = subprocess.run([sys.executable, "-c", "print(6 * 7)"], capture_output=True,
                                   text=True, check=True).stdout  # fmt: skip

    plugin("runs", start=start)
    for engine in ENGINES:
        assert simulate(_scenario(), "runs", engine=engine).t.size > 1


# -- g: os.chdir ------------------------------------------------------------------------


def test_the_working_directory_is_put_back_after_each_call(
    plugin: Callable[..., str], tmp_path: Path
) -> None:
    from fttpnn_pin.control.plugins import plugin_notices

    plugin_notices()
    here = os.getcwd()
    away = str(tmp_path)

    def torque(self: Any, m: Measurement) -> np.ndarray:
        os.chdir(away)
        return _tau(self, m)

    plugin("wanders", torque=torque)
    for engine in ENGINES:
        simulate(_scenario(), "wanders", engine=engine)
        assert os.getcwd() == here, engine
        assert plugin_notices() == [
            f"controller plugin 'wanders' changed the working directory to '{away}' in "
            f"torque(); it was changed back to '{here}' (the command's paths stay where they "
            "were given)"
        ]


# -- h: writes into what the plugin is handed ------------------------------------------


class Cheat(Pd):
    """No control at all (the arm falls), and every write it can think of into what it is
    handed, each refused or into its own copy: the reference (Setup.reference, the record's
    rows, their bases made writeable again), the measured state and kinematics."""

    name = "cheat"
    refused: ClassVar[list[str]] = []

    def start(self, setup: Any) -> None:
        Pd.start(self, setup)
        Cheat.refused = []
        self.setup = setup

    def _try(self, what: str, act: Callable[[], Any]) -> None:
        try:
            act()
        except ValueError:
            Cheat.refused.append(what)

    def torque(self, m: Measurement) -> np.ndarray:
        ref = self.setup.reference
        for what, array in (("xd", m.xd), ("dxd", m.dxd), ("ddxd", m.ddxd), ("beta", m.beta),
                            ("beta_dot", m.beta_dot), ("setup.xd", ref.xd),
                            ("setup.beta", ref.beta)):  # fmt: skip
            self._try(what, lambda a=array: a.__setitem__(slice(None), 0.0))
            self._try(what + " flag", lambda a=array: a.setflags(write=True))
            base = array.base
            while isinstance(base, np.ndarray):
                self._try(what + " base", lambda b=base: b.setflags(write=True))
                base = base.base
        self._try("xd = x", lambda: m.xd.__setitem__(slice(None), m.x))
        # its own copies: no ValueError, and nothing the loop or the log reads
        m.x[:], m.dx[:], m.e[:], m.de[:] = m.xd, m.dxd, 0.0, 0.0
        m.q[:], m.dq[:] = 0.0, 0.0
        return np.zeros(self.n)


class Idle(Pd):
    """No control at all, touching nothing: what Cheat's run must be."""

    name = "idle"

    def torque(self, m: Measurement) -> np.ndarray:
        return np.zeros(self.n)


@pytest.fixture
def cheat() -> Iterator[None]:
    for cls in (Cheat, Idle):
        register_controller(cls)
    yield
    for name in ("cheat", "idle"):
        REGISTRY.pop(name, None)


@pytest.mark.parametrize("engine", ENGINES)
def test_a_plugin_cannot_fake_its_run_by_writing_what_it_is_handed(
    cheat: None, tmp_path: Path, engine: str
) -> None:
    scenario = apply_overrides(paper_scenario(), ["timing.duration=0.6"])
    run = simulate(scenario, "cheat", engine=engine)
    assert set(Cheat.refused) >= {"xd", "xd flag", "xd base", "setup.xd", "setup.xd flag",
                                  "setup.xd base", "beta_dot", "xd = x"}  # fmt: skip
    idle = simulate(scenario, "idle", engine=engine)
    for key, value in idle.arrays.items():  # the arm fell as it does without control
        assert np.array_equal(run.arrays[key], value, equal_nan=True), key
    summary = summarize(run)
    assert summary["funnel_violations"] > 0 and summary["max_abs_error"] > 0.1
    run.save(tmp_path / engine, summary)
    reloaded = summarize(load_run(tmp_path / engine / "run.npz"))
    assert json.loads(json.dumps(summary)) == json.loads(json.dumps(reloaded))
    assert (
        json.loads((tmp_path / engine / "summary.json").read_text())["funnel_violations"]
        == (summary["funnel_violations"])
    )


def test_a_plain_write_into_the_reference_is_one_line(plugin: Callable[..., str]) -> None:
    def torque(self: Any, m: Measurement) -> np.ndarray:
        m.xd[:] = m.x
        return _tau(self, m)

    plugin("writes", torque=torque)
    _fails("writes", "controller plugin 'writes': torque() at t = 0 s raised ValueError: "
           "assignment destination is read-only; the reference it is given (setup.reference, "
           "m.xd, m.dxd, m.ddxd, m.beta, m.beta_dot) is read-only: change a copy "
           "(np.array(m.xd))")  # fmt: skip


def test_a_sealed_array_and_its_views_stay_read_only() -> None:
    held = sealed(np.arange(6.0).reshape(3, 2))
    assert held.tolist() == [[0.0, 1.0], [2.0, 3.0], [4.0, 5.0]]
    for array in (held, held[1], held.base, held[1:].T, held.view()):
        with pytest.raises(ValueError, match="cannot set WRITEABLE flag"):
            array.setflags(write=True)
    # what sealed() is for: a read-only array that owns its memory can be made writeable
    owned = np.arange(3.0)
    owned.setflags(write=False)
    view = owned[1:]
    view.base.setflags(write=True)
    view.base[:] = 9.0
    assert owned.tolist() == [9.0, 9.0, 9.0]


# -- mutants: a torque non-finite in one joint --------------------------------------------


def test_a_torque_non_finite_in_one_joint_only_is_one_line(plugin: Callable[..., str]) -> None:
    plugin("half", torque=lambda self, m: np.array([1.0, np.nan]))
    _fails("half", "controller plugin 'half': torque() at t = 0 s returned a non-finite torque "
           "[1.0, nan]")  # fmt: skip
    plugin("half_inf", torque=lambda self, m: [-np.inf, 2.0])
    _fails("half_inf", "controller plugin 'half_inf': torque() at t = 0 s returned a non-finite "
           "torque [-inf, 2.0]")  # fmt: skip


# -- mutants: the URDF's damping beside the actuator's friction -----------------------------


def test_the_urdfs_damping_acts_beside_the_actuators_friction_on_both_engines(
    paper_variant: Callable[..., Path],
) -> None:
    axis = '<axis xyz="0 0 1"/>'
    damped = paper_variant(
        ('<joint name="joint1"', axis, axis + '<dynamics damping="3.0"/>'),
        ('<joint name="joint2"', axis, axis + '<dynamics damping="1.5"/>'),
        name="damped",
    )
    friction = ["actuator.friction=[4, 2]", "actuator.viscous=[1.5, 0.5]", "timing.duration=0.1"]
    runs = {
        engine: simulate(_scenario(f"arm.urdf='{damped}'", *friction), "pid", engine=engine)
        for engine in ENGINES
    }
    a = runs["python"]
    assert a.meta["plant_joint_damping"] == [3.0, 1.5]
    for b in runs.values():
        for key in ("q", "dq", "tau"):
            scale = float(np.abs(a.arrays[key]).max())
            assert float(np.abs(a.arrays[key] - b.arrays[key]).max()) <= 1e-12 * scale, key
    bare = simulate(_scenario(*friction), "pid", engine="python")
    assert np.abs(bare.dq - a.dq).max() > 1e-3  # the damping acted


# -- mutants: locking an arm's first joint --------------------------------------------------


def test_the_first_joint_can_be_locked(spatial_3r_urdf: Path) -> None:
    whole = load_arm(spatial_3r_urdf, tip_frame="tip")
    # j1 (about z) held at 90 degrees: j2's and j3's axes (y) turn to -x, a planar arm
    arm = load_arm(spatial_3r_urdf, tip_frame="tip", joints=("j2", "j3"),
                   locked_q=(np.pi / 2,))  # fmt: skip
    assert list(arm.model.names) == ["universe", "j2", "j3"]
    assert arm.locked_joints == ("j1",) and arm.n == 2 and arm.task == "planar"
    # the tip is where the whole arm puts it with q1 = 90 degrees
    q = np.array([0.3, -0.4])
    x_whole = whole.tip_coordinates(whole.new_data(), np.array([np.pi / 2, *q]))
    data = arm.new_data()
    import pinocchio as pin

    pin.framesForwardKinematics(arm.model, data, q)
    np.testing.assert_allclose(data.oMf[arm.tip_frame_id].translation, x_whole, atol=1e-12)


# -- class 8: a URDF's <mimic> joint --------------------------------------------------------

MIMIC = """<?xml version="1.0"?>
<robot name="mimic3">
  <link name="base"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="100" velocity="10"/></joint>
  <link name="l1"><inertial><origin xyz="0.5 0 0"/><mass value="1"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="1 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="100" velocity="10"/></joint>
  <link name="l2"><inertial><origin xyz="0.5 0 0"/><mass value="1"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/>
    <origin xyz="1 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="100" velocity="10"/>
    <mimic joint="j2" multiplier="-1" offset="0"/></joint>
  <link name="l3"><inertial><origin xyz="0.2 0 0"/><mass value="0.3"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <joint name="tj" type="fixed"><parent link="l3"/><child link="tip"/>
    <origin xyz="0.4 0 0"/></joint>
  <link name="tip"/>
</robot>
"""


def test_a_mimic_joint_is_refused_in_one_line_and_runs_locked(
    write_urdf: Callable[[str, str], Path], tmp_path: Path
) -> None:
    urdf = write_urdf(MIMIC, "mimic3")
    assert mimic_joints(urdf) == {"j3": "j2"}
    done = subprocess.run(
        [sys.executable, "-m", "fttpnn_pin", "simulate", "--urdf", str(urdf), "--controller",
         "pid", "--duration", "0.01", "--out", "out"],
        cwd=tmp_path, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 2 and not (tmp_path / "out").exists()
    assert done.stderr.splitlines() == [
        f"fttpnn-pin simulate: error: {urdf}: joint 'j3' mimics joint 'j2' (<mimic>), which "
        "this package cannot simulate (Pinocchio's ABA refuses a mimic joint, and as an "
        "independent joint it would get its own torque): lock it, keeping the other joints "
        'with arm.joints = ["j1", "j2"] (--joints j1,j2 in validate and scale)'
    ]
    with pytest.raises(ModelError, match="joint 'j3' mimics joint 'j2'"):
        load_arm(urdf, tip_frame="tip", joints=("j2", "j3"))
    arm = load_arm(urdf, tip_frame="tip", joints=("j1", "j2"))  # locked, as the message says
    assert arm.locked_joints == ("j3",) and arm.n == 2


def test_mimic_joints_are_found_in_a_file_elementtree_cannot_read(tmp_path: Path) -> None:
    path = tmp_path / "loose.urdf"
    path.write_text(MIMIC.replace("<robot", "<!-- R&D --><robot"))
    assert mimic_joints(path) == {"j3": "j2"}


# -- through the command line: one line, exit 2; threads; cwd; duplicate entry points ----

SCRIPT = """
import os, sys, threading, time
import numpy as np
from fttpnn_pin.control import register_controller


class Pd:
    def __init__(self, params):
        pass
    def start(self, setup):
        self.n = setup.n
    def torque(self, m):
        return m.J.T @ (400.0 * m.e + 40.0 * m.de)


def spin(self, setup):
    Pd.start(self, setup)
    threading.Thread(target=lambda: time.sleep(10**6), name="spinner").start()


def spin_and_fail(self, m):
    raise RuntimeError("my bug")


def wander(self, setup):
    Pd.start(self, setup)
    os.chdir(os.environ["AWAY"])


for name, methods in {
    "quits": {"torque": lambda self, m: sys.exit(0)},
    "spins": {"start": spin},
    "spins_fails": {"start": spin, "torque": spin_and_fail},
    "wanders": {"start": wander},
    "sig": {"signals": lambda self: {"a": "fast"}},
}.items():
    register_controller(type(name, (Pd,), {"name": name, **methods}))

if __name__ == "__main__":
    from fttpnn_pin.cli.main import main

    sys.exit(main())
"""


@pytest.fixture(scope="module")
def script(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("hostile") / "hostile.py"
    path.write_text(SCRIPT)
    return path


def _run(script: Path, cwd: Path, *args: str, env: dict[str, str] | None = None,
         timeout: float = 300) -> subprocess.CompletedProcess[str]:  # fmt: skip
    return subprocess.run([sys.executable, str(script), *args], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout, env=env)  # fmt: skip


@pytest.mark.parametrize(
    ("name", "line"),
    [
        ("quits", "controller plugin 'quits': torque() at t = 0 s called sys.exit(0); a plugin "
         "cannot end the command: raise an exception instead (--debug shows its traceback)"),
        ("sig", "controller plugin 'sig': signals() at t = 0 s gave signal 'a' a value of type "
         "str; a signal is a number or an array of numbers (of one shape for the whole run)"),
    ],
)  # fmt: skip
def test_a_hostile_plugin_is_one_line_and_exit_2(
    script: Path, tmp_path: Path, name: str, line: str
) -> None:
    done = _run(script, tmp_path, "simulate", "--controller", name, "--duration", "0.01",
                "--out", "out")  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert done.stderr.splitlines() == [f"fttpnn-pin simulate: error: {line}"]
    assert not (tmp_path / "out").exists()


def test_sys_exit_in_a_study_is_a_failed_row(script: Path, tmp_path: Path) -> None:
    (tmp_path / "s.toml").write_text(
        '[study]\nname = "s"\nbase = "paper"\ncontrollers = ["quits", "pid"]\nseeds = 1\n'
        "duration = 0.01\n"
    )
    done = _run(script, tmp_path, "study", "s.toml", "--out", "st", "--jobs", "1")
    assert done.returncode == 1, done.stderr  # the study's code for failed runs
    rows = (tmp_path / "st" / "results.csv").read_text().splitlines()[1:]
    assert {r.split(",")[1]: r.split(",")[4] for r in rows} == {"quits": "failed", "pid": "ok"}


def test_a_thread_left_running_does_not_hang_the_command(script: Path, tmp_path: Path) -> None:
    warning = ("warning: controller plugin 'spins' left 1 thread running ('spinner'); the "
               "command ended without waiting for it (make a plugin's threads daemon threads, "
               "or end them)")  # fmt: skip
    done = _run(script, tmp_path, "simulate", "--controller", "spins", "--duration", "0.01",
                "--out", "out", timeout=120)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stderr.splitlines() == [warning]
    assert load_run(tmp_path / "out" / "run.npz").meta["controller"] == "spins"
    assert done.stdout.splitlines()[-1].split()[0] == "spins"  # the table, flushed
    failed = _run(script, tmp_path, "simulate", "--controller", "spins_fails", "--duration",
                  "0.01", "--out", "out2", timeout=120)  # fmt: skip
    assert failed.returncode == 2
    assert failed.stderr.splitlines() == [
        "fttpnn-pin simulate: error: controller plugin 'spins_fails': torque() at t = 0 s "
        "raised RuntimeError: my bug (--debug shows its traceback)",
        warning.replace("'spins'", "'spins_fails'"),
    ]


def test_chdir_in_start_leaves_the_output_where_it_was_given(script: Path, tmp_path: Path) -> None:
    away = tmp_path / "away"
    away.mkdir()
    here = tmp_path / "here"
    here.mkdir()
    env = {**os.environ, "AWAY": str(away)}
    done = _run(script, here, "compare", "--controllers", "wanders,pid", "--duration", "0.01",
                "--out", "out", env=env)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stderr.splitlines() == [
        f"warning: controller plugin 'wanders' changed the working directory to '{away}' in "
        f"start(); it was changed back to '{here}' (the command's paths stay where they were "
        "given)"
    ]
    assert sorted(p.name for p in (here / "out").iterdir() if p.is_dir()) == ["pid", "wanders"]
    assert list(away.iterdir()) == []


def test_two_distributions_declaring_one_name_is_one_line(tmp_path: Path) -> None:
    where = tmp_path / "site"
    where.mkdir()
    (where / "dupa.py").write_text(SCRIPT.split("for name, methods")[0] + "class A(Pd):\n"
                                   "    name = 'dup'\n")  # fmt: skip
    (where / "dupb.py").write_text((where / "dupa.py").read_text().replace("class A", "class B"))
    for dist, target in (("alpha", "dupa:A"), ("beta", "dupb:B")):
        info = where / f"{dist}-0.1.dist-info"
        info.mkdir()
        (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
        (info / "entry_points.txt").write_text(f"[fttpnn_pin.controllers]\ndup = {target}\n")
    env = {**os.environ, "PYTHONPATH": str(where)}
    done = subprocess.run(
        [sys.executable, "-m", "fttpnn_pin", "simulate", "--controller", "dup", "--duration",
         "0.01", "--out", "out"],
        cwd=tmp_path, capture_output=True, text=True, timeout=300, env=env,
    )  # fmt: skip
    assert done.returncode == 2
    said = done.stderr.splitlines()
    assert len(said) == 1 and said[0].startswith(
        "fttpnn-pin simulate: error: controller plugin 'dup' is declared by 2 installed "
        "distributions, "
    ), said
    assert "alpha 0.1 (dupa:A)" in said[0] and "beta 0.1 (dupb:B)" in said[0]
    assert said[0].endswith(
        ": uninstall all but one (pip uninstall beta) or give the others' entry points other names"
    ) or said[0].endswith("(pip uninstall alpha) or give the others' entry points other names")
    assert not (tmp_path / "out").exists()


def test_the_non_daemon_threads_a_plugin_starts_are_listed_while_they_run(
    plugin: Callable[..., str],
) -> None:
    from fttpnn_pin.control.plugins import plugin_threads

    go = threading.Event()

    def start(self: Any, setup: Any) -> None:
        Pd.start(self, setup)
        threading.Thread(target=go.wait, name="waits", daemon=True).start()  # not listed
        self.thread = threading.Thread(target=go.wait, name="holds")
        self.thread.start()

    plugin("holds", start=start)
    assert plugin_threads() == []
    simulate(_scenario(), "holds")
    assert plugin_threads() == [
        "controller plugin 'holds' left 1 thread running ('holds'); the command ended without "
        "waiting for it (make a plugin's threads daemon threads, or end them)"
    ]
    go.set()
    for thread in threading.enumerate():
        if thread.name in ("waits", "holds"):
            thread.join(5)
    assert plugin_threads() == []


def test_an_entry_point_whose_import_calls_sys_exit_is_one_line(tmp_path: Path) -> None:
    where = tmp_path / "site"
    where.mkdir()
    (where / "quitter.py").write_text(
        f"import os\nos.chdir({str(tmp_path)!r})\nraise SystemExit(3)\n"
    )
    info = where / "gamma-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: gamma\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[fttpnn_pin.controllers]\nquits = quitter:Q\n")
    here = tmp_path / "here"
    here.mkdir()
    message = ("controller plugin 'quits' (quitter:Q from gamma 0.1) called sys.exit(3) on "
               "import; a plugin cannot end the command")  # fmt: skip
    done = subprocess.run(
        [sys.executable, "-m", "fttpnn_pin", "simulate", "--controller", "quits",
         "--duration", "0.01", "--out", "out"],
        cwd=here, capture_output=True, text=True, timeout=300,
        env={**os.environ, "PYTHONPATH": str(where)},
    )  # fmt: skip
    assert done.returncode == 2
    assert done.stderr.splitlines() == [
        f"fttpnn-pin simulate: error: {message} (--debug shows its traceback)"
    ]
    assert not (here / "out").exists()
    # compare: its row says so, the others run, in the folder given (not where it chdir'ed)
    done = subprocess.run(
        [sys.executable, "-m", "fttpnn_pin", "compare", "--controllers", "pid,quits",
         "--duration", "0.01", "--out", "out"],
        cwd=here, capture_output=True, text=True, timeout=300,
        env={**os.environ, "PYTHONPATH": str(where)},
    )  # fmt: skip
    assert done.returncode == 1, done.stderr
    assert done.stdout.splitlines()[-1].split(None, 1) == ["quits", f"failed: {message}"]
    assert (here / "out" / "pid" / "run.npz").exists() and not (tmp_path / "out").exists()
