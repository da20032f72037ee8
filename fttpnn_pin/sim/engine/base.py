"""The engine protocol: what every engine of a run's closed loop offers, and what it leaves.

A run is three steps, the same whichever engine steps it:

- **prepare**: :func:`~fttpnn_pin.sim.setup.prepare` (shared by all engines) checks
  everything that can be refused and builds the :class:`~fttpnn_pin.sim.setup.Prepared` run:
  the arm, the funnel, the reference on the control grid, the initial state, the started
  controller, the real-arm models made concrete;
- **run**: an :class:`Engine` steps it to its end and leaves a :class:`LoopResult` (the logs
  it filled, the plant's damping, when the payload landed, its wall time, its own meta), or
  raises :class:`~fttpnn_pin.errors.SimulationDiverged` naming the time;
- **result**: :func:`~fttpnn_pin.sim.finish.finish` turns the :class:`LoopResult` into the
  :class:`~fttpnn_pin.sim.results.Run` and its meta, for every engine alike.

The engines (one module each, none importing another; what the two compiled ones share with
the C++ module is :mod:`fttpnn_pin.sim.engine.bridge`): the Python reference sampled loop
(:mod:`~fttpnn_pin.sim.engine.python`), the compiled sampled engine
(:mod:`~fttpnn_pin.sim.engine.compiled`), and the continuous mode's two implementations
(:mod:`~fttpnn_pin.sim.engine.continuous`). :func:`~fttpnn_pin.sim.engine.engine_for` picks
the one a run takes.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ...errors import SimulationDiverged
from ...scenario.core import Scenario
from ..recorder import Recorder
from ..setup import Prepared

__all__ = ["Engine", "LoopResult", "ProgressFn", "one_by_one", "payload_step"]

ProgressFn = Callable[[float], None]
"""Called with the completed fraction of a run (0 to 1), about a hundred times a run."""


@dataclass(frozen=True, eq=False)
class LoopResult:
    """What the step loop leaves: the logs, the plant's damping, when the payload landed
    (-1: never), the wall time [s] and what ran it (the engine, and its statistics)."""

    log: Recorder
    damping: np.ndarray | None
    payload_step: int
    wall_time: float
    engine: dict[str, Any]


class Engine(Protocol):
    """One engine of the closed loop: it steps :func:`~fttpnn_pin.sim.setup.prepare`-d runs.

    Attributes:
        name: what the run's meta calls the engine (``meta["engine"]``): ``python`` or
            ``compiled``.
    """

    name: str

    def fits(self, run: Prepared) -> str | None:
        """Whether this engine runs ``run``.

        Args:
            run: a prepared run.

        Returns:
            None when it runs it; else the one-line reason it cannot (with the fix), the
            message of the :class:`~fttpnn_pin.errors.ConfigError` when this engine was
            asked for by name.
        """
        ...

    def run(self, run: Prepared, progress: ProgressFn | None = None) -> LoopResult:
        """Step one run to its end.

        Args:
            run: a prepared run this engine :meth:`fits`.
            progress: called with the completed fraction, about a hundred times a run.

        Returns:
            the filled logs and what ran them.

        Raises:
            SimulationDiverged: a guard broke (torque, joint speed, a singular Jacobian, the
                integrator's step), with the time [s] and the control instant.
        """
        ...

    def run_batch(
        self, runs: Sequence[Prepared], threads: int
    ) -> list[LoopResult | SimulationDiverged]:
        """Step many runs, each as :meth:`run` would (the same bytes).

        Args:
            runs: prepared runs this engine :meth:`fits`, each at most once.
            threads: at most this many threads step them (the caller bounds it by the cores;
                an engine that steps one run at a time ignores it).

        Returns:
            per run, in the given order, its :class:`LoopResult` or the
            :class:`~fttpnn_pin.errors.SimulationDiverged` it ended with, returned in its
            place, so one run's divergence leaves the others' results.
        """
        ...


def one_by_one(engine: Engine, runs: Sequence[Prepared]) -> list[LoopResult | SimulationDiverged]:
    """:meth:`Engine.run_batch` of an engine that steps one run at a time: each run in
    turn, in the calling thread, its divergence returned in its place."""
    stepped: list[LoopResult | SimulationDiverged] = []
    for run in runs:
        try:
            stepped.append(engine.run(run))
        except SimulationDiverged as exc:
            stepped.append(exc)
    return stepped


def payload_step(scenario: Scenario) -> int:
    """The control instant from which the payload rides on the tip (-1: no payload)."""
    payload, ts = scenario.payload, scenario.timing.control_period
    return int(np.ceil(payload.time / ts - 1e-9)) if payload.mass > 0 else -1
