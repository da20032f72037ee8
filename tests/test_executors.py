"""The same study on every executor gives the same table; a killed worker costs one retry."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import sys
from pathlib import Path

import pytest

from fttpnn_pin.study.campaign import run_study
from fttpnn_pin.study.executors import DaskExecutor, InProcess, LocalPool
from fttpnn_pin.study.expand import expand
from fttpnn_pin.study.study_file import load_study

SMALL = """[study]
name = "small"
controllers = ["fttpnn", "pid"]
seeds = 2
duration = 0.05
[grid]
"actuator.torque_limit" = [200.0, 1000.0]
[random]
"sensor.q_noise" = { uniform = [0.0, 1e-4] }
"""


@pytest.fixture(scope="module")
def spec(tmp_path_factory):
    path = tmp_path_factory.mktemp("spec") / "small.toml"
    path.write_text(SMALL)
    return load_study(path)


def without_wall_time(text: str) -> list[list[str]]:
    rows = list(csv.reader(io.StringIO(text)))
    drop = rows[0].index("wall_time")
    return [r[:drop] + r[drop + 1 :] for r in rows]


def _run(spec, out: Path, executor) -> tuple[list[list[str]], dict[str, bytes]]:
    try:
        outcome = run_study(spec, out, executor, stream=io.StringIO())
    finally:
        executor.close()
    assert outcome["ran"] == outcome["runs"] == 8 and outcome["status"]["ok"] == 8
    summaries = {p.parent.name: p.read_bytes() for p in (out / "runs").glob("*/summary.json")}
    return without_wall_time((out / "results.csv").read_text()), summaries


@pytest.fixture(scope="module")
def reference(spec, tmp_path_factory):
    return _run(spec, tmp_path_factory.mktemp("ref") / "out", InProcess())


def test_local_processes_give_the_same_table_and_files(spec, reference, tmp_path) -> None:
    assert _run(spec, tmp_path / "out", LocalPool(2)) == reference


def test_a_dask_cluster_gives_the_same_table_and_files(spec, reference, tmp_path) -> None:
    executor = DaskExecutor("local:2")
    assert "LocalCluster of 2 worker processes" in executor.description
    assert executor.client is None  # the cluster starts when there is a run to run
    executor.start()
    workers = executor.client.scheduler_info()["workers"]
    assert len(workers) == 2 and all("127.0.0.1" in w for w in workers)
    # issue 34: neither the nanny's fixed mmap threshold nor the sampling profiler, which
    # made a run's Python 2-3x slower on a Dask worker than in a local pool's
    settings = executor.client.run(_worker_settings)
    assert list(settings.values()) == [(None, False, "1")] * 2
    assert _run(spec, tmp_path / "out", executor) == reference


def _worker_settings() -> tuple[str | None, bool, str | None]:
    import os

    import dask

    return (os.environ.get("MALLOC_TRIM_THRESHOLD_"),
            bool(dask.config.get("distributed.worker.profile.enabled")),
            os.environ.get("OMP_NUM_THREADS"))  # fmt: skip


@pytest.mark.skipif(
    "forkserver" not in __import__("multiprocessing").get_all_start_methods(),
    reason="no fork server here: the workers are spawned",
)
def test_a_local_clusters_workers_are_forked_from_a_server_that_imported_the_engine(
    monkeypatch,
) -> None:
    """Issue 34: a spawned worker imported distributed and the package anew (1.0-1.3 s of a
    local:2 cluster's start); now each is forked from a fork server that imported them
    once, started when the executor was made, and gets the command's environment as it is
    when the cluster starts (the server's is the one it started with)."""
    import os

    from fttpnn_pin.sim.engine import native_module

    executor = DaskExecutor("local:1")  # the server starts (or is running already)
    monkeypatch.setenv("FTTPNN_TEST_LATE", "set after the server started")
    executor.start()
    try:
        (origin,) = executor.client.run(_worker_origin).values()
    finally:
        executor.close()
    parent, grandparent, engine_imported, late = origin
    assert parent != os.getpid() and grandparent == os.getpid()  # forked by the server
    assert engine_imported == (native_module()[0] is not None)  # before any batch asked
    assert late == "set after the server started"


def _worker_origin() -> tuple[int, int, bool, str | None]:
    import os

    import psutil

    parent = os.getppid()
    return (parent, psutil.Process(parent).ppid(), "fttpnn_pin.sim.native" in sys.modules,
            os.environ.get("FTTPNN_TEST_LATE"))  # fmt: skip


@pytest.mark.parametrize("kind", ["local", "dask"])
def test_a_killed_worker_loses_only_its_run(
    spec, reference, tmp_path, monkeypatch, kind: str
) -> None:
    victim = expand(spec)[3].id
    monkeypatch.setenv("FTTPNN_STUDY_KILL", victim)
    executor = LocalPool(2) if kind == "local" else DaskExecutor("local:2")
    assert _run(spec, tmp_path / "out", executor) == reference
    assert (tmp_path / "out" / "runs" / f".{victim}.killed").is_file()  # it did die once


def test_a_dask_address_nobody_answers_is_a_clear_error() -> None:
    from fttpnn_pin.errors import ConfigError

    with pytest.raises(ConfigError, match="no Dask scheduler answers there"):
        DaskExecutor("tcp://127.0.0.1:9")
    with pytest.raises(ConfigError, match="expected local:N"):
        DaskExecutor("local:zero")


def _sigint_blocked(queue) -> None:  # type: ignore[no-untyped-def]
    import signal

    queue.put(signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, set()))


@pytest.mark.skipif(not hasattr(__import__("signal"), "pthread_sigmask"), reason="POSIX only")
def test_a_worker_is_born_deaf_to_ctrl_c_and_the_command_is_not() -> None:
    """A worker spawned inside the pool's hold starts with SIGINT blocked (a Ctrl-C while it
    imports printed its traceback), and the command's own mask is back as it was after."""
    import multiprocessing
    import signal

    from fttpnn_pin.study.executors import _sigint_held

    ctx = multiprocessing.get_context("spawn")
    queue = ctx.Queue()
    before = signal.pthread_sigmask(signal.SIG_BLOCK, set())
    with _sigint_held():
        worker = ctx.Process(target=_sigint_blocked, args=(queue,))
        worker.start()
    assert signal.pthread_sigmask(signal.SIG_BLOCK, set()) == before
    assert queue.get(timeout=60) is True
    worker.join(timeout=60)


def _tasks(spec, folder: Path) -> list:
    from fttpnn_pin.study.executors import Task

    return [Task(r.id, r.controller, r.scenario, str(folder / r.id))
            for r in expand(spec)]  # fmt: skip


def test_chunks_hold_enough_steps_and_leave_the_workers_balanced(spec, tmp_path) -> None:
    from fttpnn_pin.study.executors import CHUNK_STEPS, chunks

    tasks = _tasks(spec, tmp_path)  # 8 runs of 0.05 s: 1000 steps each
    assert [len(c) for c in chunks(tasks, 2)] == [1] * 8  # 8 chunks a worker at least
    assert [len(c) for c in chunks(tasks, 1)] == [1] * 8
    assert [len(c) for c in chunks(tasks * 4, 1)] == [4] * 8  # 32 runs, 8 chunks
    # on two workers the tail shrinks to single runs: the last worker waits about a run
    assert [len(c) for c in chunks(tasks * 4, 2)] == [2] * 14 + [1] * 4
    many = tasks * 1000  # the steps bind: 200 runs of 1000 steps
    cut = chunks(many, 2)
    assert [t for c in cut for t in c] == many  # in order, none lost or doubled
    assert max(len(c) for c in cut) == CHUNK_STEPS // 1000 and len(cut) >= 8
    long = [dataclasses.replace(t, scenario=dataclasses.replace(t.scenario, timing=dataclasses.
            replace(t.scenario.timing, duration=10.0))) for t in tasks]  # fmt: skip
    assert [len(c) for c in chunks(long, 1)] == [1] * 8  # 200,000 steps: a chunk each


def test_a_plan_cut_in_parts_is_cut_as_the_whole(spec, tmp_path) -> None:
    """A plan that comes in parts (a tune's trials, 4 runs each) is cut part by part into
    the chunks of the whole plan: 2 runs while the plan is young, single runs at its end."""
    from fttpnn_pin.study.executors import chunks

    tasks = _tasks(spec, tmp_path) * 4  # 32 runs
    whole = [len(c) for c in chunks(tasks, 2)]
    parts = [len(c) for k in range(0, 32, 4) for c in chunks(tasks[k : k + 4], 2, 32, k)]
    assert parts == whole == [2] * 14 + [1] * 4


@pytest.mark.parametrize("where", ["this process", "local:2", "dask:local:2"])
def test_a_plan_in_parts_runs_every_part_and_asks_while_the_workers_run(
    spec, tmp_path, where
) -> None:
    """``run(tasks, on_done, more)``: every part's runs are run and recorded once; the pool
    and Dask ask for the next part as soon as the workers have the first — before any record
    of it is in, so what makes a part overlaps the runs — and a part at a time as the
    batches leave; this process asks after its runs."""
    tasks = _tasks(spec, tmp_path)
    parts = [tasks[2:4], tasks[4:6], tasks[6:8], []]
    events: list[str] = []

    def more() -> list:
        events.append("asked")
        return parts.pop(0)

    executor = (InProcess() if where == "this process" else LocalPool(2) if where == "local:2"
                else DaskExecutor("local:2"))  # fmt: skip
    try:
        executor.run(tasks[:2], lambda record: events.append(record["id"]), more, 8)
    finally:
        executor.close()
    done = [e for e in events if e != "asked"]
    assert sorted(done) == sorted(t.id for t in tasks) and events.count("asked") == 4
    if where != "this process":
        assert events[0] == "asked"  # the workers busy with the first part: asked then
        # and a part at a time, as chunks leave: not the whole plan at first
        assert "asked" in events[events.index(done[0]) :]
    if where == "this process":
        assert events[:3] == [tasks[0].id, tasks[1].id, "asked"]  # nothing to overlap


def test_a_worker_killed_mid_chunk_loses_only_the_run_it_ran(spec, tmp_path, monkeypatch) -> None:
    """Chunks of 4 runs on 2 workers, each run as one batch: the third run of the first
    chunk kills its worker before the batch steps. Which run killed it is not known to the
    command, so the chunk's four runs go back one by one, none losing an attempt; every run
    comes back once, and the files are those of the runs made in this process."""
    from fttpnn_pin.study import executors

    monkeypatch.setattr(executors, "CHUNKS_PER_WORKER", 1)
    tasks = _tasks(spec, tmp_path / "pool")
    victim = tasks[2].id
    monkeypatch.setenv("FTTPNN_STUDY_KILL", victim)
    records = _pool_records(tasks, 2)
    assert sorted(r["id"] for r in records) == sorted(t.id for t in tasks)
    assert (tmp_path / "pool" / f".{victim}.killed").is_file()
    assert all(r["summary"]["failed"] is None for r in records)
    monkeypatch.delenv("FTTPNN_STUDY_KILL")
    here = _tasks(spec, tmp_path / "here")
    InProcess().run(here, lambda record: None)
    for task in tasks:
        mine = (Path(task.folder) / "summary.json").read_bytes()
        assert mine == (tmp_path / "here" / task.id / "summary.json").read_bytes()


def _pool_records(tasks: list, jobs: int) -> list[dict]:
    """The records of ``tasks`` run on a pool of ``jobs`` workers, closed after."""
    records: list[dict] = []
    pool = LocalPool(jobs)
    try:
        pool.run(tasks, records.append)
    finally:
        pool.close()
    return records


def _always_killed(monkeypatch, victim: str, starts: Path) -> Path:  # type: ignore[no-untyped-def]
    """Make the test hook fire on every start of ``victim``, in the forked workers that
    inherit it, each start logging its worker's pid to ``starts`` (returned)."""
    import os

    from fttpnn_pin.study import executors

    def always_killed(task) -> None:  # type: ignore[no-untyped-def]
        if task.id == victim:
            with open(starts, "a") as log:
                log.write(f"{os.getpid()}\n")
            os._exit(86)

    monkeypatch.setattr(executors, "_killed_here", always_killed)
    monkeypatch.setattr(executors, "start_method", lambda: "fork")  # the hook is inherited
    return starts


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="forked workers")
def test_a_run_whose_worker_always_dies_is_started_attempts_times_then_failed(
    spec, tmp_path, monkeypatch
) -> None:
    """A run that kills its worker every time (the test hook made to fire on every start, in
    the forked workers that inherit it) is started exactly ATTEMPTS times, then recorded as
    failed with that count; the other runs are unharmed."""

    from fttpnn_pin.study import executors

    tasks = _tasks(spec, tmp_path / "pool")[:3]
    victim = tasks[1].id
    starts = _always_killed(monkeypatch, victim, tmp_path / "starts")
    records = _pool_records(tasks, 2)
    pids = starts.read_text().split()
    assert len(pids) == executors.ATTEMPTS == len(set(pids))  # each start, a worker lost
    assert sorted(r["id"] for r in records) == sorted(t.id for t in tasks)
    failed = {r["id"]: r["summary"]["failed"] for r in records if r["summary"]["failed"]}
    assert failed == {victim: f"its worker died {executors.ATTEMPTS} times"}
    assert (
        json.loads((tmp_path / "pool" / victim / "summary.json").read_text())["failed"]
        == (failed[victim])
    )


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="forked workers")
def test_a_run_that_always_kills_its_batch_is_found_and_only_it_fails(
    spec, tmp_path, monkeypatch
) -> None:
    """Issue 34: a worker runs its chunk as one batch, so a death there is no one run's. A
    run that kills every worker it starts in, second of a batch of three: the batch goes
    back one run a chunk, the two others finish, and the victim is started once in the
    batch and ATTEMPTS times alone, then recorded as failed."""

    from fttpnn_pin.study import executors

    monkeypatch.setattr(executors, "CHUNKS_PER_WORKER", 1)
    tasks = _tasks(spec, tmp_path / "pool")[:3]
    victim = tasks[1].id
    starts = _always_killed(monkeypatch, victim, tmp_path / "starts")
    records = _pool_records(tasks, 1)
    assert [len(c) for c in executors.chunks(tasks, 1)] == [3]  # one batch at first
    assert len(starts.read_text().split()) == 1 + executors.ATTEMPTS
    failed = {r["id"]: r["summary"]["failed"] for r in records if r["summary"]["failed"]}
    assert failed == {victim: f"its worker died {executors.ATTEMPTS} times"}
    assert sorted(r["id"] for r in records) == sorted(t.id for t in tasks)


