"""Where a study's runs execute: this process, a local process pool, or Dask distributed.

Each run is a :class:`Task` (picklable: it crosses process and machine boundaries); a
batch of them (:func:`chunks`: runs of any arms and controllers) is what an executor hands a
worker, and :func:`run_tasks` turns it into each run's ``<folder>/summary.json`` — written
atomically, so a file that exists is a finished result — and a small record for the table,
the runs the compiled engine steps taken many per native call
(:func:`fttpnn_pin.sim.batch.simulate_batch`). A divergence is a result; so is a run the
package refuses (its message is recorded). Executors only decide where :func:`run_tasks`
runs and retry the runs of a worker that died:

- :class:`InProcess` (``--jobs 1``): the batches one after the other;
- :class:`LocalPool` (``--jobs N``): ``N`` worker processes, started when there is a run to
  run (forked from the command, the package imported already; spawned where fork is unsafe:
  :func:`start_method`) and kept warm for every later run of the command; each is sent a
  batch, runs it and sends back one record per run; a worker that dies in a batch is
  replaced and the batch's runs go back one by one (which of them killed it is not known),
  so that only a run that kills its worker alone loses attempts;
- :class:`DaskExecutor` (``--dask tcp://HOST:8786`` or ``--dask local:N``): one Dask task
  per batch, which the scheduler reschedules when its worker dies; a batch that fails
  there goes back one task per run, likewise; a ``local:N`` cluster (and ``distributed``
  itself) is started only when there is a run to run, its workers forked from a fork
  server (:func:`start_fork_server`) that imported the package once, from the moment the
  executor was made.

A batch runs on one thread in its worker: the processes are the parallelism, so the runs'
Python around the stepping (prepare, summary, files) runs in parallel too, which threads of
one process would serialise on the GIL (``simulate_batch``'s threads serve a caller that
has only its own process).

No executor starts anything for a plan whose runs are all finished: a rerun of a finished
study takes as long with ``--jobs 2`` or ``--dask local:2`` as in this process
(:meth:`LocalPool.start`, :meth:`DaskExecutor.start`, called by the runner once it knows).

In each worker, :func:`fttpnn_pin.sim.setup.prepare` keeps what depends only on a
scenario's sections (the arm, the reference, a passed path check), so a study's runs of one
scenario do those once per worker. A run whose worker died :data:`ATTEMPTS` times is
recorded as failed. Workers die with the
command, however it dies (SIGKILL included): :func:`die_with_parent` runs first in every
pool worker and every ``local:N`` Dask worker. :func:`check_workers` bounds ``--jobs`` and
``local:N`` by what the machine holds and checks a ``--dask`` address's form, before anything
starts. The environment
variable ``FTTPNN_STUDY_KILL`` (a run id) makes the first worker that starts that run exit
at once: the hook the tests use to kill a worker mid-study.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import logging
import math
import multiprocessing
import os
import re
import signal
import sys
import threading
import time
import traceback
import weakref
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from multiprocessing.connection import wait as wait_for
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import ConfigError, FttpnnError, SimulationDiverged
from ..files import atomic_write_text, json_text
from ..limits import claim_blas_buffer, is_resource_error, usable_cores

if TYPE_CHECKING:  # the scenario layer (pinocchio, the controllers) only when runs are made
    from ..scenario.core import Scenario

__all__ = [
    "ATTEMPTS",
    "HEAP_MMAP_THRESHOLD",
    "HEAP_TRIM_THRESHOLD",
    "DaskExecutor",
    "InProcess",
    "LocalPool",
    "RunError",
    "Task",
    "check_workers",
    "chunks",
    "die_with_parent",
    "keep_heap",
    "make_executor",
    "run_task",
    "start_fork_server",
    "start_method",
    "stop_restarts",
    "warm_up",
]

ATTEMPTS = 3
"""Times a run is started before a dying worker makes it a failed run."""
KILL_VARIABLE = "FTTPNN_STUDY_KILL"
WORKERS_PER_CORE = 4
"""Most worker processes per core: beyond that they only wait for the cores, in memory."""
WORKER_MEMORY = 256 * 2**20
"""Memory one worker takes [bytes]: 172 MiB peak RSS measured for a 10 s paper FTTP-NN
run kept and reduced in a fresh process (2026-12-17, ``/usr/bin/time -v``: pinocchio, the
engine and the run's logs; 230 MiB before the stdlib URDF reader and the v2 run file),
rounded up with room for a longer or wider arm's."""
WATCH_PERIOD = 0.5
"""How often a worker's watchdog looks for its parent [s]."""
FORK_SERVER_MODULES = ("distributed", "fttpnn_pin.study.executors", "fttpnn_pin.sim.run",
                       "fttpnn_pin.sim.batch", "fttpnn_pin.sim.native")  # fmt: skip
"""What the fork server of a ``local:N`` cluster imports once, for every worker forked from
it (:func:`start_fork_server`): what a worker imports to run its first batch (the engine's
compiled module skipped where it is not installed)."""
WORKER_THREADS_ENVIRON = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
                          "OPENBLAS_NUM_THREADS": "1"}  # fmt: skip
