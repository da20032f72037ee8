"""The arm of a scenario and of a saved run."""

from __future__ import annotations

import pytest

from fttpnn_pin import apply_overrides, load_scenario, simulate
from fttpnn_pin.errors import RunFileError
from fttpnn_pin.scenario.resolve import arm_for, arm_from_meta


def test_saved_run_reloads_the_same_arm() -> None:
    scenario = apply_overrides(load_scenario("ur5_3dof"), ["timing.duration=0.01"])
    run = simulate(scenario, "pid")
    arm = arm_from_meta(run.meta, with_visuals=False)
    original = arm_for(scenario)
    assert arm.n == original.n == 3 and arm.rows == original.rows
    assert arm.tip_frame == original.tip_frame == "tool0"
    assert arm.gravity.tolist() == original.gravity.tolist()


def test_saved_run_with_offset_tip() -> None:
    run = simulate(
        apply_overrides(load_scenario("double_pendulum"), ["timing.duration=0.01"]), "pid"
    )
    assert arm_from_meta(run.meta, with_visuals=False).tip_frame == "link2_offset"


def test_missing_pieces() -> None:
    with pytest.raises(RunFileError, match=r"no scenario\.arm table"):
        arm_from_meta({"urdf": "x"})
    with pytest.raises(RunFileError, match="is gone"):
        arm_from_meta({"urdf": "/no/such.urdf", "scenario": {"arm": {}}})
