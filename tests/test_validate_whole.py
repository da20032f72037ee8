"""``fttpnn-pin validate`` on whole arms: n > m (Panda, UR5 position) and the pose task.

What holds for n > m is checked (and must pass on a true model), what does not is measured
and must really not hold; wrong models fail; singular states are counted apart.
"""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from fttpnn_pin import load_arm
from fttpnn_pin.cli import main
from fttpnn_pin.model.arm import Arm
from fttpnn_pin.validate import (
    DQ_RANGE,
    MAX_COND,
    NON_IDENTITIES,
    Q_RANGE,
    TAU_RANGE,
    OperationalSpaceProperties,
    format_report,
    operational,
    validate_arm,
)

PANDA = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"
UR5 = "package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"
PANDA_ARM = ["--urdf", PANDA, "--tip-frame", "panda_hand", "--params", "urdf"]
UR5_ARM = ["--urdf", UR5, "--tip-frame", "tool0", "--params", "urdf"]
FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]
WHOLE_ROWS = [
    "Property 1: Lambda symmetric (ABA response)",
    "Lambda = (J H^-1 J^T)^-1 vs ABA response",
    "Property 1: Lambda positive definite",
    "Property 1: eig Lambda in eig H / sigma(J)^2",
    "Property 2: dLambda - 2Cx skew",
    "(50) on aba motion, mu(q, dq) for Cx dx",
    "(50) on aba motion at dq = Jbar J dq",
]
POSE_FD = [
    "J position rows = dp/dq vs finite diffs",
    "J angular rows vs FD of log3(R(q) R(q0)^T)",
    "Jdot = dJ/dt vs finite differences",
]
POSITION_FD = ["J = dx/dq vs finite differences", "Jdot = dJ/dt vs finite differences"]


def cli(capfd, *argv):
    """(exit code, stdout, stderr) of ``fttpnn-pin validate ARGV``, at the fd level."""
    code = main(["validate", *map(str, argv)])
    out, err = capfd.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def panda_pose() -> Arm:
    return load_arm(PANDA, tip_frame="panda_hand", task="pose")


def test_panda_position_passes_and_says_what_was_validated(capfd):
    code, out, err = cli(capfd, *PANDA_ARM, "--samples", "40", "--json")
    assert (code, err) == (0, "")
    report = json.loads(out)
    assert report["passed"] and report["redundant"]
    assert (report["task"], report["m"], len(report["joints"])) == ("position", 3, 7)
    assert report["task_rows"] == [0, 1, 2] and report["tip_frame"] == "panda_hand"
    assert report["locked_joints"] == FINGERS
    assert [row["quantity"] for row in report["rows"]] == POSITION_FD + WHOLE_ROWS
    assert all(row["passed"] for row in report["rows"])
    # what does not hold for n > m really does not: far above rounding at every state
    gaps = {g["quantity"]: g for g in report["non_identities"]}
    assert set(gaps) == set(NON_IDENTITIES)
    assert all(g["min_rel"] > 1e-8 and g["max_rel"] > 1e-2 for g in gaps.values()), gaps


def test_panda_text_report(capfd):
    code, out, _err = cli(capfd, *PANDA_ARM, "--samples", "20")
    assert code == 0
    lines = out.splitlines()
    assert lines[1] == "tip frame   panda_hand (its origin)"
    assert "locked      panda_finger_joint1, panda_finger_joint2" in lines
    task = next(line for line in lines if line.startswith("task        "))
    assert "position: x = (x, y, z) [m], the tip's position along world x, y, z;" in task
    assert "m = 3 coordinates, n = 7 joints (4 redundant" in task
    assert any(line.startswith("worst J     sigma_min/sigma_max ") for line in lines)
    assert "skipped     0 singular states (sigma_min(J)/sigma_max(J) < 0.01)" in out
    block = out.split("not identities for n > m, so not checked")[1]
    assert all(name in block for name in NON_IDENTITIES)
    assert lines[-1] == "result: PASS (exit 0)"


