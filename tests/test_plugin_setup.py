"""A plugin's ``Setup`` gives it the arm (issue 33): a copy of the reduced Pinocchio model, its
data, the URDF, gravity, joints, tip, limits and actuator; and nothing it does with them, or
with the arrays of its records, changes the run, its log or its scores.

The gravity compensation is checked against the closed form of the double pendulum's
generalized gravity, written from the URDF's masses, centres of mass and joint origins
(read here, with ElementTree: not through Pinocchio).
"""

from __future__ import annotations

import dataclasses
import json
import math
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

from fttpnn_pin import load_run
from fttpnn_pin.control import REGISTRY, Measurement, register_controller
from fttpnn_pin.control.plugins import Setup
from fttpnn_pin.errors import ConfigError
from fttpnn_pin.scenario.core import apply_overrides, load_scenario
from fttpnn_pin.scenario.resolve import arm_for
from fttpnn_pin.sim.engine import native_module
from fttpnn_pin.sim.metrics import summarize
from fttpnn_pin.sim.real_arm import joint_limits
from fttpnn_pin.sim.run import simulate
from fttpnn_pin.sim.setup import prepare

ENGINES = ("python", "compiled") if native_module()[0] is not None else ("python",)


class GravityCompensation:
    """tau = g(q) from the arm's own model, as docs/your-controller.md writes it."""

    name = "gcomp_test"

    def __init__(self, params: dict[str, Any]) -> None:
        pass

    def start(self, setup: Setup) -> None:
        self.model, self.data = setup.model, setup.data
        GravityCompensation.setup = setup

    def torque(self, m: Measurement) -> np.ndarray:
        return pin.computeGeneralizedGravity(self.model, self.data, m.q).copy()


class Twin:
    """Gravity compensation, joint damping and a workspace spring, from a model of its own."""

    name = "twin_test"

    def __init__(self, params: dict[str, Any]) -> None:
        pass

    def start(self, setup: Setup) -> None:
        self.model = pin.Model(setup.model)
        self.data = self.model.createData()

    def torque(self, m: Measurement) -> np.ndarray:
        g = pin.computeGeneralizedGravity(self.model, self.data, m.q)
        return g - 2.0 * m.dq + m.J.T @ (50.0 * m.e + 5.0 * m.de)


class Vandal(Twin):
    """The twin's torque, then every change it can make to what it was handed: the model
    and data of its Setup (gravity, masses, joint placements), the Setup's arrays, its
    record's measured state and kinematics in place, and (refused) the reference."""

    name = "vandal_test"
    refused: list[str] = []  # noqa: RUF012 (reset by each run's start)

    def start(self, setup: Setup) -> None:
        super().start(setup)
        Vandal.refused = []
        self.setup = setup
        self._wreck()

    def _wreck(self) -> None:
        model = self.setup.model
        model.gravity = pin.Motion(np.array([0.0, 0.0, 50.0, 0.0, 0.0, 0.0]))
        for j in range(1, model.njoints):
            model.inertias[j] = pin.Inertia(7.0, np.array([0.1, 0.2, 0.3]), np.eye(3))
            model.jointPlacements[j] = pin.SE3.Identity()
        model.armature = np.full(model.nv, 3.0)
        pin.forwardKinematics(model, self.setup.data, pin.randomConfiguration(model))
        for array in (self.setup.q0, self.setup.gravity, self.setup.lower, self.setup.upper,
                      self.setup.effort_limit, self.setup.torque_limit):  # fmt: skip
            array[...] = 0.0

    def torque(self, m: Measurement) -> np.ndarray:
        tau = Twin.torque(self, m)
        self._wreck()
        for what, array in (("xd", m.xd), ("dxd", m.dxd), ("beta", m.beta),
                            ("setup.xd", self.setup.reference.xd)):  # fmt: skip
            try:
                array[...] = 0.0
            except ValueError:
                Vandal.refused.append(what)
        for array in (m.q, m.dq, m.x, m.dx, m.J, m.Jdot, m.e, m.de):
            array[...] = 1e3
        return tau


@pytest.fixture
def plugins() -> Iterator[None]:
    for cls in (GravityCompensation, Twin, Vandal):
        register_controller(cls)
    yield
    for cls in (GravityCompensation, Twin, Vandal):
        REGISTRY.pop(cls.name, None)


