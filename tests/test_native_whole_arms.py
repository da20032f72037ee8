"""The compiled engine on whole arms (issue 20) against Pinocchio and the Python reference: a
6-joint UR5 and a 7-joint Panda, position and pose tasks, n = m and n > m.

Every Pinocchio call and the engine's task error, workspace dynamics, laws and null-space
term on random states, then whole sampled runs of both engines, held to 1e-12."""

from __future__ import annotations

import os

import numpy as np
import pinocchio as pin
import pytest
from whole_arm_helpers import PANDA_Q, whole_arm, whole_arm_scenario

from fttpnn_pin import apply_overrides, simulate
from fttpnn_pin.control import (
    ComputedTorqueController,
    FttpnnController,
    Nullspace,
    NullSpaceTerm,
    PidController,
    RefPoint,
    RobustController,
    measure,
)
from fttpnn_pin.model.workspace import workspace_dynamics
from fttpnn_pin.sim.engine import control_spec, native_arm, native_module
from fttpnn_pin.sim.setup import prepare

native, why = native_module()
pytestmark = pytest.mark.skipif(
    native is None and not os.environ.get("FTTPNN_REQUIRE_NATIVE"),
    reason=f"compiled engine not installed: {why}",
)

# The wrist turned so the tool's rotation vector is near pi/2 and not near pi (as at
# tests/test_whole_arms.py's (.., -1.57, 0)): near pi, log3 loses digits (exp3(log3(R)) is
# off by 1e-14 at 3.06 rad), and a run's x_rot with them, in either engine alike.
UR5_Q = (0.0, -1.2, 1.5, -1.9, 1.57, 0.0)
ARMS = [("ur5", "position"), ("ur5", "pose"), ("panda", "position"), ("panda", "pose")]


def _arm(which: str, task: str):  # type: ignore[no-untyped-def]
    return whole_arm(which, task)


def _home(which: str) -> np.ndarray:
    return np.array(UR5_Q if which == "ur5" else PANDA_Q)


def _scenario(which: str, task: str, *extra: str):  # type: ignore[no-untyped-def]
    """A short run on a small circle centred at the tip of a comfortable configuration."""
    return whole_arm_scenario(which, task, UR5_Q if which == "ur5" else PANDA_Q, 0.05, *extra)


