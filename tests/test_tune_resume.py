"""A tune's trials are a function of its file: the same on this process, the local pool and
Dask; after a SIGKILL at any moment and a rerun; after a kill between two suggestions of one
trial; and ``--trials N`` on a finished folder continues to N."""

from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from tune_helpers import SMALL, write

from fttpnn_pin.study.executors import DaskExecutor, InProcess, LocalPool
from fttpnn_pin.tune import load_tune, open_study, run_tune


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory: pytest.TempPathFactory) -> str:
    """trials.csv of SMALL's 8 trials, in this process."""
    folder = tmp_path_factory.mktemp("reference")
    run_tune(write(folder, SMALL), folder / "out", executor=InProcess(), stream=io.StringIO())
    return (folder / "out" / "trials.csv").read_text()


@pytest.mark.parametrize("where", ["local:2", "dask:local:2"])
def test_the_same_trials_on_the_local_pool_and_on_dask(
    tmp_path: Path, uninterrupted: str, where: str
) -> None:
    executor = LocalPool(2) if where == "local:2" else DaskExecutor("local:2")
    try:
        run_tune(write(tmp_path, SMALL), tmp_path / "out", executor=executor,
                 stream=io.StringIO())  # fmt: skip
    finally:
        executor.close()
    assert (tmp_path / "out" / "trials.csv").read_text() == uninterrupted


def test_sigkill_mid_tune_then_rerun_gives_the_uninterrupted_trials(
    tmp_path: Path, uninterrupted: str
) -> None:
    """Killed (SIGKILL, the whole group) while the second batch runs: some trials told (the
    first batch, and those of the second whose runs were in), some asked and not told, some
    runs of the batch finished; the rerun asks none twice, runs no finished run again, and
    ends with the uninterrupted tune's trials, byte for byte."""
    path = write(tmp_path, SMALL)
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "fttpnn_pin", "tune", str(path), "--out", str(out),
            "--jobs", "1"]  # fmt: skip
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)  # fmt: skip
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list(out.glob("runs/*/summary.json"))) < 10:
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=60)
    finished = len(list(out.glob("runs/*/summary.json")))
    assert 10 <= finished < 16 and not (out / "trials.csv").exists()
    study = open_study(load_tune(path), out)
    states = [t.state.name for t in study.get_trials(deepcopy=False)]
    assert states[:4] == ["COMPLETE"] * 4 and "RUNNING" in states[4:], states
    # a trial is told as soon as its runs are in (and the batch is asked): the rerun's
    # batch holds the second batch's trials not told, their runs finished or not
    told = states[4:].count("COMPLETE")
    left, done = 2 * (4 - told), finished - 8 - 2 * told
    rerun = subprocess.run(argv, capture_output=True, text=True, check=False)
    assert rerun.returncode == 0, rerun.stderr
    assert f"{left} runs, {done} finished earlier, {left - done} to run" in rerun.stderr
    assert (out / "trials.csv").read_text() == uninterrupted


def test_a_trial_killed_between_two_suggestions_is_drawn_as_uninterrupted(
    tmp_path: Path, uninterrupted: str
) -> None:
    """The journal of a tune killed after trial 4's first suggestion (4 trials told, trial 4
    asked with pid.kp only): the rerun draws its pid.kd, and every later trial, as the
    uninterrupted tune does (each parameter's draw is seeded by its own name)."""
    path = write(tmp_path, SMALL, trials="4")
    out = tmp_path / "out"
    run_tune(path, out, executor=InProcess(), stream=io.StringIO(), report=False)
    spec = load_tune(write(tmp_path, SMALL))
    study = open_study(spec, out)
    trial = study.ask()
    trial.suggest_float("pid.kp", 50.0, 3000.0, log=True)
    run_tune(spec, out, executor=InProcess(), stream=io.StringIO())
    assert (out / "trials.csv").read_text() == uninterrupted


def test_more_trials_on_a_finished_folder_continue_to_n(tmp_path: Path,
                                                        uninterrupted: str) -> None:  # fmt: skip
    """4 trials (one whole batch), then --trials 8: the uninterrupted 8, no run twice."""
    path = write(tmp_path, SMALL, trials="4")
    out = tmp_path / "out"
    first = run_tune(path, out, executor=InProcess(), stream=io.StringIO())
    assert len(first.trials) == 4
    stream = io.StringIO()
    second = run_tune(path, out, trials=8, executor=InProcess(), stream=stream)
    assert second.ran == 8  # the second batch's runs only (re-evaluation: finished)
    assert (out / "trials.csv").read_text() == uninterrupted
    again = run_tune(path, out, trials=8, executor=InProcess(), stream=io.StringIO())
    assert again.ran == 0
