"""``study`` as a function: a study file's runs on local processes or a Dask cluster, into a
resumable results folder (:mod:`fttpnn_pin.study.campaign`); docs/studies.md."""

from __future__ import annotations

import csv
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any, TextIO

from ..files import KINDS, check_output_folder
from ..study import campaign
from ..study.executors import check_workers, make_executor, warm_up
from ..study.expand import StudyRun, expand
from ..study.render import Table
from ..study.study_file import StudySpec, load_study
from ..study.study_table import pooled_rates

__all__ = ["StudyResult", "run_study"]


@dataclass(frozen=True)
class StudyResult:
    """What :func:`run_study` ran and where it wrote it.

    Attributes:
        name: the study's name.
        out: its results folder (``results.csv``, ``study.md``, the figures, ``runs/<id>/``).
        plan: every run of the study, in the plan's order
            (:class:`~fttpnn_pin.study.expand.StudyRun`: controller, grid point, repetition,
            seed, scenario).
        summaries: run id -> its ``summary.json`` (every run of the plan: the ones run by
            this call and the ones an earlier call finished).
        ran: runs this call ran (the others were finished in ``out`` already).
        wall: this call's wall time [s].
        ok: runs that ran to the end.
        diverged: runs that diverged (a result, not an error).
        failed: runs whose controller failed (the exit code 1 of ``fttpnn-pin study``).

    Raises:
        ValueError: counts that do not add up to the plan, or a run without its summary.
    """

    name: str
    out: Path
    plan: tuple[StudyRun, ...]
    summaries: Mapping[str, Mapping[str, Any]]
    ran: int
    wall: float
    ok: int
    diverged: int
    failed: int

    def __post_init__(self) -> None:
        if self.ok + self.diverged + self.failed != len(self.plan):
            raise ValueError(
                f"StudyResult: {self.ok} ok + {self.diverged} diverged + {self.failed} failed "
                f"is not the plan's {len(self.plan)} runs"
            )
        missing = [run.id for run in self.plan if run.id not in self.summaries]
        if missing:
            raise ValueError(f"StudyResult: no summary for runs {missing[:3]}")
        if not 0 <= self.ran <= len(self.plan):
            raise ValueError(f"StudyResult: ran {self.ran} of {len(self.plan)} runs")
        object.__setattr__(self, "summaries", MappingProxyType(dict(self.summaries)))

    @property
    def skipped(self) -> int:
        """Runs finished by an earlier call, not run again."""
        return len(self.plan) - self.ran

    @property
    def results_csv(self) -> Path:
        """``results.csv``: one row per run (its keys, status, verdicts, metrics, wall time)."""
        return self.out / "results.csv"

    @property
    def report(self) -> Path:
        """``study.md``: the plan, the tables and the figures."""
        return self.out / "study.md"

    def rows(self) -> list[dict[str, str]]:
        """``results.csv`` read back: one dict per run, column -> cell (text; an empty cell
        is ``""``). ``pandas.read_csv(result.results_csv)`` reads the same file typed."""
        with self.results_csv.open(newline="", encoding="utf-8") as file:
            return list(csv.DictReader(file))

    def rates(self, key: str | None = None) -> Table:
        """The funnel-held and held-and-feasible rates per controller (and per value of the
        grid key ``key``), with Wilson 95 % intervals
        (:func:`fttpnn_pin.study.pooled_rates`).

        Raises:
            KeyError: ``key`` is not a grid key of the study.
        """
        return pooled_rates(self.plan, self.summaries, key)


def run_study(
    study: StudySpec | str | Path,
    out: str | Path | None = None,
    *,
    jobs: int = 1,
    dask: str | None = None,
    keep_runs: bool = False,
    yes: bool = False,
    stream: TextIO | None = None,
) -> StudyResult:
    """Run a study: ``fttpnn-pin study`` in Python.

    The options, then the study file, are checked whole (and the file expanded into runs)
    before anything runs; the plan is announced on ``stream``; the folder is locked while
    it runs. A folder holding an earlier call's runs resumes: only the unfinished run.

    Example:
        >>> result = run_study("my_study.toml", "results/my_study", jobs=2)
        >>> result.ok, result.diverged, result.failed
        >>> print(to_markdown(result.rates()))

    Args:
        study: a checked study (:func:`fttpnn_pin.study.study_file.load_study`), a study
            file or a shipped study's name.
        out: the results folder (default: ``results/<name>``).
        jobs: local worker processes (1: in this process); results do not depend on it.
        dask: a Dask scheduler's address (``tcp://HOST:8786``), or ``local:N`` for a
            LocalCluster of N worker processes; instead of ``jobs``.
        keep_runs: also keep every run's ``run.npz`` (large).
        yes: run a plan of more than 10,000 runs or an estimated hour.
        stream: the announcement and progress lines (default: stderr at call time).

    Returns:
        the :class:`StudyResult`; diverged and failed runs are counted, not raised.

    Raises:
        ConfigError: bad options, a bad study file, a folder of another kind, a plan too
            large without ``yes``: one line, before any run.
    """
    stream = sys.stderr if stream is None else stream
    workers = check_workers(jobs, dask)  # the options' form and bounds, first
    warm_up(dask)  # a local cluster's workers: their imports while the file is read
    spec = study if isinstance(study, StudySpec) else load_study(study)
    target = check_output_folder(Path(out or f"results/{spec.name}"), "--out", KINDS["study"])
    runs = expand(spec)  # every drawn value checked before a worker starts
    # locked before the plan is announced: a second command on this --out says one line
    with campaign.folder_lock(target, target):
        print(campaign.announce(runs, workers, spec.name, yes, target), file=stream, flush=True)
        executor = make_executor(jobs, dask)
        try:
            outcome = campaign.run_study(
                spec, target, executor, keep_runs=keep_runs, stream=stream, runs=runs
            )
        finally:
            executor.close()  # in the lock: forked workers hold it too, until they leave
    summaries = {r.id: outcome["summaries"][r.id] for r in runs if r.id in outcome["summaries"]}
    counts = outcome["status"]
    return StudyResult(
        name=spec.name,
        out=target,
        plan=tuple(runs),
        summaries=summaries,
        ran=int(outcome["ran"]),
        wall=float(outcome["wall"]),
        ok=int(counts["ok"]),
        diverged=int(counts["diverged"]),
        failed=int(counts["failed"]),
    )