@pytest.mark.parametrize(("which", "task"), ARMS)
def test_every_pinocchio_call_matches_on_whole_arms(which: str, task: str) -> None:
    arm, rng = _arm(which, task), np.random.default_rng(11)
    mine, data = native_arm(native, arm), arm.new_data()
    assert (mine.n, mine.m, mine.pose) == (arm.n, arm.m, arm.pose)
    for _ in range(25):
        q, dq = _home(which) + rng.normal(0, 0.5, arm.n), rng.uniform(-3, 3, arm.n)
        tau = rng.uniform(-20, 20, arm.n)
        ours = mine.kinematics(q, dq)
        for a, b in zip(ours, arm.kinematics(data, q, dq), strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-13)
        # straight from Pinocchio too: all six LOCAL_WORLD_ALIGNED rows for a pose
        pin.computeJointJacobiansTimeVariation(arm.model, data, q, dq)
        pin.updateFramePlacements(arm.model, data)
        J6 = pin.getFrameJacobian(arm.model, data, arm.tip_frame_id, pin.LOCAL_WORLD_ALIGNED)
        placement = data.oMf[arm.tip_frame_id]
        if arm.pose:
            np.testing.assert_allclose(ours[2], J6, rtol=1e-12, atol=1e-13)
            np.testing.assert_allclose(ours[0][3:], pin.log3(placement.rotation), atol=1e-13)
        else:
            np.testing.assert_allclose(ours[2], J6[list(arm.rows)], rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(ours[0][:3], placement.translation, atol=1e-13)
        np.testing.assert_allclose(
            mine.aba(q, dq, tau), pin.aba(arm.model, data, q, dq, tau), rtol=1e-12, atol=1e-11
        )
        for a, b in zip(mine.joint_dynamics(q, dq), arm.joint_dynamics(data, q, dq), strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("which", ["ur5", "panda"])
def test_the_pose_task_error_is_log3_of_the_rotation_between(which: str) -> None:
    """e = [pd - p; log3(exp3(xd_rot) exp3(x_rot)^T)], as Arm.task_error and as the formula
    in numpy, up to rotations of nearly pi."""
    arm, rng = _arm(which, "pose"), np.random.default_rng(12)
    mine = native_arm(native, arm)
    for size in (0.0, 1e-9, 0.3, 1.5, 3.0):
        for _ in range(6):
            x, xd = rng.normal(0, 1, 6), rng.normal(0, 1, 6)
            xd[3:] = pin.log3(pin.exp3(size * _unit(rng)) @ pin.exp3(x[3:]))
            e = mine.task_error(xd, x)
            np.testing.assert_allclose(e, arm.task_error(xd, x), rtol=0, atol=1e-12)
            rot = pin.log3(pin.exp3(xd[3:]) @ pin.exp3(x[3:]).T)
            np.testing.assert_allclose(e[3:], rot, rtol=0, atol=1e-12)
            np.testing.assert_array_equal(e[:3], xd[:3] - x[:3])
    position = native_arm(native, _arm(which, "position"))
    x, xd = rng.normal(0, 1, 3), rng.normal(0, 1, 3)
    np.testing.assert_array_equal(position.task_error(xd, x), xd - x)


def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(0, 1, 3)
    return v / np.linalg.norm(v)


@pytest.mark.parametrize(("which", "task"), ARMS)
def test_workspace_dynamics_match_on_whole_arms(which: str, task: str) -> None:
    """(51)-(53) for a square J (the UR5's pose), the operational-space form for n > m,
    against the Python reference and, for n > m, Pinocchio's own inverse mass matrix."""
    arm, rng = _arm(which, task), np.random.default_rng(13)
    data = arm.new_data()
    for _ in range(15):
        q, dq = _home(which) + rng.normal(0, 0.3, arm.n), rng.uniform(-2, 2, arm.n)
        H, C, g = arm.joint_dynamics(data, q, dq)
        _x, _dx, J, Jdot = arm.kinematics(data, q, dq)
        ours = native.workspace_dynamics(H, C, g, J, Jdot)
        theirs = workspace_dynamics(H, C, g, J, Jdot)
        for a, b in zip(ours, theirs, strict=True):
            assert a.shape == b.shape == (arm.m,) * a.ndim
            np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-11 * np.abs(b).max())
        if arm.n > arm.m:
            minv = pin.computeMinverse(arm.model, arm.new_data(), q)
            minv = np.triu(minv) + np.triu(minv, 1).T
            lam = np.linalg.inv(J @ minv @ J.T)
            jbar = minv @ J.T @ lam
            np.testing.assert_allclose(ours[0], lam, rtol=1e-9, atol=1e-9 * np.abs(lam).max())
            np.testing.assert_allclose(ours[2], jbar.T @ g, rtol=1e-9, atol=1e-9)


def _controllers(scenario, arm, freeze=None):  # type: ignore[no-untyped-def]
    return {
        "fttpnn": FttpnnController(scenario.fttpnn, scenario.funnel),
        "fttpnn_aw": FttpnnController(scenario.fttpnn, scenario.funnel, freeze),
        "pid": PidController(scenario.pid),
        "robust": RobustController(scenario.robust),
        "ctc": ComputedTorqueController(scenario.ctc, arm),
    }


@pytest.mark.parametrize("name", ["fttpnn", "fttpnn_aw", "pid", "robust", "ctc"])
@pytest.mark.parametrize(("which", "task"), [("ur5", "pose"), ("panda", "pose"),
                                             ("panda", "position")])  # fmt: skip
def test_every_law_matches_on_whole_arms(which: str, task: str, name: str) -> None:
    """Both forms of every law at random states and references, a per-coordinate funnel
    (the rotational bounds differ from the position's), the weights after each step."""
    scenario = apply_overrides(_scenario(which, task), ["fttpnn.leakage=0.2"])
    arm, rng = _arm(which, task), np.random.default_rng(14)
    data, m = arm.new_data(), arm.m
    run = prepare(scenario, "pid")
    records = []
    for _ in range(12):
        q, dq = _home(which) + rng.normal(0, 0.3, arm.n), rng.uniform(-2, 2, arm.n)
        x = arm.kinematics(data, q, dq)[0]
        xd = x + rng.normal(0, 0.01, m)  # inside the funnel (FTTP-NN's z within its bounds)
        beta = np.full(m, rng.uniform(0.05, 1.0))
        beta_dot = np.full(m, rng.uniform(-2, 0))
        if arm.pose:
            beta[3:], beta_dot[3:] = rng.uniform(0.05, 1.0), rng.uniform(-2, 0)
        point = RefPoint(xd, rng.normal(0, 0.5, m), rng.normal(0, 1, m), beta, beta_dot)
        records.append(measure(arm, data, 0.0, q, dq, point))
    # fttpnn_aw: a limit half of the steps exceed (the torques of the zero weights)
    plain = FttpnnController(scenario.fttpnn, scenario.funnel)
    plain.start(run.reference, run.q0)
    peaks = [np.abs(plain.continuous(s, np.zeros(plain.state_size()))[0]).max() for s in records]
    freeze = np.full(arm.n, float(np.median(peaks)))
    ctrl = _controllers(scenario, arm, freeze)[name]
    ctrl.start(run.reference, run.q0)
    spec = control_spec(native, name, scenario, arm, freeze if name == "fttpnn_aw" else None)
    theirs = native.Controller(spec, arm.n, m, native_arm(native, arm))
    frozen = 0
    for s in records:
        q, dq, x, dx, J, Jdot, point = s.q, s.dq, s.x, s.dx, s.J, s.Jdot, s
        beta, beta_dot = s.beta, s.beta_dot
        state = rng.normal(0, 1e-3, ctrl.state_size())
        tau, dstate = ctrl.continuous(s, state)
        t2, d2 = theirs.continuous(point.xd, point.dxd, point.ddxd, beta, beta_dot, q, dq, x,
                                   dx, J, Jdot, state.tolist())  # fmt: skip
        np.testing.assert_allclose(t2, tau, rtol=1e-12, atol=1e-12 * np.abs(tau).max())
        np.testing.assert_allclose(d2, dstate, rtol=1e-12, atol=1e-12 * np.abs(dstate).max(
            initial=1.0))  # fmt: skip
        tau = ctrl.torque(s)
        t2 = theirs.sampled(point.xd, point.dxd, point.ddxd, beta, beta_dot, q, dq, x, dx, J,
                            Jdot, run.reference.control_period)  # fmt: skip
        np.testing.assert_allclose(t2, tau, rtol=1e-12, atol=1e-12 * np.abs(tau).max())
        if name.startswith("fttpnn"):
            frozen += ctrl.saturated(tau)
            # to 1e-12 of their size: a weight summed from many steps may cancel to ~0
            weights = np.concatenate([ctrl.theta.ravel(), ctrl.n_w.ravel(), ctrl.m_w.ravel()])
            np.testing.assert_allclose(theirs.state, weights, rtol=0,
                                       atol=1e-12 * np.abs(weights).max())  # fmt: skip
            np.testing.assert_allclose(theirs.eps, ctrl.transformed_error(), rtol=1e-12)
            for a, b in zip(theirs.estimates, ctrl.estimates(), strict=True):
                np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * np.abs(b).max())
        elif name == "pid":
            np.testing.assert_allclose(theirs.state, ctrl._integral, rtol=1e-12, atol=1e-300)
    if name == "fttpnn_aw":
        assert 0 < frozen < 12  # both branches of the freeze were taken


