"""Resume against a foreign summary or run file (issue 22): a ``summary.json`` or ``run.npz``
planted in a run's folder that belongs to another run is redone, by ``study`` and by
``reproduce`` (both resume through :func:`fttpnn_pin.study.campaign.run_runs`), in the
results folder and in the earlier one a finished run would be taken from.

Another run's summary may match this run's scenario hash and controller and differ only in
its id: a study's id holds the package version, so the same scenario run by another version
is another run; a reproduce run's id is its name in the plan.
"""

from __future__ import annotations

import io
import json
import shutil
from pathlib import Path
from typing import Any

import pytest
from study_helpers import TINY

from fttpnn_pin import paper_scenario
from fttpnn_pin.paper.plan import paper_plan
from fttpnn_pin.paper.reproduction import _spec, paper_runs
from fttpnn_pin.study.campaign import finished_summary, run_file_problem, run_runs, run_study
from fttpnn_pin.study.executors import InProcess
from fttpnn_pin.study.expand import expand
from fttpnn_pin.study.study_file import load_study

ANOTHER_VERSION = "0123456789abcdef"  # the id of the same scenario run by another version


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, Path]:
    """A finished tiny study (8 runs) with every run.npz kept, to copy and tamper with."""
    path = tmp_path_factory.mktemp("spec") / "tiny.toml"
    path.write_text(TINY)
    spec = load_study(path)
    out = tmp_path_factory.mktemp("done") / "out"
    run_study(spec, out, InProcess(), stream=io.StringIO(), keep_runs=True)
    return spec, out


def _three(runs: list[Any]) -> tuple[Any, Any, Any]:
    """A run, another of its controller (another scenario), one of another controller."""
    mine = runs[2]
    theirs = next(r for r in runs if r.controller == mine.controller and r.id != mine.id)
    other = next(r for r in runs if r.controller != mine.controller)
    assert theirs.scenario_hash != mine.scenario_hash
    return mine, theirs, other


def _summary(folder: Path) -> dict[str, Any]:
    return json.loads((folder / "summary.json").read_text())


def _plant_summary(folder: Path, summary: dict[str, Any]) -> None:
    (folder / "summary.json").write_text(json.dumps(summary))


@pytest.mark.parametrize("where", ["here", "earlier"])
@pytest.mark.parametrize("foreign", ["another version's", "another run's", "another run file"])
def test_a_study_redoes_a_run_whose_files_are_another_runs(
    study, tmp_path: Path, foreign: str, where: str
) -> None:
    spec, done = study
    runs = expand(spec)
    mine, theirs, _ = _three(runs)
    out = tmp_path / "out"
    shutil.copytree(done, out)
    folder = out / "runs" / mine.id
    if where == "earlier":  # a rerun into a new folder that takes finished runs from out
        target = tmp_path / "new"
        (target / "runs").mkdir(parents=True)
    if foreign == "another version's":
        _plant_summary(folder, {**_summary(folder), "id": ANOTHER_VERSION})
    elif foreign == "another run's":
        _plant_summary(folder, _summary(out / "runs" / theirs.id))
    else:  # this run's summary beside the other run's file
        shutil.copyfile(out / "runs" / theirs.id / "run.npz", folder / "run.npz")
        assert run_file_problem(folder / "run.npz") is None  # a run file, only not this one's
    stream = io.StringIO()
    if where == "here":
        outcome = run_study(spec, out, InProcess(), stream=stream, keep_runs=True)
        assert (outcome["ran"], outcome["skipped"]) == (1, 7)
        assert "8 runs, 7 finished earlier, 1 to run on this process; 1 redone" in stream.getvalue()
        redone = folder
    else:
        executed = run_runs(runs, target / "runs", InProcess(), title="study tiny",
                            stream=stream, keep=lambda run: True, earlier=out / "runs")  # fmt: skip
        assert executed.ran == [mine.id] and executed.taken == 7
        redone = target / "runs" / mine.id
    summary, problem = finished_summary(redone, mine)
    assert problem is None and summary is not None and summary["id"] == mine.id
    assert run_file_problem(redone / "run.npz", mine) is None


def test_the_run_files_problem_names_what_is_foreign(study, tmp_path: Path) -> None:
    spec, done = study
    mine, theirs, other = _three(expand(spec))
    path = done / "runs" / theirs.id / "run.npz"
    why = run_file_problem(path, mine)
    assert why == f"run.npz is another run's (scenario hash {theirs.scenario_hash}, not " + (
        f"{mine.scenario_hash})"
    )
    why = run_file_problem(done / "runs" / other.id / "run.npz", mine)
    assert why == f"run.npz is of controller {other.controller!r}, not {mine.controller!r}"
    assert run_file_problem(done / "runs" / mine.id / "run.npz", mine) is None


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[Any], Path]:
    """Three of the paper plan's runs at 0.01 s, run as ``reproduce`` runs them."""
    plan = paper_plan(paper_scenario())
    runs = [r for r in paper_runs(plan, 0.01) if r.spec.base == "paper"][:3]
    out = tmp_path_factory.mktemp("reproduce") / "runs"
    run_runs(
        runs, out, InProcess(), title="reproduce", stream=io.StringIO(),
        keep=lambda run: run.spec.keep, attach=_spec, reduce=True, redo_failed=True,
    )  # fmt: skip
    return runs, out


@pytest.mark.parametrize("where", ["here", "earlier"])
@pytest.mark.parametrize("foreign", ["its id edited", "another run's"])
def test_reproduce_redoes_a_run_whose_summary_is_another_runs(
    reproduced, tmp_path: Path, foreign: str, where: str
) -> None:
    runs, done = reproduced
    mine, theirs = runs[0], runs[1]
    out = tmp_path / "runs"
    shutil.copytree(done, out)
    folder = out / mine.id
    summary = _summary(folder)
    assert summary["id"] == mine.id and summary["run"]["name"] == mine.id
    if foreign == "its id edited":  # the same scenario, controller and spec under another name
        _plant_summary(folder, {**summary, "id": theirs.id})
    else:
        _plant_summary(folder, _summary(out / theirs.id))
    target = out if where == "here" else tmp_path / "stage" / "runs"
    executed = run_runs(
        runs, target, InProcess(), title="reproduce", stream=io.StringIO(),
        keep=lambda run: run.spec.keep, attach=_spec, reduce=True, redo_failed=True,
        earlier=None if where == "here" else out,
    )  # fmt: skip
    assert executed.ran == [mine.id]
    assert executed.taken == (0 if where == "here" else 2)
    found, problem = finished_summary(target / mine.id, mine, _spec(mine))
    assert problem is None and found is not None and found["id"] == mine.id


def test_every_reproduce_runs_file_would_pass_its_owner_check() -> None:
    """The owner check hashes the scenario a run file's meta holds (scenario_to_dict, through
    JSON): for every run of the paper's plan that is its plan's hash, so no kept run is redone
    forever."""
    from fttpnn_pin.scenario.core import scenario_from_dict, scenario_to_dict
    from fttpnn_pin.study.expand import scenario_hash

    runs = paper_runs(paper_plan(paper_scenario()))
    assert sum(r.spec.keep for r in runs) > 10
    for run in runs:
        stored = json.loads(json.dumps(scenario_to_dict(run.scenario)))
        assert scenario_hash(scenario_from_dict(stored)) == run.scenario_hash, run.id
