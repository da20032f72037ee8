"""How long a study's plan will take, timed on this machine before it starts.

A run's cost depends on the arm (2 joints or 7), the controller (FTTP-NN's networks or a
PID), the engine, and the machine and its load (5x between sessions on this project's
machine). No table of constants holds all of that, so :func:`estimate_wall` times it. The
runs still to run are grouped by what sets the cost of a step (:func:`cost_groups`:
controller, ``timing.mode``, ``timing.plant_substeps``, the grid's or draws' ``arm`` keys),
and one run of each group, cut to :data:`CALIBRATION_STEPS` control steps (its own length
if shorter), is run here: once in this process, which pays what a worker pays once
(loading the arm, the path check, the reference), then warm in as many processes at once
as the study will have workers, forked from this one, each repeating it for
:data:`TIMED_WINDOW` seconds of stepping. So the cores, and whatever else the machine runs,
are shared as the workers will share them (two processes each ran 2x slower than one here,
under other work). Their step cost (the engine's loop time over the steps) and overhead
(prepare, summary, file) give each run's estimate: the overhead, its steps at that cost,
and :data:`POST_FRACTION` of it for the summary of the steps beyond the short run's. The
sum is shared between the workers, never below the longest run; the pool's start
(:data:`POOL_START`), what a worker pays once (the cold run's overhead beyond a warm
one's) and the report (:data:`FINISH_COST`) are added. Where this process cannot fork
(threads, macOS), the short run is timed alone and ``min(workers, cores)`` share the sum.

A plan the table puts under :data:`QUICK_PLAN` (:data:`STEP_COST` and :data:`RUN_COST`
unscaled) is timed by each group's first short run alone, not by warm copies: the warm
copies cost 0.13-0.15 s a group, a share of such a plan worth more than the precision they
add to it (they are what makes a long plan's estimate hold to 3x).

Nothing of this is written: the short runs go to a temporary folder, and the estimate is
only printed (:func:`fttpnn_pin.study.campaign.announce`). A group whose short runs do not
run through (they diverge or are refused), or beyond :data:`MOST_GROUPS` groups or
:data:`CALIBRATION_BUDGET` seconds, is estimated from :data:`STEP_COST` and
:data:`RUN_COST` scaled by how this machine ran the timed groups. Runs that diverge stop
early, so the estimate is an upper bound as far as divergence goes (the gains study: half
its runs diverge), and it holds for the machine as loaded when it was made.
docs/studies.md gives measured figures.
"""

from __future__ import annotations

import dataclasses
import os
import statistics
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..control.registry import CONTROLLERS
from ..limits import is_resource_error, usable_cores
from .expand import StudyRun

__all__ = [
    "CALIBRATION_BUDGET",
    "CALIBRATION_STEPS",
    "FINISH_COST",
    "MOST_GROUPS",
    "PLUGIN_STEP_COST",
    "POOL_START",
    "POST_FRACTION",
    "QUICK_PLAN",
    "RUN_COST",
    "STEP_COST",
    "TIMED_REPEATS",
    "TIMED_WINDOW",
    "Calibration",
    "WallEstimate",
    "calibrate",
    "cost_groups",
    "estimate_wall",
    "pending_runs",
]

