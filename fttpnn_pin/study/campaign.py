"""``fttpnn-pin study``: run a study file's runs, resumably, and write its table and report.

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

import json
import sys
import time
import types
import typing
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

from .._version import __version__
from ..errors import ConfigError
from ..files import KINDS, atomic_write_text, check_output_folder, json_text, write_marker
from ..scenario.core import scenario_to_dict
from ..sim.metrics import Divergence, NullspaceMetrics, RotationMetrics, RunSummary
from ..sim.outcome import funnel_held, held_and_feasible, row_status, wilson_interval
from .executors import DaskExecutor, InProcess, LocalPool, Task
from .expand import StudyRun, estimate_wall, expand, total_steps
from .progress import RunProgress
from .render import Table, to_markdown
from .study_file import StudySpec
from .study_table import results_csv

__all__ = [
    "LARGE_RUNS",
    "LARGE_WALL",
    "StudyOutcome",
    "announce",
    "finished_summary",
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
        fields = typing.get_type_hints(hint)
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


def summary_problem(summary: Any, run: StudyRun) -> str | None:
    """Why ``summary`` is not ``run``'s finished summary, or None when it is.

    It must be a JSON object with ``run``'s id, scenario hash and controller, and every key
    its status requires, of its type: for an ``ok`` run every key of
    :class:`~fttpnn_pin.sim.metrics.RunSummary` (a summary written before a key was added
    lacks it and is redone: docs/studies.md).
    """
    if not isinstance(summary, dict):
        return "not a JSON object"
    for key, want in (("id", run.id), ("scenario_hash", run.scenario_hash),
                      ("controller", run.controller)):  # fmt: skip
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


def finished_summary(folder: Path, run: StudyRun) -> tuple[dict[str, Any] | None, str | None]:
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
    except (OSError, ValueError) as exc:  # a folder, unreadable, not JSON
        return None, f"unreadable ({type(exc).__name__})"
    problem = summary_problem(summary, run)
    return (None, problem) if problem else (summary, None)


def announce(runs: Sequence[StudyRun], workers: int, name: str, yes: bool) -> str:
    """The plan's announcement: its runs, control steps and a rough wall time on ``workers``.

    Raises:
        ConfigError: more than :data:`LARGE_RUNS` runs or :data:`LARGE_WALL` estimated,
            without ``yes``: one line with the count, the estimate and ``--yes``.
    """
    from ..sim.engine import native_module

    engine = "compiled" if native_module()[0] is not None else "python"
    wall = estimate_wall(runs, workers, engine)
    steps = total_steps(runs)[0]  # each distinct timing once: no run's scenario is built
    line = (f"{len(runs):,} runs, {steps:,} control steps, roughly {_duration(wall)} on "
            f"{workers} worker{'s' if workers > 1 else ''} ({engine} engine)")  # fmt: skip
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
               "median max|e| t>=T [m]", "median peak tau_cmd [N m]")  # fmt: skip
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
            f"[{100 * real_low:.3g}, {100 * real_high:.3g}] %", median("max_abs_error_after_T"),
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
        executor: where the runs execute.
        keep_runs: also keep every run's ``run.npz``.
        stream: progress (default: stderr at call time).
        runs: ``expand(spec)``, when the caller has it already (a large plan expands once).

    Returns:
        ``runs``, ``ran``, ``skipped`` counts, ``wall`` [s], and ``status`` counts.
    """
    stream = sys.stderr if stream is None else stream
    started = time.perf_counter()
    runs = expand(spec) if runs is None else runs
    target = check_output_folder(out, "--out", KINDS["study"])  # its kind, its files only
    target.mkdir(parents=True, exist_ok=True)
    write_marker(target, "fttpnn-pin study", KINDS["study"])  # no manifest: the study rule
    atomic_write_text(target / "study.json", json_text(_plan(spec, runs)))
    runs_dir = target.resolve() / "runs"  # absolute: a Dask worker may run elsewhere
    summaries: dict[str, dict[str, Any]] = {}
    walls: dict[str, float | None] = {}
    redone = 0
    for run in runs:
        found, problem = finished_summary(runs_dir / run.id, run)
        if problem is not None:  # damaged or foreign: cleared, so the run writes afresh
            redone += 1
            _clear(runs_dir / run.id / "summary.json")
        elif found is not None and (not keep_runs or (runs_dir / run.id / "run.npz").is_file()):
            summaries[run.id] = found
    todo = [r for r in runs if r.id not in summaries]
    print(
        f"study {spec.name}: {len(runs)} runs, {len(runs) - len(todo)} finished earlier, "
        f"{len(todo)} to run on {executor.description}"
        + (f"; {redone} redone (damaged or foreign summary)" if redone else ""),
        file=stream, flush=True,
    )  # fmt: skip
    by_id = {r.id: r for r in runs}
    progress = RunProgress(len(runs), stream, done=len(runs) - len(todo))

    def done(record: dict[str, Any]) -> None:
        run = by_id[record["id"]]
        summaries[run.id] = record["summary"]
        walls[run.id] = record["wall_time"]
        label = f"{run.id} {run.controller} {_describe(run)}"
        progress(label.rstrip(), record["summary"], record["wall_time"])

    tasks = [
        Task(r.id, r.controller, scenario_to_dict(r.scenario), str(runs_dir / r.id), keep_runs,
             attach={"scenario_hash": r.scenario_hash})
        for r in todo
    ]  # fmt: skip
    try:
        executor.run(tasks, done)
    finally:
        progress.close()
    ran_wall = time.perf_counter() - started
    for run in runs:  # the wall times of runs finished earlier: from their own files
        walls.setdefault(run.id, _wall_of(runs_dir / run.id))
    for run in todo:
        if walls.get(run.id) is not None:
            atomic_write_text(runs_dir / run.id / "wall.json",
                              json_text({"wall_time": walls[run.id]}))  # fmt: skip
    atomic_write_text(target / "results.csv", results_csv(runs, summaries, walls))
    figures = _figures(spec, runs, summaries, target)
    table = summary_tables(runs, summaries)
    counts = {k: sum(row_status(s) == k for s in summaries.values())
              for k in ("ok", "diverged", "failed")}  # fmt: skip
    report = _report(spec, runs, table, figures, executor.description, len(todo), ran_wall,
                     counts)  # fmt: skip
    atomic_write_text(target / "study.md", report)
    wall = time.perf_counter() - started
    print(f"study {spec.name}: {len(todo)} runs in {ran_wall:.1f} s "
          f"({counts['ok']} ok, {counts['diverged']} diverged, {counts['failed']} failed); "
          f"{target / 'results.csv'}, {target / 'study.md'}", file=stream, flush=True)  # fmt: skip
    return {"runs": len(runs), "ran": len(todo), "skipped": len(runs) - len(todo),
            "wall": wall, "status": counts}  # fmt: skip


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
    from ..viz.style import save

    written = []
    swept = [k for k, _ in spec.grid] + [k for k, _ in spec.random]
    for k, key in enumerate(swept):
        name = f"held_{k + 1}_{key.replace('.', '_')}.png"
        save(plot_held_rate(runs, summaries, key), out / name)
        written.append((name, f"funnel held against {key}, per controller (95 % intervals)"))
    save(plot_distributions(runs, summaries), out / "distributions.png")
    written.append(("distributions.png", "distributions of the error after T and the peak torque"))
    return written


def _report(
    spec: StudySpec,
    runs: Sequence[StudyRun],
    table: Table,
    figures: Sequence[tuple[str, str]],
    executor: str,
    ran: int,
    wall: float,
    counts: dict[str, int],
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
    ]
    for name, caption in figures:
        lines += [f"![{caption}]({name})", ""]
    return "\n".join(lines)