@pytest.mark.parametrize(("which", "task"), [("ur5", "position"), ("panda", "position"),
                                             ("panda", "pose")])  # fmt: skip
def test_the_nullspace_term_is_its_formula(which: str, task: str) -> None:
    """(I - J^T J#^T)(-kp (q - q_p) - kd dq), J# = J^T (J J^T + lambda^2 I)^-1, as
    NullSpaceTerm and as the formula through the SVD; a square arm gets nothing."""
    arm, rng = _arm(which, task), np.random.default_rng(15)
    data = arm.new_data()
    params = Nullspace(kp=7.0, kd=1.5, damping=0.05)
    posture = _home(which) + rng.normal(0, 0.1, arm.n)
    term = NullSpaceTerm(params, posture)
    scenario = _scenario(which, task)
    spec = control_spec(native, "pid", scenario, arm, None, term)
    assert (spec.nullspace_kp, spec.nullspace_kd, spec.nullspace_damping) == (7.0, 1.5, 0.05)
    theirs = native.Controller(spec, arm.n, arm.m, native_arm(native, arm))
    point = RefPoint(np.zeros(arm.m), np.zeros(arm.m), np.zeros(arm.m), np.ones(arm.m),
                     np.zeros(arm.m))  # fmt: skip
    for _ in range(10):
        q, dq = posture + rng.normal(0, 0.3, arm.n), rng.normal(0, 1, arm.n)
        s = measure(arm, data, 0.0, q, dq, point)
        ours = theirs.nullspace(q, dq, s.J)
        np.testing.assert_allclose(ours, term.torque(s), rtol=1e-12, atol=1e-12)
        U, S, Vt = np.linalg.svd(s.J, full_matrices=False)
        jsharp = Vt.T @ np.diag(S / (S**2 + params.damping**2)) @ U.T
        want = (np.eye(arm.n) - s.J.T @ jsharp.T) @ (-7.0 * (q - posture) - 1.5 * dq)
        np.testing.assert_allclose(ours, want, rtol=0, atol=1e-11)
    square = _arm("ur5", "pose")
    spec = control_spec(native, "pid", scenario, square, None, NullSpaceTerm(params, UR5_Q))
    c6 = native.Controller(spec, 6, 6, native_arm(native, square))
    J = square.kinematics(square.new_data(), np.array(UR5_Q), np.zeros(6))[2]
    assert np.all(c6.nullspace(np.array(UR5_Q) + 0.1, np.ones(6), J) == 0.0)


