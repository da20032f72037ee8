"""Run many simulations, in parallel or not, and save each one where it belongs.

Each run is a :class:`RunSpec` with a prepared :class:`~fttpnn_pin.scenario.Scenario`. A
worker (a process of a ``spawn`` pool, or the caller itself for ``jobs = 1``) simulates it,
writes ``<dir>/run.npz`` and ``<dir>/summary.json`` and returns the summary; nothing a
worker writes depends on which worker ran it or on how many there are. A run that diverges is
a result: its ``summary.json`` carries ``diverged`` = {time, step, reason} and no ``run.npz``
is left. Workers report progress as events through a queue; :class:`Progress` prints them.
"""

from __future__ import annotations

import multiprocessing
import signal
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, TextIO

from ..errors import FttpnnError, SimulationDiverged
from ..files import atomic_write_text, json_text
from ..scenario.core import Scenario
from ..sim.loop import simulate
from ..sim.metrics import scenario_divergence, summarize
from .measure import reduce_run, status

__all__ = ["Progress", "RunFailedError", "RunSpec", "execute"]

Event = tuple[Any, ...]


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


def _silent(event: Event) -> None:
    """Where events go when nobody listens."""


_SINK: Callable[[Event], None] = _silent  # this process's event sink: a queue or a Progress


def _init_worker(queue: Any) -> None:
    global _SINK
    _SINK = queue.put
    # Ctrl-C reaches the whole process group: the parent stops the pool and says so once.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _write_json(path: Path, data: dict[str, Any]) -> None:
    # The same text Run.save writes, so a diverged run's summary.json reads like the others.
    atomic_write_text(path, json_text(data))


def _plain(spec: RunSpec) -> dict[str, Any]:
    """The spec as it reads back from summary.json (lists, not tuples)."""
    return {**asdict(spec), "overrides": list(spec.overrides)}


def _work(index: int, spec: RunSpec, scenario: Scenario, directory: str) -> dict[str, Any]:
    """Simulate one run, save it, return its summary (executed in a worker or in-process)."""
    _SINK(("start", index))
    started = time.perf_counter()
    out = Path(directory)
    try:
        result = simulate(
            scenario, spec.controller, progress=lambda f: _SINK(("progress", index, f))
        )
    except SimulationDiverged as exc:
        summary = {"run": _plain(spec), **scenario_divergence(scenario, spec.controller, exc)}
        out.mkdir(parents=True, exist_ok=True)
        (out / "run.npz").unlink(missing_ok=True)  # a stale file from an earlier reproduce
        _write_json(out / "summary.json", summary)
    except FttpnnError as exc:  # the message says which run, wherever it ran
        raise RunFailedError(f"run {spec.name}: {exc}") from None
    else:
        summary = {
            **summarize(result),
            "extra": reduce_run(result),
            "diverged": None,
            "run": _plain(spec),
        }
        if spec.keep:
            result.save(out, summary)
        else:
            out.mkdir(parents=True, exist_ok=True)
            (out / "run.npz").unlink(missing_ok=True)  # a stale file from an earlier reproduce
            _write_json(out / "summary.json", summary)
    _SINK(("done", index, time.perf_counter() - started, summary))
    return summary


class Progress:
    """Prints run progress on a stream: a live status line on a terminal, else one line per
    run start and finish."""

    def __init__(self, names: list[str], stream: TextIO) -> None:
        self.names, self.stream, self.tty = names, stream, stream.isatty()
        self.active: dict[int, float] = {}
        self.walls: dict[str, float] = {}

    def _tag(self, i: int) -> str:
        return f"[{i + 1}/{len(self.names)}] {self.names[i]}"

    def _print(self, text: str) -> None:
        print(("\r\033[K" if self.tty else "") + text, file=self.stream, flush=True)

    def __call__(self, event: Event) -> None:
        kind, i = event[0], event[1]
        if kind == "start":
            self.active[i] = 0.0
            if not self.tty:
                self._print(f"{self._tag(i)} ...")
        elif kind == "progress":
            if self.tty and int(100 * event[2]) == int(100 * self.active.get(i, 0.0)):
                return
            self.active[i] = event[2]
        elif kind == "done":
            self.active.pop(i, None)
            wall, s = event[2], event[3]
            self.walls[self.names[i]] = wall
            what = status(s) if s.get("diverged") else f"{s['duration']:.4g} s simulated"
            self._print(f"{self._tag(i)}: {what} in {wall:.1f} s")
        if self.tty and self.active:
            running = sorted(self.active.items())
            line = " | ".join(f"{self._tag(k)} {100 * f:3.0f} %" for k, f in running)
            print("\r\033[K" + line, end="", file=self.stream, flush=True)


def _drain(queue: Any, sink: Callable[[Event], None]) -> None:
    while not queue.empty():
        sink(queue.get())


def execute(
    specs: tuple[RunSpec, ...],
    scenarios: dict[str, Scenario],
    runs_dir: Path,
    jobs: int,
    progress: Callable[[Event], None],
) -> dict[str, dict[str, Any]]:
    """Run every spec (in a pool of ``jobs`` processes, or in-process for 1) and save it.

    Returns:
        run name -> summary, in the order of ``specs``.
    """
    global _SINK
    args = [(i, s, scenarios[s.name], str(runs_dir / s.name)) for i, s in enumerate(specs)]
    if jobs == 1:
        _SINK = progress
        try:
            return {s.name: _work(*a) for s, a in zip(specs, args, strict=True)}
        finally:
            _SINK = _silent
    # spawn: workers start clean (no forked Pinocchio state, the same on every OS).
    ctx = multiprocessing.get_context("spawn")
    queue = ctx.Queue()
    results: dict[str, dict[str, Any]] = {}
    pool = ProcessPoolExecutor(jobs, mp_context=ctx, initializer=_init_worker, initargs=(queue,))
    with pool:
        futures = {pool.submit(_work, *a): s.name for s, a in zip(specs, args, strict=True)}
        pending = set(futures)
        try:
            while pending:
                done, pending = wait(pending, timeout=0.1, return_when=FIRST_COMPLETED)
                _drain(queue, progress)
                for fut in done:
                    results[futures[fut]] = fut.result()
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
    _drain(queue, progress)  # the workers flushed their queues on exit: their last lines
    return {s.name: results[s.name] for s in specs}