def test_a_dask_task_carries_a_batch_and_a_failed_batch_goes_back_run_by_run(
    spec, reference, tmp_path, monkeypatch
) -> None:
    """Issue 34: a Dask task is a batch of runs, not one run. With the scheduler allowed no
    retry, the batch whose worker the test hook kills fails at once; its runs go back as
    one task each (the victim's hook fires once), and the table is the reference's."""
    import dask
    from distributed import get_task_stream

    from fttpnn_pin.study import executors

    # 8 runs on 2 workers in 2 batches of 4 (the chunks' own sizes: their test)
    monkeypatch.setattr(executors, "chunks", lambda tasks, workers, *plan: [tasks[:4], tasks[4:]])
    victim = expand(spec)[3].id
    monkeypatch.setenv("FTTPNN_STUDY_KILL", victim)
    out = tmp_path / "out"
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        executor = DaskExecutor("local:2")
        executor.start()
        try:
            with get_task_stream(executor.client) as stream:
                outcome = run_study(spec, out, executor, stream=io.StringIO())
        finally:
            executor.close()
    assert outcome["status"]["ok"] == 8
    assert without_wall_time((out / "results.csv").read_text()) == reference[0]
    keys = [task["key"] for task in stream.data]
    batches = [k for k in keys if k.startswith("fttpnn-batch-") and not k.endswith("-1")]
    singles = [k for k in keys if k.endswith("-1")]
    assert len(batches) == 1  # the batch that did not fail ran as one task
    assert len(singles) == 4 and f"fttpnn-batch-{victim}-1" in singles


