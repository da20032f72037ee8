"""The same study on every executor gives the same table; a killed worker costs one retry."""

from __future__ import annotations

import csv
import io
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
    workers = executor.client.scheduler_info()["workers"]
    assert len(workers) == 2 and all("127.0.0.1" in w for w in workers)
    assert _run(spec, tmp_path / "out", executor) == reference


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
