"""The runner every plan of runs goes through, resumably, and ``fttpnn-pin study`` on it.

:func:`run_runs` is the general runner: given runs (anything with an id, a controller, a
scenario hash and a scenario: :class:`PlannedRun`) and a ``runs/`` folder, it keeps every run
whose files there validate, takes finished runs from an earlier folder (hard links, no copy)
when asked, runs the others on an executor with one progress printer, and writes each run's
``wall.json`` as it finishes (``wall_time``: the whole task's [s]; ``loop_time``: the
engine's stepping alone, None for a run that did not finish: a benchmark's floor). A study
(:func:`run_study`) and the paper's reproduction (:func:`fttpnn_pin.paper.reproduce`) both
run through it; the latter writes into a :func:`resumable_stage`.


Into ``DIR``: ``study.json`` (the expanded plan and the package version, first),
``runs/<id>/summary.json`` for every run (``run.npz`` too with ``keep_runs``), then
``results.csv`` (:mod:`fttpnn_pin.study.study_table`), the figures
(:mod:`fttpnn_pin.viz.study_figures`) and ``study.md``. A run whose ``summary.json``
validates (:func:`summary_problem`: its id, its scenario hash, every key its status requires)
is finished: a rerun — after an interruption, or with more seeds — runs only the others, and
says how many, and how many of them it redoes because their file was damaged or another's.
:func:`announce` says how large a plan is before it starts, and refuses a very large one
without ``--yes``. The folder is the package's (checked as every results folder is)
and is written in place, not staged, so that finished runs survive an interruption; the
table and the report are written atomically at the end.
"""

from __future__ import annotations

import contextlib
import functools
import importlib
import json
import os
import shutil
import sys
import threading
import time
import types
import typing
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, TextIO, TypeVar

from .._version import __version__
from ..errors import ConfigError, FttpnnError
from ..files import (
    KINDS,
    MARKER,
    TEMP_SUFFIX,
    as_written_to,
    atomic_write_text,
    check_output_folder,
    hidden_name,
    json_safe,
    json_text,
    remove_stale_temporaries,
    replace_folder,
    write_marker,
    writing_in_place,
)
from ..limits import is_resource_error, usable_cores
from ..scenario.core import Scenario, scenario_from_dict
from ..sim.metric_defs import label
from ..sim.metrics import Divergence, NullspaceMetrics, RotationMetrics, RunSummary
from ..sim.outcome import funnel_held, held_and_feasible, row_status, wilson_interval
from ..values import type_hints
from .estimate import estimate_wall
from .executors import DaskExecutor, InProcess, LocalPool, Task, start_method
from .expand import StudyRun, expand, scenario_hash, total_steps
from .progress import RunProgress
from .render import Table, to_markdown
from .study_file import StudySpec
from .study_table import pooled_tables, results_csv

__all__ = [
    "LARGE_RUNS",
    "LARGE_WALL",
    "RESUME_SUFFIX",
    "Executed",
    "PlannedRun",
    "Prefetch",
    "StudyOutcome",
    "announce",
    "finished_summary",
    "folder_lock",
    "resumable_stage",
    "run_file_problem",
    "run_runs",
    "run_study",
    "summary_problem",
    "summary_tables",
]

StudyOutcome = dict[str, Any]


LARGE_RUNS = 10_000
"""Plans of more runs than this ask for ``--yes`` (:func:`announce`)."""
LARGE_WALL = 3600.0
"""Plans estimated to take longer than this [s] ask for ``--yes`` (:func:`announce`)."""
_TASK_KEYS: dict[str, Any] = {
    **typing.get_type_hints(RotationMetrics),
    **typing.get_type_hints(NullspaceMetrics),
}
"""Summary keys only some tasks have (a pose's orientation error, a redundant arm's drift):
checked when present, required of none."""
_STATUS_HINTS: dict[str, dict[str, Any]] = {
    # ok: every key RunSummary declares (required or not: this version writes them all),
    # except those of some tasks only
    "ok": {**{k: v for k, v in typing.get_type_hints(RunSummary).items() if k not in _TASK_KEYS},
           "diverged": None, "failed": None},
    # diverged: the fields of sim.metrics.scenario_divergence, which has no type of its own
    "diverged": {"controller": str, "control_period": float, "plant_substeps": int,
                 "duration": float, "preset_time": float, "diverged": Divergence,
                 "failed": None},
    "failed": {"controller": str, "diverged": None, "failed": str},
}  # fmt: skip
"""The keys a summary of each status must hold, with their types."""


def _conforms(value: Any, hint: Any) -> bool:
    """Whether a JSON value has the form ``hint`` (a summary type's annotation) describes."""
    if hint is None or hint is type(None):
        return value is None
    if hint is Any:
        return True
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        return any(_conforms(value, a) for a in args)
    if origin is typing.Literal:
        return value in args
    if origin is list:
        return isinstance(value, list) and all(_conforms(v, args[0]) for v in value)
    if typing.is_typeddict(hint):
        fields = type_hints(hint)
        return (
            isinstance(value, dict)
            and set(fields) <= set(value)
            and all(_conforms(value[k], h) for k, h in fields.items())
        )
    if hint is float:  # JSON writes 10.0 as 10.0, but a hand-written 10 is a number too
        return isinstance(value, int | float) and not isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, hint)