RUNS = [("ur5", "pose", "fttpnn"), ("ur5", "pose", "ctc"), ("ur5", "position", "fttpnn"),
        ("ur5", "position", "ctc"), ("panda", "pose", "fttpnn"), ("panda", "pose", "pid"),
        ("panda", "position", "robust"), ("panda", "position", "ctc")]  # fmt: skip


FLOORS = {
    "e": lambda r: float(np.abs(r.x).max()),
    "eps": lambda r: 1.0,
    "nullspace_drift": lambda r: float(np.abs(r.q).max()),
}


@pytest.mark.parametrize(("which", "task", "name"), RUNS)
def test_a_whole_arm_run_agrees_with_the_python_loop(which: str, task: str, name: str) -> None:
    """0.05 s of a 6- and a 7-joint arm, both tasks: every recorded array agrees to 1e-12 of
    its size (the networks' estimates to 1e-11), with the null-space term on for n > m."""
    scenario = _scenario(which, task, "nullspace.kp=40", "nullspace.kd=3")
    a, b = simulate(scenario, name, engine="python"), simulate(scenario, name, engine="compiled")
    assert a.meta["engine"] == "python" and b.meta["engine"] == "compiled"
    assert a.meta["n"] == (6 if which == "ur5" else 7) and a.meta["m"] == _arm(which, task).m
    assert set(a.arrays) == set(b.arrays)
    for key in a.arrays:
        if a[key].dtype.kind != "f":
            continue
        scale = max(float(np.nanmax(np.abs(a[key]))), 1e-300)
        # e = x_d - x is x's rounding, held to x's size (CTC's e is 1e-8: relative to
        # itself it would measure nothing); eps ~ e / beta likewise, to at least 1; the
        # null-space drift (of q - q_p, computed from q) to q's size
        scale = max(scale, FLOORS.get(key, lambda _r: 0.0)(a))
        worst = float(np.nanmax(np.abs(a[key] - b[key]))) / scale
        assert worst <= (1e-11 if key.endswith("_hat") else 1e-12), (key, worst)
    assert np.abs(a.tau).max() > 0


