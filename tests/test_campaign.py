"""A study run: its files, resuming after an interruption, kept runs, the command line."""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from portable import table_difference
from test_executors import SMALL, without_wall_time

from fttpnn_pin.sim.results import load_run
from fttpnn_pin.study.campaign import run_study
from fttpnn_pin.study.executors import InProcess
from fttpnn_pin.study.study_file import load_study


@pytest.fixture(scope="module")
def spec(tmp_path_factory):
    path = tmp_path_factory.mktemp("spec") / "small.toml"
    path.write_text(SMALL)
    return load_study(path)


@pytest.fixture(scope="module")
def done(spec, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("done") / "out"
    run_study(spec, out, InProcess(), stream=io.StringIO())
    return out


def test_the_study_writes_its_plan_table_report_and_figures(spec, done: Path) -> None:
    plan = json.loads((done / "study.json").read_text())
    assert plan["name"] == "small" and len(plan["runs"]) == 8 and plan["study_file"] == SMALL
    assert (done / ".fttpnn-pin").is_file()
    report = (done / "study.md").read_text()
    assert "## Funnel held, per grid point and controller" in report
    for name in ("held_1_actuator_torque_limit.png", "held_2_sensor_q_noise.png",
                 "distributions.png"):  # fmt: skip
        assert (done / name).stat().st_size > 10_000 and f"]({name})" in report
    for run in plan["runs"]:
        summary = json.loads((done / "runs" / run["id"] / "summary.json").read_text())
        assert summary["id"] == run["id"] and summary["controller"] == run["controller"]
        assert not (done / "runs" / run["id"] / "run.npz").exists()


def test_figures_drawn_in_forked_copies_are_those_drawn_here(
    spec, done: Path, tmp_path: Path, monkeypatch
) -> None:
    """The study's figures, drawn in forked copies (the first ones) while the command draws
    the last, are the bytes the command draws alone; a copy whose figure fails is drawn
    again in the command, which raises its error."""
    from matplotlib.figure import Figure

    from fttpnn_pin.study import campaign
    from fttpnn_pin.study.expand import expand

    runs = expand(spec)
    summaries = {r.id: json.loads((done / "runs" / r.id / "summary.json").read_text())
                 for r in runs}  # fmt: skip
    forks = []
    real_fork = os.fork

    def fork() -> int:
        pid = real_fork()
        if pid:
            forks.append(pid)
        return pid

    monkeypatch.setattr(campaign.os, "fork", fork)
    monkeypatch.setattr(campaign, "start_method", lambda: "fork")  # whatever threads pytest has
    written = campaign._figures(spec, runs, summaries, tmp_path / "forked")
    assert len(written) >= 2 and len(forks) == len(written) - 1
    monkeypatch.setattr(campaign, "start_method", lambda: "spawn")  # no copies
    campaign._figures(spec, runs, summaries, tmp_path / "here")
    assert len(forks) == len(written) - 1
    for name, _caption in written:
        assert (tmp_path / "forked" / name).read_bytes() == (tmp_path / "here" / name).read_bytes()
    monkeypatch.setattr(campaign, "start_method", lambda: "fork")

    def broken() -> Figure:
        raise ValueError("a figure that cannot be drawn")

    with pytest.raises(ValueError, match="cannot be drawn"):
        campaign._draw_all([(tmp_path / "bad" / "a.png", broken),
                            (tmp_path / "bad" / "b.png", Figure)])  # fmt: skip
    assert len(forks) == len(written)  # the broken one was tried in a copy first
    assert not (tmp_path / "bad" / "a.png").exists()


def test_a_rerun_runs_only_what_is_missing(spec, done: Path, tmp_path: Path) -> None:
    import shutil

    out = tmp_path / "out"
    shutil.copytree(done, out)
    ids = [r["id"] for r in json.loads((out / "study.json").read_text())["runs"]]
    (out / "runs" / ids[1] / "summary.json").unlink()
    (out / "runs" / ids[5] / "summary.json").write_text('{"id": "trunc')  # damaged: rerun
    stream = io.StringIO()
    outcome = run_study(spec, out, InProcess(), stream=stream)
    assert (outcome["ran"], outcome["skipped"]) == (2, 6)
    assert "8 runs, 6 finished earlier, 2 to run" in stream.getvalue()
    # the summaries it returns, run now or earlier, are what the files hold
    assert outcome["summaries"] == {
        i: json.loads((out / "runs" / i / "summary.json").read_text()) for i in ids
    }
    assert without_wall_time((out / "results.csv").read_text()) == without_wall_time(
        (done / "results.csv").read_text()
    )


def test_a_non_finite_number_is_tabled_alike_run_now_or_finished_earlier(
    spec, tmp_path: Path, monkeypatch
) -> None:
    """A summary number that is not finite (a command ratio of inf: a non-finite command)
    is null in its summary.json; the study's table writes it the same whether the run ran
    in this command or was read back from its file by a resumed one."""
    import math

    from fttpnn_pin.sim import metrics

    real = metrics.summarize

    def summarize(run, *args, **kwargs):
        return {**real(run, *args, **kwargs), "command_ratio": math.inf}

    monkeypatch.setattr(metrics, "summarize", summarize)
    out = tmp_path / "out"
    run_study(spec, out, InProcess(), stream=io.StringIO())
    fresh = without_wall_time((out / "results.csv").read_text())
    ids = [r["id"] for r in json.loads((out / "study.json").read_text())["runs"]]
    assert json.loads((out / "runs" / ids[0] / "summary.json").read_text())["command_ratio"] is None
    (out / "runs" / ids[0] / "summary.json").unlink()  # one runs again, seven are read back
    run_study(spec, out, InProcess(), stream=io.StringIO())
    assert without_wall_time((out / "results.csv").read_text()) == fresh
    column = fresh[0].index("command_ratio")
    assert {row[column] for row in fresh[1:]} == {""}


def test_keep_runs_keeps_every_run_npz(spec, tmp_path: Path) -> None:
    out = tmp_path / "out"
    run_study(spec, out, InProcess(), keep_runs=True, stream=io.StringIO())
    for folder in (out / "runs").iterdir():
        run = load_run(folder)
        assert run.t[-1] == pytest.approx(0.05)


def test_a_kept_run_that_diverges_on_its_rerun_leaves_no_older_run_npz(tmp_path: Path) -> None:
    """A kept run redone (its summary gone) that now diverges writes its summary and removes
    the run.npz an earlier run left in its folder: a diverged row has no run file, and a
    stale one would be read as this run's."""
    study = tmp_path / "boom.toml"
    study.write_text(SMALL.replace('controllers = ["fttpnn", "pid"]', 'controllers = ["pid"]')
                     .replace("seeds = 2", "seeds = 1").split("[grid]")[0]
                     + '[grid]\n"guard.max_torque" = [1.0, 1e8]\n')  # fmt: skip
    spec = load_study(study)
    out = tmp_path / "out"
    run_study(spec, out, InProcess(), keep_runs=True, stream=io.StringIO())
    summaries = {p.parent: json.loads(p.read_text()) for p in out.glob("runs/*/summary.json")}
    diverged = [f for f, s in summaries.items() if s["diverged"]]
    finished = [f for f, s in summaries.items() if not s["diverged"]]
    assert len(diverged) == len(finished) == 1 and (finished[0] / "run.npz").is_file()
    assert not (diverged[0] / "run.npz").exists()
    (diverged[0] / "run.npz").write_bytes((finished[0] / "run.npz").read_bytes())  # older file
    (diverged[0] / "summary.json").unlink()
    stream = io.StringIO()
    run_study(spec, out, InProcess(), keep_runs=True, stream=stream)
    assert "2 runs, 1 finished earlier, 1 to run" in stream.getvalue()
    assert json.loads((diverged[0] / "summary.json").read_text())["diverged"]
    assert not (diverged[0] / "run.npz").exists()


def test_an_interrupted_study_resumes(tmp_path: Path) -> None:
    study = tmp_path / "long.toml"
    study.write_text(SMALL.replace("seeds = 2", "seeds = 10").replace("0.05", "0.2"))
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "fttpnn_pin", "study", str(study), "--out", str(out),
            "--jobs", "1"]  # fmt: skip
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list(out.glob("runs/*/summary.json"))) < 3:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    finished = len(list(out.glob("runs/*/summary.json")))
    assert 3 <= finished < 40 and not (out / "results.csv").exists()
    rerun = subprocess.run(argv, capture_output=True, text=True, check=False)
    assert rerun.returncode == 0, rerun.stderr
    assert f"40 runs, {finished} finished earlier, {40 - finished} to run" in rerun.stderr
    rows = (out / "results.csv").read_text().splitlines()
    assert len(rows) == 41


