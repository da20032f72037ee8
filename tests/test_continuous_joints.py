"""Arms with continuous joints (issue 30): Pinocchio's configuration q (a continuous joint's
(cos, sin): nq > n), moved by ``pin.integrate`` in both engines.

Two arms: a small spatial 3R whose first and last joints are ``type="continuous"`` (beside its
twin with the same joints revolute, which moves identically: the same physics in other
coordinates), and the Kinova Jaco2 of example-robot-data (6 joints, 3 continuous, nq 9),
taken as a user would: ``validate``, ``scale``, ``simulate``, ``replay --html``.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path
from typing import ClassVar

import numpy as np
import pinocchio as pin
import pytest
from test_replay_frames import assert_frames_follow_the_run
from urdf_texts import SPATIAL_3R

from fttpnn_pin import apply_overrides, load_arm, load_scenario, simulate
from fttpnn_pin.control.base import Measurement
from fttpnn_pin.control.nullspace import Nullspace, NullSpaceTerm
from fttpnn_pin.errors import RunFileError
from fttpnn_pin.model.configuration import difference, integrate, to_angles, to_configuration
from fttpnn_pin.scenario.core import scenario_to_dict
from fttpnn_pin.sim.engine import native_arm, native_module
from fttpnn_pin.sim.plant import rk4_step
from fttpnn_pin.sim.real_arm import joint_limits
from fttpnn_pin.sim.results import Run, check_layout, load_run
from fttpnn_pin.viz.replay import play as replay

HERE = Path(__file__).resolve().parent
DOCS = HERE.parent / "docs" / "controller.md"
JACO2 = "package://example-robot-data/robots/kinova_description/robots/kinova.urdf"
JACO2_TIP = "j2s6s200_end_effector"

REVOLUTE_3R = SPATIAL_3R
CONTINUOUS_3R = REVOLUTE_3R.replace('"j1" type="revolute"', '"j1" type="continuous"').replace(
    '"j3" type="revolute"', '"j3" type="continuous"'
)
assert CONTINUOUS_3R.count('type="continuous"') == 2


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    """A fresh ``python -m fttpnn_pin`` process."""
    return subprocess.run([sys.executable, "-m", "fttpnn_pin", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=900)  # fmt: skip


def _agree(a: Run, b: Run, keys: tuple[str, ...], tol: float) -> None:
    """As tests/test_plugin_engine.py: the largest difference against the array's scale (e's
    against x's: an error that is nearly zero cancels x_d - x)."""
    for key in keys:
        scale = max(float(np.abs(a["x" if key == "e" else key]).max()), 1e-300)
        worst = float(np.abs(a[key] - b[key]).max()) / scale
        assert worst <= tol, (key, worst)


def _re_integrated(path: Path, k: int) -> tuple[np.ndarray, np.ndarray]:
    """docs/controller.md's re-integration of period k (numpy and Pinocchio alone)."""
    block = DOCS.read_text().split("<!-- re-integrate: tests/test_run_file_v2.py -->", 1)[1]
    scope: dict[str, object] = {"path": str(path), "k": k}
    exec(compile(block.split("```python", 1)[1].split("```", 1)[0], str(DOCS), "exec"), scope)
    q1, dq1 = scope["q1"], scope["dq1"]
    assert isinstance(q1, np.ndarray) and isinstance(dq1, np.ndarray)
    return q1, dq1


# -- the small arm ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def arms(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The continuous 3R, its revolute twin, and a scenario for each (``scale`` on the
    continuous one; the twin's is the same with its URDF)."""
    where = tmp_path_factory.mktemp("arms")
    (where / "cont.urdf").write_text(CONTINUOUS_3R)
    (where / "rev.urdf").write_text(REVOLUTE_3R)
    urdf = str(where / "cont.urdf")
    made = _cli("scale", "--urdf", urdf, "--tip-frame", "tip", "--no-check", cwd=where)
    assert made.returncode == 0, made.stderr
    (where / "cont.toml").write_text(made.stdout)
    (where / "rev.toml").write_text(made.stdout.replace(urdf, str(where / "rev.urdf")))
    return {name: where / name for name in ("cont.urdf", "rev.urdf", "cont.toml", "rev.toml")}