"""The numerical libraries' threads a ``local:N`` worker starts with: one, as Dask's nanny
sets them for a worker it spawns (``distributed.nanny.pre-spawn-environ``)."""
CHUNK_STEPS = 200_000
"""Control steps a chunk of runs sent to a local worker holds at least (a 10 s paper run:
one run a chunk), so that the messages' cost (about a millisecond) is lost in the runs'."""
CHUNKS_PER_WORKER = 8
"""A plan is cut into at least this many chunks per worker, so that the last ones balance: a
tune's batch of 32 runs of 1 s on 2 workers goes in chunks of 2, its barrier waiting at most
one 2-run chunk (4 at a chunk of 4 runs: 0.3 s a batch)."""
STOP_WAIT = 5.0
"""How long :meth:`LocalPool.close` waits for a worker to leave before it ends it [s]."""
_PR_SET_PDEATHSIG = 1
_DASK_ADDRESS = re.compile(r"(tcp|tls|ucx|ws|wss)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d+)")

Record = dict[str, Any]
OnDone = Callable[[Record], None]
More = Callable[[], Sequence["Task"]]
"""A plan's further tasks, asked for while the first ones run (a tune's next trial): each
call returns the next ones, an empty sequence when there are no more."""


@dataclass(frozen=True)
class Task:
    """One run, as a worker is sent it.

    Attributes:
        id: the run's id (:func:`fttpnn_pin.study.expand.run_id`).
        controller: the controller's registry name.
        scenario: the run's validated scenario. It crosses to a worker pickled: unpickling
            a frozen dataclass sets its fields without validating them again, so a worker
            pays nothing for it (a plain dict read back through ``scenario_from_dict`` cost
            0.5 ms a run, and writing it 0.2 ms in the command).
        folder: where its ``summary.json`` (and ``run.npz``) go.
        keep: also write ``run.npz``.
        reduce: add ``extra`` (:func:`fttpnn_pin.study.measure.reduce_run`) to the summary.
        attach: more entries for the summary (``reproduce``: ``run``, the run's spec).
    """

    id: str
    controller: str
    scenario: Scenario
    folder: str
    keep: bool = False
    reduce: bool = False
    attach: dict[str, Any] = field(default_factory=dict)


def _killed_here(task: Task) -> None:
    """The test hook of the module docstring: exit like a killed worker, once per run."""
    if os.environ.get(KILL_VARIABLE) != task.id:
        return
    marker = Path(task.folder).parent / f".{task.id}.killed"
    if not marker.exists():
        marker.parent.mkdir(parents=True, exist_ok=True)
        marker.write_text("killed once by FTTPNN_STUDY_KILL\n")
        os._exit(86)


def run_task(task: Task) -> Record:
    """Simulate one run and write its ``summary.json``; return its record (:func:`run_tasks`
    of that run alone)."""
    return run_tasks([task])[0]


def run_tasks(tasks: Sequence[Task], threads: int = 1) -> list[Record]:
    """Simulate a batch of runs and write each one's ``summary.json``; their records.

    Every run is prepared here (:func:`fttpnn_pin.sim.setup.prepare`; a refused one is a
    failed record); those the compiled batch steps (built-in laws, sampled mode:
    :func:`fttpnn_pin.sim.batch.batchable`) go to one :func:`~fttpnn_pin.sim.batch.
    simulate_batch` call on ``threads`` threads, the others (plugins, continuous mode, the
    Python engine) through :func:`~fttpnn_pin.sim.run.run_prepared` one by one. Each run's
    summary and files are those :func:`run_task` of it alone writes, to the byte: the batch
    gives each run what its single run gives (tests/test_batch.py).

    Args:
        tasks: the batch, any mix of arms, controllers and scenarios.
        threads: the batch's threads (1 in a local pool's worker or a Dask task: the
            processes are the parallelism, so the runs' Python — prepare, summary, files —
            runs in parallel too).

    Returns:
        per task, in order, ``{"id", "summary", "wall_time", "loop_time"}``: ``summary``
        carries ``diverged`` (None, or when and why) or ``failed`` (the package's message for
        a run it refused); ``wall_time`` is the run's share of the batch [s] (its own
        prepare, stepping, summary and files, and an equal share of the batch's own cost),
        ``loop_time`` the stepping's alone (None for a run that did not finish) [s].
    """
    from ..sim.batch import batchable, simulate_batch
    from ..sim.engine import select
    from ..sim.run import run_prepared
    from ..sim.setup import Prepared, prepare

    module = select("auto") if tasks else None
    outcomes: list[Any] = [None] * len(tasks)  # Run, SimulationDiverged or FttpnnError
    own = [0.0] * len(tasks)  # each run's own time [s]: a single-path run's stepping too
    ready: list[tuple[int, Prepared]] = []
    for i, task in enumerate(tasks):
        _killed_here(task)
        started = time.perf_counter()
        try:
            run = prepare(task.scenario, task.controller)
        except FttpnnError as exc:  # refused before its first step: a failed run
            outcomes[i] = exc
        else:
            if batchable(run, module):
                ready.append((i, run))
            else:  # today's single path, in its place
                try:
                    outcomes[i] = run_prepared(run)
                except FttpnnError as exc:  # SimulationDiverged included
                    outcomes[i] = exc
        own[i] = time.perf_counter() - started
    batch_started = time.perf_counter()
    # only a kept run's file is written: the others skip finish's look at a derivable eps
    saved = [tasks[i].keep for i, _run in ready]
    stepped = simulate_batch([run for _i, run in ready], threads, saved) if ready else []
    # the batch's own cost beyond its runs' stepping (finishing them), shared equally
    shared = time.perf_counter() - batch_started
    for (i, _run), outcome in zip(ready, stepped, strict=True):
        outcomes[i] = outcome
        shared -= getattr(outcome, "wall_time", 0.0)
    share = max(0.0, shared) / max(1, len(ready))
    for (i, _run), outcome in zip(ready, stepped, strict=True):  # its stepping, its share
        own[i] += getattr(outcome, "wall_time", 0.0) + share
    records = []
    for i, task in enumerate(tasks):
        started = time.perf_counter()
        summary, loop_time = _write_run(task, outcomes[i])
        wall = own[i] + time.perf_counter() - started
        records.append({"id": task.id, "summary": summary, "wall_time": wall,
                        "loop_time": loop_time})  # fmt: skip
    return records


