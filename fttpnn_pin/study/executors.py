"""Where a study's runs execute: this process, a local process pool, or Dask distributed.

Each run is a :class:`Task` (plain data: it crosses process and machine boundaries) that
:func:`run_task` turns into ``<folder>/summary.json`` — written atomically, so a file that
exists is a finished result — and a small record for the table. A divergence is a result; so
is a run the package refuses (its message is recorded). Executors only decide where
:func:`run_task` runs and retry a run whose worker died:

- :class:`InProcess` (``--jobs 1``);
- :class:`LocalPool` (``--jobs N``): a ``spawn`` process pool, rebuilt after a worker dies;
- :class:`DaskExecutor` (``--dask tcp://HOST:8786`` or ``--dask local:N``): the tasks go to a
  Dask scheduler, which reschedules the task of a worker that dies.

A run whose worker died :data:`ATTEMPTS` times is recorded as failed. Workers die with the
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
import multiprocessing
import os
import re
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import ConfigError, FttpnnError, SimulationDiverged
from ..files import atomic_write_text, json_text
from ..scenario.core import scenario_from_dict
from ..sim.loop import simulate
from ..sim.metrics import scenario_divergence, summarize
from .measure import reduce_run

__all__ = [
    "ATTEMPTS",
    "DaskExecutor",
    "InProcess",
    "LocalPool",
    "Task",
    "check_workers",
    "die_with_parent",
    "make_executor",
    "run_task",
]

ATTEMPTS = 3
"""Times a run is started before a dying worker makes it a failed run."""
KILL_VARIABLE = "FTTPNN_STUDY_KILL"
WORKERS_PER_CORE = 4
"""Most worker processes per core: beyond that they only wait for the cores, in memory."""
WORKER_MEMORY = 256 * 2**20
"""Memory one worker takes [bytes]: 230 MiB peak RSS measured for a 10 s paper run in a
fresh process (2026-12-17; pinocchio, yourdfpy and the run's logs), rounded up."""
WATCH_PERIOD = 0.5
"""How often a worker's watchdog looks for its parent [s]."""
_PR_SET_PDEATHSIG = 1
_DASK_ADDRESS = re.compile(r"(tcp|tls|ucx|ws|wss)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d+)")

Record = dict[str, Any]
OnDone = Callable[[Record], None]


@dataclass(frozen=True)
class Task:
    """One run, as plain data.

    Attributes:
        id: the run's id (:func:`fttpnn_pin.study.expand.run_id`).
        controller: the controller's registry name.
        scenario: the scenario as a plain dict (``scenario_to_dict``).
        folder: where its ``summary.json`` (and ``run.npz``) go.
        keep: also write ``run.npz``.
        reduce: add ``extra`` (:func:`fttpnn_pin.study.measure.reduce_run`) to the summary.
        attach: more entries for the summary (``reproduce``: ``run``, the run's spec).
    """

    id: str
    controller: str
    scenario: dict[str, Any]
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
    """Simulate one run and write its ``summary.json``; return its record.

    Returns:
        ``{"id", "summary", "wall_time"}``; ``summary`` carries ``diverged`` (None, or when and
        why) or ``failed`` (the package's message for a run it refused).
    """
    _killed_here(task)
    started = time.perf_counter()
    folder = Path(task.folder)
    scenario = scenario_from_dict(task.scenario)
    summary: dict[str, Any]
    try:
        result = simulate(scenario, task.controller)
    except SimulationDiverged as exc:
        summary = {**scenario_divergence(scenario, task.controller, exc), "failed": None}
    except FttpnnError as exc:
        summary = {"controller": task.controller, "diverged": None, "failed": str(exc)}
    else:
        summary = {**summarize(result), "diverged": None, "failed": None}
        if task.reduce:
            summary["extra"] = reduce_run(result)
    summary = {**summary, **task.attach, "id": task.id}
    folder.mkdir(parents=True, exist_ok=True)
    if task.keep and not (summary["diverged"] or summary["failed"]):
        result.save(folder, summary)
    else:
        (folder / "run.npz").unlink(missing_ok=True)  # a stale file from an earlier run
        atomic_write_text(folder / "summary.json", json_text(summary))
    return {"id": task.id, "summary": summary, "wall_time": time.perf_counter() - started}


def _failed(task: Task, reason: str) -> Record:
    """The record (and summary.json) of a run that could not be run to the end."""
    summary = {"controller": task.controller, "diverged": None, "failed": reason,
               **task.attach, "id": task.id}  # fmt: skip
    folder = Path(task.folder)
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write_text(folder / "summary.json", json_text(summary))
    return {"id": task.id, "summary": summary, "wall_time": None}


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
    """A pool worker's initializer: die with the command, and ignore Ctrl-C — it reaches the
    whole process group, and the command stops the pool and says so once
    (:mod:`fttpnn_pin.cli.interrupt`)."""
    die_with_parent(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def most_workers() -> tuple[int, str]:
    """(the most worker processes this machine holds, why): :data:`WORKERS_PER_CORE` per
    core, and :data:`WORKER_MEMORY` each of the memory available now."""
    from ..sim.setup import available_memory

    cores = os.cpu_count() or 1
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

    def run(self, tasks: Sequence[Task], on_done: OnDone) -> None:
        """Run ``tasks``, calling ``on_done`` with each record."""
        for task in tasks:
            on_done(run_task(task))

    def close(self) -> None:
        """Nothing to release."""


class LocalPool:
    """A pool of ``jobs`` spawned processes; rebuilt (and the lost runs retried) when a
    worker dies.

    Args:
        jobs: worker processes (>= 2).
    """

    def __init__(self, jobs: int) -> None:
        self.jobs = jobs
        self.description = f"{jobs} local processes"
        self._context = multiprocessing.get_context("spawn")

    def run(self, tasks: Sequence[Task], on_done: OnDone) -> None:
        """Run ``tasks`` on the pool, calling ``on_done`` with each record as it finishes.

        At most ``jobs`` runs are in flight, so every submitted run has started: when a
        worker dies, exactly those runs lose an attempt and go back to the queue.
        """
        queue = list(tasks)[::-1]  # popped from the end: the study's order
        attempts: dict[str, int] = {}
        while queue:
            pool = ProcessPoolExecutor(
                self.jobs,
                mp_context=self._context,
                initializer=_start_worker,
                initargs=(os.getpid(),),
            )
            running: dict[Any, Task] = {}
            try:
                while queue or running:
                    while queue and len(running) < self.jobs:
                        task = queue.pop()
                        attempts[task.id] = attempts.get(task.id, 0) + 1
                        with _sigint_held():
                            running[pool.submit(run_task, task)] = task
                    done, _ = wait(running, return_when=FIRST_COMPLETED)
                    broken = []
                    for future in done:
                        task = running.pop(future)
                        try:
                            on_done(future.result())
                        except BrokenProcessPool:
                            broken.append(task)
                    if broken:  # a worker died: every run in flight is lost with the pool
                        broken += list(running.values())
                        running.clear()
                        for task in broken:
                            if attempts[task.id] >= ATTEMPTS:
                                on_done(_failed(task, f"its worker died {ATTEMPTS} times"))
                            else:
                                queue.append(task)
                        break
            except BaseException:
                pool.shutdown(wait=False, cancel_futures=True)
                raise
            pool.shutdown(wait=True, cancel_futures=True)

    def close(self) -> None:
        """Nothing held between runs."""


class DaskExecutor:
    """Runs on a Dask scheduler: an existing one (``tcp://host:8786``) or a ``LocalCluster``
    of ``N`` worker processes started here (``local:N``).

    Args:
        address: ``tcp://...`` (or any address ``distributed.Client`` takes) or ``local:N``.

    Raises:
        ConfigError: the address is malformed, or no scheduler answers there.
    """

    def __init__(self, address: str) -> None:
        from distributed import Client, LocalCluster

        self.cluster = None
        check_workers(1, address)
        if address.startswith("local:"):
            count = address.partition(":")[2]
            self.cluster = LocalCluster(
                n_workers=int(count), threads_per_worker=1, processes=True,
                dashboard_address=None, host="127.0.0.1",
            )  # fmt: skip
            self.client = Client(self.cluster)
            self.client.register_plugin(_die_with_command(os.getpid()))
            self.description = f"a Dask LocalCluster of {count} worker processes"
        else:
            try:
                self.client = Client(address, timeout="10s")
            except (OSError, TimeoutError) as exc:
                raise ConfigError(f"--dask {address}: no Dask scheduler answers there ({exc})",
                                  key="dask") from None  # fmt: skip
            workers = len(self.client.scheduler_info().get("workers", {}))
            self.description = f"the Dask scheduler at {address} ({workers} workers)"

    def run(self, tasks: Sequence[Task], on_done: OnDone) -> None:
        """Submit every task; call ``on_done`` with each record as it finishes."""
        from distributed import as_completed

        by_key = {}
        futures = []
        for task in tasks:
            future = self.client.submit(run_task, task, key=f"fttpnn-run-{task.id}", pure=False)
            by_key[future.key] = task
            futures.append(future)
        for future in as_completed(futures):
            task = by_key[future.key]
            if future.status == "finished":
                on_done(future.result())
            else:  # KilledWorker after the scheduler's own retries, or an unexpected error
                on_done(_failed(task, f"the Dask task failed: {future.exception()!r}"))

    def close(self) -> None:
        """Close the client (and the local cluster it started)."""
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def _die_with_command(parent: int) -> Any:
    """A Dask worker plugin: :func:`die_with_parent` in every worker of a ``local:N``
    cluster, restarted ones too (their parent is this command: the cluster's nannies run
    in it)."""
    from distributed import WorkerPlugin

    class DieWithCommand(WorkerPlugin):
        name = "fttpnn-die-with-command"

        def setup(self, worker: Any) -> None:
            die_with_parent(parent)

    return DieWithCommand()


def make_executor(jobs: int, dask: str | None) -> InProcess | LocalPool | DaskExecutor:
    """The executor the options name (``--dask`` wins over ``--jobs``)."""
    if dask:
        return DaskExecutor(dask)
    return InProcess() if jobs <= 1 else LocalPool(jobs)