def test_a_dask_batch_lost_with_its_worker_after_it_finished_is_read_when_it_is_again(
    spec, monkeypatch
) -> None:
    """A batch that finished on a worker which then died (running another batch) is lost,
    and the scheduler computes it again: the runner waits for it, it does not record its
    runs as failed (a killed-worker study under load recorded "the Dask task failed: None").
    Stand-ins for the client and ``as_completed``: the first batch, of one run, is read as
    lost once; nothing is submitted again."""
    import collections

    import distributed

    from fttpnn_pin.study import executors

    class Future:
        def __init__(self, key: str, batch: list) -> None:
            self.key, self.batch, self.reads = key, batch, 0

        @property
        def status(self) -> str:
            self.reads += 1
            return "lost" if self.key.endswith("-1") and self.reads == 1 else "finished"

        def result(self) -> list:
            return [{"id": task.id} for task in self.batch]

    class Client:
        def scheduler_info(self) -> dict:
            return {"workers": {"a": {}, "b": {}}}

        def submit(self, function, batch, key, pure) -> Future:  # type: ignore[no-untyped-def]
            submitted.append(key)
            return Future(key, batch)

    class AsCompleted:
        def __init__(self, futures: list) -> None:
            self.queue = collections.deque(futures)

        def add(self, future: Future) -> None:
            self.queue.append(future)

        def count(self) -> int:
            return len(self.queue)

        def __iter__(self):  # type: ignore[no-untyped-def]
            while self.queue:
                yield self.queue.popleft()

    monkeypatch.setattr(distributed, "as_completed", AsCompleted)
    monkeypatch.setattr(executors, "chunks", lambda tasks, workers, *plan: [tasks[:1], tasks[1:]])
    tasks = [executors.Task(r.id, r.controller, r.scenario, "unused") for r in expand(spec)]
    submitted: list[str] = []
    executor = DaskExecutor("local:2")
    executor.client = Client()
    done: list = []
    executor.run(tasks, done.append)
    executor.client = None  # nothing was started
    assert sorted(record["id"] for record in done) == sorted(task.id for task in tasks)
    assert all("summary" not in record for record in done)  # none recorded as failed
    assert len(submitted) == 2  # the lost one was waited for, not run again


