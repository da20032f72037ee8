"""Beyond the paper's arm: example-robot-data's double pendulum (2-DOF, y-z plane) and the
first three joints of its UR5 (3-D position), both tracking with the funnel held."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from fttpnn_pin import apply_overrides, load_arm, load_scenario, simulate, summarize
from fttpnn_pin.errors import ModelError
from fttpnn_pin.scenario.resolve import arm_for, arm_from_meta

DOUBLE_PENDULUM = (
    "package://example-robot-data/robots/double_pendulum_description/urdf/double_pendulum.urdf"
)


def _shipped(name: str):
    return load_scenario(name)


@pytest.fixture(scope="module")
def pendulum_run():
    return simulate(apply_overrides(_shipped("double_pendulum"), ["timing.duration=1.5"]), "fttpnn")


def test_double_pendulum_plane_and_gravity_come_from_the_model() -> None:
    arm = arm_for(_shipped("double_pendulum"))
    assert arm.rows == (1, 2)  # joint axes along world x: the y-z plane
    assert arm.gravity.tolist() == [0.0, 0.0, -9.81]  # in the plane: z is a workspace row
    assert np.all(np.asarray(arm.model.damping) == 0.05)


def test_double_pendulum_tracks_inside_the_funnel(pendulum_run) -> None:
    run = pendulum_run
    s = summarize(run)
    assert s["funnel_violations"] == 0
    assert s["band"] == 0.003
    assert s["settling_time"] is not None and s["settling_time"] < 1.0
    assert s["max_abs_error_after_T"] < 0.003
    # a circle of radius 0.05 m in world (y, z) was tracked, not a point held
    assert np.ptp(run.x[:, 0]) > 0.08 and np.ptp(run.x[:, 1]) > 0.05


def test_damped_plant_reintegrates_with_the_recorded_damping(pendulum_run) -> None:
    run = pendulum_run
    damping = np.array(run.meta["plant_joint_damping"])
    assert damping.tolist() == [0.05, 0.05]
    arm = arm_from_meta(run.meta, with_visuals=False)
    model, data = arm.model, arm.new_data()
    h = run.meta["control_period"]
    k = 1234
    q, v, tau = run.q[k], run.dq[k], run.tau[k]

    def f(q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return pin.aba(model, data, q, v, tau - damping * v)

    k1 = f(q, v)
    k2 = f(q + h / 2 * v, v + h / 2 * k1)
    k3 = f(q + h / 2 * (v + h / 2 * k1), v + h / 2 * k2)
    k4 = f(q + h * (v + h / 2 * k2), v + h * k3)
    v_next = v + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert np.allclose(v_next, run.dq[k + 1], rtol=0, atol=1e-10)


def test_ur5_first_three_joints_track_a_3d_circle() -> None:
    scenario = apply_overrides(_shipped("ur5_3dof"), ["timing.duration=1.5"])
    arm = arm_for(scenario)
    assert arm.n == 3 and arm.rows == (0, 1, 2)
    assert [arm.model.names[i] for i in range(1, 4)] == [
        "shoulder_pan_joint",
        "shoulder_lift_joint",
        "elbow_joint",
    ]
    run = simulate(scenario, "fttpnn")
    s = summarize(run)
    assert run.Hx_hat.shape[1:] == (3, 3) and run.gx_true.shape[1:] == (3,)
    assert s["funnel_violations"] == 0
    assert s["max_abs_error_after_T"] < scenario.evaluation.band
    # the circle is tilted: all three coordinates move
    assert np.all(np.ptp(run.x[run.t > 1.0], axis=0) > 0.01)
    assert np.abs(run.gx_true).max() > 10  # gravity acts on this arm


def test_loader_errors() -> None:
    with pytest.raises(ModelError, match="has no joint 'wrist_9'"):
        load_arm(
            "package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf",
            joints=("shoulder_pan_joint", "wrist_9"),
        )
    with pytest.raises(ModelError, match="locked_q has 1 angles but 3 joints"):
        load_arm(
            "package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf",
            joints=("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"),
            locked_q=(0.1,),
        )
    with pytest.raises(ModelError, match="only package://example-robot-data"):
        load_arm("package://other/robot.urdf")
    # the whole UR5 loads (every joint of its chain, a position task); a planar task needs
    # parallel joint axes, which it has not
    whole = load_arm("package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf")
    assert (whole.n, whole.m, whole.task) == (6, 3, "position")
    with pytest.raises(ModelError, match="not parallel"):
        load_arm(
            "package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf",
            task="planar",
        )


def test_tip_offset_moves_the_controlled_point() -> None:
    base = load_arm(DOUBLE_PENDULUM, tip_frame="link2")
    tip = load_arm(DOUBLE_PENDULUM, tip_frame="link2", tip_offset=(0.0, 0.0, 0.2))
    q = np.zeros(2)
    assert tip.tip_frame == "link2_offset"
    assert np.allclose(
        tip.tip_position(tip.new_data(), q) - base.tip_position(base.new_data(), q), [0.0, 0.2]
    )


def test_computed_torque_knows_the_damping() -> None:
    """The ideal reference uses the whole true plant, joint damping included."""
    run = simulate(apply_overrides(_shipped("double_pendulum"), ["timing.duration=1.5"]), "ctc")
    assert summarize(run)["max_abs_error_after_T"] < 1e-5
