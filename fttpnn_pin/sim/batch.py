"""Many runs per native call (issue 34): K prepared runs stepped by the compiled engine on
T threads, with no Python between their periods.

:func:`simulate_batch` takes :func:`~fttpnn_pin.sim.setup.prepare`-d runs and returns, in
their order, what :func:`~fttpnn_pin.sim.run.run_prepared` would have made of each: its
:class:`~fttpnn_pin.sim.results.Run` (the same bytes, arrays and meta) or its
:class:`~fttpnn_pin.errors.SimulationDiverged` (the same time, step, reason and hint),
returned in its place rather than raised, so one run's divergence leaves the others' results.

The compiled part (src/native/engine.cpp, ``run_batch``, through the compiled engine's
:meth:`~fttpnn_pin.sim.engine.CompiledEngine.run_batch`): every sampled run of a built-in
law gets its own engine run (its arms, so its own Pinocchio ``Data``, and its own law
state) writing into its own preallocated log; T ``std::thread`` s take the next run's index
from an atomic counter and step it to its end with the GIL released. No two runs share a
number, so neither T nor the order in which the threads take the runs changes a byte
(tests/test_batch.py). The calling thread checks Python's signals every 10 ms: a Ctrl-C
stops every run within one period of the slowest thread and raises ``KeyboardInterrupt``.

What the batch does not step — a controller plugin (its law is Python, called each period
with the GIL), ``timing.mode = "continuous"``, an arm the installed engine does not hold,
or no compiled engine at all — runs on today's single path (``run_prepared`` with
``engine="auto"``), in the calling thread after the batch, in its place in the result.
"""

from __future__ import annotations

from collections.abc import Sequence
from types import ModuleType

from ..control.registry import controller_info
from ..errors import ConfigError, SimulationDiverged
from ..limits import usable_cores
from .diagnosis import divergence_hint
from .engine import POLL, CompiledEngine, engine_fits, select
from .finish import finish
from .results import Run
from .run import run_prepared
from .setup import Prepared, check_memory

__all__ = ["POLL", "batchable", "cores", "simulate_batch"]


def cores() -> int:
    """The cores this process may run on (:func:`fttpnn_pin.limits.usable_cores`: its CPU
    affinity, else the machine's count)."""
    return usable_cores()


def batchable(run: Prepared, module: ModuleType | None) -> bool:
    """Whether the compiled batch steps ``run``: a built-in law (not a plugin), sampled
    mode, an arm the installed engine ``module`` holds (None: no compiled engine)."""
    if module is None or not hasattr(module, "run_batch"):
        return False
    plugin = controller_info(run.controller_name).plugin is not None
    return not plugin and run.scenario.timing.mode == "sampled" and engine_fits(module, run.arm)


def simulate_batch(
    prepared_runs: Sequence[Prepared],
    threads: int | None = None,
    saved: Sequence[bool] | None = None,
) -> list[Run | SimulationDiverged]:
    """Step the prepared runs, many per native call, and finish each.

    Args:
        prepared_runs: from :func:`~fttpnn_pin.sim.setup.prepare`, each at most once (a
            prepared run is one run); any mix of controllers, seeds, plants and limits.
        threads: at most this many threads step the batch (None: one per core); never more
            than the cores this process may use, nor than the runs.
        saved: per run, whether its :class:`Run` will be saved (None: all may be). One that
            will not is not given what only a file holds: a law without estimates (PID,
            robust, CTC) steps without logging Pinocchio's H_x, C_x, g_x — the summary
            compares them with FTTP-NN's estimates alone, and they cost about 5 % of a PID
            run's stepping, 3 ms of a 1 s run's 57 — nor its eps, the funnel's
            transformation of its e (1.2 ms a 1 s PID run), which a file leaves out too
            and :mod:`~fttpnn_pin.sim.derive` rebuilds; and
            :func:`~fttpnn_pin.sim.finish.finish` does not look whether a controller's own
            eps could be left out of its file (0.9 ms a 1 s FTTP-NN run): its ``derived``
            keeps eps. Every other array, the meta and the summary are the same to the bit.

    Returns:
        per run, in the given order, its :class:`Run` (``wall_time``: its own stepping time
        [s]) or the :class:`SimulationDiverged` it ended with (with its hint), exactly what
        :func:`~fttpnn_pin.sim.run.run_prepared` returns or raises for it.

    Raises:
        ConfigError: ``threads`` below 1, a run given twice, ``saved`` not one per run, or
            the batch's logs would not fit in memory.
        KeyboardInterrupt: a Ctrl-C while the batch ran (it stops within a period).
    """
    runs = list(prepared_runs)
    keep = [True] * len(runs) if saved is None else [bool(s) for s in saved]
    if len(keep) != len(runs):
        raise ConfigError(
            f"simulate_batch: saved has {len(keep)} entries for {len(runs)} runs; give one "
            "per run, or none",
            key="saved",
        )
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int)
                                or threads < 1):  # fmt: skip
        raise ConfigError(f"threads = {threads!r}: expected a whole number >= 1", key="threads")
    if len({id(run) for run in runs}) != len(runs):
        raise ConfigError(
            "simulate_batch: a prepared run is given twice; prepare each run once "
            "(fttpnn_pin.sim.prepare)",
            key="prepared_runs",
        )
    results: list[Run | SimulationDiverged | None] = [None] * len(runs)
    module = select("auto") if runs else None
    batch = [i for i, run in enumerate(runs) if batchable(run, module)]
    if batch:
        largest = max((runs[i] for i in batch), key=lambda r: r.scenario.timing.steps * r.arm.n)
        check_memory(largest.scenario, largest.arm, runs=len(batch))
        assert module is not None
        _step(module, [runs[i] for i in batch], min(threads or cores(), cores()), batch,
              results, [keep[i] for i in batch])  # fmt: skip
    for i, run in enumerate(runs):
        if results[i] is None:  # today's single path
            try:
                results[i] = run_prepared(run)
            except SimulationDiverged as exc:
                results[i] = exc
    return [r for r in results if r is not None]


def _step(
    module: ModuleType,
    runs: list[Prepared],
    threads: int,
    where: list[int],
    results: list[Run | SimulationDiverged | None],
    saved: list[bool],
) -> None:
    """The compiled batch of ``runs``; each one's result into ``results[where[j]]``."""
    stepped = CompiledEngine(module).run_batch(runs, threads, saved)
    for j, (run, looped) in enumerate(zip(runs, stepped, strict=True)):
        if isinstance(looped, SimulationDiverged):
            results[where[j]] = looped.with_hint(divergence_hint(run, looped))
        else:
            results[where[j]] = finish(run, looped, saved=saved[j])