def test_closing_a_dask_cluster_drops_its_info_records(caplog) -> None:
    """What a closing local cluster logs below a warning (a refused heartbeat's traceback,
    after the cluster restored its loggers' level) is dropped; a warning is not; the level
    is restored after."""
    import logging

    class Closing:
        def close(self) -> None:
            logging.getLogger("distributed.batched").info("Batched Comm Closed")
            logging.getLogger("distributed.nanny").warning("Worker process still alive")

    root = logging.getLogger("distributed")
    before = root.level
    root.setLevel(logging.INFO)  # Dask's own default
    try:
        executor = DaskExecutor("local:1")
        executor.client, executor.cluster = Closing(), Closing()
        with caplog.at_level(logging.INFO, logger="distributed"):
            root.setLevel(logging.INFO)
            executor.close()
        assert [r.getMessage() for r in caplog.records] == ["Worker process still alive"] * 2
        assert root.level == logging.INFO and executor.client is executor.cluster is None
    finally:
        root.setLevel(before)


def test_a_pool_starts_its_workers_for_runs_and_closes_them() -> None:
    """Made, or run with nothing to run, a pool has no worker; started, it has them all (the
    runner starts it once it knows a run is to be run: they are warm for its first run)."""
    pool = LocalPool(2)
    pool.run([], lambda record: None)
    assert pool._workers == []
    pool.start()
    workers = [w.process for w in pool._workers]
    assert len(workers) == 2 and all(p.is_alive() for p in workers)
    pool.start()  # started already: the same workers
    assert [w.process for w in pool._workers] == workers
    pool.close()
    assert not any(p.is_alive() for p in workers)


