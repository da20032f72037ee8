"""Run a fixed list of simulations (``reproduce``'s) and save each one where it belongs.

Each run is a :class:`RunSpec` with a prepared :class:`~fttpnn_pin.scenario.Scenario`;
:func:`execute` hands them to the executors ``study`` uses (:mod:`fttpnn_pin.study.executors`:
this process for ``jobs = 1``, else a spawned local pool) and counts them with the same
progress printer (:class:`~fttpnn_pin.study.progress.RunProgress`). Each run writes
``<dir>/<name>/summary.json`` (and ``run.npz``); nothing a worker writes depends on which
worker ran it or on how many there are. A run that diverges is a result: its summary carries
``diverged`` = {time, step, reason} and no ``run.npz`` is left. A run the package refuses is
not: :class:`RunFailedError` names it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import FttpnnError
from .executors import Task, make_executor
from .progress import RunProgress

if TYPE_CHECKING:  # the scenario layer (pinocchio, the controllers) only when runs are made
    from ..scenario.core import Scenario

__all__ = ["RunFailedError", "RunSpec", "execute"]


class RunFailedError(FttpnnError):
    """A run failed for a reason other than divergence (the message names the run)."""


@dataclass(frozen=True)
class RunSpec:
    """One simulation: a controller on a shipped scenario with some overrides.

    Attributes:
        name: folder name under ``runs/`` and key in every table.
        controller: ``fttpnn``, ``pid``, ``robust`` or ``ctc``.
        overrides: ``section.key=value`` strings applied to the base scenario.
        label: what the run is, for tables.
        base: the shipped scenario the overrides apply to (``paper``, ``asr_twodof``, ...).
        keep: write ``run.npz`` beside ``summary.json`` (False: the summary only; the
            overrides in it rerun the case with ``fttpnn-pin simulate``).
    """

    name: str
    controller: str
    overrides: tuple[str, ...] = ()
    label: str = ""
    base: str = "paper"
    keep: bool = True


def _plain(spec: RunSpec) -> dict[str, Any]:
    """The spec as it reads back from summary.json (lists, not tuples)."""
    return {**asdict(spec), "overrides": list(spec.overrides)}


def execute(
    specs: tuple[RunSpec, ...],
    scenarios: dict[str, Scenario],
    runs_dir: Path,
    jobs: int,
    progress: RunProgress | None = None,
) -> dict[str, dict[str, Any]]:
    """Run every spec (in a pool of ``jobs`` processes, or in-process for 1) and save it.

    Returns:
        run name -> summary, in the order of ``specs``.

    Raises:
        RunFailedError: a run the package refused (not a divergence), naming it.
    """
    tasks = [
        Task(s.name, s.controller, scenarios[s.name],
             str(runs_dir.resolve() / s.name), keep=s.keep, reduce=True,
             attach={"run": _plain(s)})
        for s in specs
    ]  # fmt: skip
    results: dict[str, dict[str, Any]] = {}

    def done(record: dict[str, Any]) -> None:
        results[record["id"]] = record["summary"]
        if progress is not None:
            progress(record["id"], record["summary"], record["wall_time"])

    executor = make_executor(jobs, None)
    try:
        executor.run(tasks, done)
    finally:
        executor.close()
        if progress is not None:
            progress.close()
    for spec in specs:
        failed = results[spec.name].get("failed")
        if failed:
            raise RunFailedError(f"run {spec.name}: {failed}")
    return {s.name: results[s.name] for s in specs}