class PlannedRun(Protocol):
    """What the runner needs of a run (a study's :class:`~fttpnn_pin.study.expand.StudyRun`
    has it, and so does a run of the paper's plan)."""

    @property
    def id(self) -> str:
        """Its folder's name under ``runs/``."""
        ...

    @property
    def controller(self) -> str:
        """The controller's registry name."""
        ...

    @property
    def scenario_hash(self) -> str:
        """:func:`~fttpnn_pin.study.expand.scenario_hash` of its scenario."""
        ...

    @property
    def scenario(self) -> Scenario:
        """Its scenario (built only for a run that runs)."""
        ...


R = TypeVar("R", bound=PlannedRun)


def summary_problem(
    summary: Any, run: PlannedRun, expect: Mapping[str, Any] | None = None
) -> str | None:
    """Why ``summary`` is not ``run``'s finished summary, or None when it is.

    It must be a JSON object with ``run``'s id, scenario hash and controller (and the
    entries of ``expect``, e.g. the paper run's spec), and every key its status requires, of
    its type: for an ``ok`` run every key of :class:`~fttpnn_pin.sim.metrics.RunSummary` (a
    summary written before a key was added lacks it and is redone: docs/studies.md).
    """
    if not isinstance(summary, dict):
        return "not a JSON object"
    wanted = {"id": run.id, "scenario_hash": run.scenario_hash, "controller": run.controller,
              **(expect or {})}  # fmt: skip
    for key, want in wanted.items():
        if summary.get(key) != want:
            return f"{key} is {summary.get(key)!r}, not {want!r}"
    status = row_status(summary)
    for key, hint in _STATUS_HINTS[status].items():
        if key not in summary:
            return f"{status} but no {key}"
        if not _conforms(summary[key], hint):
            return f"{key} = {summary[key]!r} is not {hint}"
    for key, hint in _TASK_KEYS.items():
        if key in summary and not _conforms(summary[key], hint):
            return f"{key} = {summary[key]!r} is not {hint}"
    return None


def finished_summary(
    folder: Path, run: PlannedRun, expect: Mapping[str, Any] | None = None
) -> tuple[dict[str, Any] | None, str | None]:
    """(``run``'s finished summary in ``folder`` or None, why the file there is not it).

    No file: (None, None), a run still to do. A file that does not validate
    (:func:`summary_problem`: damaged, foreign, of an older version, or a folder): (None, the
    reason), a run to redo.
    """
    path = folder / "summary.json"
    if not path.exists() and not path.is_symlink():
        return None, None
    try:
        summary = json.loads(path.read_text())
        problem = summary_problem(summary, run, expect)
    except (OSError, ValueError, RecursionError) as exc:  # a folder, not JSON, nested too deep
        if is_resource_error(exc):  # too many open files says nothing of the file
            raise
        return None, f"unreadable ({type(exc).__name__})"
    return (None, problem) if problem else (summary, None)


def run_file_problem(path: Path, run: PlannedRun | None = None) -> str | None:
    """Why ``path`` is not a kept run's ``run.npz`` (``run``'s, when given), or None when it
    is one: a regular file that :func:`fttpnn_pin.sim.results.load_run` loads — every
    check it makes (the zip, each member's header, the meta, the layout), and every stored
    array read, each member's CRC with it: a file that passes here is one the figures and
    ``replay`` can read — and, with ``run``, whose meta names ``run``'s controller and holds a
    scenario of ``run``'s scenario hash (another run's file beside this run's summary is
    redone, as a foreign summary is). Whatever the damage (a flipped byte, a meta nested
    past Python's stack, a truncated file), the answer is a reason, never an exception:
    only the machine's limits (out of memory, too many open files) are raised, since they
    say nothing of the file.
    """
    from ..sim.results import load_run

    if path.is_symlink() or not path.is_file():
        return "no run.npz"
    try:
        meta = load_run(path).meta
    except Exception as exc:  # the damage decides what comes up (listed in the docstring)
        if is_resource_error(exc):
            raise
        return f"run.npz does not load ({_first_words(exc)})"
    return None if run is None else _run_file_owner(meta, run)


def _first_words(exc: BaseException) -> str:
    """An exception's type and the start of its message, for a resume line's reasons."""
    text = str(exc).split(": ", 1)[-1] if isinstance(exc, FttpnnError) else str(exc)
    return f"{type(exc).__name__}: {text[:120]}" if text else type(exc).__name__