@pytest.mark.parametrize("option", ["--jobs 2", "--dask local:2"])
def test_a_rerun_with_nothing_to_run_starts_no_pool_or_cluster(
    spec, reference, tmp_path, monkeypatch, option: str
) -> None:
    """Issue 22: a finished study rerun with --dask local:2 started a cluster (5.2 s against
    3.2 s). Now no worker is spawned and ``distributed`` is not even imported."""
    from fttpnn_pin.study.executors import make_executor

    out = tmp_path / "out"
    _run(spec, out, InProcess())

    def spawned(self: LocalPool) -> None:
        raise AssertionError("a pool worker was started")

    monkeypatch.setattr(LocalPool, "_spawn", spawned)
    monkeypatch.setitem(sys.modules, "distributed", None)  # any import of it fails
    executor = make_executor(2, None) if option == "--jobs 2" else make_executor(1, "local:2")
    stream = io.StringIO()
    try:
        outcome = run_study(spec, out, executor, stream=stream)
    finally:
        executor.close()
    assert (outcome["ran"], outcome["skipped"]) == (0, 8)
    assert f"8 runs, 8 finished earlier, 0 to run on {executor.description}" in stream.getvalue()
    assert without_wall_time((out / "results.csv").read_text()) == reference[0]


def test_a_worker_is_forked_only_from_a_command_with_one_thread() -> None:
    import threading

    from fttpnn_pin.study.executors import start_method

    if sys.platform.startswith("linux") and threading.active_count() == 1:
        assert start_method() == "fork"
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    other.start()
    try:
        assert start_method() == "spawn"  # a copy could inherit a lock the thread held
    finally:
        stop.set()
        other.join()