def _write_run(task: Task, outcome: Any) -> tuple[dict[str, Any], float | None]:
    """``task``'s ``summary.json`` (and ``run.npz``) from its outcome — a Run, the
    SimulationDiverged it ended with, or the package's error refusing it — and the
    stepping's time (None for a run that did not finish) [s]."""
    from ..sim.metrics import scenario_divergence, summarize
    from .measure import reduce_run

    folder = Path(task.folder)
    summary: dict[str, Any]
    loop_time = None
    if isinstance(outcome, SimulationDiverged):
        summary = {**scenario_divergence(task.scenario, task.controller, outcome), "failed": None}
    elif isinstance(outcome, FttpnnError):
        summary = {"controller": task.controller, "diverged": None, "failed": str(outcome)}
    else:
        summary = {**summarize(outcome), "diverged": None, "failed": None}
        loop_time = outcome.wall_time
        if task.reduce:
            summary["extra"] = reduce_run(outcome)
    summary = {**summary, **task.attach, "id": task.id}
    folder.mkdir(parents=True, exist_ok=True)
    if task.keep and not (summary["diverged"] or summary["failed"]):
        outcome.save(folder, summary)
    else:
        (folder / "run.npz").unlink(missing_ok=True)  # a stale file from an earlier run
        atomic_write_text(folder / "summary.json", json_text(summary))
    return summary, loop_time


def _failed(task: Task, reason: str) -> Record:
    """The record (and summary.json) of a run that could not be run to the end."""
    summary = {"controller": task.controller, "diverged": None, "failed": reason,
               **task.attach, "id": task.id}  # fmt: skip
    folder = Path(task.folder)
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write_text(folder / "summary.json", json_text(summary))
    return {"id": task.id, "summary": summary, "wall_time": None, "loop_time": None}


HEAP_MMAP_THRESHOLD = 32 * 2**20
"""glibc's ``M_MMAP_THRESHOLD`` in a process that runs batches [bytes] (its largest: a
block this large or larger is mapped on its own and given back when freed)."""
HEAP_TRIM_THRESHOLD = 64 * 2**20
"""glibc's ``M_TRIM_THRESHOLD`` there [bytes]: the free memory at the top of the heap it
keeps rather than gives back to the system."""
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # <malloc.h>


@functools.cache  # once per process (a forked copy inherits glibc's settings with it)
def keep_heap() -> bool:
    """Keep this process's freed memory for its next batch of runs (glibc; elsewhere
    nothing): blocks under :data:`HEAP_MMAP_THRESHOLD` from the heap, and up to
    :data:`HEAP_TRIM_THRESHOLD` of free heap kept.

    With glibc's own, adaptive settings a batch's memory (its runs' logs, their
    summaries' temporary arrays) was given back when the batch ended and mapped and faulted
    in anew by the next: 321-325 page faults a 1 s paper run in a process running batches
    of 10, 0-1 with these; the Python a run beyond its stepping 5.0-6.0 -> 4.0-4.8 ms. A run
    of its own (``simulate``) frees its memory before the next allocates it and loses
    nothing (94 faults a run either way). The peak is the same either way: a worker keeps
    at most 64 MiB it no longer uses. Called by the processes that run batches: a local
    pool's workers, a ``local:N`` Dask cluster's, and the command with ``--jobs 1``.

    Returns:
        whether glibc took the settings (False: another C library, or none to call).
    """
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None)
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # musl and others: no mallopt
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    # both: setting either one alone fixes the other at its default (a 128 KiB threshold
    # maps every log and temporary array on its own: 2,386 faults a run)
    return bool(mallopt(_M_MMAP_THRESHOLD, HEAP_MMAP_THRESHOLD)) and bool(
        mallopt(_M_TRIM_THRESHOLD, HEAP_TRIM_THRESHOLD)
    )


def die_with_parent(parent: int) -> None:
    """End this worker process when ``parent`` (the command that started it) dies.

    Two means, because each misses a case. On Linux the kernel sends SIGKILL at the parent's
    death (``prctl(PR_SET_PDEATHSIG)``): at once, even while the compiled loop holds the GIL
    for a long run. It fires when the parent's *thread* that started this process ends;
    that thread is the one running :meth:`LocalPool.run` (which waits for the pool) or the
    Dask cluster's event loop (which lives until the cluster closes), so it fires no early.
    A daemon thread also polls ``os.getppid()`` every :data:`WATCH_PERIOD` s: the means where
    prctl does not exist (macOS), and a second one where it does. A parent already gone when
    this runs (a race with the fork) ends the worker here.

    Args:
        parent: the pid of the process that must outlive this one.
    """
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):  # no libc prctl: the watchdog alone
            pass
    if os.getppid() != parent:
        os._exit(0)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(WATCH_PERIOD)
        os._exit(0)

    threading.Thread(target=watch, name="fttpnn-die-with-parent", daemon=True).start()


