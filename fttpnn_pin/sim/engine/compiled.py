"""The compiled sampled engine: the whole step loop in C++ (src/native/engine.cpp,
``SampledRun::advance``), one run or a batch of them on threads.

Every period the module measures, runs the law (a built-in one in C++, a plugin's Python
through :func:`_python_law`), the actuator chain, ZOH + RK4 on Pinocchio's ABA and records,
with no Python in between; :func:`native_stepper` builds one run's ``SampledRun`` from the
prepared run (its arms, settings, reference and the log's arrays it writes into,
:mod:`fttpnn_pin.sim.engine.bridge`). :meth:`CompiledEngine.run` advances it a hundredth at a
time (for progress); :meth:`CompiledEngine.run_batch` hands many to the module's
``run_batch``, T ``std::thread`` s stepping them with the GIL released, each run with its own
arms (so its own Pinocchio ``Data``) and its own law state: neither T nor the order in which
the threads take the runs changes a byte (tests/test_batch.py). The calling thread checks
Python's signals every :data:`POLL`: a Ctrl-C stops every run within one period of the
slowest thread and raises ``KeyboardInterrupt``.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from types import ModuleType
from typing import Any

import numpy as np

from ...control.base import Measurement
from ...control.plugins import PluginAdapter
from ...control.registry import controller_info
from ...errors import ConfigError, SimulationDiverged
from ..plant import joint_damping
from ..recorder import Recorder
from ..setup import Prepared
from .base import LoopResult, ProgressFn, payload_step
from .bridge import (
    arm_refusal,
    engine_divergence,
    native_arms,
    native_buffers,
    native_settings,
)

__all__ = ["POLL", "CompiledEngine", "native_stepper"]

POLL = 0.01
"""How often the calling thread checks Python's signals while a batch runs [s]."""


class CompiledEngine:
    """The compiled sampled loop of ``module`` (:class:`~fttpnn_pin.sim.engine.base.Engine`):
    the package's laws and, on an engine built for them, a controller plugin's Python, on
    the arms the module holds (``MAX_DOF`` joints).

    Args:
        module: the compiled module (:func:`~fttpnn_pin.sim.engine.bridge.select`).
    """

    name = "compiled"

    def __init__(self, module: ModuleType) -> None:
        self.module = module

    def fits(self, run: Prepared) -> str | None:
        """None when the module steps ``run``; else why not: a continuous run, a plugin on
        an engine built before plugins could run in it, an arm it does not hold."""
        module = self.module
        if run.scenario.timing.mode != "sampled":
            return (
                f"timing.mode = {run.scenario.timing.mode!r}: the compiled sampled engine "
                "runs sampled runs; the continuous engine runs it"
            )
        plugin = controller_info(run.controller_name).plugin is not None
        if plugin and not hasattr(module.Kind, "external"):
            # an engine built before plugins could run in it
            return (
                "the installed compiled engine cannot call a controller plugin: rebuild it "
                "(pip install -e .) or use --engine python"
            )
        return arm_refusal(module, run.arm)

    def run(self, run: Prepared, progress: ProgressFn | None = None) -> LoopResult:
        """Step the run to its end in C++ (raises :class:`SimulationDiverged`)."""
        return _native_loop(run, self.module, progress)

    def run_batch(
        self, runs: Sequence[Prepared], threads: int, truth: Sequence[bool] | None = None
    ) -> list[LoopResult | SimulationDiverged]:
        """Step the runs in one call of the module's ``run_batch`` on ``threads`` threads.

        Args:
            runs: sampled runs of built-in laws (a plugin's law is Python, called each
                period with the GIL: it runs on :meth:`run`) on arms the module holds.
            threads: at most this many threads (the module takes no more than the runs).
            truth: per run, whether its log holds Pinocchio's H_x, C_x, g_x where it logs
                no estimates (:meth:`~fttpnn_pin.sim.setup.Prepared.new_log`; None: every
                run's does, as does a module built before they could be left out).

        Returns:
            per run, in order, its :class:`LoopResult` (``wall_time``: its own stepping
            time [s]) or its :class:`SimulationDiverged`.

        Raises:
            ConfigError: a run the batch cannot step, before any is stepped.
            KeyboardInterrupt: a Ctrl-C while the batch ran (it stops within a period).
        """
        for run in runs:
            reason = self.fits(run)
            if reason is None and controller_info(run.controller_name).plugin is not None:
                reason = (
                    f"controller plugin '{run.controller_name}': a batch steps the package's "
                    "own laws only; a plugin's run steps alone (CompiledEngine.run)"
                )
            if reason is not None:
                raise ConfigError(reason, key="engine")
        module = self.module
        logged = (
            [True] * len(runs)
            if truth is None or not getattr(module, "TRUE_MODEL_OPTIONAL", False)
            else [bool(t) for t in truth]
        )
        made = [native_stepper(run, module, t) for run, t in zip(runs, logged, strict=True)]
        statuses = module.run_batch([stepper for stepper, _log, _at in made], threads, POLL)
        stepped: list[LoopResult | SimulationDiverged] = []
        for run, (_stepper, log, landing), status in zip(runs, made, statuses, strict=True):
            code, step, value, *_rest, wall = status
            if code == 0:  # only a Ctrl-C pauses a batch's run, and it raised in run_batch
                raise RuntimeError(f"engine: a batch's run stopped at step {step} unfinished")
            if code == 1:
                stepped.append(LoopResult(log, joint_damping(run.arm), landing, float(wall),
                                          {"engine": "compiled"}))  # fmt: skip
                continue
            stepped.append(
                engine_divergence(code, int(step), float(value), run.reference, run.scenario.guard)
            )
        return stepped


