"""``run_tune``: Optuna's ask/tell on the study runner, resumable, batch by batch.

A trial is a study of its own (:meth:`TuneSpec.study <fttpnn_pin.tune.tune_file.TuneSpec.study>`):
the base with the trial's parameters set, the tune's controller, ``seeds`` repetitions with
the ``[random]`` draws — the same draws for every trial (common random numbers: two trials
differ by their parameters only). Its runs go through the study's runner
(:func:`fttpnn_pin.study.campaign.run_runs`) into ``DIR/runs/<id>/``, on the executor given
(this process, the local pool, Dask), so runs, seeds and files are a study's.

The loop, per batch of ``batch`` trials (trial numbers ``[b, b + batch)``, ``b`` a multiple
of ``batch``; the last one cut at the budget): ask the batch's trials one after the other,
each suggesting every ``[space]`` key; run all their runs at once (several trials in flight);
then tell them in trial order, each with its constraints (``Trial.set_constraint``: a value
<= 0 is met) and its objectives' aggregates, each as soon as its runs are in and every
trial of the batch is asked (``run_runs(on_summary=...)``). On the local pool and on Dask a
fresh batch's trials are asked one by one while the runs of those asked before them run
(``run_runs(more=...)``: Optuna's ask, 6-8 ms a trial of TPE, no longer leaves the workers
waiting). Either way the journal gets the same asks, in the same order, before the same
tells in the same order, so the trials are those of asking the whole batch, running it,
then telling it.
The study lives in ``DIR/optuna.journal`` (``JournalStorage(JournalFileBackend)``),
written as it goes.

Resume. The sampler is a function of the journal (:mod:`fttpnn_pin.tune.samplers`), and a
rerun continues the same sequence of journal writes: a batch's trials that were asked are
not asked again (a trial killed between two suggestions gets its missing ones, drawn as the
uninterrupted tune draws them: per parameter), the batch's runs finished earlier are taken
from ``runs/`` (the study runner's resume), and the trials not yet told are told, in order.
So a tune killed at any moment and rerun ends with the trials an uninterrupted tune has —
tested by SIGKILL (tests/test_tune_resume.py). ``--trials N`` on an existing folder continues
to N trials in all; it equals an uninterrupted tune of N when the earlier budget was a
multiple of ``batch`` (else the earlier last batch was told before the next was asked).
A wall-time budget starts no batch after it is spent (the trials then depend on the
machine's speed: a budget in trials is the reproducible one).

Aggregates (over a trial's seeds, in repetition order): ``mean``; ``worst`` (the largest
of a minimised key, the smallest of a maximised one); ``cvar`` at level a: the mean of the
worst ceil(a n) values. A run that did not end (diverged, or refused by the package) or whose
key is None counts as the worst possible value (+inf minimised, -inf maximised).
A constraint holds for a trial when it holds in at least k = ceil(share n) of its n runs;
its Optuna value is (k - holding runs) / n for a verdict and, for ``KEY OP BOUND``, the k-th
smallest of the runs' violations (``value - bound`` for <=, ``bound - value`` for >=,
``|value - bound|`` for ==; inf for a run without the value): <= 0 exactly when it holds
(a strict < or > at equality gets the smallest positive number).
"""

from __future__ import annotations

import contextlib
import json
import math
import sys
import time
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from .._version import __version__
from ..errors import ConfigError
from ..files import (
    KINDS,
    atomic_write_text,
    check_output_folder,
    json_text,
    remove_stale_temporaries,
    write_marker,
    writing_in_place,
)
from ..sim.outcome import feasible as feasible_verdict
from ..sim.outcome import funnel_held, held_and_feasible, row_status
from ..study.campaign import LARGE_RUNS, Prefetch, folder_lock, run_runs
from ..study.executors import DaskExecutor, InProcess, LocalPool, make_executor, warm_up
from ..study.expand import StudyRun, expand
from .samplers import make_sampler
from .tune_file import Constraint, Objective, TuneSpec, load_tune

if TYPE_CHECKING:
    import optuna

__all__ = [
    "JOURNAL",
    "TrialRow",
    "TuneResult",
    "aggregate",
    "best_and_pareto",
    "constraint_value",
    "open_study",
    "run_tune",
    "trial_runs",
]