def test_ur5_whole_arm_position_and_pose(capfd):
    """n = 6 > m = 3 takes the operational-space checks; the pose (n = m = 6) keeps (51)-(53)."""
    code, out, _err = cli(capfd, *UR5_ARM, "--samples", "30", "--json")
    report = json.loads(out)
    assert code == 0 and report["redundant"] and report["locked_joints"] == []
    assert [row["quantity"] for row in report["rows"]] == POSITION_FD + WHOLE_ROWS
    code, out, _err = cli(capfd, *UR5_ARM, "--task", "pose", "--samples", "30", "--json")
    report = json.loads(out)
    assert code == 0 and report["passed"] and not report["redundant"]
    assert (report["task"], report["m"]) == ("pose", 6) and report["non_identities"] == []
    names = [row["quantity"] for row in report["rows"]]
    assert names[:3] == POSE_FD and "Property 2: dHx - 2Cx skew, Pinocchio" in names


def _draws(arm: Arm, samples: int, seed: int) -> list[np.ndarray]:
    """The q of each state validate_arm draws (same generator, same order)."""
    rng = np.random.default_rng(seed)
    qs = []
    for _ in range(samples):
        qs.append(rng.uniform(-Q_RANGE, Q_RANGE, arm.n))
        rng.uniform(-DQ_RANGE, DQ_RANGE, arm.n)
        rng.uniform(-TAU_RANGE, TAU_RANGE, arm.n)
    return qs


def test_singular_states_are_counted_apart_not_averaged(panda_pose, monkeypatch):
    samples, seed = 60, 3
    data = panda_pose.new_data()
    ratios = []
    for q in _draws(panda_pose, samples, seed):
        sigma = np.linalg.svd(panda_pose.kinematics(data, q, 0 * q)[2], compute_uv=False)
        ratios.append(sigma[-1] / sigma[0])
    singular = sum(r < 1 / MAX_COND for r in ratios)
    assert 0 < singular < samples  # the seed has both kinds
    seen = []
    state = OperationalSpaceProperties.state

    def counting(self, q, *args):
        seen.append(q.copy())
        return state(self, q, *args)

    monkeypatch.setattr(OperationalSpaceProperties, "state", counting)
    report = validate_arm(panda_pose, None, samples=samples, seed=seed)
    assert report.passed and report.skipped == singular
    assert len(seen) == samples - singular  # the singular ones reach no workspace check
    for q in seen:
        sigma = np.linalg.svd(panda_pose.kinematics(data, q, 0 * q)[2], compute_uv=False)
        assert sigma[-1] / sigma[0] >= 1 / MAX_COND
    k = int(np.argmin(ratios))
    assert report.worst_sigma_state == k
    assert report.worst_sigma_ratio == pytest.approx(ratios[k], rel=1e-12)
    assert report.worst_sigma_q == pytest.approx(tuple(_draws(panda_pose, samples, seed)[k]))
    text = format_report(report)
    assert f"skipped     {singular} singular states" in text
    assert f"worst J     sigma_min/sigma_max {ratios[k]:.3g} at state {k}" in text


def _patched_model(monkeypatch, change):
    """Make the operational-space checks see a wrong Lambda, Cx or gx."""
    true = operational.pinocchio_workspace_dynamics

    def wrong(arm, data, q, dq):
        return change(arm, data, q, dq, *true(arm, data, q, dq))

    monkeypatch.setattr(operational, "pinocchio_workspace_dynamics", wrong)


def _failed(report):
    return {row.quantity for row in report.rows if not row.passed}


def test_a_slightly_wrong_lambda_is_caught(panda_pose, monkeypatch):
    _patched_model(monkeypatch, lambda arm, data, q, dq, lam, Cx, gx: (1.001 * lam, Cx, gx))
    report = validate_arm(panda_pose, None, samples=20, seed=1)
    assert report.exit_code == 1
    failed = _failed(report)
    assert "Lambda = (J H^-1 J^T)^-1 vs ABA response" in failed
    assert "(50) on aba motion, mu(q, dq) for Cx dx" in failed
    # ABA's own Lambda is symmetric and J is right: those rows still pass
    assert not failed & {"Property 1: Lambda symmetric (ABA response)", *POSE_FD}


def test_a_lambda_out_of_its_eigenvalue_bounds_is_caught(panda_pose, monkeypatch):
    _patched_model(monkeypatch, lambda arm, data, q, dq, lam, Cx, gx: (1e4 * lam, Cx, gx))
    failed = _failed(validate_arm(panda_pose, None, samples=20, seed=1))
    assert "Property 1: eig Lambda in eig H / sigma(J)^2" in failed
    assert "Property 1: Lambda positive definite" not in failed