def native_stepper(
    run: Prepared, module: ModuleType, truth: bool = True
) -> tuple[Any, Recorder, int]:
    """The compiled sampled run of ``run``, not yet stepped: the engine's ``SampledRun``
    (its arms, settings, reference and the log's arrays it writes into), the log, and the
    instant the payload lands (-1: never). One per run: its arms hold their own Pinocchio
    ``Data`` and its controller its own state (a batch, :mod:`fttpnn_pin.sim.batch`, steps
    many of them at once on threads: :meth:`CompiledEngine.run_batch`). Without ``truth``
    its log leaves out Pinocchio's H_x, C_x, g_x unless it logs estimates beside them
    (:meth:`~fttpnn_pin.sim.setup.Prepared.new_log`)."""
    scenario, ref, real = run.scenario, run.reference, run.real
    log = run.new_log(truth)
    landing = payload_step(scenario)
    loop = native_settings(module, run, log)
    loop.substeps, loop.payload_step = scenario.timing.plant_substeps, landing
    loop.rate_limit, loop.delay, loop.q_quantum = real.rate_limit, real.delay, real.q_quantum
    if np.any(np.isfinite(real.stall_torque)):
        loop.stall_torque, loop.no_load_speed = real.stall_torque, real.no_load_speed
    loop.lag = real.lag
    ctrl = run.controller  # a plugin's Python, called by the engine each period
    law = _python_law(module, ctrl, run) if isinstance(ctrl, PluginAdapter) else None
    stepper = module.SampledRun(
        **native_arms(module, run),
        loop=loop,
        xd=np.ascontiguousarray(ref.xd),
        dxd=np.ascontiguousarray(ref.dxd),
        ddxd=np.ascontiguousarray(ref.ddxd),
        beta=np.ascontiguousarray(ref.beta),
        beta_dot=np.ascontiguousarray(ref.beta_dot),
        beta_rot=None if ref.beta_rot is None else np.ascontiguousarray(ref.beta_rot),
        beta_rot_dot=None if ref.beta_rot_dot is None else np.ascontiguousarray(ref.beta_rot_dot),
        **native_buffers(log),
        q_noise=real.q_noise,
        dq_noise=real.dq_noise,
        disturbance=real.disturbance,
        q0=run.q0,
        dq0=run.dq0,
        law=law,
    )
    return stepper, log, landing


def _native_loop(run: Prepared, module: ModuleType, progress: ProgressFn | None) -> LoopResult:
    """The compiled step loop, advanced a hundredth of the run at a time (for progress)."""
    steps = run.scenario.timing.steps
    stepper, log, landing = native_stepper(run, module)
    ctrl = run.controller
    plugin = ctrl if isinstance(ctrl, PluginAdapter) else None
    chunk = max(1, steps // 100)
    started = time.perf_counter()
    done = 0
    while True:
        if plugin is None:
            code, step, value, *_ = stepper.advance(done + chunk)
        else:  # the plugin's code runs in there: its context (cwd, forks, threads) is watched
            with plugin.running():
                code, step, value, *_ = stepper.advance(done + chunk)
        if code == 0:
            done = step
            if progress is not None:
                progress(done / max(steps, 1))
            continue
        if code == 1:
            break
        raise engine_divergence(code, int(step), float(value), run.reference, run.scenario.guard)
    wall = time.perf_counter() - started
    if progress is not None:
        progress(1.0)
    return LoopResult(log, joint_damping(run.arm), landing, wall, {"engine": "compiled"})


def _python_law(module: ModuleType, adapter: PluginAdapter, run: Prepared) -> Any:
    """A plugin's law for the compiled loop: the engine builds the same
    :class:`~fttpnn_pin.control.base.Measurement` each period as the Python loop (its
    fields named here, checked there), calls the plugin's ``torque`` and does what
    :meth:`~fttpnn_pin.control.plugins.PluginAdapter.torque` does around it, with its pieces.
    The record's reference rows are views of the adapter's sealed copy, never of the run's
    own reference (which the engine follows and the scores are computed from)."""
    ref, rows, arm = adapter.reference, adapter.rows, run.arm
    assert ref is not None and rows is not None, "a plugin law of an adapter never started"
    return module.PythonLaw(
        call=adapter.plugin.torque,
        checked=adapter.checked,
        failed=adapter.failed,
        signals=adapter.log_signals if adapter.has_signals else None,
        record=Measurement,
        fields=[field.name for field in dataclasses.fields(Measurement)],
        t=ref.t, xd=ref.xd, dxd=ref.dxd, ddxd=ref.ddxd, beta=rows.beta, beta_dot=rows.beta_dot,
        n=arm.n, m=arm.m,
    )  # fmt: skip
