"""Whole arms (issue 20): every joint of a 6- and a 7-joint arm, redundancy, the pose task.

What is pinned here, each against an independent computation: the pose task's log3 error and
its Jacobian's angular rows against finite differences of the orientation; the null-space
term against its formula through the SVD; the operational-space dynamics against Pinocchio's
own inverse mass matrix; whole runs re-integrated from outside through ``pinocchio.aba``;
and what is refused before a run starts.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pinocchio as pin
import pytest
from whole_arm_helpers import PANDA_Q, UR5, whole_arm, whole_arm_scenario

from fttpnn_pin import ConfigError, apply_overrides, load_arm, paper_scenario, simulate
from fttpnn_pin.control import Nullspace, NullSpaceTerm, ReferenceRows, damped_pinv, measure
from fttpnn_pin.errors import ModelError
from fttpnn_pin.model.workspace import workspace_dynamics
from fttpnn_pin.sim.metrics import summarize
from fttpnn_pin.sim.results import Run, load_run
from fttpnn_pin.sim.setup import prepare

UR5_Q = (0.0, -1.2, 1.5, -1.9, -1.57, 0.0)


def _arm(which: str, task: str):  # type: ignore[no-untyped-def]
    return whole_arm(which, task)


def _scenario(which: str, task: str, *extra: str):  # type: ignore[no-untyped-def]
    """A short run on a small circle centred at the tip of a comfortable configuration."""
    return whole_arm_scenario(which, task, UR5_Q if which == "ur5" else PANDA_Q, 0.02, *extra)


def test_whole_arms_load_every_joint_of_the_tip_chain() -> None:
    ur5, panda = _arm("ur5", "position"), _arm("panda", "pose")
    assert (ur5.n, ur5.m, ur5.task, ur5.locked_joints) == (6, 3, "position", ())
    # the Panda's fingers are off the root -> hand chain: locked, and said so
    assert (panda.n, panda.m) == (7, 6)
    assert panda.locked_joints == ("panda_finger_joint1", "panda_finger_joint2")
    # the default task: position for more than two joints, planar for the paper's arm
    assert load_arm(UR5, tip_frame="tool0").task == "position"
    assert load_arm().task == "planar" and load_arm().m == 2


def test_a_task_needs_as_many_joints_as_coordinates() -> None:
    with pytest.raises(ModelError, match="pose task has 6 coordinates and needs at least 6"):
        load_arm(UR5, tip_frame="tool0", task="pose", joints=("shoulder_pan_joint",
                                                               "shoulder_lift_joint",
                                                               "elbow_joint"))  # fmt: skip
    with pytest.raises(ConfigError, match=r"arm\.task"):
        apply_overrides(paper_scenario(), ['arm.task="orientation"'])


def test_pose_jacobian_angular_rows_are_the_orientation_rate() -> None:
    """omega = J_w dq: log3(R(q + h dq) R(q - h dq)^T) / 2h, central differences."""
    arm, rng = _arm("panda", "pose"), np.random.default_rng(3)
    data, h = arm.new_data(), 1e-6
    for _ in range(5):
        q, dq = np.array(PANDA_Q) + rng.normal(0, 0.3, 7), rng.normal(0, 1, 7)
        _x, dx, J, _Jd = arm.kinematics(data, q, dq)

        def rotation(qq: np.ndarray) -> np.ndarray:
            pin.framesForwardKinematics(arm.model, data, qq)
            return data.oMf[arm.tip_frame_id].rotation.copy()

        omega = pin.log3(rotation(q + h * dq) @ rotation(q - h * dq).T) / (2 * h)
        np.testing.assert_allclose(J[3:] @ dq, omega, rtol=0, atol=1e-7)
        np.testing.assert_allclose(dx[3:], omega, rtol=0, atol=1e-7)
        # and the position rows against the tip's motion
        p = (arm.tip_position(data, q + h * dq) - arm.tip_position(data, q - h * dq)) / (2 * h)
        np.testing.assert_allclose(dx[:3], p, rtol=0, atol=1e-7)


def test_pose_jdot_is_the_jacobians_time_derivative() -> None:
    arm, rng = _arm("ur5", "pose"), np.random.default_rng(4)
    data, h = arm.new_data(), 1e-6
    q, dq = np.array(UR5_Q) + rng.normal(0, 0.3, 6), rng.normal(0, 1, 6)
    _x, _dx, _J, Jdot = arm.kinematics(data, q, dq)
    jp = arm.kinematics(data, q + h * dq, dq)[2]
    jm = arm.kinematics(data, q - h * dq, dq)[2]
    np.testing.assert_allclose(Jdot, (jp - jm) / (2 * h), rtol=0, atol=1e-7)


def test_log3_error_is_the_rotation_to_the_desired_orientation() -> None:
    """e_rot = log3(R_d R^T): R_d = exp3(a) R gives a back, in the world frame."""
    arm, rng = _arm("ur5", "pose"), np.random.default_rng(5)
    data = arm.new_data()
    for _ in range(5):
        q = np.array(UR5_Q) + rng.normal(0, 0.5, 6)
        x = arm.tip_coordinates(data, q)
        a = rng.normal(0, 0.6, 3)
        xd = x.copy()
        xd[3:] = pin.log3(pin.exp3(a) @ pin.exp3(x[3:]))
        xd[:3] += 0.01
        e = arm.task_error(xd, x)
        np.testing.assert_allclose(e[3:], a, rtol=0, atol=1e-12)
        np.testing.assert_allclose(e[:3], 0.01, rtol=0, atol=1e-15)
        # a difference of rotation vectors is not the error (it would be wrong here)
        assert np.abs((xd[3:] - x[3:]) - a).max() > 1e-3
        # the batched form is the row-by-row one
        both = arm.task_error(np.stack([xd, xd]), np.stack([x, x]))
        np.testing.assert_allclose(both[1], e, rtol=0, atol=1e-14)


def test_log3_error_rate_is_minus_omega_up_to_a_turn_of_its_direction() -> None:
    """The chosen rate de = omega_d - omega (Measurement.de) against the true d/dt log3(R_d R^T)
    = -Jlog3 omega: exact at e = 0; off it, -omega - e x omega / 2 + O(|e|^2), a term
    orthogonal to e, so the size of the error moves exactly at the chosen rate:
    e . de/dt = -e . omega."""
    arm, rng = _arm("panda", "pose"), np.random.default_rng(6)
    data, h = arm.new_data(), 1e-6
    q, dq = np.array(PANDA_Q), rng.normal(0, 1, 7)
    x0 = arm.tip_coordinates(data, q)
    omega = arm.kinematics(data, q, dq)[1][3:]
    gaps, second = [], []
    for size in (0.0, 0.02, 0.04):
        xd = x0.copy()
        xd[3:] = pin.log3(pin.exp3(size * np.array([0.6, 0.0, 0.8])) @ pin.exp3(x0[3:]))
        e = arm.task_error(xd, x0)[3:]
        ep = arm.task_error(xd, arm.tip_coordinates(data, q + h * dq))[3:]
        em = arm.task_error(xd, arm.tip_coordinates(data, q - h * dq))[3:]
        rate = (ep - em) / (2 * h)
        gaps.append(float(np.abs(rate + omega).max()))
        second.append(float(np.abs(rate + omega + 0.5 * np.cross(e, omega)).max()))
        assert abs(e @ rate + e @ omega) < 1e-7 * max(1.0, float(np.abs(omega).max()))
    assert gaps[0] < 1e-7  # exact at zero error
    assert 1.8 < gaps[2] / gaps[1] < 2.2  # first order in |e| ...
    assert 3.0 < second[2] / second[1] < 5.0  # ... and e x omega / 2 is all of that order
    assert second[2] < 0.1 * gaps[2]


def test_nullspace_term_is_its_formula() -> None:
    """(I - J^T J#^T)(-kp (q - q_p) - kd dq), J# from the SVD: V S/(S^2 + l^2) U^T."""
    arm, rng = _arm("panda", "position"), np.random.default_rng(7)
    data = arm.new_data()
    params = Nullspace(kp=7.0, kd=1.5, damping=0.05)
    posture = np.array(PANDA_Q)
    term = NullSpaceTerm(params, posture)
    scenario = _scenario("panda", "position")
    run = prepare(scenario, "pid")
    for k in range(4):
        q, dq = posture + rng.normal(0, 0.3, 7), rng.normal(0, 1, 7)
        s = measure(arm, data, 0.0, q, dq, ReferenceRows(run.reference).at(k))
        U, S, Vt = np.linalg.svd(s.J, full_matrices=False)
        jsharp = Vt.T @ np.diag(S / (S**2 + params.damping**2)) @ U.T
        np.testing.assert_allclose(damped_pinv(s.J, params.damping), jsharp, atol=1e-12)
        want = (np.eye(7) - s.J.T @ jsharp.T) @ (-7.0 * (q - posture) - 1.5 * dq)
        np.testing.assert_allclose(term.torque(s), want, rtol=0, atol=1e-12)
        # without damping the term has no task force: J^+T tau_n = 0
        exact = NullSpaceTerm(dataclasses.replace(params, damping=0.0), posture).torque(s)
        np.testing.assert_allclose(np.linalg.pinv(s.J).T @ exact, 0.0, atol=1e-10)


def test_operational_space_dynamics_against_pinocchios_inverse_mass_matrix() -> None:
    arm, rng = _arm("panda", "position"), np.random.default_rng(8)
    data = arm.new_data()
    q, dq = np.array(PANDA_Q) + rng.normal(0, 0.2, 7), rng.normal(0, 0.5, 7)
    H, C, g = arm.joint_dynamics(data, q, dq)
    _x, _dx, J, Jdot = arm.kinematics(data, q, dq)
    Hx, Cx, gx = workspace_dynamics(H, C, g, J, Jdot)
    minv = pin.computeMinverse(arm.model, arm.new_data(), q)
    minv = np.triu(minv) + np.triu(minv, 1).T
    lam = np.linalg.inv(J @ minv @ J.T)
    np.testing.assert_allclose(Hx, lam, rtol=1e-10)
    assert np.all(np.linalg.eigvalsh(Hx) > 0)  # Property 1: symmetric positive definite
    jbar = minv @ J.T @ lam
    np.testing.assert_allclose(gx, jbar.T @ g, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(Cx, lam @ (J @ minv @ C - Jdot) @ jbar, rtol=1e-8, atol=1e-8)
    # a square J gives (51)-(53) back through the same formula
    ur5 = _arm("ur5", "pose")
    q6 = np.array(UR5_Q)
    H6, C6, g6 = ur5.joint_dynamics(ur5.new_data(), q6, dq[:6])
    _x, _dx, J6, Jd6 = ur5.kinematics(ur5.new_data(), q6, dq[:6])
    Hx6 = workspace_dynamics(H6, C6, g6, J6, Jd6)[0]
    jinv = np.linalg.inv(J6)
    np.testing.assert_allclose(Hx6, jinv.T @ H6 @ jinv, rtol=1e-9)


def _model_of(run: Run) -> pin.Model:
    """The plant from outside: the URDF, its locked joints at neutral, the run's gravity."""
    full = pin.buildModelFromUrdf(run.meta["urdf"])
    lock = [full.getJointId(name) for name in run.meta["locked_joints"]]
    model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    model.gravity.linear = np.array(run.meta["gravity"])
    return model


def _rk4(model: pin.Model, q, v, tau, damping, h):  # type: ignore[no-untyped-def]
    data = model.createData()

    def f(qq, vv):  # type: ignore[no-untyped-def]
        return pin.aba(model, data, qq, vv, tau - damping * vv)

    k1q, k1v = v, f(q, v)
    k2q, k2v = v + h / 2 * k1v, f(q + h / 2 * k1q, v + h / 2 * k1v)
    k3q, k3v = v + h / 2 * k2v, f(q + h / 2 * k2q, v + h / 2 * k2v)
    k4q, k4v = v + h * k3v, f(q + h * k3q, v + h * k3v)
    return q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q), v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)