def _run_file_owner(meta: Any, run: PlannedRun) -> str | None:
    """Why a run file's meta is not ``run``'s (its controller and its scenario's hash)."""
    if not isinstance(meta, dict):
        return "run.npz holds no meta"
    if meta.get("controller") != run.controller:
        return f"run.npz is of controller {meta.get('controller')!r}, not {run.controller!r}"
    try:
        digits = scenario_hash(scenario_from_dict(meta["scenario"]))
    except (KeyError, TypeError, ValueError, RecursionError, FttpnnError):
        return "run.npz holds no scenario that reads"
    if digits != run.scenario_hash:
        return f"run.npz is another run's (scenario hash {digits}, not {run.scenario_hash})"
    return None


def announce(
    runs: Sequence[StudyRun], workers: int, name: str, yes: bool, out: Path | None = None
) -> str:
    """The plan's announcement: its runs, control steps and a wall time on ``workers``, timed
    here on a short run of each kind (:func:`~fttpnn_pin.study.estimate.estimate_wall`; the
    runs with a summary in ``out`` are not counted).

    Raises:
        ConfigError: more than :data:`LARGE_RUNS` runs or :data:`LARGE_WALL` estimated,
            without ``yes``: one line with the count, the estimate and ``--yes``.
    """
    from ..sim.engine import native_module

    engine = "compiled" if native_module()[0] is not None else "python"
    estimate = estimate_wall(runs, workers, engine, out)
    wall = estimate.wall
    steps = total_steps(runs)[0]  # each distinct timing once: a scenario built per kind only
    still = f" for the {estimate.pending:,} to run" if estimate.pending < len(runs) else ""
    line = (f"{len(runs):,} runs, {steps:,} control steps, roughly {_duration(wall)}{still} "
            f"on {workers} worker{'s' if workers > 1 else ''} ({engine} engine, "
            f"{estimate.basis})")  # fmt: skip
    if not yes and (len(runs) > LARGE_RUNS or wall > LARGE_WALL):
        raise ConfigError(
            f"study {name}: {line}, more than {LARGE_RUNS:,} runs or an estimated "
            f"{_duration(LARGE_WALL)}; pass --yes to run it, or shrink [grid] or study.seeds",
            key="yes",
        )
    return f"study {name}: {line}"


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    return f"{seconds / 60:.0f} min" if seconds < 7200 else f"{seconds / 3600:.1f} h"


def _plan(spec: StudySpec, runs: Sequence[StudyRun]) -> dict[str, Any]:
    return {
        "name": spec.name,
        "version": __version__,
        "base": spec.base_name,
        "controllers": list(spec.controllers),
        "seeds": spec.seeds,
        "seed": spec.seed,
        "grid": [[k, list(v)] for k, v in spec.grid],
        "random": [[k, {d.kind: list(d.values)}] for k, d in spec.random],
        "study_file": spec.source,
        "runs": [
            {
                "id": r.id,
                "controller": r.controller,
                "point": dict(r.point),
                "repetition": r.repetition,
                "drawn": dict(r.drawn),
                "seed": r.seed,
            }
            for r in runs
        ],
    }


def summary_tables(runs: Sequence[StudyRun], summaries: dict[str, dict[str, Any]]) -> Table:
    """Per grid point and controller: runs, their fates, the funnel-held rate with its 95 %
    Wilson interval, the rate of runs that held the funnel AND were feasible on a real arm
    (:func:`fttpnn_pin.sim.outcome.held_and_feasible`) with its own, and medians of the error
    after T and of the commanded torque peak."""
    import numpy as np

    groups: dict[tuple[Any, ...], list[StudyRun]] = {}
    for run in runs:
        groups.setdefault((tuple(run.point), run.controller), []).append(run)
    keys = [k for k, _ in runs[0].point] if runs else []
    headers = (*keys, "controller", "runs", "ok", "diverged", "failed", "funnel held",
               "95 % interval", "held and feasible", "95 % interval (feasible)",
               f"median {label('max_error_norm_after_T')}",
               f"median {label('peak_torque_cmd')}")  # fmt: skip
    rows = []
    for (point, controller), members in groups.items():
        states = [row_status(summaries[r.id]) for r in members]
        held = sum(funnel_held(summaries[r.id]) for r in members)
        low, high = wilson_interval(held, len(members))
        verdicts = [held_and_feasible(summaries[r.id]) for r in members]
        real = verdicts.count(True)  # an unknown verdict (an older summary) is not a success
        unknown = verdicts.count(None)
        real_low, real_high = wilson_interval(real, len(members))
        ok = [summaries[r.id] for r in members if row_status(summaries[r.id]) == "ok"]

        def median(key: str, found: list[dict[str, Any]] = ok) -> str:
            values = [s[key] for s in found if s.get(key) is not None]
            return f"{float(np.median(values)):.4g}" if values else "-"

        rows.append((
            *(f"{v}" for _, v in point), controller, str(len(members)), str(states.count("ok")),
            str(states.count("diverged")), str(states.count("failed")),
            f"{held}/{len(members)} ({100 * held / len(members):.3g} %)",
            f"[{100 * low:.3g}, {100 * high:.3g}] %",
            f"{real}/{len(members)} ({100 * real / len(members):.3g} %)"
            + (f", {unknown} ?" if unknown else ""),
            f"[{100 * real_low:.3g}, {100 * real_high:.3g}] %", median("max_error_norm_after_T"),
            median("peak_torque_cmd"),
        ))  # fmt: skip
    note = (
        "funnel held: the run ended and its error never left (13); the interval is Wilson's "
        "95 % score interval. held and feasible: the funnel held and a real arm could have "
        "performed the run (within the URDF's limits, no torque chatter: summary.json's "
        "feasible); a trailing 'k ?' counts k runs whose summary predates that verdict, "
        "not counted as feasible. Medians over the runs that ended."
    )
    return Table("Funnel held, per grid point and controller", headers, tuple(rows), note)


