"""What the compiled engine's bridge and the plant keep between runs of one process: the
description of an arm's own model (the nominal engine arm's) and its URDF limits, once per
arm object.

Each run still gets its own engine arm (it holds the Pinocchio Data its run writes as it
steps, and a batch steps runs at once); runs from a warm process equal runs from a cold one
to the bit, alone or stepped together in a batch.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fttpnn_pin import apply_overrides, paper_scenario
from fttpnn_pin.sim import real_arm, setup
from fttpnn_pin.sim.batch import simulate_batch
from fttpnn_pin.sim.engine import bridge
from fttpnn_pin.sim.results import Run
from fttpnn_pin.sim.run import run_prepared

MODULE, WHY = bridge.native_module()
pytestmark = pytest.mark.skipif(MODULE is None, reason=f"no compiled engine: {WHY}")
SHORT = apply_overrides(paper_scenario(), ["timing.duration=0.05"])


def _bits(run: Run) -> dict[str, bytes]:
    return {key: value.tobytes() for key, value in run.arrays.items()}


def test_a_warm_process_steps_the_same_bits_as_a_cold_one() -> None:
    bridge._own_spec.cache_clear()
    real_arm._kept_limits.cache_clear()
    cold = run_prepared(setup.prepare(SHORT, "fttpnn"))
    heavier = apply_overrides(SHORT, ["plant.mass_scale=1.2", "sensor.q_noise=1e-4"])
    run_prepared(setup.prepare(heavier, "pid"))  # another run in between, the same arm
    warm = run_prepared(setup.prepare(SHORT, "fttpnn"))
    assert bridge._own_spec.cache_info().hits >= 2
    assert real_arm._kept_limits.cache_info().hits >= 2
    assert _bits(cold) == _bits(warm)
    assert cold.meta == warm.meta
    # stepped together on threads, each from its own engine arms: as each alone
    pairs = [(SHORT, "fttpnn"), (heavier, "pid"), (SHORT, "pid"), (heavier, "fttpnn")]
    batch = simulate_batch([setup.prepare(s, c) for s, c in pairs], threads=2)
    bridge._own_spec.cache_clear()
    for (scenario, controller), together in zip(pairs, batch, strict=True):
        assert isinstance(together, Run)
        alone = run_prepared(setup.prepare(scenario, controller))
        assert _bits(together) == _bits(alone), controller


def _raw(spec: object, field: str) -> bytes:
    return np.asarray(getattr(spec, field)).tobytes()


def test_each_call_gets_its_own_engine_arm_from_the_kept_description() -> None:
    bridge._own_spec.cache_clear()
    arm = setup.prepare(SHORT, "pid").arm
    one, two = bridge.native_arm(MODULE, arm), bridge.native_arm(MODULE, arm)
    assert one is not two
    assert bridge._own_spec.cache_info().hits == 1
    kept, fresh = bridge._own_spec(MODULE, arm), bridge._arm_spec(MODULE, arm, arm.model)
    assert kept.rows == fresh.rows and kept.pose == fresh.pose
    assert kept.tip_parent == fresh.tip_parent
    for field in ("tip_rotation", "tip_translation", "gravity"):
        assert (
            np.asarray(getattr(kept, field)).tobytes()
            == np.asarray(getattr(fresh, field)).tobytes()
        )
    for a, b in zip(kept.joints, fresh.joints, strict=True):
        for field in ("parent", "type", "mass", "armature"):
            assert getattr(a, field) == getattr(b, field)
        for field in ("rotation", "translation", "lever", "inertia"):
            assert (
                np.asarray(getattr(a, field)).tobytes() == np.asarray(getattr(b, field)).tobytes()
            )
    # another model of the arm (a plant's) is read afresh, never from the kept one
    heavier = arm.model.copy()
    heavier.inertias[1].mass = 2.0 * float(heavier.inertias[1].mass)
    spec = bridge._arm_spec(MODULE, arm, heavier)
    assert spec.joints[0].mass == 2.0 * kept.joints[0].mass
    bridge.native_arm(MODULE, arm, heavier)
    assert bridge._own_spec.cache_info().misses == 1


def test_each_run_gets_its_own_copy_of_the_kept_urdf_limits() -> None:
    real_arm._kept_limits.cache_clear()
    arm = setup.prepare(SHORT, "pid").arm
    one, two = real_arm.joint_limits(arm), real_arm.joint_limits(arm)
    fresh = real_arm._read_limits(arm)
    for field in ("lower", "upper", "velocity", "effort"):
        mine, other = getattr(one, field), getattr(two, field)
        assert mine is not other and mine.flags.writeable
        assert mine.tobytes() == other.tobytes() == getattr(fresh, field).tobytes()
        mine[0] = 123.0  # a run's own copy
        assert getattr(real_arm.joint_limits(arm), field)[0] != 123.0
    with pytest.raises(ValueError, match="read-only"):
        real_arm._kept_limits(arm).effort[0] = 1.0
    # another arm object (here the same model, a new Arm) is read afresh
    other_arm = dataclasses.replace(arm)
    real_arm.joint_limits(other_arm)
    assert real_arm._kept_limits.cache_info().misses == 2