@pytest.mark.parametrize(
    ("which", "task", "controller"),
    [("ur5", "position", "fttpnn"), ("ur5", "pose", "robust"), ("panda", "pose", "fttpnn"),
     ("panda", "position", "pid")],
)  # fmt: skip
def test_whole_arm_runs_reintegrate_through_pinocchio(which, task, controller) -> None:
    """Every recorded step of a 6- and a 7-joint run is Pinocchio's response to its torque."""
    run = simulate(_scenario(which, task), controller, engine="python")
    model = _model_of(run)
    assert model.nv == run.meta["n"] == (6 if which == "ur5" else 7)
    damping = np.array(run.meta["plant_joint_damping"] or np.zeros(model.nv))
    h = run.meta["control_period"]
    for k in range(0, run.t.size - 1, 17):
        q, v = _rk4(model, run.q[k], run.dq[k], run.tau[k], damping, h)
        np.testing.assert_allclose(q, run.q[k + 1], rtol=0, atol=1e-12)
        np.testing.assert_allclose(v, run.dq[k + 1], rtol=0, atol=1e-9)
    # the logged error is the task's: log3 on a pose's orientation rows
    arm = _arm(which, task)
    e = arm.task_error(run.xd, run.x)
    np.testing.assert_array_equal(run.e, e)
    summary = summarize(run)
    if task == "pose":
        assert summary["max_abs_rot_error"] >= 0 and "rms_rot_error_after_T" in summary
    else:
        assert "max_abs_rot_error" not in summary
    if arm.n > arm.m:
        assert run.nullspace_drift.shape == run.t_model.shape
        assert summary["nullspace_drift_max"] >= summary["nullspace_drift_final"] >= 0
    else:
        assert "nullspace_drift" not in run.arrays


