"""Study integrity: resumes trust only summaries that validate, seeds are derived, names are
names, workers die with the command, executor options are bounded and checked, large plans
are announced and ask for --yes, random study files never give a traceback."""

from __future__ import annotations

import io
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from study_helpers import TINY

from fttpnn_pin.errors import ConfigError
from fttpnn_pin.study import campaign
from fttpnn_pin.study.campaign import announce, finished_summary, run_study, summary_problem
from fttpnn_pin.study.estimate import WallEstimate
from fttpnn_pin.study.executors import InProcess, check_workers, most_workers
from fttpnn_pin.study.expand import expand, run_id
from fttpnn_pin.study.study_file import ScenarioBuilder, load_study, set_keys

CLI = [sys.executable, "-m", "fttpnn_pin", "study"]


def _spec(tmp_path: Path, text: str = TINY) -> Any:
    path = tmp_path / "tiny.toml"
    path.write_text(text)
    return load_study(path)


@pytest.fixture(scope="module")
def done(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, Path]:
    """A finished tiny study (8 runs), to copy and damage."""
    spec = _spec(tmp_path_factory.mktemp("spec"))
    out = tmp_path_factory.mktemp("done") / "out"
    run_study(spec, out, InProcess(), stream=io.StringIO())
    return spec, out


# --- resume: what counts as finished ------------------------------------------------------


def _keep(s: dict[str, Any], other: dict[str, Any]) -> Any:
    return s


def _only_id(s: dict[str, Any], other: dict[str, Any]) -> Any:
    return {"id": s["id"]}


def _drop(key: str) -> Callable[[dict[str, Any], dict[str, Any]], Any]:
    return lambda s, other: {k: v for k, v in s.items() if k != key}


def _set(key: str, value: Any) -> Callable[[dict[str, Any], dict[str, Any]], Any]:
    return lambda s, other: {**s, key: value}


def _foreign(s: dict[str, Any], other: dict[str, Any]) -> Any:
    return {**other, "id": s["id"]}  # another run's summary, its id edited to match


@pytest.mark.parametrize(
    ("edit", "finished"),
    [
        (_keep, True),
        (_only_id, False),  # trusted as an ok run with blank metrics before
        (_drop("scenario_hash"), False),
        (_drop("max_abs_error"), False),
        (_drop("chatter_hz"), False),  # an older summary, before a key existed: redone
        (_set("max_abs_error", "0.1"), False),
        (_set("funnel_violations", 1.5), False),
        (_set("funnel_violations", True), False),
        (_set("peak_torque_per_joint", [1.0, "x"]), False),
        (_set("controller", "robust"), False),
        (_set("diverged", {"time": 0.1}), False),  # diverged without its fields
        (_set("diverged", {"time": 0.1, "step": 2, "reason": "r", "hint": "h"}), False),
        (_set("failed", "the worker died"), True),  # a failed run is a finished result
        (_foreign, False),
        (lambda s, other: [s], False),
        (lambda s, other: None, False),
    ],
)
def test_only_a_summary_that_validates_is_finished(done, edit, finished: bool) -> None:
    spec, out = done
    runs = expand(spec)
    run, other = runs[0], runs[3]
    mine = json.loads((out / "runs" / run.id / "summary.json").read_text())
    theirs = json.loads((out / "runs" / other.id / "summary.json").read_text())
    assert summary_problem(mine, run) is None  # what the study writes validates
    assert (summary_problem(edit(mine, theirs), run) is None) is finished


def test_fresh_summaries_of_every_status_validate(tmp_path: Path) -> None:
    """No endless redo: what this version writes for ok, diverged and failed runs passes."""
    text = TINY.replace('"actuator.torque_limit" = [200.0, 1000.0]',
                        '"timing.control_period" = [5e-5, 5e-3]')  # fmt: skip
    spec = _spec(tmp_path, text.replace("0.01", "0.5"))
    out = tmp_path / "out"
    outcome = run_study(spec, out, InProcess(), stream=io.StringIO())
    assert outcome["status"]["diverged"] > 0 and outcome["status"]["ok"] > 0
    for run in expand(spec):
        summary, problem = finished_summary(out / "runs" / run.id, run)
        assert problem is None and summary is not None
    failed = {"controller": "pid", "diverged": None, "failed": "x", "id": run.id,
              "scenario_hash": run.scenario_hash}  # fmt: skip
    assert summary_problem({**failed, "controller": run.controller}, run) is None


def _garbage(path: Path) -> None:
    path.write_bytes(b"\x00\xff garbage")