@dataclass
class Executed:
    """What :func:`run_runs` did.

    Attributes:
        summaries: run id -> its summary, for every run (those finished earlier too).
        walls: run id -> wall time [s] (from its ``wall.json`` for one finished earlier; None
            where unknown).
        ran: the ids of the runs this call ran, in the plan's order.
        taken: how many finished runs came from the earlier folder.
        redone: how many were run again because their files did not validate.
        wall: this call's wall time [s].
    """

    summaries: dict[str, dict[str, Any]]
    walls: dict[str, float | None]
    ran: list[str]
    taken: int = 0
    redone: int = 0
    wall: float = 0.0
    reasons: dict[str, str] = field(default_factory=dict)


def _nothing(run: Any) -> dict[str, Any]:
    return {}


def run_runs(
    runs: Sequence[R],
    runs_dir: Path,
    executor: InProcess | LocalPool | DaskExecutor,
    *,
    title: str,
    stream: TextIO,
    keep: Callable[[R], bool] = lambda run: False,
    label: Callable[[R], str] = lambda run: run.id,
    attach: Callable[[R], dict[str, Any]] = _nothing,
    reduce: bool = False,
    redo_failed: bool = False,
    earlier: Path | None = None,
    started_workers: Callable[[], None] = lambda: None,
    more: Callable[[], Sequence[R]] | None = None,
    plan: int | None = None,
    on_summary: Callable[[str, dict[str, Any]], None] | None = None,
) -> Executed:
    """Run every unfinished run of ``runs`` into ``runs_dir/<id>/``: the one runner.

    A run is finished when its ``summary.json`` validates (:func:`summary_problem`, with the
    entries ``attach`` adds) and, if ``keep``, its ``run.npz`` is there
    (:func:`run_file_problem`); one that is not is cleared and run again. With ``earlier``
    (the ``runs/`` folder of a previous result), a run finished there and not here is taken
    from it by hard links (a copy where links cannot be made), not rerun.

    Args:
        runs: the plan, in its order (the progress and the returned ids follow it).
        runs_dir: where each run's folder goes (absolute: a Dask worker may run elsewhere).
        executor: where the runs execute (started here, and only when a run is to be run).
        title: the head of the announcement line (``study NAME``, ``reproduce``).
        stream: progress.
        keep: whether a run keeps its ``run.npz``.
        label: a run's name in its progress line.
        attach: more summary entries of a run (checked again when it resumes).
        reduce: add :func:`~fttpnn_pin.study.measure.reduce_run`'s ``extra`` to the summaries.
        redo_failed: run again a run whose summary says it failed (a study keeps it: it is a
            result; the paper's reproduction needs every run).
        earlier: a previous result's ``runs/`` folder to take finished runs from.
        started_workers: called once the executor's workers are started (not at all when
            nothing is to be run): a thread the caller starts goes there, after the fork
            (:func:`~fttpnn_pin.study.executors.start_method` forks from one thread only).
        more: the rest of the plan, in parts made while the first runs run (a tune's next
            trial, asked of Optuna while the workers run the trials asked before it:
            :data:`~fttpnn_pin.study.executors.More`); each part's runs are checked as
            ``runs`` are, a run already in the plan is not run twice, and the announcement
            gives the plan's count (``plan``) instead of what was finished earlier.
        plan: the runs ``runs`` and ``more`` will make in all (None: ``len(runs)``).
        on_summary: called in this process with each run's id and summary as the summary
            comes in (a tune tells a trial whose runs are in while others run); not for a
            run finished earlier (its summary is in the result).

    Returns:
        the summaries and wall times of every run, and what was run, taken and redone.
    """
    started = time.perf_counter()
    runs_dir = runs_dir.resolve()
    out = Executed({}, {}, [])

    def finished(folder: Path, run: R) -> tuple[dict[str, Any] | None, str | None]:
        found, problem = finished_summary(folder, run, attach(run))
        if found is not None and redo_failed and found.get("failed"):
            return None, f"failed: {found['failed']}"
        if found is not None and keep(run) and row_status(found) == "ok":
            problem = run_file_problem(folder / "run.npz", run)
            found = None if problem else found
        return found, problem

    by_id: dict[str, R] = {}  # the plan so far, in its order
    todo: list[R] = []

    def check(part: Sequence[R]) -> list[R]:
        """The runs of ``part`` new to the plan and not finished: the ones to run."""
        mine = []
        for run in part:
            if run.id in by_id:
                continue
            by_id[run.id] = run
            folder = runs_dir / run.id
            found, problem = finished(folder, run)
            if found is None and earlier is not None and (earlier / run.id).is_dir():
                there, _ = finished(earlier / run.id, run)
                if there is not None:
                    _take(earlier / run.id, folder)
                    found, problem = there, None
                    out.taken += 1
            if problem is not None:  # damaged, foreign or failed: cleared, to write afresh
                out.redone += 1
                out.reasons[run.id] = problem
                _clear(folder / "summary.json")
            elif found is not None:
                out.summaries[run.id] = found
                continue
            mine.append(run)
        todo.extend(mine)
        return mine

    first = check(runs)
    count = len(by_id) if plan is None else max(plan, len(by_id))
    finished_earlier = (
        f"{len(by_id) - len(first)} finished earlier, {len(first)} to run"
        if more is None
        else "run as they are made"
    )
    print(
        f"{title}: {count} runs, {finished_earlier} on {executor.description}"
        + (f"; {out.redone} redone ({_why(out.reasons)})" if out.redone else ""),
        file=stream, flush=True,
    )  # fmt: skip
    if first or more is not None:  # the workers start while the tasks are made; none for a
        executor.start()  # plan with nothing to run
        started_workers()
    progress = RunProgress(count, stream, done=len(by_id) - len(first))

    def done(record: dict[str, Any]) -> None:
        run = by_id[record["id"]]
        # as its summary.json reads back (a non-finite number is null there), so that a
        # table of runs run now and one of runs finished earlier write it alike
        out.summaries[run.id] = json_safe(record["summary"])
        wall = out.walls[run.id] = record["wall_time"]
        if wall is not None:
            times = {"wall_time": wall, "loop_time": record.get("loop_time")}  # the engine's
            atomic_write_text(runs_dir / run.id / "wall.json", json_text(times))
        progress(label(run), record["summary"], wall)
        if on_summary is not None:
            on_summary(run.id, out.summaries[run.id])

    def tasks(part: Sequence[R]) -> list[Task]:
        return [
            Task(r.id, r.controller, r.scenario, str(runs_dir / r.id), keep(r),
                 reduce, attach={"scenario_hash": r.scenario_hash, **attach(r)})
            for r in part
        ]  # fmt: skip

    def more_tasks() -> list[Task]:
        """The next part of the plan with a run to run (its finished runs counted)."""
        assert more is not None
        while part := more():
            before = len(by_id)
            mine = check(part)
            progress.skip(len(by_id) - before - len(mine))
            if mine:
                return tasks(mine)
        return []

    try:
        executor.run(tasks(first), done, more_tasks if more is not None else None, count)
    finally:
        progress.close()
    for run in by_id.values():  # the wall times of runs finished earlier: from their files
        out.walls.setdefault(run.id, _wall_of(runs_dir / run.id))
    out.ran = [r.id for r in todo]
    out.wall = time.perf_counter() - started
    return out