JOURNAL = "optuna.journal"
"""The study's journal in the results folder (Optuna's JournalFileBackend)."""
_IDENTITY_EXCLUDED = ("trials", "wall_time", "reevaluate")
"""[tune] keys a resumed tune may change: its budget and its re-evaluation."""

Executor = InProcess | LocalPool | DaskExecutor


@dataclass(frozen=True)
class TrialRow:
    """One trial as the outputs show it.

    Attributes:
        number: Optuna's trial number (0-based, the ask order).
        state: ``COMPLETE``, ``RUNNING`` (asked, not told: an interrupted tune) or ``FAIL``.
        params: the searched keys' values.
        values: the objectives' aggregates, in the file's order (None until told).
        columns: the summary columns of trials.csv (objective and constraint keys, aggregated;
            a verdict's share of seeds).
        constraints: constraint text -> its Optuna value (<= 0: met).
        feasible: every constraint met.
        runs: its runs' ids, in repetition order.
    """

    number: int
    state: str
    params: dict[str, Any]
    values: tuple[float, ...] | None
    columns: dict[str, float]
    constraints: dict[str, float]
    feasible: bool
    runs: tuple[str, ...]


@dataclass
class TuneResult:
    """What :func:`run_tune` did and found.

    Attributes:
        spec: the tune.
        out: its results folder.
        trials: every trial, in trial order.
        best: the best feasible trial by the first objective (None: no feasible trial).
        pareto: the feasible trials no other feasible trial dominates (trial order).
        ran: runs this call ran (the others were finished earlier).
        wall: this call's wall time [s].
        loop_wall: the ask/run/tell loop's wall time [s].
        runs_wall: of which in the study runner, running the trials' runs [s].
        reevaluation: the default-against-tuned rows of tune.md (empty: none).
        importances: parameter -> importance (empty: skipped, :attr:`importance_note` why).
        importance_note: how the importances were computed, or why not.
        files: what was written, relative to ``out``.
    """

    spec: TuneSpec
    out: Path
    trials: list[TrialRow]
    best: TrialRow | None
    pareto: list[TrialRow]
    ran: int = 0
    wall: float = 0.0
    loop_wall: float = 0.0
    runs_wall: float = 0.0
    reevaluation: list[dict[str, Any]] = field(default_factory=list)
    importances: dict[str, float] = field(default_factory=dict)
    importance_note: str = ""
    files: list[str] = field(default_factory=list)

    @property
    def overhead(self) -> float:
        """The tuner's own share of the loop's wall time (asks, tells, the journal) [-]."""
        return 0.0 if self.loop_wall <= 0 else max(0.0, 1 - self.runs_wall / self.loop_wall)


def trial_runs(
    spec: TuneSpec, params: Mapping[str, Any], reevaluation: bool = False
) -> list[StudyRun]:
    """The runs of one trial (or of its re-evaluation on unseen seeds), in repetition order."""
    return expand(spec.study(dict(params), reevaluation))


def _worst_first(values: list[float], objective_max: bool) -> list[float]:
    return sorted(values) if objective_max else sorted(values, reverse=True)


def aggregate(values: Sequence[float], how: str, level: float, maximise: bool) -> float:
    """A trial's objective from its seeds' values (module docstring)."""
    values = list(values)
    if how == "mean" or len(values) == 1:
        if any(math.isinf(v) for v in values):
            worst = -math.inf if maximise else math.inf
            return worst if worst in values else next(v for v in values if math.isinf(v))
        return sum(values) / len(values)
    ordered = _worst_first(values, maximise)
    if how == "worst":
        return ordered[0]
    tail = ordered[: max(1, math.ceil(level * len(values) - 1e-9))]
    if any(math.isinf(v) for v in tail):
        return tail[0]
    return sum(tail) / len(tail)


def _value(summary: Mapping[str, Any], key: str, maximise: bool = False) -> float:
    """A run's value of ``key``; the worst possible for a run that did not end or lacks it."""
    value = summary.get(key) if row_status(summary) == "ok" else None
    if value is None or isinstance(value, bool):
        return -math.inf if maximise else math.inf
    return float(value)


def _verdict(summary: Mapping[str, Any], key: str) -> bool:
    if key == "held":
        return funnel_held(summary)
    if key == "held_and_feasible":
        return bool(held_and_feasible(summary))
    return bool(feasible_verdict(summary))