@contextlib.contextmanager
def _sigint_held() -> Iterator[None]:
    """Hold Ctrl-C back while the pool may spawn a worker (it does so in ``submit``).

    A spawned worker inherits the signal mask: with SIGINT blocked it cannot be interrupted
    while it imports, before :func:`_start_worker` ignores SIGINT (a Ctrl-C there printed a
    worker's traceback). Blocked, not ignored, in this process: a Ctrl-C in the window is
    delivered when it closes, not lost."""
    if not hasattr(signal, "pthread_sigmask"):  # not POSIX: nothing to hold
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _start_worker(parent: int) -> None:
    """A pool worker's start: die with the command, ignore Ctrl-C — it reaches the whole
    process group, and the command stops the pool and says so once
    (:mod:`fttpnn_pin.cli.interrupt`) — and import the engine now, before the first run."""
    die_with_parent(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # a forked copy: not the command's handler
    claim_blas_buffer()  # a spawned worker under ``ulimit -v``: as the command does
    keep_heap()
    from ..sim import engine, run  # noqa: F401  (the package, pinocchio, the engines)

    engine.select("auto")


def _serve(conn: Connection, parent: int) -> None:
    """A local worker: run each chunk of tasks ``conn`` brings as one batch
    (:func:`run_tasks`), sending back ``("done", record)`` per run, in order, until it
    brings None or closes. A bug in a run (an
    exception that is not the package's) goes back as ``("error", text)``; the machine's
    limit (out of memory, a full disk, too many open files: :func:`fttpnn_pin.limits.
    is_resource_error`), in a run or while the worker starts, as ``("resource", exc)``, which
    the command raises: it is not the run's result, and no other worker would fare better."""
    try:
        _start_worker(parent)
    except Exception as exc:
        if not is_resource_error(exc):
            raise
        conn.send(("resource", _plain(exc)))
        with contextlib.suppress(EOFError, OSError):
            conn.recv()  # the command reads it with the chunk it sends: not a dead worker's
        return
    while True:
        try:
            chunk = conn.recv()
        except EOFError:  # the command closed its end: nothing more to do
            return
        if chunk is None:
            return
        try:
            records = run_tasks(chunk)
        except Exception as exc:
            if is_resource_error(exc):
                conn.send(("resource", _plain(exc)))
            else:
                names = ", ".join(task.id for task in chunk)
                conn.send(("error", f"runs {names}: {traceback.format_exc()}"))
            return
        for record in records:
            conn.send(("done", record))


def _plain(exc: BaseException) -> BaseException:
    """The machine's-limit ``exc`` as a built-in exception of its kind, which unpickles in
    any process (numpy's ``_ArrayMemoryError`` takes other arguments than its message)."""
    if isinstance(exc, MemoryError):
        return MemoryError(str(exc))
    if isinstance(exc, OSError):
        return OSError(exc.errno, exc.strerror, exc.filename)
    return ImportError(str(exc), name=getattr(exc, "name", None))


def _steps(task: Task) -> float:
    """A task's control steps (its scenario's ``timing.steps``, at least 1)."""
    return float(max(1, task.scenario.timing.steps))


def chunks(
    tasks: Sequence[Task], workers: int, plan: int | None = None, before: int = 0
) -> list[list[Task]]:
    """Cut ``tasks``, in order, into the chunks a local worker is sent at once.

    A chunk takes runs until it holds :data:`CHUNK_STEPS` control steps, but never more than
    ``len(tasks) / (CHUNKS_PER_WORKER * workers)`` runs (rounded up), so that no worker is
    left with a long last chunk while the others wait. A study of 10 s paper runs goes one
    run a chunk; one of 0.01 s runs, 50 a chunk or fewer. With several workers the chunks
    also shrink towards the end (at most a ``2 * workers``-th of the runs still to cut, as
    OpenMP's guided schedule), down to one run: the workers take chunks as they finish, so
    the last one's wait for the others is at most about a run, not a chunk — a tune's batch
    of 32 one-second runs went in chunks of 2 and waited 1.5 s over 25 batches.

    ``tasks`` may be a part of a plan that comes in parts (:data:`More`): ``plan`` is the
    whole plan's count and ``before`` how many of it were cut before, so that the part is cut
    as the whole plan would be.
    """
    total = len(tasks) if plan is None else max(plan, before + len(tasks))
    most = max(1, math.ceil(total / (CHUNKS_PER_WORKER * max(1, workers))))
    out: list[list[Task]] = []
    chunk: list[Task] = []
    steps = 0.0
    size = most
    for i, task in enumerate(tasks):
        if not chunk and workers > 1:  # a chunk starts: its size from the runs still to cut
            size = max(1, min(most, math.ceil((total - before - i) / (2 * workers))))
        chunk.append(task)
        steps += _steps(task)
        if steps >= CHUNK_STEPS or len(chunk) >= size:
            out.append(chunk)
            chunk, steps = [], 0.0
    if chunk:
        out.append(chunk)
    return out


class _Parts:
    """A plan that comes in parts (:data:`More`), for an executor that overlaps making them
    with running them: its first part with a task in it (None: ``more`` has no more), then
    each further part cut into chunks as the whole plan would be (:func:`chunks`).

    Args:
        tasks: the plan's first part (empty: the first of ``more``'s with a task is).
        more: its further parts (None: there are none).
        plan: the count the plan will have (None: ``len(tasks)``).
    """

    def __init__(self, tasks: Sequence[Task], more: More | None, plan: int | None) -> None:
        self.more, self.plan = more, plan
        while not tasks and self.more is not None:  # a first part with nothing to run
            tasks = self._take()
        self.first, self.cut = tasks, len(tasks)

    @property
    def open(self) -> bool:
        """Whether ``more`` may give another part."""
        return self.more is not None

    def chunks(self, workers: int) -> list[list[Task]]:
        """The next part, in chunks for ``workers`` ([] once there are no more)."""
        part = self._take()
        cut = chunks(part, workers, self.plan, self.cut) if part else []
        self.cut += len(part)
        return cut

    def _take(self) -> Sequence[Task]:
        part = self.more() if self.more is not None else []
        if not part:
            self.more = None
        return part


def start_method() -> str:
    """How a local worker starts: ``fork`` on Linux from a command with one thread — the
    worker is a copy of the command, the package and the engine imported already (a spawned
    worker spends 1-2.5 s importing them, on a core the runs need) — else ``spawn`` (macOS,
    where fork is unsafe, and a command with threads, e.g. a progress bar's: a forked copy
    could inherit a lock another thread held)."""
    if sys.platform.startswith("linux") and threading.active_count() == 1:
        return "fork"
    return "spawn"


class RunError(FttpnnError):
    """A run raised an error the package did not expect (a bug): its worker's traceback."""


@dataclass(eq=False)
class _Worker:
    """One local worker: its process, the command's end of its pipe, and the runs of the
    chunk sent to it that have not come back yet (the first is the one running)."""

    process: Any
    conn: Connection
    sent: deque[Task] = field(default_factory=deque)


def most_workers() -> tuple[int, str]:
    """(the most worker processes this machine holds, why): :data:`WORKERS_PER_CORE` per
    core, and :data:`WORKER_MEMORY` each of the memory available now."""
    from ..sim.setup import available_memory

    cores = usable_cores()
    have = available_memory()
    by_cores = WORKERS_PER_CORE * cores
    by_memory = by_cores if have is None else max(1, have // WORKER_MEMORY)
    why = (f"{WORKERS_PER_CORE} per core on {cores} cores"
           + ("" if have is None else f"; {WORKER_MEMORY / 2**20:.0f} MiB each of "
              f"{have / 2**30:.3g} GiB available"))  # fmt: skip
    return min(by_cores, by_memory), why


def check_workers(jobs: int, dask: str | None) -> int:
    """Check ``--jobs`` / ``--dask`` before anything starts; the number of workers they ask
    for (that of a remote scheduler is not known yet: 1).

    Raises:
        ConfigError: ``--jobs`` < 1, a malformed ``--dask`` address (no scheme, no port, a
            port out of range, ``local:x``, ``local:0``), or more local workers than
            :func:`most_workers`; one line with the bound and why.
    """
    if dask is None:
        if jobs < 1:
            raise ConfigError(f"--jobs {jobs} must be >= 1", key="jobs")
        option, count = f"--jobs {jobs}", jobs
    elif dask.startswith("local:"):
        text = dask.partition(":")[2]
        if not text.isdigit() or int(text) < 1:
            raise ConfigError(f"--dask {dask}: expected local:N with N >= 1 workers",
                              key="dask")  # fmt: skip
        option, count = f"--dask {dask}", int(text)
    else:
        match = _DASK_ADDRESS.fullmatch(dask)
        if match is None or not 1 <= int(match.group(3)) <= 65535:
            raise ConfigError(
                f"--dask {dask}: expected a scheduler address SCHEME://HOST:PORT (e.g. "
                "tcp://10.0.0.5:8786, scheme tcp, tls, ucx, ws or wss; port 1-65535) or "
                "local:N",
                key="dask",
            )
        return 1
    bound, why = most_workers()
    if count > bound:
        raise ConfigError(
            f"{option}: this machine holds at most {bound} worker processes ({why}); give "
            f"{bound} or fewer",
            key="dask" if dask else "jobs",
        )
    return count


class InProcess:
    """Every run in this process, one after the other."""

    description = "this process"

    def start(self) -> None:
        """Nothing to start."""

    def run(
        self, tasks: Sequence[Task], on_done: OnDone, more: More | None = None,
        plan: int | None = None,
    ) -> None:  # fmt: skip
        """Run ``tasks`` in batches (:func:`chunks`; this process keeps its freed memory
        for the next: :func:`keep_heap`), then those ``more`` gives, calling
        ``on_done`` with each record: a Ctrl-C loses only the batch that was running (the
        earlier ones' files are written). ``plan``: the count the plan will have with
        ``more``'s (unused here: one process has nothing to overlap)."""
        while True:
            for chunk in chunks(tasks, 1):
                keep_heap()  # once, before the first batch
                for record in run_tasks(chunk):
                    on_done(record)
            tasks = more() if more is not None else []
            if not tasks:
                return

    def close(self) -> None:
        """Nothing to release."""


class LocalPool:
    """``jobs`` worker processes, started by :meth:`start` (or the first :meth:`run` with
    runs to run: a pool with nothing to do starts none) and kept for every :meth:`run` until
    :meth:`close`.

    Each worker starts as :func:`start_method` says (a spawned one imports the package and
    the engine first, while the command goes on), then runs the chunk of runs
    (:func:`chunks`) it is sent as one batch (:func:`run_tasks`) and sends each run's
    record back, in order; it is sent the next chunk when the last record of its chunk is
    in (a worker waiting in its pipe: the command's send never blocks on a busy one). A
    worker that dies running one run loses that run an attempt (the runs after it in its
    chunk go back to the front of the queue); one that dies in a batch of several sends
    each of its unfinished runs back to the front alone, none losing an attempt; a new
    worker takes its place while the others go on.

    Args:
        jobs: worker processes (>= 1).
    """

    def __init__(self, jobs: int) -> None:
        self.jobs = jobs
        self.description = f"{jobs} local processes"
        self._workers: list[_Worker] = []

    def start(self) -> None:
        """Start the workers the pool lacks (all of them at first; none when they run): the
        runner calls it once it knows a run is to be run, so that spawned workers import the
        package while it prepares the runs."""
        try:
            while len(self._workers) < self.jobs:
                self._workers.append(self._spawn())
        except BaseException:
            self._stop(at_once=True)
            raise

    def _spawn(self) -> _Worker:
        """Start one worker (Ctrl-C held meanwhile: it inherits the signal mask)."""
        context: Any = multiprocessing.get_context(start_method())  # fork's or spawn's
        mine, theirs = context.Pipe()
        with _sigint_held():
            process = context.Process(
                target=_serve, args=(theirs, os.getpid()), name="fttpnn-worker", daemon=True
            )
            process.start()
        theirs.close()
        return _Worker(process, mine)

    def run(
        self, tasks: Sequence[Task], on_done: OnDone, more: More | None = None,
        plan: int | None = None,
    ) -> None:  # fmt: skip
        """Run ``tasks`` on the workers, calling ``on_done`` with each record as it comes.

        With ``more``, the plan comes in parts: whenever fewer chunks wait than there are
        workers, this process asks ``more`` for the next part before it waits for the
        workers, so that what makes a part (a tune's next trial: Optuna's ask) is made
        while the workers run the earlier ones, not while they wait. ``plan``: the count
        the plan will have, so that its parts are cut as the whole would be (:func:`chunks`).

        Raises:
            RunError: a run raised an error that is not the package's (its traceback).
        """
        parts = _Parts(tasks, more, plan)
        if not parts.first:  # nothing to run: no worker is started for it
            return
        self.start()  # after close: a pool made anew
        queue = deque(chunks(parts.first, self.jobs, plan))
        deaths: dict[str, int] = {}
        try:
            while queue or any(w.sent for w in self._workers) or parts.open:
                for worker in list(self._workers):
                    if queue and not worker.sent:
                        worker.sent.extend(queue.popleft())
                        try:
                            worker.conn.send(list(worker.sent))
                        except OSError:  # it died idle: its chunk goes to the next one
                            self._replace(worker, queue, deaths, on_done, ran=False)
                if parts.open and len(queue) < self.jobs:
                    queue.extend(parts.chunks(self.jobs))  # the workers run: sent next loop
                    continue
                by_wait: dict[Any, _Worker] = {w.conn: w for w in self._workers if w.sent}
                by_wait.update({w.process.sentinel: w for w in self._workers if w.sent})
                for ready in wait_for(list(by_wait)):
                    worker = by_wait[ready]
                    if worker in self._workers and not self._receive(worker, on_done):
                        self._replace(worker, queue, deaths, on_done)
        except BaseException:
            self._stop(at_once=True)
            raise

    def _receive(self, worker: _Worker, on_done: OnDone) -> bool:
        """Take every record ``worker`` has sent; False when it is dead.

        Raises:
            RunError: a run raised an error that is not the package's (its traceback).
            MemoryError, OSError: the machine's limit, met by the worker (or by ``on_done``
                in this process: a full disk is not a dead worker).
        """
        while True:
            try:
                if not worker.conn.poll():
                    break
                kind, value = worker.conn.recv()
            except (EOFError, OSError):  # its end closed: it died
                return False
            if kind == "resource":
                raise value
            if kind == "error":
                raise RunError(value)
            task = worker.sent.popleft()
            if task.id != value["id"]:  # a worker runs its chunk in order
                raise RunError(f"a worker sent run {value['id']} for {task.id}")
            on_done(value)
        return bool(worker.process.is_alive())

    def _replace(
        self,
        worker: _Worker,
        queue: deque[list[Task]],
        deaths: dict[str, int],
        on_done: OnDone,
        ran: bool = True,
    ) -> None:
        """A worker died: its running run loses an attempt (or fails; none if it died before
        it was sent its chunk: ``ran`` False), the rest of its chunk goes back to the front of
        the queue, and a new worker takes its place."""
        lost = list(worker.sent)
        worker.conn.close()
        worker.process.join(timeout=STOP_WAIT)
        self._workers.remove(worker)
        if lost and not ran:
            queue.appendleft(lost)
        elif len(lost) > 1:  # it died in a batch: which run killed it is not known, so no
            # run loses an attempt, and each goes back alone: the one that kills is found
            queue.extendleft([task] for task in reversed(lost))
        elif lost:
            running, rest = lost[0], lost[1:]
            deaths[running.id] = deaths.get(running.id, 0) + 1
            if deaths[running.id] >= ATTEMPTS:
                on_done(_failed(running, f"its worker died {ATTEMPTS} times"))
            else:
                rest.insert(0, running)
            if rest:
                queue.appendleft(rest)
        self._workers.append(self._spawn())

    def _stop(self, at_once: bool) -> None:
        """End every worker: asked to leave (or, ``at_once``, terminated), then joined."""
        for worker in self._workers:
            with contextlib.suppress(OSError, ValueError):
                if at_once:
                    worker.process.terminate()
                else:
                    worker.conn.send(None)
        deadline = time.monotonic() + STOP_WAIT
        for worker in self._workers:
            worker.process.join(timeout=max(0.0, deadline - time.monotonic()))
            if worker.process.is_alive():
                worker.process.kill()
                worker.process.join()
            worker.conn.close()
        self._workers = []

    def close(self) -> None:
        """Let the workers go (they leave when their pipe says so)."""
        self._stop(at_once=False)


class DaskExecutor:
    """Runs on a Dask scheduler: an existing one (``tcp://host:8786``) or a ``LocalCluster``
    of ``N`` worker processes started here (``local:N``).

    Args:
        address: ``tcp://...`` (or any address ``distributed.Client`` takes) or ``local:N``.

    Raises:
        ConfigError: the address is malformed, or no scheduler answers there.
    """

    def __init__(self, address: str) -> None:
        check_workers(1, address)
        self.address = address
        self.local = address.startswith("local:")
        self.cluster: Any = None
        self.client: Any = None
        if self.local:  # started by start(): not for a plan with nothing to run
            start_fork_server()  # that, at once: its imports while the command reads its input
            count = address.partition(":")[2]
            noun = "process" if count == "1" else "processes"
            self.description = f"a Dask LocalCluster of {count} worker {noun}"
        else:  # connected now: a wrong address is said before anything runs
            self.start()

    def start(self) -> None:
        """Start the ``local:N`` cluster (importing ``distributed``: about a second) and its
        client, or connect to the scheduler; nothing when the client is there.

        Raises:
            ConfigError: no scheduler answers at the address.
        """
        if self.client is not None:
            return
        if self.local:
            method = start_fork_server()
        from distributed import Client, LocalCluster

        if self.local:
            import dask

            # Two of Dask's defaults cost the runs' Python in the cluster this command starts:
            # the workers' statistical profiler samples every thread's stack each 10 ms, on
            # the GIL; and the nanny's MALLOC_TRIM_THRESHOLD_ (to give memory back) fixes
            # glibc's mmap threshold at 128 KiB, so that every temporary array of a run's
            # summary (a 1 s paper run's: 320 KiB) is mapped and faulted in anew: a run's
            # Python took 2-3x as long as in a local pool's worker (bench/run.py --goals)
            # And two monitors for a dashboard this cluster does not have: the event loops'
            # blocking check every 20 ms and the system monitor every 0.5 s took 0.1 s of CPU
            # a second, idle, across the command and its workers (1.7 s of a 17 s study on
            # 2 cores); at 1 s and 5 s, 0.03 s. And the memory monitors, every 0.1 s in each
            # worker (its event loop's thread, which takes the GIL from the runs) and in each
            # nanny (in this command): every 1 s, the command's CPU while a 400-run study ran
            # went from 1.6-2.0 to 1.4-1.6 s; the limit it enforces (terminate at 95 % of
            # the worker's memory) is a backstop here, where a run checks its memory itself.
            environ = dict(dask.config.get("distributed.nanny.pre-spawn-environ") or {})
            environ.pop("MALLOC_TRIM_THRESHOLD_", None)
            quiet = {"distributed.worker.profile.enabled": False,
                     "distributed.worker.multiprocessing-method": method,
                     "distributed.nanny.pre-spawn-environ": environ,
                     "distributed.admin.tick.interval": "1s",
                     "distributed.admin.system-monitor.interval": "5s",
                     "distributed.worker.memory.monitor-interval": "1s"}  # fmt: skip
            with dask.config.set(quiet):
                # env: a worker forked from the server has the environment the server
                # started with; the nanny sets this process's, as it is now, in each
                # worker before it runs (what a run reads: FTTPNN_PIN_ENGINE, the tests'
                # kill hook; what a library reads as it loads is the server's)
                self.cluster = LocalCluster(
                    n_workers=int(self.address.partition(":")[2]), threads_per_worker=1,
                    processes=True, dashboard_address=None, host="127.0.0.1",
                    env=dict(os.environ),
                )  # fmt: skip
            _LOCAL_CLUSTERS.add(self.cluster)
            self.client = Client(self.cluster)
            self.client.register_plugin(_die_with_command(os.getpid()))
            return
        try:
            self.client = Client(self.address, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise ConfigError(f"--dask {self.address}: no Dask scheduler answers there ({exc})",
                              key="dask") from None  # fmt: skip
        workers = len(self.client.scheduler_info().get("workers", {}))
        self.description = f"the Dask scheduler at {self.address} ({workers} workers)"

    def run(
        self, tasks: Sequence[Task], on_done: OnDone, more: More | None = None,
        plan: int | None = None,
    ) -> None:  # fmt: skip
        """Submit the tasks, one Dask task per batch (:func:`chunks` for the scheduler's
        workers); call ``on_done`` with each record as its batch finishes (nothing is started
        for no task). A batch that fails there (KilledWorker after the scheduler's own
        retries, or an error) goes back as one Dask task per run, so that only the run that
        fails is recorded as failed; one lost with its worker after it finished is waited
        for while the scheduler computes it again. With ``more``, the next part is asked for
        whenever the scheduler holds fewer than two batches a worker, so that what makes a
        part (a tune's next trial) is made while the cluster runs the earlier ones;
        ``plan``: the count the plan will have (:func:`chunks`)."""
        parts = _Parts(tasks, more, plan)
        if not parts.first:
            return
        self.start()
        from distributed import as_completed

        workers = max(1, len(self.client.scheduler_info().get("workers", {})))
        by_key: dict[str, list[Task]] = {}

        def submit(batch: list[Task]) -> Any:
            key = f"fttpnn-batch-{batch[0].id}-{len(batch)}"
            by_key[key] = batch
            return self.client.submit(run_tasks, batch, key=key, pure=False)

        pending = as_completed([submit(batch) for batch in chunks(parts.first, workers, plan)])

        def top_up() -> None:
            while parts.open and pending.count() < 2 * workers:
                for batch in parts.chunks(workers):
                    pending.add(submit(batch))

        top_up()
        for future in pending:
            batch = by_key.pop(future.key)
            if future.status in ("lost", "pending"):
                # finished, then lost with its worker before it was read (the worker died
                # running another batch): the scheduler computes it again, and it comes
                # back here when it has (read as failed, its runs were recorded "the Dask
                # task failed: None", tests/test_executors.py)
                by_key[future.key] = batch
                pending.add(future)
            elif future.status == "finished":
                for record in future.result():
                    on_done(record)
            elif len(batch) > 1:  # which run failed it is not known: each alone
                for task in batch:
                    pending.add(submit([task]))
            else:
                on_done(_failed(batch[0], f"the Dask task failed: {future.exception()!r}"))
            top_up()

    def close(self) -> None:
        """Close the client (and the local cluster it started), if there is one.

        Dask's messages below a warning are dropped meanwhile: a local cluster restores its
        loggers' level (info) before its event loop stops, and a heartbeat the closing
        scheduler refused then printed an info record with its traceback after a study's
        last line (once in a 400-run ``local:1`` study)."""
        loggers = logging.getLogger("distributed")
        level = loggers.level
        loggers.setLevel(max(logging.WARNING, loggers.getEffectiveLevel()))
        try:
            if self.client is not None:
                self.client.close()
            if self.cluster is not None:
                self.cluster.close()
        finally:
            loggers.setLevel(level)
        self.client = self.cluster = None


def start_fork_server() -> str:
    """Start multiprocessing's fork server, if this system has one and it is not running,
    importing :data:`FORK_SERVER_MODULES`; how a ``local:N`` cluster starts its workers:
    ``forkserver``, or ``spawn`` where there is none (Windows).

    A spawned Dask worker is a new interpreter that imports ``distributed`` and then the
    package before its first run. Forked from a server that imported them once, started
    while the command read its input, a ``local:2`` cluster's start (the command's own
    import of ``distributed`` included) went from 1.26-1.32 s to 0.68-0.83 s and its close
    from 0.21-0.25 s to 0.03-0.04 s (a forked worker leaves without an interpreter's
    teardown; docs/controller.md, section 6). Forked from the server, not from
    the command: the command has the cluster's threads by then, and a copy could inherit a
    lock one of them held (:func:`start_method`). The server is a process of its own; it
    leaves when this process does. Its environment is this process's with
    :data:`WORKER_THREADS_ENVIRON` for the variables not set, which is what Dask's nanny
    gives a worker it spawns; it cannot give one forked from the server (``distributed``'s
    own setting is not read here: importing it would import numpy, in this process, before
    the server has started). It starts with SIGINT blocked, and so do the workers forked
    from it: a Ctrl-C reaches the whole process group, and the command closes the cluster
    and says so once (:mod:`fttpnn_pin.cli.interrupt`).
    """
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return "spawn"
    from multiprocessing import forkserver, resource_tracker

    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(list(FORK_SERVER_MODULES))
    missing = {k: v for k, v in WORKER_THREADS_ENVIRON.items() if k not in os.environ}
    os.environ.update(missing)  # the server's environment is this process's, when it starts
    try:
        # the server's resource tracker first: its own start unblocks SIGINT in this thread
        resource_tracker.ensure_running()
        with _sigint_held():  # the server's mask too: a Ctrl-C printed its imports' traceback
            forkserver.ensure_running()
    finally:
        for key in missing:
            del os.environ[key]
    return "forkserver"


_LOCAL_CLUSTERS: weakref.WeakSet[Any] = weakref.WeakSet()
"""The ``local:N`` clusters this process started and has not collected."""


def stop_restarts() -> None:
    """Tell the nannies of every ``local:N`` cluster this process started not to restart a
    worker that goes (``Nanny.close_gracefully``): what the command's Ctrl-C and SIGTERM
    handler does before it stops the workers (:mod:`fttpnn_pin.cli.interrupt`). A nanny,
    in this process's event-loop thread, restarted each stopped worker while the command
    exited, forked a new one and relaunched the resource tracker the handler had ended,
    with a warning (1 of 8 Ctrl-Cs of a 400-run ``local:2`` study)."""
    for cluster in list(_LOCAL_CLUSTERS):
        for nanny in list(getattr(cluster, "workers", {}).values()):
            with contextlib.suppress(Exception):  # one closing already: nothing to tell it
                nanny.close_gracefully(reason="fttpnn-pin-interrupted")


def warm_up(dask: str | None) -> None:
    """Start now what a ``--dask local:N`` cluster's workers will be forked from
    (:func:`start_fork_server`), so that its imports run while the command reads its input
    and plans; nothing for another executor. A plan with nothing to run leaves the server
    unused: it leaves with the command (its imports take another core, not the command's)."""
    if dask is not None and dask.startswith("local:"):
        start_fork_server()


def _die_with_command(command: int) -> Any:
    """A Dask worker plugin: :func:`die_with_parent` in every worker of a ``local:N``
    cluster, restarted ones too. Their parent is this command (spawned by the nannies,
    which run in it) or the fork server it started (:func:`start_fork_server`), which
    leaves when the command does: a worker whose parent is neither (the command is gone
    already) leaves at once."""
    from distributed import WorkerPlugin

    class DieWithCommand(WorkerPlugin):
        name = "fttpnn-die-with-command"

        def setup(self, worker: Any) -> None:
            import psutil  # distributed's own dependency

            parent = os.getppid()
            if parent != command:
                try:
                    served = psutil.Process(parent).ppid() == command
                except psutil.Error:  # the server is gone already
                    served = False
                if not served:
                    os._exit(0)
            die_with_parent(parent)
            keep_heap()

    return DieWithCommand()


def make_executor(jobs: int, dask: str | None) -> InProcess | LocalPool | DaskExecutor:
    """The executor the options name (``--dask`` wins over ``--jobs``)."""
    if dask:
        return DaskExecutor(dask)
    return InProcess() if jobs <= 1 else LocalPool(jobs)
