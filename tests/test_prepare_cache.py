"""What prepare keeps between runs of one process: the arm, the reference, a passed path
check, the arm's rank check and the initial state.

Kept by the exact sections they read: a run of another seed, noise or limit shares them, a
changed section (even 0.0 -> -0.0) or an edited URDF does not, a refused path is refused
again, and a kept reference cannot be written through. Runs from a warm process equal runs
from a cold one to the bit; the row reductions of the summary equal numpy's.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fttpnn_pin import apply_overrides, paper_scenario, simulate
from fttpnn_pin.errors import ConfigError
from fttpnn_pin.scenario import resolve
from fttpnn_pin.scenario.parts import ArmConfig
from fttpnn_pin.sim import setup
from fttpnn_pin.sim.metrics import across

SHORT = apply_overrides(paper_scenario(), ["timing.duration=0.05"])


def _forget() -> None:
    setup._kept_reference.cache_clear()
    setup._passed_path.cache_clear()
    setup._checked_rank.cache_clear()
    setup._STARTS.clear()
    resolve._kept_arm.cache_clear()


def test_a_warm_process_runs_to_the_same_bits_as_a_cold_one() -> None:
    _forget()
    cold = simulate(SHORT, "fttpnn")
    noisy = apply_overrides(SHORT, ["sensor.q_noise=1e-4", "seed=3"])
    simulate(noisy, "pid")  # another run in between: same sections, other draws
    warm = simulate(SHORT, "fttpnn")
    assert setup._kept_reference.cache_info().hits >= 2
    assert setup._passed_path.cache_info().hits >= 2
    assert resolve._kept_arm.cache_info().hits >= 2
    assert cold.arrays.keys() == warm.arrays.keys()
    for key in cold.arrays:
        assert cold.arrays[key].tobytes() == warm.arrays[key].tobytes(), key
    _forget()
    again = simulate(noisy, "pid")
    assert again.arrays["q"].tobytes() == simulate(noisy, "pid").arrays["q"].tobytes()


def test_a_changed_section_is_not_served_the_kept_one() -> None:
    _forget()
    first = setup.prepare(SHORT, "pid")
    signed = dataclasses.replace(
        SHORT, trajectory=dataclasses.replace(SHORT.trajectory, phase=-0.0)
    )
    assert signed.trajectory == SHORT.trajectory  # equal as dataclasses: repr tells them apart
    setup.prepare(signed, "pid")
    assert setup._kept_reference.cache_info().misses == 2
    longer = setup.prepare(apply_overrides(SHORT, ["timing.duration=0.06"]), "pid")
    assert longer.reference.t.size == first.reference.t.size + 200


def test_a_run_gets_its_own_writable_reference_and_the_kept_one_is_read_only() -> None:
    _forget()
    one, two = setup.prepare(SHORT, "pid"), setup.prepare(SHORT, "pid")
    assert one.reference.xd is not two.reference.xd
    one.reference.xd[0, 0] = 99.0  # a run's own copy
    assert two.reference.xd[0, 0] != 99.0
    ref = setup._kept_reference(  # the kept one: a call with the same key
        repr((SHORT.timing, SHORT.trajectory, SHORT.funnel)),
        SHORT.timing, SHORT.trajectory, SHORT.funnel, None,
    )  # fmt: skip
    with pytest.raises(ValueError, match="read-only"):
        ref.xd[0, 0] = 1.0


def test_a_refused_path_is_refused_every_time() -> None:
    _forget()
    far = apply_overrides(SHORT, ["trajectory.radius=1.2"])  # x(0) = (1, 1) is reachable
    for _ in range(2):
        with pytest.raises(ConfigError, match="leaves the reachable workspace"):
            setup.prepare(far, "pid")
    assert setup._passed_path.cache_info().currsize == 0


def test_the_initial_state_is_kept_by_its_sections_and_each_run_gets_a_copy() -> None:
    """Solved once for runs that share the arm, ``initial`` and the trajectory (another mass
    error: the same start); a run's q0 is its own; a changed section (-0.0 too) or guess is
    solved again; a singular start is refused every time."""
    _forget()
    one = setup.prepare(SHORT, "pid")
    two = setup.prepare(apply_overrides(SHORT, ["plant.mass_scale=1.1"]), "fttpnn")
    assert len(setup._STARTS) == 1 and one.q0 is not two.q0
    assert one.q0.tobytes() == two.q0.tobytes()
    assert one.q0.tobytes() == setup.initial_state(SHORT, one.arm)[0].tobytes()
    one.q0[0] = 99.0  # a run's own copy
    assert setup.prepare(SHORT, "pid").q0[0] != 99.0
    signed = dataclasses.replace(SHORT, initial=dataclasses.replace(
        SHORT.initial, dx0=(-0.0, *SHORT.initial.dx0[1:])))  # fmt: skip
    setup.prepare(signed, "pid")
    other = setup.prepare(apply_overrides(SHORT, ["initial.q_guess=[-1.0, -1.5]"]), "pid")
    assert len(setup._STARTS) == 3
    assert other.q0.tobytes() != one.q0.tobytes()  # the other elbow
    assert setup._checked_rank.cache_info().misses == 1  # one arm: its rank checked once
    stretched = apply_overrides(SHORT, ["initial.x0=[2.0, 0.0]", "initial.on_path=false"])
    for _ in range(2):
        with pytest.raises(ConfigError, match="puts the arm at a singularity"):
            setup.prepare(stretched, "pid")
    assert len(setup._STARTS) == 3


def test_an_edited_urdf_is_loaded_afresh(tmp_path) -> None:
    from fttpnn_pin.model.arm import paper_urdf

    _forget()
    path = tmp_path / "arm.urdf"
    text = paper_urdf().read_text()
    path.write_text(text)
    config = ArmConfig(urdf=str(path))
    before = resolve.load_arm_config(config)
    assert resolve.load_arm_config(config) is before
    heavier = text.replace('<mass value="', '<mass value="1', 1)
    assert heavier != text
    path.write_text(heavier)
    after = resolve.load_arm_config(config)
    assert after is not before
    masses = (
        [float(i.mass) for i in before.model.inertias],
        [float(i.mass) for i in after.model.inertias],
    )
    assert masses[0] != masses[1]


@pytest.mark.parametrize("columns", [1, 2, 3, 6, 7, 8, 9])
def test_the_row_reductions_equal_numpys_to_the_bit(columns: int) -> None:
    rng = np.random.default_rng(columns)
    values = rng.normal(size=(5001, columns)) * rng.choice([1e-12, 1.0, 1e6], (5001, columns))
    values[::7] = 0.0
    values[3, 0] = np.nan
    squares = values**2
    assert across(np.add, squares).tobytes() == np.sum(squares, axis=1).tobytes()
    assert across(np.maximum, np.abs(values)).tobytes() == np.max(np.abs(values), axis=1).tobytes()
    mask = values > 0.5
    assert np.array_equal(across(np.logical_or, mask), np.any(mask, axis=1))