def _why(reasons: Mapping[str, str]) -> str:
    """What the redone runs were, in the resume line's words."""
    kinds = (
        ["damaged or foreign summary"]
        if any(not r.startswith(("failed", "no run.npz", "run.npz")) for r in reasons.values())
        else []
    )
    kinds += ["failed"] if any(r.startswith("failed") for r in reasons.values()) else []
    kinds += (
        ["run.npz missing, damaged or another run's"]
        if any(r.startswith(("no run.npz", "run.npz")) for r in reasons.values())
        else []
    )
    return "; ".join(kinds)


def _take(source: Path, target: Path) -> None:
    """Put a finished run's files from ``source`` into ``target`` (hard links: instant and no
    space, the files are never written in place; a copy across file systems)."""
    target.mkdir(parents=True, exist_ok=True)
    for name in ("run.npz", "wall.json", "summary.json"):  # the summary last: it finishes it
        path = source / name
        if not path.is_file() or path.is_symlink():
            continue
        temporary = target / f".{name}{TEMP_SUFFIX}"
        temporary.unlink(missing_ok=True)
        try:
            os.link(path, temporary)
        except OSError:
            shutil.copyfile(path, temporary)
        os.replace(temporary, target / name)


RESUME_SUFFIX = ".fttpnn-resume"
"""Suffix of the hidden folder beside a results folder that :func:`resumable_stage` writes."""