CALIBRATION_STEPS = {"compiled": 2000, "python": 300}
"""Control steps of a timed short run, by engine: enough that the loop's logs leave the
caches as a whole run's do (300 steps measured a third faster a step than 2,000 or 200,000
on the compiled engine), few enough that a group costs tens of milliseconds."""
TIMED_WINDOW = 0.1
"""Seconds of stepping a timed copy gathers, repeating its short run (at most
:data:`TIMED_REPEATS` times): one 2-joint short run is 10-25 ms, which a loaded machine's
scheduler can double (single runs' estimates of the gains study ranged 37-69 s)."""
TIMED_REPEATS = 5
CALIBRATION_BUDGET = 2.0
"""Seconds of short runs after which the remaining groups are not timed but scaled."""
MOST_GROUPS = 16
"""Groups timed at most (the ones with the most steps first); the rest are scaled."""
STEP_COST = {"compiled": 6.0e-6, "python": 7.5e-5}
"""A plant substep's wall time [s] by engine, for a group not timed (then scaled by how this
machine ran the timed ones): the 2-joint paper arm's, measured 4.5-7 us compiled under
load (2026-12-18; a 6-joint UR5 takes 20-30 us, a 7-joint Panda 25-30 us)."""
PLUGIN_STEP_COST = 2.0e-5
"""What a plugin's code adds to a step of a group not timed [s]: the workspace PD of
docs/your-controller.md measured 24 us a step against the built-in PID's 6.8 (2026-12-17)."""
RUN_COST = 0.02
"""A run's overhead besides its steps [s] for a group not timed: prepare, summary and file of
a warm worker, 5-30 ms measured (2026-12-18)."""
POST_FRACTION = 0.1
"""The summary's and the reference's cost per step, as a fraction of the loop's: 0.09 on a
10 s paper run, 0.1-0.2 on a 2 s SO-101 run (2026-12-18)."""
POOL_START = 0.1
"""What starting a local pool adds [s]: its workers are forked from the command, the package
and the engine imported already (the figures' import thread starts after them,
:class:`fttpnn_pin.study.campaign.Prefetch`): 0.02 s measured for two (2026-12-24; 1.3-2.0 s
when they were spawned and each imported the package)."""
QUICK_PLAN = 60.0
"""A plan the table puts under this [s] is timed by one cold short run a group, alone (the
module docstring): still this machine's step cost, now, for its arm and controller, without
the warm copies that share the cores as the workers will (0.13-0.15 s a group, 1-2 % of such
a plan: more than the precision they add to it)."""
FINISH_COST = (0.5, 0.3)
"""(fixed, per figure) [s]: ``results.csv``, the figures (one per swept key, and the
distributions) and ``study.md`` after the runs: 1.5 s for the gains study's four figures,
about 3 s for so101's eight, on this project's loaded 2-core machine (2026-12-18)."""


@dataclasses.dataclass(frozen=True)
class Calibration:
    """What one group's timed short run gave.

    Attributes:
        step: wall time of a control step [s] (at the group's plant substeps).
        run: a warm run's overhead besides its steps [s].
        together: how many processes ran it at once when timed (0: not timed, scaled from
            :data:`STEP_COST`).
        once: what a worker pays once more before its first such run [s]: the cold short
            run's overhead beyond a warm one's (the path check, the reference, the arm).
    """

    step: float
    run: float
    together: int
    once: float = 0.0


@dataclasses.dataclass(frozen=True)
class WallEstimate:
    """A plan's estimated wall time and what it rests on.

    Attributes:
        wall: the whole command's wall time from the announcement on [s].
        pending: runs still to run (the others have a ``summary.json``).
        timed: groups timed on a short run here.
        scaled: groups scaled from the table instead.
        took: seconds the short runs took.
        warm: whether they were timed warm on the workers' number of processes (False: a
            quick plan's, once each, alone: :data:`QUICK_PLAN`).
    """

    wall: float
    pending: int
    timed: int
    scaled: int
    took: float
    warm: bool = True

    @property
    def basis(self) -> str:
        """What the announcement says of it, in a few words."""
        if self.pending == 0:
            return "nothing to run"
        if self.timed:
            what = (f"{self.timed} kind{'s' if self.timed > 1 else ''} of run timed here "
                    f"{'' if self.warm else 'once, alone, '}in {self.took:.1f} s")  # fmt: skip
        else:
            what = "from typical step costs"
        if self.scaled and self.timed:
            what += f", {self.scaled} scaled"
        return f"{what}; less where runs diverge"


def pending_runs(runs: Sequence[StudyRun], folder: Path | None) -> list[StudyRun]:
    """The runs of ``runs`` without a ``<folder>/runs/<id>/summary.json`` (all without a
    folder): a cheap look, not the runner's validation — a damaged summary counts as
    finished here, and is redone."""
    if folder is None:
        return list(runs)
    try:
        present = set(os.listdir(folder / "runs"))
    except OSError:
        return list(runs)
    return [
        r
        for r in runs
        if r.id not in present or not (folder / "runs" / r.id / "summary.json").is_file()
    ]


def cost_groups(runs: Sequence[StudyRun]) -> dict[tuple[Any, ...], list[StudyRun]]:
    """``runs`` by what sets the cost of their steps (the module docstring): (controller,
    ``timing.mode``, ``timing.plant_substeps``, the ``arm`` keys' values), each group's runs
    in the plan's order."""
    if not runs:
        return {}
    names = [k for k, _ in (*runs[0].point, *runs[0].drawn)]  # every run's, in this order
    arm = [i for i, k in enumerate(names) if k == "arm" or k.startswith("arm.")]
    timings: dict[int, tuple[str, int]] = {}  # each distinct timing once (as total_steps)
    groups: dict[tuple[Any, ...], list[StudyRun]] = {}
    for run in runs:
        timing = timings.get(id(run.timing))
        if timing is None:
            timing = timings[id(run.timing)] = (run.timing.mode, run.timing.plant_substeps)
        values = (*run.point, *run.drawn)
        key = (run.controller, *timing, tuple(repr(values[i][1]) for i in arm))
        groups.setdefault(key, []).append(run)
    return groups