def test_nullspace_term_is_applied_and_only_for_redundant_arms() -> None:
    """tau_cmd = the law + the null-space term on the measured state (n > m), and nothing
    is added when n = m."""
    scenario = _scenario("ur5", "position", "nullspace.kp=40", "nullspace.kd=3")
    run = simulate(scenario, "robust", engine="python")
    arm = _arm("ur5", "position")
    prepared = prepare(scenario, "robust")
    rows = ReferenceRows(prepared.reference)
    data = arm.new_data()
    for k in (0, 50, 150):
        s = measure(arm, data, float(run.t[k]), run.q[k], run.dq[k], rows.at(k))
        law = prepared.controller.torque(s)
        assert prepared.nullspace is not None
        want = law + prepared.nullspace.torque(s)
        np.testing.assert_allclose(run.tau_cmd[k], want, rtol=0, atol=1e-12)
        assert np.abs(prepared.nullspace.torque(s)).max() > 0
    assert prepare(_scenario("ur5", "pose"), "robust").nullspace is None


def test_ctc_tracks_a_pose_on_the_true_model() -> None:
    """Computed torque on the true model makes e'' + kd e' + kp e = 0: with the start on the
    path, the pose error stays at rounding level. A wrong log3 sign, Jacobian row order or
    Jdot would break it at once."""
    run = simulate(_scenario("panda", "pose", "timing.duration=0.05"), "ctc", engine="python")
    assert np.abs(run.e).max() < 1e-6