def test_the_command_line(tmp_path: Path) -> None:
    study = tmp_path / "s.toml"
    study.write_text(SMALL)
    done = subprocess.run(
        [sys.executable, "-m", "fttpnn_pin", "study", str(study), "--out", str(tmp_path / "o"),
         "--jobs", "2"],
        capture_output=True, text=True, check=False, env={**os.environ, "COLUMNS": "100"},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "study small: 8 runs, 0 finished earlier, 8 to run on 2 local processes" in done.stderr
    assert "[8/8] " in done.stderr  # a line per run when stderr is not a terminal
    assert (tmp_path / "o" / "results.csv").read_text().count("\n") == 9


@pytest.mark.slow
@pytest.mark.stored
@pytest.mark.parametrize("name", ["gains", "period"])
def test_docs_quote_the_shipped_studies_as_they_run_now(name: str, tmp_path: Path) -> None:
    """docs/studies.md's generated tables are these studies' tables today: a change that moves
    a count, or a median by more than another CPU does (tests/portable.py ``SENSITIVE``), fails
    here until ``scripts/study_docs.py`` is run again."""
    out = tmp_path / name
    spec = load_study(name)
    run_study(spec, out, InProcess(), stream=io.StringIO())
    report = (out / "study.md").read_text()
    table = report.split("## Funnel held, per grid point and controller\n", 1)[1]
    table = table.split("\n![", 1)[0].strip()
    docs = (Path(__file__).resolve().parent.parent / "docs" / "studies.md").read_text()
    lines = table.splitlines()
    assert lines[0] in docs, f"docs/studies.md has no table for {name}: run scripts/study_docs.py"
    at = docs.splitlines().index(lines[0])
    shown = "\n".join(docs.splitlines()[at : at + len(lines)])
    # the page was written on another CPU: the counts as printed, the medians within SENSITIVE
    difference = table_difference(shown, table, sensitive=2)
    assert difference is None, (
        f"docs/studies.md is stale for {name} ({difference}): run scripts/study_docs.py"
    )


@pytest.mark.parametrize("where", ["this process", "local:2"])
def test_a_plan_made_in_parts_runs_each_run_once_and_reuses_finished_ones(
    spec, done: Path, tmp_path: Path, where: str
) -> None:
    """``run_runs(..., more=...)``: the parts' runs are checked as the first ones are — a
    run a part repeats is not run twice, a part whose runs finished earlier is taken from
    their files and counted, not run — and the summaries are those of one plan."""
    import shutil

    from fttpnn_pin.study.campaign import run_runs
    from fttpnn_pin.study.executors import LocalPool
    from fttpnn_pin.study.expand import expand

    runs = expand(spec)
    target = tmp_path / "runs"
    for run in runs[6:]:  # the last part finished earlier
        shutil.copytree(done / "runs" / run.id, target / run.id)
    parts = [runs[2:5], runs[4:6], runs[6:], []]  # runs[4] twice
    stream = io.StringIO()
    executor = InProcess() if where == "this process" else LocalPool(2)
    try:
        executed = run_runs(runs[:2], target, executor, title="parts", stream=stream,
                            more=lambda: parts.pop(0), plan=8)  # fmt: skip
    finally:
        executor.close()
    assert executed.ran == [r.id for r in runs[:6]]  # in the plan's order, runs[4] once
    assert set(executed.summaries) == {r.id for r in runs}
    for run in runs:
        assert executed.summaries[run.id] == json.loads(
            (done / "runs" / run.id / "summary.json").read_text()
        )
    text = stream.getvalue()
    assert "parts: 8 runs, run as they are made on" in text
    # a line per run run, out of the plan's 8 (the finished part counted when it is asked
    # for, which on the pool can be before the earlier parts' last records)
    lines = [line for line in text.splitlines() if line.startswith("[")]
    assert len(lines) == 6 and all(line.split("]")[0].endswith("/8") for line in lines)
