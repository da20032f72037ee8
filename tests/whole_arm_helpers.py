"""The whole arms the tests run: the UR5 to tool0 (6 joints) and the Panda to its hand (7, the
fingers locked), each loaded once, and a short scenario on a small circle at a pose of them."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fttpnn_pin import Arm, Scenario, apply_overrides, load_arm, paper_scenario

UR5 = "package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"
PANDA = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"
PANDA_Q = (0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.8)
_loaded: dict[tuple[str, str], Arm] = {}


def whole_arm(which: str, task: str) -> Arm:
    """``ur5`` or ``panda`` on ``task``, loaded once."""
    if (which, task) not in _loaded:
        urdf, tip = (UR5, "tool0") if which == "ur5" else (PANDA, "panda_hand")
        _loaded[which, task] = load_arm(urdf, tip_frame=tip, task=task)
    return _loaded[which, task]


def whole_arm_scenario(
    which: str, task: str, q: Sequence[float], duration: float, *extra: str
) -> Scenario:
    """A circle of 5 cm centred at the tip at ``q`` (also the start's guess), started on it,
    gravity along -z, 0.1 ms period, ``extra`` overrides last."""
    urdf, tip = (UR5, "tool0") if which == "ur5" else (PANDA, "panda_hand")
    arm = whole_arm(which, task)
    centre = ",".join(map(str, np.round(arm.tip_position(arm.new_data(), np.array(q)), 3)))
    return apply_overrides(
        paper_scenario(),
        [
            f'arm.urdf="{urdf}"', f'arm.tip_frame="{tip}"', f'arm.task="{task}"',
            "arm.gravity=[0,0,-9.81]", f"trajectory.centre=[{centre}]",
            "trajectory.radius=0.05", "trajectory.u=[1,0,0]", "trajectory.v=[0,1,0]",
            f"initial.x0=[{centre}]", "initial.dx0=[0,0,0]", "initial.on_path=true",
            "initial.q_guess=[" + ",".join(map(str, q)) + "]", f"timing.duration={duration!r}",
            "timing.control_period=1e-4", "timing.model_log_period=1e-3", *extra,
        ],
    )  # fmt: skip