def test_whole_arms_refused_before_the_run() -> None:
    with pytest.raises(ConfigError, match=r"nullspace\.posture has 3 angles but the arm has 7"):
        prepare(_scenario("panda", "position", "nullspace.posture=[0,0,0]"), "pid")
    with pytest.raises(ConfigError, match=r'timing\.mode = "continuous"'):
        prepare(_scenario("ur5", "position", 'timing.mode="continuous"'), "pid")
    with pytest.raises(ConfigError, match=r"initial\.q_guess needs 7"):
        prepare(_scenario("panda", "pose", "initial.q_guess=[0,1]"), "pid")


def test_a_pose_run_replays_and_plots_its_position_and_orientation(tmp_path) -> None:
    """The replay draws a pose run's position (the arm shows the orientation); the figures
    give each orientation coordinate its own axis, in radians."""
    from fttpnn_pin.viz.any_arm import write_figures
    from fttpnn_pin.viz.replay import plan_replay

    run = simulate(_scenario("ur5", "pose"), "pid", engine="python")
    run.save(tmp_path / "run")
    saved = load_run(tmp_path / "run" / "run.npz")
    plan = plan_replay(saved, fps=30.0)
    assert plan.desired.shape[1] == 3 and plan.tip.shape[1] == 3 and plan.arm.m == 6
    written = write_figures({"pid": saved}, tmp_path / "figures")
    assert {p.name for p in written} >= {f"axis_{i}.png" for i in range(1, 7)}


