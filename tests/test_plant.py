"""The plant: RK4 on pinocchio.aba, its order of accuracy, substeps and joint damping."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from fttpnn_pin.model.arm import Arm, load_arm
from fttpnn_pin.sim.plant import Plant, joint_damping, rk4_step

DOUBLE_PENDULUM = (
    "package://example-robot-data/robots/double_pendulum_description/urdf/double_pendulum.urdf"
)


def _fine(
    arm: Arm, q: np.ndarray, dq: np.ndarray, tau: np.ndarray, duration: float, steps: int = 20000
) -> tuple[np.ndarray, np.ndarray]:
    data = arm.new_data()
    damping = np.array(arm.model.damping)
    h = duration / steps
    for _ in range(steps):
        q, dq = rk4_step(arm, data, q, dq, tau, h, damping if damping.any() else None)
    return q, dq


def test_rk4_is_fourth_order() -> None:
    arm = load_arm()
    q0, dq0, tau = np.array([0.3, 1.2]), np.array([1.0, -2.0]), np.array([5.0, -3.0])
    q_ref, _ = _fine(arm, q0, dq0, tau, 0.2)
    errors = []
    for substeps in (10, 20, 40):
        q, _ = Plant(arm, 0.2, substeps).hold(q0, dq0, tau)
        errors.append(np.abs(q - q_ref).max())
    ratios = [errors[i] / errors[i + 1] for i in range(2)]
    assert all(13 < r < 19 for r in ratios), (errors, ratios)  # 2^4 = 16 per halving


def test_hold_is_substeps_of_rk4() -> None:
    arm = load_arm()
    q0, dq0, tau = np.array([0.1, 0.4]), np.array([0.2, 0.3]), np.array([1.0, 1.0])
    plant = Plant(arm, 1e-3, 3)
    q, dq = q0, dq0
    data = arm.new_data()
    for _ in range(3):
        q, dq = rk4_step(arm, data, q, dq, tau, 1e-3 / 3)
    assert np.array_equal(plant.hold(q0, dq0, tau)[0], q)
    assert plant.damping is None and joint_damping(arm) is None  # the paper's arm has none


def test_damping_is_applied_and_dissipates() -> None:
    arm = load_arm(DOUBLE_PENDULUM, tip_frame="link2", gravity=(0.0, 0.0, 0.0))
    plant = Plant(arm, 1e-3, 1)
    assert plant.damping.tolist() == joint_damping(arm).tolist() == [0.05, 0.05]
    q, dq = np.array([0.3, -0.5]), np.array([2.0, -1.0])
    data = arm.new_data()

    def energy(q: np.ndarray, dq: np.ndarray) -> float:
        return 0.5 * dq @ pin.crba(arm.model, data, q) @ dq  # no gravity: kinetic only

    e0 = energy(q, dq)
    for _ in range(200):
        q, dq = plant.hold(q, dq, np.zeros(2))
    assert energy(q, dq) < 0.9 * e0
    # ...while the same arm without damping conserves it (to RK4's accuracy)
    arm.model.damping[:] = 0.0
    free = Plant(arm, 1e-3, 1)
    q, dq = np.array([0.3, -0.5]), np.array([2.0, -1.0])
    for _ in range(200):
        q, dq = free.hold(q, dq, np.zeros(2))
    assert energy(q, dq) == pytest.approx(e0, rel=1e-6)


def test_tip_mass_adds_m_jt_j_to_the_inertia() -> None:
    from fttpnn_pin.sim.plant import with_tip_mass

    arm = load_arm()
    heavy = with_tip_mass(arm, 0.5)
    q = np.array([0.4, 1.1])
    d0, d1 = arm.new_data(), heavy.new_data()
    _x, _dx, J, _Jd = arm.kinematics(d0, q, np.zeros(2))
    added = pin.crba(heavy.model, d1, q) - pin.crba(arm.model, d0, q)
    assert np.allclose(np.triu(added), np.triu(0.5 * J.T @ J), atol=1e-12)
    assert arm.model.inertias[2].mass == pytest.approx(1.74)  # the original is untouched