def _required(share: float, n: int) -> int:
    return max(1, math.ceil(share * n - 1e-9))


def constraint_value(
    constraint: Constraint, summaries: Sequence[Mapping[str, Any]], share: float
) -> tuple[float, int]:
    """(Optuna's value of ``constraint`` over a trial's runs, how many runs meet it)."""
    n = len(summaries)
    k = _required(share, n)
    if constraint.op is None:
        held = sum(_verdict(s, constraint.key) for s in summaries)
        return (k - held) / n, held
    bound = float(constraint.bound or 0.0)
    margins, held = [], 0
    for s in summaries:
        v = _value(s, constraint.key)
        if math.isinf(v):
            margins.append(math.inf)
            continue
        margin = {
            "<=": v - bound,
            "<": v - bound,
            ">=": bound - v,
            ">": bound - v,
            "==": abs(v - bound),
        }[constraint.op]
        strict = constraint.op in ("<", ">")
        held += margin < 0 if strict else margin <= 0
        margins.append(margin)
    value = sorted(margins)[k - 1]
    if constraint.op in ("<", ">") and value == 0.0:
        value = 5e-324  # the bound itself: not met, and Optuna must see it so
    return value, held


def _columns(
    spec: TuneSpec, summaries: Sequence[Mapping[str, Any]], held: Mapping[str, int]
) -> dict[str, float]:
    """trials.csv's summary columns of one trial."""
    out: dict[str, float] = {}
    for o in spec.objectives:
        values = [_value(s, o.key, o.maximise) for s in summaries]
        out[o.key] = aggregate(values, spec.aggregate, spec.cvar_level, o.maximise)
    for c in spec.constraints:
        if c.op is None:
            out[f"{c.key}_share"] = held[c.text] / len(summaries)
        elif c.key not in out:
            maximise = c.op in (">=", ">")  # the worst of a lower bound is the smallest
            values = [_value(s, c.key, maximise) for s in summaries]
            out[c.key] = aggregate(values, spec.aggregate, spec.cvar_level, maximise)
    return out


def _identity(spec: TuneSpec) -> dict[str, Any]:
    """What a resumed tune must share with the folder's: the file's content but the budget."""
    from ..scenario.core import read_toml

    data = read_toml(spec.source, spec.name)
    data["tune"] = {k: v for k, v in data["tune"].items() if k not in _IDENTITY_EXCLUDED}
    return json.loads(json.dumps(data, sort_keys=True, default=str))


def _quiet() -> contextlib.AbstractContextManager[Any]:
    """Optuna's info lines and experimental warnings off (the tune prints its own lines)."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    stack = contextlib.ExitStack()
    stack.enter_context(warnings.catch_warnings())
    warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
    warnings.filterwarnings("ignore", message=".*constraint value is ignored.*")
    warnings.filterwarnings("ignore", message="PedAnovaImportanceEvaluator computes")
    return stack


def open_study(spec: TuneSpec, out: Path) -> optuna.Study:
    """The tune's Optuna study in ``out/optuna.journal`` (created, or loaded to resume)."""
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    storage = JournalStorage(JournalFileBackend(str(out / JOURNAL)))
    return optuna.create_study(
        storage=storage,
        study_name=spec.name,
        directions=[o.direction for o in spec.objectives],  # type: ignore[misc]
        sampler=make_sampler(spec),
        load_if_exists=True,
    )


def _suggest(trial: optuna.Trial, spec: TuneSpec) -> dict[str, Any]:
    for p in spec.space:
        if p.kind == "uniform":
            trial.suggest_float(p.key, float(p.values[0]), float(p.values[1]))
        elif p.kind == "log_uniform":
            trial.suggest_float(p.key, float(p.values[0]), float(p.values[1]), log=True)
        elif p.kind == "int":
            trial.suggest_int(p.key, int(p.values[0]), int(p.values[1]))
        else:
            trial.suggest_categorical(p.key, list(p.values))
    return {p.key: trial.params[p.key] for p in spec.space}