def _chain_urdf(path, joints: int) -> str:  # type: ignore[no-untyped-def]
    """A serial arm of ``joints`` revolute joints alternating about z and y, 0.2 m links."""
    links = "".join(
        f'<link name="l{i}"><inertial><origin xyz="0 0 0.1"/><mass value="1"/>'
        f'<inertia ixx="0.01" iyy="0.01" izz="0.004" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        for i in range(joints + 1)
    )
    chain = "".join(
        f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>'
        f'<origin xyz="0 0 {0.0 if i == 0 else 0.2}"/><axis xyz="0 {i % 2} {1 - i % 2}"/>'
        f'<limit lower="-3" upper="3" effort="100" velocity="5"/></joint>'
        for i in range(joints)
    )
    path.write_text(f'<robot name="chain">{links}{chain}</robot>')
    return str(path)


def test_an_arm_longer_than_the_engine_runs_on_the_python_loop(tmp_path) -> None:
    """An 8-joint arm is past the compiled engine's fixed capacity (7): auto runs it on the
    Python loop and says so in the meta; --engine compiled is refused in one line."""
    from fttpnn_pin.sim.engine import native_module

    urdf = _chain_urdf(tmp_path / "chain8.urdf", 8)
    arm = load_arm(urdf, tip_frame="l8")
    q = np.array([0.0, 0.5, 0.0, 0.6, 0.0, 0.5, 0.0, 0.3])
    c = ",".join(map(str, np.round(arm.tip_position(arm.new_data(), q), 3)))
    scenario = apply_overrides(paper_scenario(), [
        f'arm.urdf="{urdf}"', 'arm.tip_frame="l8"', "arm.gravity=[0,0,-9.81]",
        f"trajectory.centre=[{c}]", "trajectory.radius=0.02", "trajectory.u=[1,0,0]",
        "trajectory.v=[0,1,0]", f"initial.x0=[{c}]", "initial.dx0=[0,0,0]",
        "initial.on_path=true", "initial.q_guess=[" + ",".join(map(str, q)) + "]",
        "timing.duration=0.002", "timing.control_period=1e-4",
    ])  # fmt: skip
    run = simulate(scenario, "pid")
    assert run.meta["engine"] == "python" and run.meta["n"] == 8
    if native_module()[0] is not None:
        with pytest.raises(ConfigError, match="holds up to 7 joints"):
            simulate(scenario, "pid", engine="compiled")


def test_a_torque_of_rounding_is_no_chatter() -> None:
    """CTC leaves a UR5 wrist at 1e-14 N m of rounding, flipping sign at every sample: under
    the deadband (1e-9 of the run's peak torque) that is no chatter; a real switching
    torque of 0.5 N m still is, and so is a whole CTC pose run's verdict: feasible."""
    from fttpnn_pin.sim.metrics import CHATTER_DEADBAND, chatter_hz

    t = np.arange(1000)
    tau = np.zeros((1000, 2))
    tau[:, 0] = 3e-14 * (-1.0) ** t  # rounding
    tau[:, 1] = 10.0 + 0.0 * t  # a steady push
    deadband = CHATTER_DEADBAND * 52.0
    assert chatter_hz(tau, 1.0) == 999.0  # without the deadband: every sample
    assert chatter_hz(tau, 1.0, deadband) == 0.0
    tau[:, 1] = 0.5 * (-1.0) ** t
    assert chatter_hz(tau, 1.0, deadband) == 999.0
    run = simulate(_scenario("ur5", "pose", "timing.duration=0.05"), "ctc", engine="python")
    summary = summarize(run)
    assert summary["chatter_hz"] < 100 and summary["feasible"], summary["infeasible"]