def _short(run: StudyRun, steps: int) -> Any:
    """``run``'s scenario cut to ``steps`` control steps (its own if it has fewer)."""
    scenario = run.scenario
    timing = scenario.timing
    if timing.steps <= steps:
        return scenario
    return dataclasses.replace(
        scenario, timing=dataclasses.replace(timing, duration=steps * timing.control_period)
    )


def calibrate(
    run: StudyRun, steps: int, folder: Path, processes: int = 1, warm: bool = True
) -> Calibration | None:
    """Time ``run`` cut to ``steps`` control steps in ``folder``: once here (what a worker
    pays once: the arm, the path check, the reference), then warm on ``processes`` processes
    at once, forked from this one (the cores, and whatever else the machine runs, shared as
    the study's workers will share them; here alone where this process cannot fork).
    Without ``warm``, the once alone: its step cost, and :data:`RUN_COST` for a run's
    overhead (the cold run's holds what a worker pays once).

    Returns:
        the warm runs' mean step cost and overhead; None when the run does not run through
        (refused, diverged, or a plugin's error: the study says why).
    """
    from .executors import Task, run_task, start_method

    try:
        scenario = _short(run, steps)
        task = Task("calibration", run.controller, scenario, str(folder / run.id))
        cold = run_task(task)
        if cold["loop_time"] is None:
            return None
        if not warm:
            step = cold["loop_time"] / scenario.timing.steps
            return Calibration(step, RUN_COST, 1, max(0.0, cold["wall_time"] - cold["loop_time"]
                                                      - RUN_COST))  # fmt: skip
        together = processes if processes > 1 and start_method() == "fork" else 1
        records = _forked(task, together) if together > 1 else _repeated(task)
    except Exception as exc:  # whatever the run raises, the study raises again, in its words
        if is_resource_error(exc):
            raise
        return None
    loops = [r["loop_time"] for r in records]
    if not records or any(loop is None for loop in loops):
        return None
    n = scenario.timing.steps
    step = sum(loops) / (n * len(loops))
    overhead = max(0.0, statistics.fmean(r["wall_time"] - r["loop_time"] for r in records))
    once = max(0.0, cold["wall_time"] - cold["loop_time"] - overhead)
    return Calibration(step, overhead, together, once)


def _repeated(task: Any) -> list[dict[str, Any]]:
    """``task`` run warm until its loops took :data:`TIMED_WINDOW` seconds, or
    :data:`TIMED_REPEATS` times: each run's ``wall_time`` and ``loop_time``."""
    from .executors import run_task

    records: list[dict[str, Any]] = []
    looped = 0.0
    while len(records) < TIMED_REPEATS and looped < TIMED_WINDOW:
        record = run_task(task)
        records.append({k: record[k] for k in ("wall_time", "loop_time")})
        if record["loop_time"] is None:
            break
        looped += record["loop_time"]
    return records


def _forked(task: Any, processes: int) -> list[dict[str, Any]]:
    """:func:`_repeated` of ``task`` in ``processes`` forked copies of this process at once,
    each in its own folder; the records of those that ran it."""
    import multiprocessing

    context = multiprocessing.get_context("fork")
    pipes, children = [], []
    go = context.Event()  # all start together: a fork takes longer than a short run may
    try:
        for k in range(processes):
            mine = dataclasses.replace(task, folder=f"{task.folder}-{k}")
            receive, send = context.Pipe(duplex=False)
            child = context.Process(target=_timed_child, args=(mine, send, go, os.getpid()),
                                    daemon=True)  # fmt: skip
            child.start()
            send.close()
            pipes.append(receive)
            children.append(child)
        go.set()
        records = []
        for receive in pipes:
            try:
                record = receive.recv()
            except EOFError:  # the child died: its time is not known
                continue
            if record is not None:
                records.extend(record)
        for child in children:
            child.join(timeout=5.0)
        return records
    finally:  # after Ctrl-C too: no timing copy outlives the estimate
        for child in children:
            if child.is_alive():
                child.kill()
            child.join()
        for receive in pipes:
            receive.close()