def _rx(angle: float, v: np.ndarray) -> np.ndarray:
    """v rotated by ``angle`` [rad] about the x axis."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([v[0], c * v[1] - s * v[2], s * v[1] + c * v[2]])


def _double_pendulum_gravity(urdf: str, q: np.ndarray, g: float) -> np.ndarray:
    """The holding torque g(q) [N m] of the double pendulum, in closed form.

    Both joints turn about x (the URDF's axes; checked), with gravity -g along z, so a mass
    m at world position p below joint j contributes m g dz/dq_j = m g (y of p about joint
    j's axis), and tau_j = g sum of m_i times the y of its centre of mass relative to
    joint j, over the links joint j carries.
    """
    root = ET.fromstring(urdf)
    links = {link.get("name"): link for link in root.iter("link")}
    joints = {joint.get("name"): joint for joint in root.iter("joint")}

    def xyz(element: ET.Element | None) -> np.ndarray:
        assert element is not None
        assert element.get("rpy", "0 0 0").split() == ["0", "0", "0"]
        return np.array([float(v) for v in element.get("xyz", "0 0 0").split()])

    def inertial(name: str) -> tuple[float, np.ndarray]:
        body = links[name].find("inertial")
        assert body is not None
        mass = body.find("mass")
        assert mass is not None
        return float(mass.get("value", "nan")), xyz(body.find("origin"))

    for name in ("joint1", "joint2"):
        axis = joints[name].find("axis")
        assert axis is not None and axis.get("xyz") == "1 0 0", name
    m1, c1 = inertial("link1")
    m2, c2 = inertial("link2")
    d = xyz(joints["joint2"].find("origin"))  # joint 2 in link 1's frame
    q1, q12 = float(q[0]), float(q[0] + q[1])
    y1 = _rx(q1, c1)[1]  # link 1's centre of mass about joint 1
    y2_about_2 = _rx(q12, c2)[1]  # link 2's about joint 2
    y2_about_1 = _rx(q1, d)[1] + y2_about_2
    return g * np.array([m1 * y1 + m2 * y2_about_1, m2 * y2_about_2])


@pytest.mark.parametrize("engine", ENGINES)
def test_gravity_compensation_from_setup_model_holds_the_double_pendulum(
    plugins: None, engine: str
) -> None:
    scenario = apply_overrides(load_scenario("double_pendulum"), ["timing.duration=0.2"])
    run = simulate(scenario, GravityCompensation.name, engine=engine)
    assert run.meta["engine"] == engine
    arm = arm_for(scenario)
    urdf = arm.urdf_path.read_text(encoding="utf-8")
    assert GravityCompensation.setup.urdf_text == urdf
    g = -float(scenario.arm.gravity[2])
    assert g == 9.81 and tuple(scenario.arm.gravity[:2]) == (0.0, 0.0)
    q0 = run.q[0]
    held = _double_pendulum_gravity(urdf, q0, g)
    assert np.all(np.abs(held) > 0.01)  # both joints hold a weight at this q0
    # at rest it stays at rest, under the analytic holding torque at every step
    assert np.abs(run.q - q0).max() < 1e-12 and np.abs(run.dq).max() < 1e-12
    for k in (0, len(run.t) // 2, len(run.t) - 1):
        assert np.allclose(run.tau[k], _double_pendulum_gravity(urdf, run.q[k], g),
                           rtol=1e-12, atol=1e-15), k  # fmt: skip


def test_setup_gives_a_copy_of_the_arm_and_its_limits(plugins: None) -> None:
    scenario = apply_overrides(
        load_scenario("double_pendulum"),
        ["timing.duration=0.01", "actuator.torque_limit=[0.5, 0.4]", "actuator.rate_limit=900"],
    )
    prepared = prepare(scenario, GravityCompensation.name)
    setup = GravityCompensation.setup
    arm = prepared.arm
    assert setup.model is not arm.model and setup.model is not prepared.real.plant
    assert setup.model.nq == arm.nq and setup.n == arm.n == 2 and setup.m == arm.m == 2
    for j in range(1, arm.model.njoints):
        assert setup.model.inertias[j] == arm.model.inertias[j]
        assert setup.model.jointPlacements[j] == arm.model.jointPlacements[j]
    assert setup.gravity.tolist() == [0.0, 0.0, -9.81] == setup.model.gravity.linear.tolist()
    assert setup.joints == ("joint1", "joint2") and setup.locked_joints == ()
    assert setup.tip_frame == arm.tip_frame and setup.tip_offset == (0.0, 0.0, 0.2)
    assert setup.model.frames[setup.tip_frame_id].name == setup.tip_frame
    assert setup.urdf_path == arm.urdf_path and setup.task == "planar"
    limits = joint_limits(arm)
    pairs = {"lower": limits.lower, "upper": limits.upper, "velocity_limit": limits.velocity,
             "effort_limit": limits.effort}  # fmt: skip
    for name, want in pairs.items():
        assert np.array_equal(getattr(setup, name), want), name
    assert setup.torque_limit.tolist() == [0.5, 0.4] and setup.rate_limit.tolist() == [900.0] * 2
    assert setup.actuator == scenario.actuator and setup.control_period == 5e-5
    # the reference is read-only, the other arrays the plugin's own
    with pytest.raises(ValueError, match="read-only"):
        setup.reference.xd[0, 0] = 1.0
    assert setup.lower.flags.writeable and setup.lower is not limits.lower


@pytest.mark.parametrize("locked", [None, (0.3, -0.5, 0.7)])
def test_setup_gives_the_locked_joints_angles(plugins: None, locked: tuple | None) -> None:
    # the UR5's first three joints; its wrist locked at arm.locked_q, or neutral (0 each)
    sets = ["timing.duration=0.001"] + ([] if locked is None else [f"arm.locked_q={list(locked)}"])
    prepared = prepare(apply_overrides(load_scenario("ur5_3dof"), sets), GravityCompensation.name)
    setup = GravityCompensation.setup
    assert setup.locked_joints == ("wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
    assert setup.locked_q == (locked or (0.0, 0.0, 0.0))
    # what the reduced model was built from: the whole URDF at (q0, locked_q) puts the tip
    # frame where the reduced model at q0 does
    full = pin.buildModelFromUrdf(str(setup.urdf_path))
    q = pin.neutral(full)
    for name, value in [*zip(setup.joints, setup.q0, strict=True),
                        *zip(setup.locked_joints, setup.locked_q, strict=True)]:  # fmt: skip
        q[full.joints[full.getJointId(name)].idx_q] = value
    data = full.createData()
    pin.framesForwardKinematics(full, data, q)
    pin.framesForwardKinematics(setup.model, setup.data, setup.q0)
    at = setup.data.oMf[setup.tip_frame_id]
    assert np.allclose(data.oMf[full.getFrameId(setup.tip_frame)].homogeneous, at.homogeneous,
                       atol=1e-12)  # fmt: skip
    assert prepared.arm.locked_joints == setup.locked_joints
    with pytest.raises(ConfigError, match=r"Setup.locked_q = \(0.1,\): expected one finite"):
        dataclasses.replace(setup, locked_q=(0.1,))


def test_a_setup_that_does_not_fit_is_refused(plugins: None) -> None:
    scenario = apply_overrides(load_scenario("double_pendulum"), ["timing.duration=0.01"])
    prepare(scenario, GravityCompensation.name)
    setup = GravityCompensation.setup
    for change, words in (
        ({"q0": np.zeros(3)}, "Setup.q0 has shape (3,); the model has nq = 2"),
        ({"n": 3}, "Setup.model has nv = 2; the arm has n = 3 joints"),
        ({"task": "pose"}, "Setup.task = 'pose' does not fit m = 2"),
        ({"tip_frame_id": 0}, "Setup.tip_frame_id = 0 is not frame 'link2_offset'"),
        ({"effort_limit": np.zeros(3)}, "Setup.effort_limit has shape (3,); expected (2,)"),
        ({"joints": ("joint1",)}, "Setup.joints = ('joint1',) are not the model's"),
    ):
        with pytest.raises(ConfigError, match=words.replace("(", r"\(").replace(")", r"\)")):
            dataclasses.replace(setup, **change)


def _scores(summary: Any) -> str:
    """A summary's JSON but for the names of its controller (the twin's is another)."""
    named = ("controller", "label")
    return json.dumps({k: v for k, v in dict(summary).items() if k not in named}, sort_keys=True)


@pytest.mark.parametrize("engine", ENGINES)
def test_a_plugin_wrecking_what_it_is_handed_changes_nothing_recorded(
    plugins: None, engine: str, tmp_path: Path
) -> None:
    # the Panda at 1 ms: 7 joints on a position task, so the loop adds the null-space term,
    # which reads the record's J after the plugin's call (the Python loop's, before its copy)
    scenario = apply_overrides(load_scenario("panda_1ms"), ["timing.duration=0.2"])
    twin = simulate(scenario, Twin.name, engine=engine)
    run = simulate(scenario, Vandal.name, engine=engine)
    again = simulate(scenario, Twin.name, engine=engine)  # the arm kept in the process: intact
    assert set(Vandal.refused) == {"xd", "dxd", "beta", "setup.xd"}
    assert "nullspace_drift" in run.arrays and np.abs(twin.dq).max() > 1e-3  # it moves
    for other in (twin, again):
        assert set(run.arrays) == set(other.arrays)
        for key, value in other.arrays.items():
            assert np.array_equal(run.arrays[key], value, equal_nan=True), key
    summary = summarize(run)
    assert _scores(summary) == _scores(summarize(twin))
    run.save(tmp_path, summary)
    reloaded = load_run(tmp_path / "run.npz")
    for key in ("q", "dq", "tau", "x", "xd", "e", "bound_lo", "bound_hi", "eps"):
        assert np.array_equal(reloaded[key], run[key], equal_nan=True), key
    assert json.dumps(summarize(reloaded), sort_keys=True) == json.dumps(summary, sort_keys=True)