def _scenario(path: Path, *overrides: str) -> object:
    return apply_overrides(load_scenario(path), ["timing.duration=0.3", *overrides])


def test_a_continuous_joint_is_two_coordinates_and_one_velocity(arms: dict[str, Path]) -> None:
    arm, twin = load_arm(arms["cont.urdf"]), load_arm(arms["rev.urdf"])
    assert (arm.n, arm.nq, arm.continuous) == (3, 5, True)
    assert (twin.n, twin.nq, twin.continuous) == (3, 3, False)
    assert [j.shortname() for j in arm.model.joints[1:]] == ["JointModelRUBZ", "JointModelRY",
                                                             "JointModelRUBY"]  # fmt: skip
    lower, upper = arm.angle_limits()  # no angle limit on a continuous joint
    assert lower.tolist() == [-np.inf, -3.0, -np.inf] and upper.tolist() == [np.inf, 3.0, np.inf]
    limits = joint_limits(arm)
    assert limits.lower.tolist() == [-np.inf, -3.0, -np.inf]
    angles = np.array([3.0, -1.2, -2.5])
    q = arm.configuration(angles)
    assert np.allclose(q, [np.cos(3.0), np.sin(3.0), -1.2, np.cos(-2.5), np.sin(-2.5)], atol=0)
    assert np.allclose(arm.angles(q), angles, rtol=0, atol=1e-15)
    # the same pose as the revolute twin at the same angles
    data, tdata = arm.new_data(), twin.new_data()
    assert np.allclose(arm.tip_coordinates(data, q), twin.tip_coordinates(tdata, angles),
                       rtol=0, atol=1e-15)  # fmt: skip
    # integrate turns the angle (across pi here), difference takes the short way round
    v = np.array([0.4, 0.1, -0.9])
    assert np.allclose(arm.angles(arm.integrate(q, v)), np.angle(np.exp(1j * (angles + v))),
                       rtol=0, atol=1e-14)  # fmt: skip
    assert np.allclose(arm.difference(q, arm.integrate(q, v)), v, rtol=0, atol=1e-14)