@pytest.mark.parametrize("fault", ["actuator.torque_limit=[30, 30, 30, 30, 30, 30, 30]",
                                   "sensor.q_noise=1e-4"])  # fmt: skip
def test_a_redundant_run_with_a_real_arm_model_agrees(fault: str) -> None:
    """The null-space term on the measured state (sensor) and before the actuator chain
    (saturation), fttpnn_aw freezing on J^T tau_x alone."""
    scenario = _scenario("panda", "pose", "nullspace.kp=40", "nullspace.kd=3",
                         "timing.duration=0.03", fault)  # fmt: skip
    for name in ("fttpnn_aw", "pid"):
        a = simulate(scenario, name, engine="python")
        b = simulate(scenario, name, engine="compiled")
        for key in ("q", "dq", "tau", "tau_cmd", "x", "e"):
            scale = max(float(np.abs(a[key]).max()), 1e-300)
            assert float(np.abs(a[key] - b[key]).max()) <= 1e-11 * scale, (key, name)


def test_the_engine_refuses_what_it_cannot_hold() -> None:
    """Arms and arrays past the fixed capacity (kMaxDof = 7, native.MAX_DOF) and a pose or
    redundant arm in the continuous mode (prepare refuses those first; the engine does not
    rely on it)."""
    assert native.MAX_DOF == 7
    spec = native.ArmSpec()
    chain = []
    for j in range(native.MAX_DOF + 1):
        joint = native.JointSpec()
        joint.parent, joint.mass = j, 1.0
        chain.append(joint)
    spec.joints, spec.rows = chain, [0, 1, 2]
    with pytest.raises(ValueError, match="too many joints"):
        native.Arm(spec)
    panda = native_arm(native, _arm("panda", "position"))
    with pytest.raises(ValueError, match="kMaxDof"):
        panda.aba(np.zeros(8), np.zeros(8), np.zeros(8))
    with pytest.raises(ValueError, match="kMaxDof"):
        native.workspace_dynamics(np.eye(8), np.eye(8), np.zeros(8), np.eye(8), np.eye(8))
    run = prepare(_scenario("panda", "position", "timing.duration=0.001"), "pid")
    loop = native.Loop()
    loop.steps, loop.dt, loop.model_every = 2, 1e-4, 1
    buffers = {key: np.zeros((3, 7 if key in ("q", "dq", "tau") else 3))
               for key in ("q", "dq", "tau", "x", "dx")}  # fmt: skip
    control = control_spec(native, "pid", run.scenario, run.arm)
    with pytest.raises(ValueError, match="square position tasks only"):
        native.run_continuous(
            plant=panda, nominal=panda, payload=None, payload_time=0.0, control=control,
            reference=native.CircleFunnel(), loop=loop, tolerances=native.Tolerances(),
            **buffers, hx_true=np.zeros((3, 9)), cx_true=np.zeros((3, 9)),
            gx_true=np.zeros((3, 3)), tau_cmd=None, eps=None, hx_hat=None, cx_hat=None,
            gx_hat=None, q0=run.q0, dq0=run.dq0,
        )  # fmt: skip