def test_a_study_starts_its_workers_before_its_figure_thread(spec, tmp_path, monkeypatch) -> None:
    """Issue 34: the study started its figures' import thread before its workers, so every
    worker was spawned (importing the package anew, 1-2.5 s each) where it could be forked
    (:func:`start_method` forks from a command with one thread). The thread now starts once
    the workers are: none is alive when a worker's start method is chosen (the test
    runner's own threads, pytest-xdist's, may be)."""
    import threading

    from fttpnn_pin.study import executors

    alive: list[list[str]] = []
    original = executors.start_method

    def recorded() -> str:
        alive.append([t.name for t in threading.enumerate()])
        return original()

    monkeypatch.setattr(executors, "start_method", recorded)
    _run(spec, tmp_path / "out", LocalPool(2))
    assert len(alive) == 2
    assert not any("_prefetch" in name for names in alive for name in names), alive


def test_a_run_off_the_batch_counts_its_stepping_once(tmp_path, monkeypatch) -> None:
    """A run the compiled batch does not step (here: the Python engine, asked for) runs on
    the single path while the batch is prepared: its record's wall time holds its stepping
    once (the batch's bookkeeping added it a second time: twice the loop)."""
    from fttpnn_pin import apply_overrides, paper_scenario
    from fttpnn_pin.study.executors import Task, run_tasks

    monkeypatch.setenv("FTTPNN_PIN_ENGINE", "python")
    scenario = apply_overrides(paper_scenario(), ["timing.duration=0.1"])
    run_tasks([Task("warm", "pid", scenario, str(tmp_path / "warm"))])  # the arm, kept
    (record,) = run_tasks([Task("python", "pid", scenario, str(tmp_path / "python"))])
    assert record["summary"]["failed"] is None and record["summary"]["engine"] == "python"
    assert record["loop_time"] <= record["wall_time"] < 1.5 * record["loop_time"]


_BATCHES = """
import resource, sys
import numpy as np
from fttpnn_pin.study.executors import keep_heap
kept = keep_heap() if sys.argv[1] == "kept" else None
def batch():  # ten runs' logs of 3.2 MB alive at once, then all freed
    logs = [np.ones(400_000) for _ in range(10)]
    return sum(float(log[-1]) for log in logs)
batch()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(5):
    batch()
print(kept, resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def test_a_process_that_keeps_its_heap_maps_a_batchs_memory_once() -> None:
    """keep_heap: glibc's adaptive settings give a batch's memory back when it is freed, so
    the next batch faults every page in again; kept, the pages are reused."""
    import subprocess

    def faults(mode: str) -> tuple[str, int]:
        done = subprocess.run([sys.executable, "-c", _BATCHES, mode], capture_output=True,
                              text=True, check=True, timeout=120)  # fmt: skip
        kept, count = done.stdout.split()
        return kept, int(count)

    kept, with_heap = faults("kept")
    if kept != "True":
        pytest.skip("not glibc: keep_heap changes nothing here")
    _none, without = faults("default")
    pages = 5 * 10 * 400_000 * 8 // 4096  # every page of five batches
    assert without > pages // 2  # the adaptive settings: each batch faulted in anew
    assert with_heap < pages // 50