def _empty_folder(path: Path) -> None:
    path.unlink()
    path.mkdir()


def _id_only(path: Path) -> None:
    path.write_text(json.dumps({"id": path.parent.name}))


@pytest.mark.parametrize("damage", [_garbage, _id_only])
def test_a_damaged_summary_is_redone_and_counted(done, tmp_path: Path, damage) -> None:
    spec, ref = done
    out = tmp_path / "out"
    shutil.copytree(ref, out)
    runs = expand(spec)
    damage(out / "runs" / runs[2].id / "summary.json")
    (out / "runs" / runs[6].id / "summary.json").unlink()  # missing: to run, not redone
    stream = io.StringIO()
    outcome = run_study(spec, out, InProcess(), stream=stream)
    assert (outcome["ran"], outcome["skipped"]) == (2, 6)
    assert "8 runs, 6 finished earlier, 2 to run on this process; 1 redone" in stream.getvalue()
    assert (out / "results.csv").read_bytes().count(b"\n") == 9
    summary, problem = finished_summary(out / "runs" / runs[2].id, runs[2])
    assert problem is None and summary is not None and "max_abs_error" in summary


def test_a_folder_where_the_summary_goes_is_not_a_traceback(done, tmp_path: Path) -> None:
    """The output folder check (ownership of outputs) may refuse the foreign folder in one
    line naming it; if it lets it through, the run is redone."""
    spec, ref = done
    out = tmp_path / "out"
    shutil.copytree(ref, out)
    run = expand(spec)[2]
    _empty_folder(out / "runs" / run.id / "summary.json")
    assert finished_summary(out / "runs" / run.id, run)[1] is not None  # not finished
    stream = io.StringIO()
    try:
        run_study(spec, out, InProcess(), stream=stream)
    except ConfigError as exc:
        assert f"{run.id}/summary.json" in str(exc) and "\n" not in str(exc)
    else:
        assert "1 redone" in stream.getvalue()
        assert finished_summary(out / "runs" / run.id, run)[1] is None


# --- seeds, names ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("section", "line"),
    [("grid", "seed = [1, 2]"), ("random", "seed = { choice = [1, 2] }"),
     ("random", "seed = { uniform = [0, 10] }")],
)  # fmt: skip
def test_seed_is_derived_so_grid_and_random_may_not_set_it(
    tmp_path: Path, section: str, line: str
) -> None:
    text = TINY.split("[grid]")[0] + f"[{section}]\n{line}\n"
    with pytest.raises(ConfigError, match="scenario seed is derived") as info:
        _spec(tmp_path, text)
    assert info.value.key == f"{section}.seed"


def test_results_have_one_seed_column(done) -> None:
    header = (done[1] / "results.csv").read_text().splitlines()[0].split(",")
    assert header.count("seed") == 1


@pytest.mark.parametrize(
    ("name", "ok"),
    [("robustness", True), ("my study (v2)", True), ("a" * 64, True), ("../escape", False),
     ("a/b", False), ("a\\b", False), ("..", False), (".", False), ("", False), (" x", False),
     ("a" * 65, False), ("x..y", False), ("tab\tname", False), (".hidden", False),
     ("-rf", False)],
)  # fmt: skip
def test_a_study_name_is_a_folder_name(tmp_path: Path, name: str, ok: bool) -> None:
    text = TINY.replace('name = "tiny"', f"name = {json.dumps(name)}")
    if ok:
        assert _spec(tmp_path, text).name == name
        return
    with pytest.raises(ConfigError, match="not a plain folder name") as info:
        _spec(tmp_path, text)
    assert info.value.key == "study.name" and "\n" not in str(info.value)


# --- executors: options, bounds -------------------------------------------------------------


@pytest.mark.parametrize(
    ("jobs", "dask", "words"),
    [(0, None, "must be >= 1"), (10**6, None, "holds at most"),
     (1, "local:1000000", "holds at most"), (1, "local:x", "expected local:N"),
     (1, "local:0", "expected local:N"), (1, "local:", "expected local:N"),
     (1, "localhost", "SCHEME://HOST:PORT"), (1, "127.0.0.1:8786", "SCHEME://HOST:PORT"),
     (1, "tcp://127.0.0.1", "SCHEME://HOST:PORT"), (1, "tcp://h:0", "SCHEME://HOST:PORT"),
     (1, "tcp://h:99999", "SCHEME://HOST:PORT"), (1, "tcp://h:port", "SCHEME://HOST:PORT"),
     (1, "ftp://h:21", "SCHEME://HOST:PORT")],
)  # fmt: skip
def test_executor_options_are_checked_first(jobs: int, dask: str | None, words: str) -> None:
    with pytest.raises(ConfigError, match=words.replace("(", r"\(")) as info:
        check_workers(jobs, dask)
    assert "\n" not in str(info.value)