@contextlib.contextmanager
def resumable_stage(target: Path, command: str, kind: str) -> Iterator[Path]:
    """Write a results folder under a hidden name beside ``target`` that outlives a failure,
    then move it into place whole.

    The stage is ``.<name>.fttpnn-resume`` beside ``target``: created (with a marker of
    ``kind`` and no manifest) or, when an earlier attempt failed or was interrupted, taken up
    again — it must be the package's, of ``kind``, holding only the kind's files
    (:func:`~fttpnn_pin.files.check_output_folder`), and not being written by another
    command (a lock on the folder). On success the stage gets its marker with the manifest
    and replaces ``target`` whole; on any exception ``target`` is untouched and the stage
    stays, so that a rerun resumes from it. So a failed or interrupted command leaves an
    earlier ``target`` as it was, and a rerun redoes only what is missing.

    Raises:
        ConfigError: the stage is not the package's or of another kind, or another command
            writes it now.
    """
    final = target.resolve()
    stage = final.parent / f".{hidden_name(final.name)}{RESUME_SUFFIX}"
    check_output_folder(target, "--out", kind)
    if stage.exists() or stage.is_symlink():
        check_output_folder(stage, "--out", kind)  # ours, of this kind, only its files
    final.parent.mkdir(parents=True, exist_ok=True)
    stage.mkdir(exist_ok=True)
    with folder_lock(stage, target), writing_in_place(stage):
        remove_stale_temporaries(stage)  # what a killed save left (a rerun's own files stay)
        write_marker(stage, command, kind)  # by the kind's rule until it is finished
        try:
            yield stage
        except OSError as exc:  # a full disk names the file under --out, not the stage
            named = as_written_to(exc, stage, final)
            if named is exc:
                raise
            raise named from None
        files = sorted(
            path.relative_to(stage).as_posix()
            for path in stage.rglob("*")
            if path.is_file() and path.name != MARKER
        )
        write_marker(stage, command, kind, files)
        if final.is_dir():
            check_output_folder(target, "--out", kind)  # something may have been put there
        replace_folder(stage, final)


_HELD: dict[Path, int] = {}
"""Folders whose lock this process holds -> how many blocks hold it (``study``'s command
line and its :func:`run_study` both do)."""


@contextlib.contextmanager
def folder_lock(folder: Path, shown: Path | str, option: str = "--out") -> Iterator[Path]:
    """Hold an exclusive lock on ``folder`` (created if absent) while the block runs: two
    commands must not write one results folder, or one stage, at once.

    The lock is the operating system's (``flock``): released when this process ends,
    however it ends; a rerun after a crash finds it free. It is re-entrant in one process. A
    folder this call created is removed again if the block fails while it is still empty.

    Args:
        folder: the folder to lock.
        shown: the path the user gave, for the message.
        option: the option that gave it.

    Yields:
        ``folder``.

    Raises:
        ConfigError: another process holds the lock: one line with its pid (Linux: from
            ``/proc/locks``) and the fix.
    """
    key = folder.resolve()
    if key in _HELD:
        _HELD[key] += 1
        try:
            yield folder
        finally:
            _HELD[key] -= 1
        return
    created = not folder.exists()
    folder.mkdir(parents=True, exist_ok=True)
    try:
        with _flock(folder, shown, option):
            _HELD[key] = 1
            try:
                yield folder
            finally:
                del _HELD[key]
    except BaseException:
        if created:
            with contextlib.suppress(OSError):  # only while empty: nothing of a run is lost
                folder.rmdir()
        raise


@contextlib.contextmanager
def _flock(folder: Path, shown: Path | str, option: str) -> Iterator[None]:
    try:
        import fcntl
    except ImportError:  # no POSIX locks (Windows): one command at a time is the user's care
        yield
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ConfigError(
                f"{option} {shown} is in use by another fttpnn-pin command"
                f"{_lock_holder(fd)}; wait for it to end, or choose another folder"
            ) from None
        except OSError:  # a file system without locks (ENOLCK: some NFS): as on Windows
            pass
        yield
    finally:
        os.close(fd)


def _lock_holder(fd: int) -> str:
    """`` (pid N)`` of the process whose ``flock`` holds ``fd``'s folder (``/proc/locks``:
    ``1: FLOCK  ADVISORY  WRITE <pid> <major>:<minor>:<inode> 0 EOF``), or nothing."""
    found = os.fstat(fd)
    where = f"{os.major(found.st_dev):02x}:{os.minor(found.st_dev):02x}:{found.st_ino}"
    try:
        lines = Path("/proc/locks").read_text().splitlines()
    except OSError:  # not Linux
        return ""
    for line in lines:
        fields = line.split()
        if "FLOCK" in fields and where in fields and "->" not in fields:  # not a waiter
            pid = fields[fields.index(where) - 1]
            if pid.isdigit() and int(pid) != os.getpid():
                return f" (pid {pid})"
    return ""


