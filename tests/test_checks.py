"""validate on any arm: 3 joints (no closed form), the double pendulum, and checks that fail."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from fttpnn_pin import load_arm
from fttpnn_pin.cli import main
from fttpnn_pin.cli.validate import format_report, validate_arm
from fttpnn_pin.model.analytic import PAPER_PARAMS
from fttpnn_pin.model.workspace import pinocchio_workspace_dynamics
from fttpnn_pin.validate.properties import KinematicsFiniteDifferences, WorkspaceProperties

UR5 = "package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"
UR5_ARM = ["--urdf", UR5, "--tip-frame", "tool0",
           "--joints", "shoulder_pan_joint,shoulder_lift_joint,elbow_joint"]  # fmt: skip
PENDULUM = (
    "package://example-robot-data/robots/double_pendulum_description/urdf/double_pendulum.urdf"
)
PENDULUM_ARM = ["--urdf", PENDULUM, "--tip-frame", "link2", "--tip-offset", "0,0,0.2"]
MODEL_INDEPENDENT = [
    "J = dx/dq vs finite differences",
    "Jdot = dJ/dt vs finite differences",
    "Property 1: Hx symmetric, Pinocchio",
    "Property 1: Hx positive definite, Pinocchio",
    "Property 2: dHx - 2Cx skew, Pinocchio",
    "(50) on aba motion, Pinocchio Hx, Cx, gx",
]


def cli(capfd, *argv):
    """(exit code, stdout, stderr) of ``fttpnn-pin validate ARGV``, at the fd level."""
    code = main(["validate", *argv])
    out, err = capfd.readouterr()
    return code, out, err


def test_ur5_first_three_joints_pass_the_model_independent_checks(capfd):
    code, out, err = cli(capfd, *UR5_ARM, "--params", "urdf", "--samples", "200")
    assert (code, err) == (0, ""), out
    rows = {line[:44].rstrip(): line[44:].split() for line in out.splitlines()}
    for name in MODEL_INDEPENDENT:
        assert name in rows, (name, out)
        assert "yes" in rows[name] and "NO" not in rows[name], rows[name]
    assert "no analytic comparison exists for 3 joints" in out
    assert "q in [-pi, pi)^3 rad" in out
    assert "joints      shoulder_pan_joint, shoulder_lift_joint, elbow_joint" in out
    assert "H (54)" not in out and "p1" not in out  # no closed form, no P table
    assert out.splitlines()[-1] == "result: PASS (exit 0)"


def test_ur5_json_report(capfd):
    code, out, _err = cli(capfd, *UR5_ARM, "--params", "urdf", "--samples", "100", "--json")
    report = json.loads(out)
    assert code == 0 and report["passed"] is True
    assert report["analytic"] is False and report["param_rows"] == [] and report["gaps"] == []
    assert [row["quantity"] for row in report["rows"]] == MODEL_INDEPENDENT
    assert all(row["passed"] for row in report["rows"])
    assert report["joints"] == ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"]
    assert 0 < report["skipped"] < 30  # near the elbow-straight and over-the-base poses


def test_three_joints_are_not_the_papers_arm(capfd):
    code, out, err = cli(capfd, *UR5_ARM, "--samples", "10")
    assert (code, out) == (2, "")
    assert len(err.splitlines()) == 1 and "exactly two revolute joints" in err


def test_double_pendulum_with_its_own_params_names_its_gaps(capfd):
    code, out, _err = cli(capfd, *PENDULUM_ARM, "--params", "urdf", "--samples", "100", "--json")
    report = json.loads(out)
    # usable with simulate (exit 3), not described by the paper's closed forms
    assert code == 3 and report["analytic"] is True and report["consistent"] is True
    gaps = report["gaps"]
    for joint in ("joint1", "joint2"):
        assert f"joint '{joint}' has damping 0.05; (54)-(56) have none" in gaps
    assert any(g.startswith("link 1's centre of mass is") and "off the line" in g for g in gaps)
    rows = {row["quantity"]: row for row in report["rows"]}
    # Pinocchio's own model satisfies what any arm's must, whatever the closed forms say
    for name in MODEL_INDEPENDENT[2:]:
        assert rows[name]["passed"], name
    assert report["tip_frame"] == "link2_offset"


def test_double_pendulum_text_lists_the_gaps_as_failures(capfd):
    code, out, _err = cli(capfd, *PENDULUM_ARM, "--params", "urdf", "--samples", "50")
    assert code == 3
    gap_block = out.split("cannot express in this URDF (failures):")[1]
    assert "damping 0.05" in gap_block and "centre of mass" in gap_block
    assert out.splitlines()[-1] == "result: USABLE, not the paper's closed forms (exit 3)"


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--joints", "joint1,elbow"], "has no joint 'elbow'; its joints are: joint1, joint2"),
        (["--joints", "joint1,,joint2"], "distinct joint names"),
        (["--joints", "joint1,joint1"], "distinct joint names"),
        (["--joints", "joint1"], "has 1 joint;"),
        (["--tip-offset", "0,0"], "--tip-offset (= arm.tip_offset) must be three finite numbers"),
        (
            ["--tip-offset", "0,nan,0"],
            "--tip-offset (= arm.tip_offset) must be three finite numbers",
        ),
    ],
    ids=["unknown", "empty", "twice", "one joint", "two numbers", "nan"],
)
def test_bad_joints_and_offsets_are_one_line_exit_2(capfd, argv, words):
    code, out, err = cli(capfd, *argv)
    assert (code, out) == (2, "")
    assert len(err.splitlines()) == 1, err
    assert err.startswith("fttpnn-pin validate: error: ") and words in err


def test_tip_offset_moves_the_compared_point(capfd, paper_variant):
    """The paper's arm cut 0.1 m short at link 2, controlled 0.1 m further out, is the paper's."""
    edit = ('<joint name="tip_joint"', '<origin xyz="1 0 0"', '<origin xyz="0.9 0 0"')
    path = str(paper_variant(edit))
    code, out, _err = cli(capfd, "--urdf", path, "--gravity=0,-9.8,0", "--samples", "50")
    assert code == 3 and "l2                    1          0.9" in out
    code, out, _err = cli(capfd, "--urdf", path, "--gravity=0,-9.8,0", "--samples", "50",
                          "--tip-offset", "0.1,0,0")  # fmt: skip
    assert code == 0, out


def test_model_independent_run_on_the_papers_arm_sees_the_same_states():
    """Without closed forms, the Pinocchio rows are the ones of the full run, number for number."""
    arm = load_arm()
    full = {r.quantity: r for r in validate_arm(arm, PAPER_PARAMS, samples=100, seed=2).rows}
    bare = validate_arm(arm, None, samples=100, seed=2)
    assert bare.passed and not bare.analytic and bare.param_rows == ()
    for row in bare.rows[2:]:
        assert row == full[row.quantity]
    assert "no analytic comparison was asked for" in format_report(bare)


def _ur5():
    return load_arm(UR5, tip_frame="tool0", joints=tuple(UR5_ARM[-1].split(",")))


def test_finite_differences_catch_a_jacobian_of_the_wrong_frame():
    arm = _ur5()
    data = arm.new_data()
    rng = np.random.default_rng(1)
    right, wrong = KinematicsFiniteDifferences(arm), KinematicsFiniteDifferences(arm)
    for _ in range(20):
        q, dq = rng.uniform(-3, 3, 3), rng.uniform(-3, 3, 3)
        _x, _dx, J, Jdot = arm.kinematics(data, q, dq)
        right.state(q, dq, J, Jdot)
        # the LOCAL frame's rows: what a wrong reference frame in arm.kinematics would give
        local = pin.getFrameJacobian(arm.model, data, arm.tip_frame_id, pin.LOCAL)[:3]
        wrong.state(q, dq, local, Jdot * 1.001)
    assert all(row.passed for row in right.rows())
    assert not any(row.passed for row in wrong.rows())


def test_properties_catch_a_wrong_coriolis_matrix_and_a_negative_inertia():
    arm = _ur5()
    data = arm.new_data()

    def true(q, dq):
        return pinocchio_workspace_dynamics(arm, data, q, dq)

    def scaled_cx(q, dq):
        Hx, Cx, gx = true(q, dq)
        return Hx, 1.01 * Cx, gx

    def negative_hx(q, dq):
        Hx, Cx, gx = true(q, dq)
        return -Hx, Cx, gx

    checks = WorkspaceProperties({"true": true, "Cx": scaled_cx, "Hx": negative_hx})
    rng = np.random.default_rng(3)
    done = 0
    while done < 20:
        q, dq, tau = rng.uniform(-3, 3, 3), rng.uniform(-3, 3, 3), rng.uniform(-50, 50, 3)
        _x, dx, J, Jdot = arm.kinematics(data, q, dq)
        if np.linalg.cond(J) > 100:
            continue
        ddx = J @ np.array(arm.forward_dynamics(data, q, dq, tau)) + Jdot @ dq
        checks.state(q, dq, dx, ddx, np.linalg.solve(J.T, tau))
        done += 1
    passed = {row.quantity: row.passed for row in checks.rows()}
    assert all(ok for name, ok in passed.items() if name.endswith("true") or "true Hx" in name)
    assert not passed["Property 2: dHx - 2Cx skew, Cx"]
    assert not passed["(50) on aba motion, Cx Hx, Cx, gx"]
    assert passed["Property 1: Hx positive definite, Cx"]
    assert not passed["Property 1: Hx positive definite, Hx"]