def test_the_worker_bound_follows_cores_and_memory(monkeypatch) -> None:
    bound, _ = most_workers()
    assert check_workers(bound, None) == bound and check_workers(1, f"local:{bound}") == bound
    assert check_workers(1, "tcp://10.0.0.5:8786") == 1
    monkeypatch.setattr("fttpnn_pin.sim.setup.available_memory", lambda: 3 * 2**28)
    assert most_workers()[0] == min(3, bound)


def _children(pid: int) -> list[int]:
    """Every descendant of ``pid`` (from /proc)."""
    found, todo = [], [pid]
    while todo:
        parent = todo.pop()
        for entry in Path("/proc").iterdir():
            if not entry.name.isdigit():
                continue
            try:
                ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            if ppid == parent:
                found.append(int(entry.name))
                todo.append(int(entry.name))
    return found


def _alive(pid: int) -> bool:
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize(("option", "workers"), [("--jobs=2", 2), ("--dask=local:2", 2)])
def test_workers_die_with_a_killed_command(tmp_path: Path, option: str, workers: int) -> None:
    """SIGKILL of the command: its pool workers (and a resource tracker, when a spawned
    worker started one; forked workers need none) or Dask workers (and the fork server
    they are forked from, and its resource tracker) are gone within a few seconds."""
    study = tmp_path / "long.toml"
    study.write_text(TINY.replace("seeds = 2", "seeds = 50").replace("0.01", "0.5"))
    argv = [*CLI, str(study), "--out", str(tmp_path / "out"), option]
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and not list(tmp_path.glob("out/runs/*/summary.json")):
            time.sleep(0.1)
        kids = _children(proc.pid)
        assert len(kids) >= workers, kids  # the workers (and the tracker) were running
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(map(_alive, kids)):
        time.sleep(0.1)
    survivors = [k for k in kids if _alive(k)]
    for pid in survivors:  # do not leave them behind for the next test
        os.kill(pid, signal.SIGKILL)
    assert not survivors


# --- plans: fast, announced, --yes ----------------------------------------------------------


def test_a_large_grid_expands_fast_and_asks_for_yes(tmp_path: Path) -> None:
    gains = ", ".join(f"{10.0 + k}" for k in range(105))
    limits = ", ".join(f"{100.0 + k}" for k in range(10))
    text = (TINY.split("[grid]")[0].replace("seeds = 2", "seeds = 5")
            + f'[grid]\n"fttpnn.K" = [{gains}]\n"actuator.torque_limit" = [{limits}]\n'
            '[random]\n"plant.mass_scale" = { uniform = [0.7, 1.3] }\n')  # fmt: skip
    spec = _spec(tmp_path, text)
    runs = expand(spec)  # its speed: tests/test_expand.py (a ratio to a trivial loop)
    assert len(runs) == 10_500 == spec.runs
    for r in runs[:: len(runs) // 50]:  # the fast path gives what the slow one gives
        assert r.id == run_id(r.scenario, r.controller)
        settings = {**dict(r.point), **dict(r.drawn), "seed": r.scenario.seed}
        assert r.scenario == set_keys(spec.base, settings)
    with pytest.raises(ConfigError, match=r"10,500 runs, .* roughly .* pass --yes"):
        announce(runs, 2, spec.name, yes=False)
    assert "10,500 runs" in announce(runs, 2, spec.name, yes=True)
    assert "8 runs" in announce(expand(_spec(tmp_path)), 2, "tiny", yes=False)


def test_a_plan_estimated_over_an_hour_asks_for_yes(tmp_path: Path, monkeypatch) -> None:
    runs = expand(_spec(tmp_path))
    monkeypatch.setattr(campaign, "estimate_wall",
                        lambda *args: WallEstimate(3601.0, len(runs), 0, 1, 0.0))  # fmt: skip
    with pytest.raises(ConfigError, match=r"roughly 60 min .* pass --yes"):
        announce(runs, 1, "tiny", yes=False)


def test_the_builder_equals_set_keys_on_every_shipped_scenario() -> None:
    from fttpnn_pin.scenario.core import load_scenario, scenario_to_dict, shipped_scenarios

    for name in shipped_scenarios():
        base = load_scenario(name)
        builder = ScenarioBuilder(base)
        for values in ({}, {"seed": 7, "fttpnn.K": 12.0}, {"sensor.q_noise": 1e-4,
                       "plant.mass_scale": 0.8, "actuator.torque_limit": 100.0}):  # fmt: skip
            built, text = builder.build(values)
            assert built == set_keys(base, values)
            assert text == json.dumps(scenario_to_dict(built), sort_keys=True)


# --- the command line -----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "words"),
    [(["--dask", "localhost"], "SCHEME://HOST:PORT"), (["--dask", "local:0"], "local:N"),
     (["--dask", "local:100000"], "holds at most"), (["--jobs", "100000"], "holds at most")],
)  # fmt: skip
def test_bad_executor_options_are_one_line_before_anything(
    tmp_path: Path, args: list[str], words: str
) -> None:
    study = tmp_path / "s.toml"
    study.write_text(TINY)
    done = subprocess.run([*CLI, str(study), "--out", str(tmp_path / "o"), *args],
                          capture_output=True, text=True, check=False)  # fmt: skip
    assert done.returncode == 2 and words in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and not (tmp_path / "o").exists()