def run_study(
    spec: StudySpec,
    out: Path,
    executor: InProcess | LocalPool | DaskExecutor,
    keep_runs: bool = False,
    stream: TextIO | None = None,
    runs: Sequence[StudyRun] | None = None,
) -> StudyOutcome:
    """Run every unfinished run of ``spec`` into ``out`` and write the table and the report.

    Args:
        spec: the checked study (:func:`fttpnn_pin.study.study_file.load_study`).
        out: the results folder (refused before anything runs if it is not the package's).
        executor: where the runs execute (started here, and only when a run is to be run).
        keep_runs: also keep every run's ``run.npz``.
        stream: progress (default: stderr at call time).
        runs: ``expand(spec)``, when the caller has it already (a large plan expands once).

    Returns:
        ``runs``, ``ran``, ``skipped`` counts, ``wall`` [s], ``status`` counts and
        ``summaries`` (run id -> what its ``summary.json`` holds, as JSON reads it back,
        for every run with one: those run now and those finished earlier).
    """
    stream = sys.stderr if stream is None else stream
    started = time.perf_counter()
    runs = expand(spec) if runs is None else runs
    target = check_output_folder(out, "--out", KINDS["study"])  # its kind, its files only
    with folder_lock(target, out), writing_in_place(target):  # no other command writes it
        check_output_folder(out, "--out", KINDS["study"])  # again, now that it is ours alone
        remove_stale_temporaries(target)  # what a save killed outright left
        return _write_study(spec, target, executor, keep_runs, stream, runs, started)


def _prefetch(module: str) -> None:
    """Import ``module`` now, in a thread, and draw a first figure (:func:`~fttpnn_pin.viz.
    style.warm_up`), or leave it: a failed import fails again, with its error, where the
    module is used (a thread's traceback would be a second message)."""
    with contextlib.suppress(Exception):
        importlib.import_module(module)
        importlib.import_module("fttpnn_pin.viz.style").warm_up()


class Prefetch:
    """An import — the figures' Matplotlib, ~1 s — and a first figure drawn, made in a thread
    while other processes run the runs: serial time turned into time shared with them.

    :meth:`start` goes in ``run_runs(started_workers=...)``: a thread alive when the workers
    start makes them spawned, not forked (each importing the package anew, 1-2.5 s, on the
    cores the runs need). It starts the thread once however often it is called (a tune calls
    the runner a batch at a time), and never for runs in this process (there the import
    would only take their core). :meth:`join` waits for a started one, before the figures;
    a failed import fails again there, with its error.

    Args:
        executor: where the runs run.
        module: the module to import (None: none, no figures will be drawn).
    """

    def __init__(self, executor: InProcess | LocalPool | DaskExecutor, module: str | None) -> None:
        self._thread = (
            None
            if module is None or isinstance(executor, InProcess)
            else threading.Thread(target=_prefetch, args=(module,), daemon=True)
        )

    def start(self) -> None:
        """Start the import, if it is to be made and has not started."""
        if self._thread is not None and self._thread.ident is None:
            self._thread.start()

    def join(self) -> None:
        """Wait for the import, if it started."""
        if self._thread is not None and self._thread.ident is not None:
            self._thread.join()


def _write_study(
    spec: StudySpec,
    target: Path,
    executor: InProcess | LocalPool | DaskExecutor,
    keep_runs: bool,
    stream: TextIO,
    runs: Sequence[StudyRun],
    started: float,
) -> StudyOutcome:
    """:func:`run_study` in its locked folder."""
    write_marker(target, "fttpnn-pin study", KINDS["study"])  # no manifest: the study rule
    atomic_write_text(target / "study.json", json_text(_plan(spec, runs)))
    drawing = Prefetch(executor, "fttpnn_pin.viz.study_figures")
    executed = run_runs(
        runs, target / "runs", executor, title=f"study {spec.name}", stream=stream,
        keep=lambda run: keep_runs, label=lambda run: f"{run.id} {run.controller} "
        f"{_describe(run)}".rstrip(),
        started_workers=drawing.start,
    )  # fmt: skip
    summaries, walls, todo, ran_wall = (executed.summaries, executed.walls, executed.ran,
                                        time.perf_counter() - started)  # fmt: skip
    atomic_write_text(target / "results.csv", results_csv(runs, summaries, walls))
    drawing.join()  # a failed import fails again, with its error, in _figures
    figures = _figures(spec, runs, summaries, target)
    table = summary_tables(runs, summaries)
    counts = {k: sum(row_status(s) == k for s in summaries.values())
              for k in ("ok", "diverged", "failed")}  # fmt: skip
    report = _report(spec, runs, table, figures, executor.description, len(todo), ran_wall,
                     counts, pooled_tables(runs, summaries))  # fmt: skip
    atomic_write_text(target / "study.md", report)
    wall = time.perf_counter() - started
    print(f"study {spec.name}: {len(todo)} runs in {ran_wall:.1f} s "
          f"({counts['ok']} ok, {counts['diverged']} diverged, {counts['failed']} failed); "
          f"{target / 'results.csv'}, {target / 'study.md'}", file=stream, flush=True)  # fmt: skip
    return {"runs": len(runs), "ran": len(todo), "skipped": len(runs) - len(todo),
            "wall": wall, "status": counts,
            "summaries": summaries}  # fmt: skip