def _timed_child(task: Any, send: Any, go: Any, parent: int) -> None:
    """A forked timing copy: wait for ``go``, run ``task`` (:func:`_repeated`), send its
    records (None if it raised), leave."""
    import signal

    from .executors import die_with_parent

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the command's to report
    die_with_parent(parent)
    go.wait(10.0)
    try:
        records: list[dict[str, Any]] | None = _repeated(task)
    except Exception:  # the command's own timed run gave the error's answer already
        records = None
    send.send(records)
    send.close()


def _prior(key: tuple[Any, ...], engine: str, scale: float, overhead: float) -> Calibration:
    controller, _mode, substeps, _arm = key
    step = STEP_COST[engine] * substeps + (PLUGIN_STEP_COST if controller not in CONTROLLERS
                                           else 0.0)  # fmt: skip
    return Calibration(step * scale, overhead, 0)


def _run_cost(steps: int, cal: Calibration, short: int) -> float:
    """A run of ``steps`` control steps [s] (the module docstring)."""
    return cal.run + steps * cal.step + max(0, steps - short) * cal.step * POST_FRACTION


def _steps(members: Sequence[StudyRun]) -> dict[int, int]:
    """Control steps -> how many of ``members`` have that many (each timing counted once)."""
    per: dict[int, int] = {}
    counts: dict[int, int] = {}
    for run in members:
        n = per.get(id(run.timing))
        if n is None:
            n = per[id(run.timing)] = run.timing.steps
        counts[n] = counts.get(n, 0) + 1
    return counts


def estimate_wall(
    runs: Sequence[StudyRun],
    workers: int,
    engine: str,
    folder: Path | None = None,
) -> WallEstimate:
    """The wall time of ``runs`` on ``workers`` local processes (the module docstring).

    Args:
        runs: the plan.
        workers: its worker processes (1 for a remote Dask scheduler: not known yet).
        engine: ``compiled`` or ``python``: the engine the runs will use.
        folder: the results folder: runs with a summary there are not counted, nor timed.

    Returns:
        the estimate; ``wall`` is only printed, never stored.
    """
    todo = pending_runs(runs, folder)
    if not todo:
        return WallEstimate(0.0, 0, 0, 0, 0.0)
    processes = max(1, min(workers, len(todo)))
    short = CALIBRATION_STEPS[engine]
    kinds = cost_groups(todo)
    steps = {key: _steps(members) for key, members in kinds.items()}
    groups = sorted(kinds.items(),
                    key=lambda item: -sum(n * c for n, c in steps[item[0]].items()))  # fmt: skip
    figures = len(runs[0].point) + len(runs[0].drawn) + 1  # one per swept key, distributions

    def wall_of(found: dict[tuple[Any, ...], Calibration]) -> float:
        ratios = [c.step / _prior(k, engine, 1.0, 0.0).step for k, c in found.items()]
        scale = statistics.median(ratios) if ratios else 1.0
        overhead = statistics.median([c.run for c in found.values()]) if found else RUN_COST
        total = longest = 0.0
        for key, _members in groups:
            cal = found.get(key) or _prior(key, engine, scale, overhead)
            for n, count in steps[key].items():
                cost = _run_cost(n, cal, short)
                total, longest = total + count * cost, max(longest, cost)
        # costs timed on ``processes`` at once hold the sharing of the cores already (and so
        # do those scaled from them); timed alone, or not at all, the cores bound the speed-up
        shared = bool(found) and all(c.together == processes for c in found.values())
        parallel = processes if shared else max(1, min(processes, usable_cores()))
        once = max((c.once for c in found.values()), default=0.0)  # every worker, at its start
        start = POOL_START if processes > 1 else 0.0  # one worker: the command's own process
        return (max(total / parallel, longest) + start + once + FINISH_COST[0]
                + FINISH_COST[1] * figures)  # fmt: skip

    warm = wall_of({}) >= QUICK_PLAN  # the table's word, unscaled
    found: dict[tuple[Any, ...], Calibration] = {}
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="fttpnn-estimate-") as scratch:
        for key, members in groups[:MOST_GROUPS]:
            picks = dict.fromkeys([members[0], members[len(members) // 2], members[-1]])
            for run in picks:  # first, middle, last: one of them may run through
                if time.perf_counter() - started > CALIBRATION_BUDGET:
                    break  # a refused run can take seconds (its checks): the rest is scaled
                cal = calibrate(run, short, Path(scratch), processes, warm)
                if cal is not None:
                    found[key] = cal
                    break
    took = time.perf_counter() - started
    return WallEstimate(wall_of(found), len(todo), len(found), len(groups) - len(found), took,
                        warm)  # fmt: skip