_KEYS = st.sampled_from(["fttpnn.K", "actuator.torque_limit", "sensor.q_noise", "seed",
                         "funnel.T", "nosuch.key", "timing", "plant.mass_scale"])  # fmt: skip
_VALUES = st.one_of(st.floats(allow_nan=False, width=32), st.integers(-3, 3),
                    st.text(max_size=4), st.booleans())  # fmt: skip
_LINES = st.one_of(
    st.builds(lambda k, v: f"{json.dumps(k)} = {json.dumps([v])}", _KEYS, _VALUES),
    st.builds(lambda k, a, b: f"{json.dumps(k)} = {{ uniform = [{a}, {b}] }}", _KEYS,
              st.integers(-2, 2), st.integers(-2, 2)),
    st.sampled_from(["[grid]", "[random]", "[study]", "[bogus]", "x = 1", "= broken"]),
)  # fmt: skip


@settings(max_examples=8, deadline=None, suppress_health_check=list(HealthCheck))
@given(
    name=st.text(max_size=8),
    seeds=st.integers(-1, 2),
    lines=st.lists(_LINES, max_size=4),
)
def test_random_study_files_never_give_a_traceback(
    tmp_path_factory: pytest.TempPathFactory, name: str, seeds: int, lines: list[str]
) -> None:
    root = tmp_path_factory.mktemp("fuzz")
    work = root / "cwd"
    work.mkdir()
    text = (f"[study]\nname = {json.dumps(name)}\ncontrollers = [\"pid\"]\nseeds = {seeds}\n"
            "duration = 0.01\n" + "\n".join(lines) + "\n")  # fmt: skip
    (root / "s.toml").write_text(text)
    done = subprocess.run([*CLI, str(root / "s.toml"), "--jobs", "1"], cwd=work,
                          capture_output=True, text=True, check=False, timeout=300)  # fmt: skip
    assert done.returncode in (0, 2), done.stderr
    assert "Traceback" not in done.stderr
    if done.returncode == 2:
        assert len(done.stderr.strip().splitlines()) <= 2, done.stderr  # the plan line, the error
    outside = sorted(p.name for p in root.iterdir())
    assert outside == ["cwd", "s.toml"]  # nothing written beside: only under cwd/results/


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="no CPU affinity here")
def test_every_core_count_is_the_cpus_this_process_may_use() -> None:
    """A process pinned to one CPU (a cluster job's cpuset, ``taskset``) counts one core
    wherever the package counts them — the default ``--jobs`` of study, tune and reproduce,
    the most workers, the batch's threads — not the machine's."""
    import subprocess
    import sys

    probe = (
        "import os; os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})\n"
        "from fttpnn_pin.sim.batch import cores\n"
        "from fttpnn_pin.study.executors import most_workers\n"
        "import argparse\n"
        "from fttpnn_pin.cli import reproduce\n"
        "from fttpnn_pin.cli.options import add_executor_options\n"
        "jobs = []\n"
        "for add in (lambda p: add_executor_options(p, 'results'), reproduce.configure_parser):\n"
        "    parser = argparse.ArgumentParser()\n"
        "    add(parser)\n"
        "    jobs.append(parser.parse_args([]).jobs)\n"
        "print(cores(), most_workers()[1].split(' on ')[1].split(';')[0], jobs)\n"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          check=True)  # fmt: skip
    assert done.stdout.split("\n")[0] == "1 1 cores [1, 1]"
    from fttpnn_pin.limits import usable_cores

    assert usable_cores() == len(os.sched_getaffinity(0))