def _batch(trials: Sequence[Any], size: int, budget: int) -> tuple[int, int]:
    """(first, end) trial numbers of the batch to work on now (module docstring)."""
    open_numbers = [t.number for t in trials if t.state.name in ("RUNNING", "WAITING")]
    at = min(open_numbers) if open_numbers else len(trials)
    first = (at // size) * size
    if not open_numbers and first + size <= len(trials):
        first = len(trials)
    return first, min(first + size, max(budget, len(trials) if open_numbers else budget))


def _row(spec: TuneSpec, frozen: Any) -> TrialRow:
    columns = dict(frozen.user_attrs.get("columns", {}))
    constraints = {
        k: float(v) for k, v in (frozen.user_attrs.get("constraint_values") or {}).items()
    }
    told = frozen.state.name == "COMPLETE"
    return TrialRow(
        number=frozen.number,
        state=frozen.state.name,
        params={p.key: frozen.params.get(p.key) for p in spec.space},
        values=tuple(frozen.values) if told and frozen.values is not None else None,
        columns=columns,
        constraints=constraints,
        feasible=told and all(v <= 0 for v in constraints.values()),
        runs=tuple(frozen.user_attrs.get("runs", ())),
    )


def _dominates(a: TrialRow, b: TrialRow, objectives: Sequence[Objective]) -> bool:
    assert a.values is not None and b.values is not None
    better = worse = False
    for o, x, y in zip(objectives, a.values, b.values, strict=True):
        x, y = (-x, -y) if o.maximise else (x, y)
        better |= x < y
        worse |= x > y
    return better and not worse


def best_and_pareto(
    spec: TuneSpec, rows: Sequence[TrialRow]
) -> tuple[TrialRow | None, list[TrialRow]]:
    """(the best feasible trial by the first objective — the lowest number among equals —,
    the feasible trials no other feasible trial dominates)."""
    ok = [r for r in rows if r.feasible and r.values is not None]
    if not ok:
        return None, []
    first = spec.objectives[0]
    sign = -1.0 if first.maximise else 1.0
    best = min(ok, key=lambda r: (sign * r.values[0], r.number))  # type: ignore[index]
    pareto = [r for r in ok if not any(_dominates(o, r, spec.objectives) for o in ok)]
    return best, pareto


@contextlib.contextmanager
def _executor(executor: Executor | None, jobs: int, dask: str | None) -> Iterator[Executor]:
    if executor is not None:
        yield executor
        return
    made = make_executor(jobs, dask)
    try:
        yield made
    finally:
        made.close()


def run_tune(
    tune: TuneSpec | str | Path,
    out: str | Path | None = None,
    *,
    trials: int | None = None,
    jobs: int = 1,
    dask: str | None = None,
    executor: Executor | None = None,
    stream: TextIO | None = None,
    yes: bool = False,
    report: bool = True,
) -> TuneResult:
    """Tune ``tune``'s controller into ``out`` (default ``results/tune_<name>``), resuming
    what the folder holds, then write trials.csv, pareto.csv, best.toml (best/ with several
    objectives) and tune.md (:mod:`fttpnn_pin.tune.report`).

    Args:
        tune: a checked tune, a tune file or a shipped tune's name.
        out: the results folder.
        trials: the trial budget in all (default: the file's ``trials``).
        jobs: local worker processes (ignored with ``dask`` or ``executor``).
        dask: a Dask scheduler address, or ``local:N``.
        executor: an executor of the study runner to use (left open).
        stream: progress (default: stderr).
        yes: run a plan of more than 10,000 runs.
        report: write the outputs (False: the journal and the runs only).

    Returns:
        the :class:`TuneResult`.

    Raises:
        ConfigError: a bad tune file, ``trials`` < 1, a folder of another kind or of another
            tune, a plan too large without ``yes``; one line, before any run.
    """
    started = time.perf_counter()
    stream = sys.stderr if stream is None else stream
    spec = tune if isinstance(tune, TuneSpec) else load_tune(tune)
    budget = spec.trials if trials is None else trials
    if isinstance(budget, bool) or not isinstance(budget, int) or budget < 1:
        raise ConfigError(f"--trials {budget!r}: expected an integer >= 1", key="trials")
    if spec.sampler == "grid":
        points = math.prod(len(p.grid()) for p in spec.space)
        if budget > points:
            print(
                f"tune {spec.name}: the grid holds {points} points: {points} trials, not {budget}",
                file=stream,
                flush=True,
            )
            budget = points
    planned = budget * spec.seeds + 2 * spec.reevaluate
    if planned > LARGE_RUNS and not yes:
        raise ConfigError(
            f"tune {spec.name}: {budget} trials x {spec.seeds} seeds = "
            f"{budget * spec.seeds:,} runs, more than {LARGE_RUNS:,}; pass "
            "--yes to run it, or lower trials or seeds",
            key="yes",
        )
    target = check_output_folder(Path(out or f"results/tune_{spec.name}"), "--out", KINDS["tune"])
    if executor is None:
        warm_up(dask)  # a local cluster's workers: their imports while Optuna's are made
    with folder_lock(target, target), writing_in_place(target):
        check_output_folder(target, "--out", KINDS["tune"])
        remove_stale_temporaries(target)
        identity = _identity(spec)
        plan = target / "tune.json"
        if plan.is_file():
            try:
                earlier = json.loads(plan.read_text()).get("identity")
            except (OSError, ValueError, AttributeError):
                earlier = None
            if earlier != identity:
                raise ConfigError(
                    f"--out {target} holds another tune (its tune.json differs "
                    "beyond trials, wall_time, reevaluate); choose another "
                    "folder",
                    key="out",
                )
        # Optuna's journal lock is a symbolic link a killed writer leaves: ours alone now
        (target / f"{JOURNAL}.lock").unlink(missing_ok=True)
        write_marker(target, "fttpnn-pin tune", KINDS["tune"])
        atomic_write_text(
            plan,
            json_text(
                {
                    "name": spec.name,
                    "version": __version__,
                    "identity": identity,
                    "tune_file": spec.source,
                }
            ),
        )
        with _quiet(), _executor(executor, jobs, dask) as where:
            drawing = Prefetch(where, "fttpnn_pin.viz.style" if report else None)
            result = _loop(spec, target, budget, where, stream, started, drawing.start)
            if report:
                drawing.join()
                from .report import write_outputs

                write_outputs(result, where, stream)
        result.wall = time.perf_counter() - started
        return result


def _loop(
    spec: TuneSpec,
    out: Path,
    budget: int,
    executor: Executor,
    stream: TextIO,
    started: float,
    started_workers: Callable[[], None] = lambda: None,
) -> TuneResult:
    """The ask/run/tell loop; ``started_workers`` is called when the workers are (each
    batch's ``run_runs``: :class:`~fttpnn_pin.study.campaign.Prefetch`'s start)."""
    import optuna

    study = open_study(spec, out)
    loop_started = time.perf_counter()
    result = TuneResult(spec, out, [], None, [])
    print(
        f"tune {spec.name}: {spec.controller} on {spec.base_name}, sampler {spec.sampler} "
        f"(seed {spec.seed}), {budget} trials x {spec.seeds} seeds, {spec.batch} a batch, "
        f"on {executor.description}",
        file=stream,
        flush=True,
    )
    while True:
        trials = study.get_trials(deepcopy=False)
        told = sum(t.state.name in ("COMPLETE", "FAIL") for t in trials)
        open_trials = [t for t in trials if t.state.name in ("RUNNING", "WAITING")]
        if not open_trials and told >= budget:
            break
        if (
            not open_trials
            and spec.wall_time is not None
            and time.perf_counter() - started >= spec.wall_time
        ):
            print(
                f"tune {spec.name}: wall_time {spec.wall_time:g} s spent after {told} trials",
                file=stream,
                flush=True,
            )
            break
        first, end = _batch(trials, spec.batch, budget)
        batch: dict[int, optuna.Trial] = {}
        for t in sorted(trials, key=lambda t: t.number):
            if first <= t.number < end and t.state.name == "RUNNING":
                # asked before an interruption: its missing suggestions, drawn per parameter
                batch[t.number] = optuna.trial.Trial(study, t._trial_id)
                _suggest(batch[t.number], spec)
        plans: dict[int, list[StudyRun]] = {n: trial_runs(spec, trial.params)
                                            for n, trial in sorted(batch.items())}  # fmt: skip
        owner = {r.id: n for n, rs in plans.items() for r in rs}

        order: list[int] = []  # the batch's trials still to tell, once all are asked
        asked: list[bool] = [False]  # every trial of the batch asked
        got: dict[str, dict[str, Any]] = {}  # the batch's summaries so far

        def ask(study: optuna.Study = study, batch: dict[int, optuna.Trial] = batch,
                plans: dict[int, list[StudyRun]] = plans, owner: dict[str, int] = owner,
                end: int = end, order: list[int] = order,
                asked: list[bool] = asked) -> list[StudyRun]:  # fmt: skip
            """The batch's next trial asked, and its runs (none: the batch is asked)."""
            if asked[0] or len(study.get_trials(deepcopy=False)) >= end:
                if not asked[0]:
                    asked[0] = True
                    order.extend(sorted(batch))
                return []
            trial = study.ask()
            _suggest(trial, spec)
            batch[trial.number] = trial
            plans[trial.number] = trial_runs(spec, trial.params)
            owner.update(dict.fromkeys((r.id for r in plans[trial.number]), trial.number))
            return plans[trial.number]

        # A fresh batch's trials are asked one by one while the runs of those asked before
        # them run (run_runs' ``more``): the journal holds the same asks, in the same order,
        # before the same tells, so the trials are those of asking them all first. A batch
        # an interruption left part-asked asks the rest first, as its resume line counts.
        streamed = not batch and isinstance(executor, LocalPool | DaskExecutor)
        if not streamed:
            while ask():
                pass
        runs = ask() if streamed else list({r.id: r for rs in plans.values() for r in rs}.values())

        def label(run: StudyRun, owner: dict[str, int] = owner) -> str:
            return f"trial {owner[run.id]} repetition {run.repetition}"

        def tell(number: int, plans: dict[int, list[StudyRun]] = plans,
                 batch: dict[int, optuna.Trial] = batch,
                 got: dict[str, dict[str, Any]] = got) -> None:  # fmt: skip
            """Tell trial ``number`` its runs' constraints and objectives, and say it."""
            trial = batch[number]
            members = [got[r.id] for r in plans[number]]
            values, held = {}, {}
            for c in spec.constraints:
                values[c.text], held[c.text] = constraint_value(c, members, spec.share)
                trial.set_constraint(c.text, values[c.text])
            columns = _columns(spec, members, held)
            trial.set_user_attr("runs", [r.id for r in plans[number]])
            trial.set_user_attr("columns", columns)
            trial.set_user_attr("constraint_values", values)
            objective = [columns[o.key] for o in spec.objectives]
            study.tell(number, objective)
            met = all(v <= 0 for v in values.values())
            shown = ", ".join(
                f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                for k, v in trial.params.items()
            )
            score = ", ".join(f"{o.text}={columns[o.key]:.4g}" for o in spec.objectives)
            print(
                f"tune {spec.name}: trial {number}: {shown}: {score}"
                f"{'' if met else ' (constraints not met)'}",
                file=stream,
                flush=True,
            )

        def tell_ready(run_id: str | None = None, summary: dict[str, Any] | None = None,
                       order: list[int] = order, got: dict[str, dict[str, Any]] = got,
                       plans: dict[int, list[StudyRun]] = plans) -> None:  # fmt: skip
            """Take a run's summary; tell, in trial order, the trials whose runs are all in
            — once every trial of the batch is asked: the journal then holds the same asks,
            in the same order, before the same tells as when the batch is told after its
            runs, and the tells overlap the runs still running."""
            if run_id is not None and summary is not None:
                got[run_id] = summary
            while order and all(r.id in got for r in plans[order[0]]):
                tell(order.pop(0))

        if runs:
            ran_started = time.perf_counter()
            executed = run_runs(
                runs,
                out / "runs",
                executor,
                title=f"tune {spec.name} trials {first}-{end - 1}",
                stream=stream,
                label=label,
                started_workers=started_workers,
                more=ask if streamed else None,
                plan=(end - first) * len(runs) if streamed else None,
                on_summary=tell_ready,
            )
            result.runs_wall += time.perf_counter() - ran_started
            result.ran += len(executed.ran)
            got.update(executed.summaries)
        ask()  # every trial of the batch is asked: its order is known
        tell_ready()
    result.loop_wall = time.perf_counter() - loop_started
    frozen = sorted(study.get_trials(deepcopy=False), key=lambda t: t.number)
    result.trials = [_row(spec, t) for t in frozen]
    result.best, result.pareto = best_and_pareto(spec, result.trials)
    return result