def _clear(path: Path) -> None:
    """Remove what stands where a run's summary.json goes: a file, a link, an empty folder
    (one with content is not ours to remove: the folder check refuses it first)."""
    if path.is_dir() and not path.is_symlink():
        path.rmdir()
    else:
        path.unlink(missing_ok=True)


def _describe(run: StudyRun) -> str:
    """A run's grid point and repetition, for its progress line."""
    point = ", ".join(f"{k}={v}" for k, v in run.point)
    return f"({point}{', ' if point else ''}repetition {run.repetition})"


def _wall_of(folder: Path) -> float | None:
    try:
        value = json.loads((folder / "wall.json").read_text()).get("wall_time")
    except (OSError, ValueError, AttributeError):
        return None
    return float(value) if isinstance(value, (int, float)) else None


def _figures(
    spec: StudySpec, runs: Sequence[StudyRun], summaries: dict[str, dict[str, Any]], out: Path
) -> list[tuple[str, str]]:
    """Write the study's figures into ``out``: (file name, caption)."""
    from ..viz.study_figures import plot_distributions, plot_held_rate

    jobs: list[tuple[str, str, Callable[[], Any]]] = []
    swept = [k for k, _ in spec.grid] + [k for k, _ in spec.random]
    for k, key in enumerate(swept):
        jobs.append((f"held_{k + 1}_{key.replace('.', '_')}.png",
                     f"funnel held against {key}, per controller (95 % intervals)",
                     functools.partial(plot_held_rate, runs, summaries, key)))  # fmt: skip
    jobs.append(("distributions.png", "distributions of the error after T and the peak torque",
                 functools.partial(plot_distributions, runs, summaries)))  # fmt: skip
    _draw_all([(out / name, draw) for name, _caption, draw in jobs])
    return [(name, caption) for name, caption, _draw in jobs]


def _draw_all(jobs: Sequence[tuple[Path, Callable[[], Any]]]) -> None:
    """Draw and save each ``(path, draw)`` figure, the first ones in forked copies of this
    process while it draws the last (a figure is 0.15-0.35 s of Matplotlib on one core; a
    study's report waits for all of them). Forked only as the pool's workers are
    (:func:`~fttpnn_pin.study.executors.start_method`: Linux, one thread) and with a core to
    spare; a copy that fails is drawn again here, so its error is raised here as it would
    be without copies. Each file is written whole by whoever draws it (``save``)."""
    from ..viz.style import save

    forked: list[tuple[int, Path, Callable[[], Any]]] = []
    if len(jobs) > 1 and usable_cores() > 1 and start_method() == "fork":
        for path, draw in jobs[:-1]:
            pid = os.fork()
            if pid == 0:  # the copy: draw, save, leave without this process's exit handlers
                code = 1
                try:
                    save(draw(), path)
                    code = 0
                finally:
                    os._exit(code)
            forked.append((pid, path, draw))
        jobs = jobs[-1:]
    for path, draw in jobs:
        save(draw(), path)
    for pid, path, draw in forked:
        _pid, status = os.waitpid(pid, 0)
        if not os.WIFEXITED(status) or os.WEXITSTATUS(status) != 0:
            save(draw(), path)  # again here: its error, if it has one, is raised here


def _report(
    spec: StudySpec,
    runs: Sequence[StudyRun],
    table: Table,
    figures: Sequence[tuple[str, str]],
    executor: str,
    ran: int,
    wall: float,
    counts: dict[str, int],
    pooled: Sequence[Table] = (),
) -> str:
    grid = ", ".join(f"`{k}` in {list(v)}" for k, v in spec.grid) or "none"
    drawn = ", ".join(f"`{k}` ~ {d.kind}{list(d.values)}" for k, d in spec.random) or "none"
    lines = [
        f"# Study: {spec.name}",
        "",
        f"- base scenario: `{spec.base_name}`; controllers: {', '.join(spec.controllers)}",
        f"- grid: {grid}; drawn per repetition: {drawn}; {spec.seeds} repetitions, "
        f"study seed {spec.seed}",
        f"- {len(runs)} runs ({counts['ok']} ok, {counts['diverged']} diverged, "
        f"{counts['failed']} failed); this invocation ran {ran} of them on {executor} in "
        f"{wall:.1f} s (fttpnn-pin {__version__})",
        "- every run: `results.csv` (one row each), `runs/<id>/summary.json`; the plan: "
        "`study.json`",
        "",
        to_markdown(table, level=2),
        "",
        *(f"{to_markdown(t, level=2)}\n" for t in pooled),  # the rates, pooled
    ]
    for name, caption in figures:
        lines += [f"![{caption}]({name})", ""]
    return "\n".join(lines)
