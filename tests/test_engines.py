"""The engines behind one protocol (fttpnn_pin.sim.engine): which engine a run takes, what
each one's ``fits`` says, and that a one-run-at-a-time ``run_batch`` is its runs' ``run``."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from fttpnn_pin import apply_overrides, paper_scenario
from fttpnn_pin.control import REGISTRY, Measurement, register_controller
from fttpnn_pin.errors import ConfigError, SimulationDiverged
from fttpnn_pin.sim import prepare
from fttpnn_pin.sim.engine import (
    CompiledContinuous,
    CompiledEngine,
    Engine,
    LoopResult,
    PythonContinuous,
    PythonEngine,
    engine_for,
    native_module,
)

native, why = native_module()
compiled_only = pytest.mark.skipif(native is None, reason=f"no compiled engine: {why}")

SHORT = "timing.duration=0.01"
CONTINUOUS = 'timing.mode="continuous"'


class Hold:
    """A plugin with no continuous form: a joint PD towards q(0)."""

    name = "hold_engines"

    def __init__(self, params: dict[str, Any]) -> None:
        pass

    def start(self, setup: Any) -> None:
        self.q0 = setup.q0

    def torque(self, m: Measurement) -> np.ndarray:
        return 50.0 * (self.q0 - m.q) - 5.0 * m.dq


@pytest.fixture
def hold() -> Iterator[str]:
    register_controller(Hold)
    try:
        yield Hold.name
    finally:
        REGISTRY.pop(Hold.name, None)


def _run(*sets: str, controller: str = "pid") -> Any:
    return prepare(apply_overrides(paper_scenario(), [SHORT, *sets]), controller)


def _engines() -> list[Engine]:
    found: list[Engine] = [PythonEngine(), PythonContinuous()]
    if native is not None:
        found += [CompiledEngine(native), CompiledContinuous(native)]
    return found


@pytest.mark.parametrize("engine", _engines(), ids=lambda e: type(e).__name__)
def test_each_engine_fits_its_own_mode_only(engine: Engine) -> None:
    continuous = "Continuous" in type(engine).__name__
    own, other = (_run(CONTINUOUS), _run()) if continuous else (_run(), _run(CONTINUOUS))
    assert engine.fits(own) is None
    reason = engine.fits(other)
    assert reason is not None and "timing.mode" in reason and "\n" not in reason
    assert engine.name in ("python", "compiled")


def test_the_python_choice_is_the_reference_in_either_mode() -> None:
    assert isinstance(engine_for(_run(), "python"), PythonEngine)
    assert isinstance(engine_for(_run(CONTINUOUS), "python"), PythonContinuous)


@compiled_only
def test_auto_takes_the_compiled_engine_of_the_run_s_mode() -> None:
    assert isinstance(engine_for(_run()), CompiledEngine)
    assert isinstance(engine_for(_run(CONTINUOUS), "compiled"), CompiledContinuous)


def test_an_unknown_engine_is_refused_naming_the_choices() -> None:
    with pytest.raises(ConfigError, match=r"engine = 'fast': expected one of auto, compiled"):
        engine_for(_run(), "fast")


@compiled_only
def test_a_plugin_is_refused_by_the_compiled_batch_and_continuous_loop(hold: str) -> None:
    run = _run(controller=hold)
    assert CompiledEngine(native).fits(run) is None  # it steps a plugin's run on its own
    with pytest.raises(ConfigError, match="a batch steps the package's own laws only"):
        CompiledEngine(native).run_batch([_run(), run], threads=1)
    reason = CompiledContinuous(native).fits(_run(CONTINUOUS, controller=hold))
    assert reason is not None and f"controller plugin '{hold}'" in reason


def test_a_one_at_a_time_batch_is_each_run_and_keeps_a_divergence_in_place() -> None:
    engine, slow = PythonEngine(), ("timing.control_period=1e-3", "timing.duration=0.05")
    alone = engine.run(_run())  # a prepared run is one run: each is prepared afresh
    with pytest.raises(SimulationDiverged) as diverged:
        engine.run(_run(*slow, controller="fttpnn"))
    stepped = engine.run_batch([_run(), _run(*slow, controller="fttpnn")], threads=2)
    assert isinstance(stepped[0], LoopResult) and isinstance(stepped[1], SimulationDiverged)
    assert stepped[0].log.state["tau"].tobytes() == alone.log.state["tau"].tobytes()
    assert str(stepped[1]) == str(diverged.value)
