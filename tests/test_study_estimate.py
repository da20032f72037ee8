"""The plan's wall-time estimate: timed here on short runs, honest within 3x.

The fast tests pin the arithmetic with the short runs' results fixed (the module docstring
of :mod:`fttpnn_pin.study.estimate`), that nothing is written and that finished runs are
neither counted nor timed. The slow ones run small studies of different arms and
controllers through the command, as a user does, and compare the announced estimate with
the wall time from the announcement to the end: a timing test, so generous bounds
(1/3 to 3) on studies of several seconds.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from study_helpers import TINY

from fttpnn_pin.study import estimate as module
from fttpnn_pin.study.estimate import (
    FINISH_COST,
    PLUGIN_STEP_COST,
    POOL_START,
    POST_FRACTION,
    RUN_COST,
    STEP_COST,
    Calibration,
    cost_groups,
    estimate_wall,
)
from fttpnn_pin.study.expand import expand
from fttpnn_pin.study.study_file import load_study


def _runs(tmp_path: Path, text: str = TINY) -> list:
    path = tmp_path / "s.toml"
    path.write_text(text)
    return expand(load_study(path))


def _tree(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def _leftovers() -> list[str]:
    return sorted(p.name for p in Path(tempfile.gettempdir()).glob("fttpnn-estimate-*"))


def test_the_short_runs_write_nothing_and_finished_runs_are_skipped(
    tmp_path: Path, monkeypatch
) -> None:
    """TINY's pid runs all have a summary: only fttpnn's kinds are timed, only its runs
    counted; the results folder is as it was and the scratch folder is gone."""
    runs = _runs(tmp_path)
    out = tmp_path / "out"
    for run in runs:
        if run.controller == "pid":
            (out / "runs" / run.id).mkdir(parents=True)
            (out / "runs" / run.id / "summary.json").write_text("{}")
    # a temporary folder of this test's own: another test's scratch folder, in parallel,
    # is not this one's leftover
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    before, scratch = _tree(out), _leftovers()
    timed = []
    real = module.calibrate

    def spy(run, steps, folder, processes=1, warm=True):
        timed.append((run.controller, steps, processes, warm))
        return real(run, steps, folder, processes, warm)

    monkeypatch.setattr(module, "calibrate", spy)
    monkeypatch.setattr(module, "QUICK_PLAN", 0.0)  # timed warm, as a long plan is
    found = estimate_wall(runs, 2, "compiled", out)
    assert found.pending == 4 and found.timed == 1 and found.scaled == 0
    assert timed == [("fttpnn", 2000, 2, True)]  # TINY's runs are 200 steps: timed whole
    assert _tree(out) == before and _leftovers() == scratch
    assert 0 < found.wall < 60
    assert "1 kind of run timed here" in found.basis and "diverge" in found.basis
    done = estimate_wall([r for r in runs if r.controller == "pid"], 2, "compiled", out)
    assert (done.pending, done.wall, done.basis) == (0, 0.0, "nothing to run")


def test_the_arithmetic_with_the_short_runs_fixed(tmp_path: Path, monkeypatch) -> None:
    """By hand: TINY is 8 runs of 200 steps (0.01 s at 50 us), one grid key. fttpnn's short
    runs give 10 us a step and 10 ms a run; pid's do not run through, so pid is scaled from
    the table by fttpnn's ratio to it (10 / 6): 10 us a step too, and the timed overhead.
    Each run: 10 ms + 200 x 10 us = 12 ms (no steps beyond the short run's); 8 runs on one
    process: 96 ms; the report: 0.5 s + 0.3 s x 2 figures (the key, the distributions); on
    two workers, their pool's start too."""
    runs = _runs(tmp_path)

    def fixed(run, steps, folder, processes=1, warm=True):
        return Calibration(1e-5, 0.01, processes) if run.controller == "fttpnn" else None

    monkeypatch.setattr(module, "calibrate", fixed)
    one = estimate_wall(runs, 1, "compiled")
    assert (one.timed, one.scaled) == (1, 1)
    assert one.wall == pytest.approx(8 * 0.012 + 0.5 + 0.3 * 2)
    assert FINISH_COST == (0.5, 0.3)
    two = estimate_wall(runs, 2, "compiled")  # timed on two processes at once: shared by 2
    assert two.wall == pytest.approx(8 * 0.012 / 2 + POOL_START + 1.1)
    # timed alone (this process could not fork): the cores bound the speed-up
    monkeypatch.setattr(
        module,
        "calibrate",
        lambda run, steps, folder, processes=1, warm=True: Calibration(1e-5, 0.01, 1),
    )
    monkeypatch.setattr(module, "usable_cores", lambda: 1)
    assert estimate_wall(runs, 2, "compiled").wall == pytest.approx(8 * 0.012 + POOL_START + 1.1)


def test_a_long_run_adds_the_summary_share_and_bounds_the_wall(tmp_path: Path, monkeypatch) -> None:
    """Steps beyond the short run's cost POST_FRACTION more (the summary, the reference); a
    plan is never shorter than its longest run, however many workers share it; a worker's
    one-time cost is added once."""
    runs = _runs(tmp_path, TINY.replace("duration = 0.01", "duration = 1.0").replace(
        "seeds = 2", "seeds = 1"))  # fmt: skip
    monkeypatch.setattr(
        module,
        "calibrate",
        lambda run, steps, folder, processes=1, warm=True: Calibration(1e-5, 0.01, processes),
    )
    steps = 20_000
    each = 0.01 + steps * 1e-5 + (steps - 2000) * 1e-5 * POST_FRACTION
    assert estimate_wall(runs, 1, "compiled").wall == pytest.approx(4 * each + 1.1)
    assert estimate_wall(runs[:1], 2, "compiled").wall == pytest.approx(each + 1.1)  # 1 worker
    # what a worker pays before its first run (the cold short run's extra) is paid once
    monkeypatch.setattr(module, "calibrate", lambda run, steps, folder, processes=1, warm=True:
                        Calibration(1e-5, 0.01, processes, 0.25))  # fmt: skip
    assert estimate_wall(runs, 2, "compiled").wall == pytest.approx(
        4 * each / 2 + POOL_START + 0.25 + 1.1
    )


def test_kinds_that_are_not_timed_come_from_the_table(tmp_path: Path, monkeypatch) -> None:
    """No short run ran through: the table's step cost, a plugin's guess on top, and the
    table's overhead; the line says so."""
    import copy

    runs = _runs(tmp_path)
    mine = [copy.copy(run) for run in runs]
    for run in mine:
        run.controller = "mypd"  # a plugin's runs
    monkeypatch.setattr(
        module, "calibrate", lambda run, steps, folder, processes=1, warm=True: None
    )
    monkeypatch.setattr(module, "usable_cores", lambda: 2)
    plain = estimate_wall(runs, 1, "compiled")
    assert plain.wall == pytest.approx(8 * (RUN_COST + 200 * STEP_COST["compiled"]) + 1.1)
    plugin = estimate_wall(mine, 2, "python")
    step = STEP_COST["python"] + PLUGIN_STEP_COST
    assert plugin.wall == pytest.approx(8 * (RUN_COST + 200 * step) / 2 + POOL_START + 1.1)
    assert (plugin.timed, plugin.scaled) == (0, 1)
    assert plugin.basis.startswith("from typical step costs")


def test_a_quick_plan_is_timed_once_alone(tmp_path: Path, monkeypatch) -> None:
    """A plan the table puts under QUICK_PLAN: each kind timed by one cold short run in this
    process (no warm copies), its step cost that run's, a run's overhead the table's; the
    line says so. Above QUICK_PLAN the same plan is timed warm on the workers' processes."""
    runs = _runs(tmp_path)
    asked = []
    real = module.calibrate

    def spy(run, steps, folder, processes=1, warm=True):
        asked.append(warm)
        return real(run, steps, folder, processes, warm)

    monkeypatch.setattr(module, "calibrate", spy)
    quick = estimate_wall(runs, 2, "compiled")
    assert asked == [False, False] and (quick.timed, quick.warm) == (2, False)
    assert "2 kinds of run timed here once, alone, in" in quick.basis
    cal = real(runs[0], 2000, tmp_path / "scratch", 2, warm=False)
    assert cal is not None and (cal.run, cal.together) == (RUN_COST, 1)
    assert 0 < cal.step < 1e-3  # one control step of the 2-joint arm: microseconds
    asked.clear()
    monkeypatch.setattr(module, "QUICK_PLAN", 0.0)
    assert estimate_wall(runs, 2, "compiled").warm and asked == [True, True]


def test_kinds_are_controller_mode_substeps_and_arm_keys(tmp_path: Path) -> None:
    """A grid over a gain or a limit keeps one kind per controller; over the arm's keys or
    the plant substeps, one per value."""
    runs = _runs(tmp_path)
    assert sorted(k[0] for k in cost_groups(runs)) == ["fttpnn", "pid"]
    text = TINY.replace('"actuator.torque_limit" = [200.0, 1000.0]',
                        '"timing.plant_substeps" = [1, 2]\n"arm.gravity" = [[0.0, -9.81, 0.0], '
                        "[0.0, 0.0, -9.81]]")  # fmt: skip
    assert len(cost_groups(_runs(tmp_path, text))) == 2 * 2 * 2


def test_the_announcement_counts_what_is_left_to_run(tmp_path: Path) -> None:
    from fttpnn_pin.study.campaign import announce

    runs = _runs(tmp_path)
    out = tmp_path / "out"
    for run in runs[:3]:
        (out / "runs" / run.id).mkdir(parents=True)
        (out / "runs" / run.id / "summary.json").write_text("{}")
    line = announce(runs, 2, "tiny", yes=True, out=out)
    assert re.search(r"^study tiny: 8 runs, 1,600 control steps, roughly \d+ s for the 5 to "
                     r"run on 2 workers \(\w+ engine, 2 kinds of run timed here once, alone, "
                     r"in [\d.]+ s; "
                     r"less where runs diverge\)$", line), line  # fmt: skip


# --- measured: the estimate against the wall time, through the command ------------------

STUDIES = {
    # a 6-joint arm, FTTP-NN's networks against a PID: 12 runs of 1 s
    "ur5": '[study]\nname = "ur5"\nbase = "ur5"\ncontrollers = ["fttpnn", "pid"]\nseeds = 3\n'
    'duration = 1.0\n[grid]\n"actuator.torque_limit" = [150.0, 1000.0]\n',
    # a 7-joint redundant arm, FTTP-NN against computed torque, a drawn mass: 8 runs of 1 s
    "panda": '[study]\nname = "panda"\nbase = "panda"\ncontrollers = ["fttpnn", "ctc"]\n'
    'seeds = 4\nduration = 1.0\n[random]\n"plant.mass_scale" = { uniform = [0.9, 1.1] }\n',
    # the 2-joint paper arm, three controllers, many short runs (the overhead's share):
    # 180 runs of 0.5 s
    "paper": '[study]\nname = "paper"\nbase = "paper"\ncontrollers = ["fttpnn", "pid", '
    '"robust"]\nseeds = 30\nduration = 0.5\n[grid]\n"timing.control_period" = [5e-5, 1e-4]\n',
}


def _timed_study(tmp_path: Path, text: str) -> tuple[float, float, str]:
    """(the announced estimate [s], the wall time from the announcement to the end [s], the
    line) of ``fttpnn-pin study`` on ``text`` with two workers."""
    path = tmp_path / "study.toml"
    path.write_text(text)
    command = [sys.executable, "-m", "fttpnn_pin", "study", str(path), "--out",
               str(tmp_path / "out"), "--jobs", "2"]  # fmt: skip
    process = subprocess.Popen(command, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL,
                               text=True, env={**os.environ, "COLUMNS": "200"})  # fmt: skip
    assert process.stderr is not None
    announced, line = None, ""
    for text_line in process.stderr:
        if announced is None and " control steps, roughly " in text_line:
            announced, line = time.perf_counter(), text_line.strip()
    assert process.wait(timeout=600) == 0
    ended = time.perf_counter()
    assert announced is not None, "no announcement"
    found = re.search(r"roughly (\d+) (s|min)", line)
    assert found, line
    estimate = float(found.group(1)) * (60 if found.group(2) == "min" else 1)
    return estimate, ended - announced, line


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(STUDIES))
def test_the_estimate_is_within_3x_of_the_wall_time(tmp_path: Path, name: str) -> None:
    """Measured 2026-12-23 on this project's loaded 2-core machine (docs/studies.md): ur5
    9 s announced for 10.1 s, panda 6 s for 7.0 s, paper 12 s for 15.0 s (the previous
    estimate: 1 s, 1 s, 16 s)."""
    estimate, wall, line = _timed_study(tmp_path, STUDIES[name])
    assert wall > 2.0, f"{name}: {wall:.1f} s is too short to time"
    ratio = max(estimate, 0.5) / wall  # 'roughly 0 s' is rounded from below 0.5 s
    assert 1 / 3 <= ratio <= 3, f"{name}: estimated {estimate:g} s, took {wall:.1f} s ({line})"