def test_the_paper_arm_with_continuous_joints_is_the_paper_arm(tmp_path: Path) -> None:
    """validate's closed forms (1)-(5), (51)-(58) take the angles of a continuous joint's
    (cos, sin): the paper's arm with both joints continuous passes all of them."""
    from fttpnn_pin import paper_urdf

    urdf = tmp_path / "paper_continuous.urdf"
    urdf.write_text(paper_urdf().read_text().replace('type="revolute"', 'type="continuous"'))
    assert load_arm(urdf).nq == 4
    done = _cli("validate", "--urdf", str(urdf), "--gravity=0,-9.8,0", "--samples", "300",
                cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    assert "IK(FK(q)) = q, elbow = sign(q2)" in done.stdout and "result: PASS" in done.stdout


def test_a_revolute_arm_keeps_its_numbers_untouched() -> None:
    """On a revolute arm (nq = n) the helpers are q itself, q + v and q1 - q0: the bits of
    every run made before continuous joints (and of pin.integrate: checked here)."""
    model = load_arm().model
    rng = np.random.default_rng(3)
    q, v = rng.uniform(-3, 3, (2, 2))
    assert to_configuration(model, q) is q and to_angles(model, q) is q
    assert integrate(model, q, v).tobytes() == (q + v).tobytes()
    assert integrate(model, q, v).tobytes() == pin.integrate(model, q, v).tobytes()
    assert difference(model, q, v).tobytes() == (v - q).tobytes()


def test_rk4_on_the_circle_is_rk4_on_the_angle(arms: dict[str, Path]) -> None:
    """One plant step of the continuous arm from (cos, sin) lands where the revolute twin's
    RK4 on the angles does (pin.integrate at every stage, not q + h v: that would leave the
    unit circle and give another motion)."""
    arm, twin = load_arm(arms["cont.urdf"]), load_arm(arms["rev.urdf"])
    rng = np.random.default_rng(0)
    for _ in range(20):
        angles, dq, tau = rng.uniform(-3, 3, 3), rng.normal(0, 3, 3), rng.normal(0, 5, 3)
        q1, dq1 = rk4_step(arm, arm.new_data(), arm.configuration(angles), dq, tau, 1e-3)
        a1, da1 = rk4_step(twin, twin.new_data(), angles, dq, tau, 1e-3)
        assert np.allclose(arm.angles(q1), np.angle(np.exp(1j * a1)), rtol=0, atol=1e-12)
        assert np.allclose(dq1, da1, rtol=0, atol=1e-11)
        assert np.allclose(np.hypot(q1[[0, 3]], q1[[1, 4]]), 1.0, rtol=0, atol=1e-15)


def test_the_engine_integrates_and_differences_as_pinocchio(arms: dict[str, Path]) -> None:
    module, why = native_module()
    if module is None:
        pytest.skip(why)
    arm = load_arm(arms["cont.urdf"])
    engine = native_arm(module, arm)
    assert (engine.n, engine.nq) == (3, 5)
    rng = np.random.default_rng(1)
    data = arm.new_data()
    for _ in range(50):
        q, q2 = arm.configuration(rng.uniform(-3, 3, (2, 3)))
        v, dq, tau = rng.normal(size=(3, 3))
        assert np.allclose(engine.integrate(q, v), pin.integrate(arm.model, q, v), atol=1e-15)
        assert np.allclose(engine.difference(q, q2), pin.difference(arm.model, q, q2),
                           atol=1e-15)  # fmt: skip
        assert np.array_equal(engine.aba(q, dq, tau), pin.aba(arm.model, data, q, dq, tau))
        assert np.array_equal(engine.kinematics(q, dq)[0], arm.kinematics(data, q, dq)[0])


def test_the_posture_term_takes_the_short_way_round(arms: dict[str, Path]) -> None:
    """q - q_p is pin.difference: a posture at 3.1 rad seen from -3.1 rad is 0.083 rad away,
    not 6.2 (q - q_p on the (cos, sin) would be neither). Both engines' term alike."""
    arm = load_arm(arms["cont.urdf"])
    posture = arm.configuration(np.array([3.1, 0.2, -3.1]))
    q = arm.configuration(np.array([-3.1, 0.3, 3.1]))
    J = np.array([[1.0, 0.0, 0.0]])  # a task along joint 1 alone: joints 2 and 3 are free
    params = Nullspace(kp=10.0, kd=0.0, damping=0.0)
    zeros = np.zeros(3)
    s = Measurement(0.0, q, zeros, zeros[:1], zeros[:1], J, 0 * J, *([zeros[:1]] * 7))
    tau = NullSpaceTerm(params, posture, arm.model).torque(s)
    away = np.array([2 * np.pi - 6.2, 0.1, 6.2 - 2 * np.pi])
    assert np.allclose(tau, [0.0, -10 * away[1], -10 * away[2]], rtol=0, atol=1e-12)
    module, _why = native_module()
    if module is None:
        return
    spec = module.ControlSpec()
    spec.kind = module.Kind.pid
    spec.nullspace_kp, spec.nullspace_kd, spec.nullspace_damping = 10.0, 0.0, 0.0
    spec.posture = posture.tolist()
    ctrl = module.Controller(spec, 3, 1, native_arm(module, arm))
    assert np.allclose(ctrl.nullspace(q, zeros, J), tau, rtol=0, atol=1e-12)


def test_the_sensor_quantises_and_noises_the_angle(arms: dict[str, Path]) -> None:
    """An encoder reads an angle: its step and noise act on atan2(sin, cos) and give back a
    (cos, sin) on the unit circle; both engines alike, with a delay."""
    from fttpnn_pin.sim import setup

    scenario = _scenario(arms["cont.toml"], "sensor.counts_per_rev=64", "sensor.q_noise=0.01",
                         "sensor.delay=2", "sensor.dq_noise=0.001")  # fmt: skip
    prepared = setup.prepare(scenario, "pid")
    real = prepared.real
    from fttpnn_pin.sim.engine.python import _Sensor

    sensor = _Sensor(real, prepared.q0, prepared.dq0, prepared.arm.model)
    arm = prepared.arm
    q = arm.configuration(np.array([2.0, -0.7, 3.1]))
    for k in range(3):
        qm, _dqm = sensor.read(k, q, prepared.dq0)
    angle = np.floor(arm.angles(q) / real.q_quantum + 0.5) * real.q_quantum + real.q_noise[2]
    assert np.allclose(qm, arm.configuration(angle), rtol=0, atol=1e-15)
    a, b = simulate(scenario, "pid", engine="python"), simulate(scenario, "pid", engine="compiled")
    _agree(a, b, ("q", "dq", "tau", "x", "e"), 1e-11)


@pytest.mark.parametrize("controller", ["pid", "ctc", "fttpnn"])
@pytest.mark.parametrize("mode", ["sampled", "continuous"])
def test_the_two_engines_and_the_revolute_twin_run_alike(
    arms: dict[str, Path], controller: str, mode: str
) -> None:
    """Python and compiled on the continuous arm agree (1e-11, tests/test_plugin_engine.py's
    bound; the continuous mode's adaptive steps: 1e-9, tests/test_native.py's); PID and CTC,
    which read q only through the kinematics and the model, move the continuous arm as its
    revolute twin (FTTP-NN's network reads q itself, (cos, sin) here: another controller)."""
    overrides = [f'timing.mode="{mode}"']
    if controller == "fttpnn" and mode == "sampled":
        # off the path: on it r(0) = 0, and Es sgn(r) takes the sign of the engines' rounding
        # of J dq (Eigen's, numpy's), a revolute arm's as well
        overrides.append("initial.on_path=false")
    scenario = _scenario(arms["cont.toml"], *overrides)
    a = simulate(scenario, controller, engine="python")
    b = simulate(scenario, controller, engine="compiled")
    assert a.q.shape == b.q.shape == (a.t.size, 5) and a.meta["nq"] == 5
    assert a.meta["continuous_joints"] == b.meta["continuous_joints"] == [0, 2]
    if mode == "continuous":
        assert a.meta["evaluations"] == b.meta["evaluations"]
    _agree(a, b, ("q", "dq", "tau", "x", "e"), 1e-11 if mode == "sampled" else 1e-9)
    assert np.allclose(np.hypot(b.q[:, [0, 3]], b.q[:, [1, 4]]), 1.0, rtol=0, atol=1e-14)
    if controller == "fttpnn":
        return
    twin = simulate(_scenario(Path(str(arms["rev.toml"])), *overrides), controller,
                    engine="compiled")  # fmt: skip
    assert np.allclose(b.joint_angles, twin.q, rtol=0, atol=1e-10)
    assert np.allclose(b.tau, twin.tau, rtol=0, atol=1e-9 * float(np.abs(twin.tau).max()))


class _Seer:
    """A plugin that keeps the q it is shown and pushes the tip along the error."""

    name = "cj_seer"
    seen: ClassVar[list[np.ndarray]] = []

    def __init__(self, params: dict[str, object]) -> None:
        pass

    def start(self, setup: object) -> None:
        _Seer.seen = []

    def torque(self, m: Measurement) -> np.ndarray:
        _Seer.seen.append(m.q)
        return m.J.T @ (300.0 * m.e + 20.0 * m.de)


def test_a_plugin_sees_the_configuration_on_both_engines(arms: dict[str, Path]) -> None:
    from fttpnn_pin.control import REGISTRY, register_controller

    register_controller(_Seer)
    try:
        scenario = _scenario(arms["cont.toml"], "timing.duration=0.02")
        a = simulate(scenario, "cj_seer", engine="python")
        seen_python = np.array(_Seer.seen)
        b = simulate(scenario, "cj_seer", engine="compiled")
        seen_compiled = np.array(_Seer.seen)
    finally:
        REGISTRY.pop("cj_seer", None)
    assert seen_python.shape == seen_compiled.shape == (a.t.size, 5)
    assert np.array_equal(seen_compiled, b.q) and np.array_equal(seen_python, a.q)
    _agree(a, b, ("q", "dq", "tau", "x", "e"), 1e-11)


def test_a_run_file_keeps_the_configuration_and_rebuilds_x(
    arms: dict[str, Path], tmp_path: Path
) -> None:
    scenario = _scenario(arms["cont.toml"], "timing.duration=0.05")
    run = simulate(scenario, "pid", engine="compiled")
    path = run.save(tmp_path)
    with np.load(path) as f:  # the file itself: q is (cos, sin) where a joint is continuous
        q, meta = f["q"], json.loads(str(f["meta"]))
    assert q.shape == (run.t.size, 5) and meta["nq"] == 5 and meta["continuous_joints"] == [0, 2]
    assert np.allclose(q[:, 0] ** 2 + q[:, 1] ** 2, 1.0, rtol=0, atol=1e-15)
    loaded = load_run(tmp_path)
    assert "x" in loaded.arrays.derived and loaded.q.tobytes() == run.q.tobytes()
    assert loaded.x.tobytes() == run.x.tobytes()  # rebuilt from q: Pinocchio's FK, same bits
    assert np.allclose(loaded.joint_angles[:, 1], q[:, 2], rtol=0, atol=0)
    # a meta that misnames the continuous joints is refused, not misread
    bad = {**run.meta, "continuous_joints": [0, 1, 2]}
    with pytest.raises(RunFileError, match="continuous_joints"):
        check_layout(run.arrays, bad)


def test_a_continuous_joints_angle_is_unwrapped_along_the_run_and_drawn(
    arms: dict[str, Path],
) -> None:
    """Run.joint_angles turns (cos, sin) back into angles, on past pi as the joint turns; the
    joint figure draws them (no angle limit on a continuous joint)."""
    from fttpnn_pin.sim.derive import joint_angles
    from fttpnn_pin.viz.joints import plot_joints

    arm = load_arm(arms["cont.urdf"])
    turning = np.column_stack([np.linspace(2.5, 4.0, 50), np.linspace(0.3, -0.3, 50),
                               np.linspace(-2.0, -5.0, 50)])  # fmt: skip
    q = arm.configuration(turning)
    angles = joint_angles(q, [0, 2])
    assert np.allclose(angles[:, 0], turning[:, 0], rtol=0, atol=1e-12)
    assert np.allclose(angles[:, 1], turning[:, 1], rtol=0, atol=0)
    assert np.allclose(angles[:, 2], turning[:, 2], rtol=0, atol=1e-12)
    run = simulate(_scenario(arms["cont.toml"], "timing.duration=0.05"), "pid")
    fig = plot_joints({"pid": run})
    drawn = fig.axes[0].get_lines()[0].get_ydata()
    assert np.allclose(drawn[[0, -1]], run.joint_angles[[0, -1], 0], rtol=0, atol=0)
    assert not any("not drawn" in t.get_text() for ax in fig.axes for t in ax.texts)


# -- the Kinova Jaco2 ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def jaco2(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    """``scale`` on the Jaco2 (its own check run included), then 0.2 s of its scenario on
    both engines, saved."""
    where = tmp_path_factory.mktemp("jaco2")
    made = _cli("scale", "--urdf", JACO2, "--tip-frame", JACO2_TIP, cwd=where)
    assert made.returncode == 0, made.stderr
    assert "Traceback" not in made.stderr
    (where / "jaco2.toml").write_text(made.stdout)
    scenario = apply_overrides(load_scenario(where / "jaco2.toml"), ["timing.duration=0.2"])
    runs = {e: simulate(scenario, "fttpnn", engine=e) for e in ("python", "compiled")}
    paths = {e: run.save(where / e) for e, run in runs.items()}
    return {"where": where, "scenario": scenario, "runs": runs, "paths": paths,
            "scale": made}  # fmt: skip


def test_jaco2_validates_in_one_process_without_a_traceback(tmp_path: Path) -> None:
    done = _cli("validate", "--urdf", JACO2, "--tip-frame", JACO2_TIP, "--params", "urdf",
                "--samples", "200", cwd=tmp_path)  # fmt: skip
    assert done.returncode in (0, 3), done.stderr
    assert "Traceback" not in done.stderr + done.stdout
    assert "J = dx/dq vs finite differences" in done.stdout  # FD along pin.integrate
    assert re.search(r"J = dx/dq vs finite differences\s+\S+\s+\S+\s+\S+ rel \+ \S+\s+yes",
                     done.stdout)  # fmt: skip


def test_jaco2_scale_writes_angles_and_a_scenario_that_runs(jaco2: dict[str, object]) -> None:
    scenario = jaco2["scenario"]
    data = scenario_to_dict(scenario)  # type: ignore[arg-type]
    assert len(data["initial"]["q_guess"]) == 6  # joint angles, not Pinocchio's nine entries
    runs = jaco2["runs"]
    assert isinstance(runs, dict)
    for run in runs.values():
        assert run.q.shape == (run.t.size, 9) and run.dq.shape == (run.t.size, 6)
        assert run.meta["continuous_joints"] == [0, 3, 5] and run.meta["n"] == 6
        assert np.all(np.isfinite(run.tau)) and run.t[-1] == pytest.approx(0.2)


def test_jaco2_both_engines_give_the_same_run(jaco2: dict[str, object]) -> None:
    runs = jaco2["runs"]
    assert isinstance(runs, dict)
    _agree(runs["python"], runs["compiled"], ("q", "dq", "tau", "tau_cmd", "x", "e"), 1e-11)


@pytest.mark.parametrize("engine", ["python", "compiled"])
def test_jaco2_re_integrated_outside_the_package(jaco2: dict[str, object], engine: str) -> None:
    """docs/controller.md's dozen lines of numpy and Pinocchio (pin.integrate at each stage)
    land on the next row of the continuous arm's run, at instants across the run."""
    paths, runs = jaco2["paths"], jaco2["runs"]
    assert isinstance(paths, dict) and isinstance(runs, dict)
    run = runs[engine]
    worst = 0.0
    rows = run.t.size
    for k in (0, 1, rows // 3, 2 * rows // 3, rows - 2):
        q1, dq1 = _re_integrated(paths[engine], k)
        worst = max(worst, float(np.abs(q1 - run.q[k + 1]).max()))
        assert np.allclose(dq1, run.dq[k + 1], rtol=0, atol=1e-8)
        assert np.allclose(np.hypot(q1[[0, 4, 7]], q1[[1, 5, 8]]), 1.0, rtol=0, atol=1e-15)
    assert worst <= 1e-8


def test_jaco2_run_file_round_trips(jaco2: dict[str, object]) -> None:
    paths, runs = jaco2["paths"], jaco2["runs"]
    assert isinstance(paths, dict) and isinstance(runs, dict)
    for engine, run in runs.items():
        loaded = load_run(paths[engine])
        assert loaded.q.tobytes() == run.q.tobytes()
        assert np.array_equal(loaded.x, run.x), engine
        assert np.allclose(loaded.e, run.e, rtol=0, atol=1e-15)


def test_jaco2_replays_as_a_page_whose_frames_follow_the_run(
    jaco2: dict[str, object], tmp_path: Path
) -> None:
    paths = jaco2["paths"]
    assert isinstance(paths, dict)
    page = tmp_path / "jaco2.html"
    done = _cli("replay", str(paths["compiled"]), "--html", str(page), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr and page.stat().st_size > 0
    mine = tmp_path / "speed.html"  # every frame posed at its sample's (cos, sin) q
    run = load_run(paths["compiled"])
    replay.write_html_replay(run, mine, speed=0.5)
    assert assert_frames_follow_the_run(run, mine, 0.5) > 10