def test_the_skew_identity_catches_a_cx_without_its_jdot_term(panda_pose, monkeypatch):
    """Cx = Lambda J H^-1 C Jbar (dropping - Lambda Jdot Jbar) breaks Property 2 and (50)."""

    def no_jdot(arm, data, q, dq, lam, Cx, gx):
        H, C, _g = arm.joint_dynamics(data, q, dq)
        jbar = np.linalg.solve(H, arm.kinematics(data, q, dq)[2].T) @ lam
        return lam, jbar.T @ C @ jbar, gx

    _patched_model(monkeypatch, no_jdot)
    report = validate_arm(panda_pose, None, samples=20, seed=1)
    failed = _failed(report)
    assert {"Property 2: dLambda - 2Cx skew", "(50) on aba motion at dq = Jbar J dq"} <= failed
    # the exact form of (50) builds mu from C and Jdot, not from Cx: it still holds
    assert "(50) on aba motion, mu(q, dq) for Cx dx" not in failed
    assert report.exit_code == 1


def test_the_pose_jacobian_of_the_wrong_frame_is_caught(panda_pose, monkeypatch):
    """Angular rows in the LOCAL frame, not LOCAL_WORLD_ALIGNED: the log3 FD row fails."""
    kinematics = Arm.kinematics

    def local_angular(self, data, q, dq):
        x, _dx, J, Jdot = kinematics(self, data, q, dq)
        local = pin.getFrameJacobian(self.model, data, self.tip_frame_id, pin.LOCAL)
        J = np.vstack([J[:3], local[3:]])
        return x, J @ dq, J, Jdot

    monkeypatch.setattr(Arm, "kinematics", local_angular)
    failed = _failed(validate_arm(panda_pose, None, samples=10, seed=1))
    assert "J angular rows vs FD of log3(R(q) R(q0)^T)" in failed
    assert "J position rows = dp/dq vs finite diffs" not in failed


def test_property_2_holds_with_null_space_velocity_while_50_as_written_does_not(panda_pose):
    """The derivation's two claims at one state with dq mostly in the null space."""
    arm, data = panda_pose, panda_pose.new_data()
    rng = np.random.default_rng(7)
    q = rng.uniform(-1, 1, arm.n)
    H = arm.joint_dynamics(data, q, np.zeros(arm.n))[0]
    J = arm.kinematics(data, q, np.zeros(arm.n))[2]
    lam = np.linalg.inv(J @ np.linalg.solve(H, J.T))
    jbar = np.linalg.solve(H, J.T) @ lam
    dq = (np.eye(arm.n) - jbar @ J) @ rng.uniform(-3, 3, arm.n)  # null-space velocity only
    checks = OperationalSpaceProperties(arm)
    H, C, _g = arm.joint_dynamics(data, q, dq)
    _x, _dx, J, Jdot = arm.kinematics(data, q, dq)
    tau = rng.uniform(-50, 50, arm.n)
    checks.state(q, dq, tau, (H, C), (J, Jdot), np.linalg.svd(J, compute_uv=False))
    rows = {row.quantity: row for row in checks.rows()}
    assert all(row.passed for row in rows.values()), rows
    gap = {g.quantity: g for g in checks.non_identities()}["(50) with Cx dx at a general dq"]
    assert gap.min_rel > 1e-3  # J dq = 0 here, so Cx dx = 0 misses the whole Coriolis force


def test_square_arms_keep_their_rows_and_gain_the_header(capfd):
    """n = m: the same checks as before; the header says task, plane and locked joints."""
    code, out, _err = cli(capfd, "--samples", "30", "--json")
    report = json.loads(out)
    assert code == 0 and not report["redundant"] and report["non_identities"] == []
    assert (report["task"], report["task_rows"], report["locked_joints"]) == ("planar", [0, 1], [])
    assert "Property 2: dHx - 2Cx skew, Pinocchio" in [row["quantity"] for row in report["rows"]]
    code, out, _err = cli(capfd, "--samples", "30")
    assert "task        planar: x = (x, y) [m], the tip's position in the world x-y plane " \
        "(its normal: world z, the joint axes); m = 2" in out  # fmt: skip
    assert "locked      none" in out and "not identities" not in out