@pytest.mark.parametrize("base", ["ur5", "ur5_pose"])
def test_a_whole_arm_study_resumes_from_its_own_summaries(base: str, tmp_path) -> None:
    """A pose's orientation keys and a redundant arm's drift are in their summaries only:
    a rerun takes both kinds of summary as finished (and a position run's, without them)."""
    import io

    from fttpnn_pin.study.campaign import run_study
    from fttpnn_pin.study.executors import InProcess
    from fttpnn_pin.study.study_file import load_study

    path = tmp_path / "s.toml"
    path.write_text(f'[study]\nname = "w"\nbase = "{base}"\ncontrollers = ["pid"]\nseeds = 2\n'
                    "duration = 0.01\n")  # fmt: skip
    spec = load_study(path)
    out = tmp_path / "out"
    assert run_study(spec, out, InProcess(), stream=io.StringIO())["ran"] == 2
    summary = json.loads(next((out / "runs").glob("*/summary.json")).read_text())
    assert ("max_abs_rot_error" in summary) == (base == "ur5_pose")
    assert ("nullspace_drift_max" in summary) == (base == "ur5")
    again = run_study(spec, out, InProcess(), stream=io.StringIO())
    assert (again["ran"], again["skipped"]) == (0, 2)


def test_simulate_says_which_joints_it_locked(tmp_path) -> None:
    """The Panda's fingers, off the chain to the hand, are locked: the command says so."""
    import subprocess
    import sys

    done = subprocess.run(
        [sys.executable, "-m", "fttpnn_pin", "simulate", "--config", "panda", "--duration",
         "0.002", "--controller", "pid", "--out", str(tmp_path / "p")],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert (
        "arm: 7 joints, a position task (m = 3) of panda_hand; locked: panda_finger_joint1, "
        "panda_finger_joint2" in done.stderr
    )


def test_the_batched_rotation_log_and_exp_are_pinocchios() -> None:
    """A run's pose errors are computed for all its rows at once: the same numbers as
    pin.exp3 / pin.log3 row by row, at tiny angles, ordinary ones and next to pi."""
    from fttpnn_pin.model.arm import rotation_exp, rotation_log

    rng = np.random.default_rng(9)
    axes = rng.normal(size=(300, 3))
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    v = np.vstack([
        rng.normal(0, 1.5, (300, 3)), axes * (np.pi - rng.uniform(0, 1e-6, (300, 1))),
        axes * rng.uniform(0, 1e-9, (300, 1)), np.zeros((1, 3)),
    ])  # fmt: skip
    v = v[np.linalg.norm(v, axis=1) < np.pi]
    R = rotation_exp(v)
    np.testing.assert_allclose(R, [pin.exp3(x) for x in v], rtol=0, atol=1e-14)
    np.testing.assert_allclose(rotation_log(R), [pin.log3(r) for r in R], rtol=0, atol=1e-9)
    ordinary = np.linalg.norm(v, axis=1) < 3.0
    np.testing.assert_allclose(rotation_log(R[ordinary]), v[ordinary], rtol=0, atol=1e-14)
    arm = _arm("ur5", "pose")
    x = np.column_stack([rng.normal(0, 1, (50, 3)), v[:50]])
    xd = np.column_stack([rng.normal(0, 1, (50, 3)), v[50:100]])
    rows = np.array([arm.task_error(a, b) for a, b in zip(xd, x, strict=True)])
    batched = arm.task_error(xd, x)
    # an error angle next to pi loses digits in either log (pin.log3's too): 1e-9 there
    near_pi = np.linalg.norm(rows[:, 3:], axis=1) > 3.0
    np.testing.assert_allclose(batched[~near_pi], rows[~near_pi], rtol=0, atol=1e-12)
    np.testing.assert_allclose(batched[near_pi], rows[near_pi], rtol=0, atol=1e-9)
