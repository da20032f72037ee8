"""The engines of a run's closed loop behind one protocol (:class:`Engine`), one module each.

A run is prepare (:func:`~fttpnn_pin.sim.setup.prepare`, shared by all engines), run (an
engine: :func:`engine_for` picks it, :func:`run_loop` steps it) and result
(:func:`~fttpnn_pin.sim.finish.finish`, the same for all); :mod:`~fttpnn_pin.sim.engine.base`
says what each step means.

- :mod:`~fttpnn_pin.sim.engine.python`: the Python reference sampled loop
  (:class:`PythonEngine`);
- :mod:`~fttpnn_pin.sim.engine.compiled`: the compiled sampled engine, one run or a batch on
  threads (:class:`CompiledEngine`);
- :mod:`~fttpnn_pin.sim.engine.continuous`: the continuous mode, compiled DOPRI5 and scipy's
  RK45 (:class:`CompiledContinuous`, :class:`PythonContinuous`);
- :mod:`~fttpnn_pin.sim.engine.bridge`: what the two compiled ones share with the C++ module
  (which engine is asked for: :func:`select`; the arms, the controller's parameters).

docs/engines.md says where a new actuator stage or fault goes in each.
"""

from __future__ import annotations

from ...control.registry import controller_info
from ...errors import ConfigError
from ..setup import Prepared
from .base import Engine, LoopResult, ProgressFn, payload_step
from .bridge import (
    ENGINES,
    control_spec,
    engine_divergence,
    engine_fits,
    native_arm,
    native_module,
    select,
)
from .compiled import POLL, CompiledEngine, native_stepper
from .continuous import (
    METHOD,
    CompiledContinuous,
    PythonContinuous,
    native_reference,
    plugin_refusal,
    python_continuous,
    reference_point,
)
from .python import PythonEngine, actuate

__all__ = [
    "ENGINES",
    "METHOD",
    "POLL",
    "CompiledContinuous",
    "CompiledEngine",
    "Engine",
    "LoopResult",
    "ProgressFn",
    "PythonContinuous",
    "PythonEngine",
    "actuate",
    "control_spec",
    "engine_divergence",
    "engine_fits",
    "engine_for",
    "native_arm",
    "native_module",
    "native_reference",
    "native_stepper",
    "payload_step",
    "python_continuous",
    "reference_point",
    "run_loop",
    "select",
]


def engine_for(run: Prepared, engine: str = "auto") -> Engine:
    """The engine that steps ``run``.

    A continuous run takes a continuous engine, a sampled one a sampled engine; ``auto``
    takes the compiled one when it is installed and :meth:`~Engine.fits` the run (a plugin
    on an engine built before plugins, an arm longer than its matrices or a whole arm on an
    engine built before them, a plugin in continuous mode: the Python one), else the Python
    reference.

    Args:
        run: a :func:`~fttpnn_pin.sim.setup.prepare`-d run.
        engine: ``auto``, ``compiled`` (required: refused where it cannot run the run) or
            ``python`` (the reference): :data:`ENGINES`.

    Raises:
        ConfigError: an unknown engine; ``compiled`` when it is not installed or does not fit
            the run (the one line of its :meth:`~Engine.fits`).
    """
    plugin = controller_info(run.controller_name).plugin is not None
    continuous = run.scenario.timing.mode == "continuous"
    if plugin and continuous:  # no compiled engine runs it: none is looked for
        if engine == "compiled":
            raise ConfigError(plugin_refusal(run.controller_name), key="engine")
        return PythonContinuous()
    module = select(engine)
    if module is not None:
        compiled: Engine = CompiledContinuous(module) if continuous else CompiledEngine(module)
        reason = compiled.fits(run)
        if reason is None:
            return compiled
        if engine == "compiled":
            raise ConfigError(reason, key="engine")
    return PythonContinuous() if continuous else PythonEngine()


def run_loop(run: Prepared, progress: ProgressFn | None = None, engine: str = "auto") -> LoopResult:
    """Step the prepared run to its end on :func:`engine_for`'s engine (raises
    :class:`~fttpnn_pin.errors.SimulationDiverged` on the way).

    Args:
        run: a :func:`~fttpnn_pin.sim.setup.prepare`-d run.
        progress: called with the completed fraction, about a hundred times a run.
        engine: ``auto``, ``compiled`` or ``python`` (:func:`engine_for`).
    """
    return engine_for(run, engine).run(run, progress)
