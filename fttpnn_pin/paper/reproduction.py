"""``fttpnn-pin reproduce``: every simulation of the paper's Section 4, its figures and report.

The runs are data (:func:`~fttpnn_pin.paper.plan.paper_plan`): the four controllers on
the paper's scenario, the FTTP-NN sweeps over the preset boundary eta and the preset time T
(Figures 10-11), the control-period study (FTTP-NN and PID at half and double the period,
and with twice the plant substeps), and the cases beyond the paper. They go through the
general runner (:func:`fttpnn_pin.study.campaign.run_runs`: the executors, the progress
printer and the resume of ``fttpnn-pin study``), in parallel with ``--jobs``, into
``runs/<name>/``; the files do not depend on the number of workers. A run that diverges is a
result (reported as "diverged at t = ... s (reason)"), not a crash. Then, from the results
(the summaries and the kept runs), come the convergence comparisons
(:mod:`fttpnn_pin.paper.convergence`), the claims (:mod:`fttpnn_pin.paper.claims`), Figures
3-15 (:mod:`fttpnn_pin.viz.paper`, drawn from decimated series: :func:`drawn`), the HTML
replay of the FTTP-NN run, and ``report.md`` / ``report.html``.

Resume. Everything is written into a hidden stage beside ``--out``
(:func:`fttpnn_pin.study.campaign.resumable_stage`) that replaces ``--out`` whole when the
reproduction succeeds and stays when it fails or is interrupted: an earlier ``--out`` is left
as it was, and a rerun redoes only the runs that are not finished — those of the stage, and
those of the earlier ``--out`` whose summary (scenario hash, spec, keys) and ``run.npz``
validate, which are hard-linked, not rerun. A changed ``--duration`` changes every run's
scenario hash: everything runs again.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, TextIO, TypeVar

import numpy as np

from ..control.registry import PAPER_CONTROLLERS
from ..errors import FttpnnError
from ..files import KINDS, atomic_write_text, check_output_folder, copy_file
from ..scenario.core import Scenario, apply_overrides, load_scenario, paper_scenario
from ..sim.results import Run
from ..study.campaign import Executed, resumable_stage, run_runs
from ..study.execute import RunFailedError, RunSpec
from ..study.executors import make_executor
from ..study.expand import scenario_hash
from ..study.render import generated_block, splice_generated
from .claims import evaluate_claims
from .convergence import comparisons, sweep_note
from .page import render
from .plan import PAYLOAD, Plan, paper_plan
from .robustness import robustness_table
from .whole_arms import whole_arm_table

__all__ = [
    "DRAWN_BUCKETS",
    "PaperRun",
    "drawn",
    "drawn_together",
    "longest_first",
    "paper_runs",
    "reproduce",
]

DRAWN_BUCKETS = 4000
"""Buckets a run is decimated into after its transient (:func:`drawn`): those of
:func:`fttpnn_pin.viz.style.thin` (``MAX_POINTS``), which draws each bucket's min and max."""


@dataclass(frozen=True)
class PaperRun:
    """One run of the plan as the runner takes it (:class:`~fttpnn_pin.study.campaign.PlannedRun`).

    Attributes:
        spec: the plan's entry.
        scenario: its scenario (the base with the overrides and ``--duration``).
        scenario_hash: :func:`~fttpnn_pin.study.expand.scenario_hash` of it.
    """

    spec: RunSpec
    scenario: Scenario
    scenario_hash: str

    @property
    def id(self) -> str:
        """Its folder under ``runs/``: the spec's name."""
        return self.spec.name

    @property
    def controller(self) -> str:
        """The controller's registry name."""
        return self.spec.controller


def paper_runs(plan: Plan, duration: float | None = None) -> list[PaperRun]:
    """The plan's runs with their scenarios, built (and validated) here, before any worker
    starts; ``duration`` [s] sets every run's simulated time (None: the scenario's)."""
    base = paper_scenario()
    extra = [] if duration is None else [f"timing.duration={duration!r}"]
    bases = {name: base if name == "paper" else load_scenario(name) for name in
             {s.base for s in plan.runs}}  # fmt: skip
    runs = []
    for spec in plan.runs:
        scenario = apply_overrides(bases[spec.base], [*spec.overrides, *extra])
        runs.append(PaperRun(spec, scenario, scenario_hash(scenario)))
    return runs


def longest_first(plan: Plan, runs: Sequence[PaperRun]) -> list[PaperRun]:
    """``runs`` in the order they are handed to the workers: the whole arms' first (5-10 s
    each against at most 2.5 s for any other, measured on a 2-core Xeon: they ended the plan
    and made its tail), then by plant steps, longest first, so that the last to finish are
    short. Only the execution order: every table keeps the plan's."""
    whole = {case.run for case in plan.whole_arms}

    def cost(run: PaperRun) -> tuple[bool, int]:
        timing = run.scenario.timing
        return run.id not in whole, -timing.steps * timing.plant_substeps

    return sorted(runs, key=cost)  # stable: the plan's order among equals


def _spec(run: PaperRun) -> dict[str, Any]:
    """The run's spec as its summary holds it (lists, not tuples): checked on resume."""
    return {"run": {**asdict(run.spec), "overrides": list(run.spec.overrides)}}


def _peak_rows(run: Run) -> np.ndarray:
    """The rows :func:`drawn_together` keeps of one run (increasing)."""
    dq = run["dq"]
    n_rows = int(dq.shape[0])
    size = n_rows // DRAWN_BUCKETS
    T = float(run.meta["scenario"]["funnel"]["T"])
    head = min(n_rows, int(np.floor(1.2 * T / float(run.meta["control_period"]))) + 2)
    if size < 2 or head >= n_rows:
        return np.arange(n_rows)
    usable = (n_rows - head) // size * size
    blocks = dq[head : head + usable].reshape(-1, size, dq.shape[1])
    starts = head + np.arange(0, usable, size)
    picks: list[np.ndarray] = [np.arange(head), starts, np.arange(head + usable, n_rows),
                               np.array([n_rows - 1])]  # fmt: skip
    picks += [starts + blocks.argmin(axis=1)[:, j] for j in range(dq.shape[1])]
    picks += [starts + blocks.argmax(axis=1)[:, j] for j in range(dq.shape[1])]
    return np.unique(np.concatenate(picks))


K = TypeVar("K")


def drawn_together(runs: Mapping[K, Run]) -> dict[K, Run]:
    """The runs one figure draws, each cut to the rows a figure needs, the same rows for all
    of them (a figure's panels select the first run's time window in every run).

    Every row up to 1.2 T (the transient and the first-0.1-s windows draw every instant),
    then per bucket of N / :data:`DRAWN_BUCKETS` rows (50 for 10 s at 20 kHz) its first row
    and the rows of each joint velocity's min and max, and the last row, united over the
    runs. The arrays a v2 file leaves out (x, the error, eps, ...) are rebuilt for these rows
    only; the velocity peaks are the rows of the tip velocity's and the error's spikes, so
    :func:`~fttpnn_pin.viz.style.thin`'s min/max envelope draws the picture it drew from
    every row (a stride alone would skip the FTTP-NN velocity spikes, a few samples long).
    Runs of different lengths keep their own rows.
    """
    grids = {(int(r["dq"].shape[0]), float(r.meta["control_period"])) for r in runs.values()}
    if len(grids) != 1:
        return {k: r.at_rows(_peak_rows(r)) for k, r in runs.items()}
    rows = np.unique(np.concatenate([_peak_rows(r) for r in runs.values()]))
    return {k: r.at_rows(rows) for k, r in runs.items()}


def drawn(run: Run) -> Run:
    """One run cut to the rows a figure needs (:func:`drawn_together`)."""
    return drawn_together({0: run})[0]


class _Runs:
    """The kept runs the figures read, loaded on first use and kept: ``runs.group(names)``
    those runs cut to common rows (:func:`drawn_together`), ``runs.full(name)`` one at every
    instant (the torques).

    Args:
        folder: the ``runs/`` folder.
        names: the runs that may be read (kept, not diverged).
    """

    def __init__(self, folder: Path, names: set[str]) -> None:
        self.folder, self.names = folder, names
        self._full: dict[str, Run] = {}
        self._groups: dict[tuple[str, ...], dict[str, Run]] = {}

    def __contains__(self, name: object) -> bool:
        return name in self.names

    def full(self, name: str) -> Run:
        from ..sim.results import load_run

        if name not in self._full:
            self._full[name] = load_run(self.folder / name)
        return self._full[name]

    def group(self, names: Sequence[str]) -> dict[str, Run]:
        key = tuple(names)
        if key not in self._groups:
            self._groups[key] = drawn_together({n: self.full(n) for n in key})
        return self._groups[key]


def _figure_runs(plan: Plan, summaries: dict[str, dict[str, Any]]) -> set[str]:
    """The runs a figure draws that can be drawn (kept and not diverged)."""
    swept = (*plan.eta_sweep, *plan.T_sweep, *plan.payload_runs)
    needed = {*PAPER_CONTROLLERS, *(name for _, name in swept)}
    needed |= {c.run for c in plan.robustness if c.group == "example arm" and "centre" in c.setting}
    return {n for n in needed if n in summaries and not summaries[n]["diverged"]}


def _figures(
    plan: Plan, runs: _Runs, summaries: dict[str, dict[str, Any]]
) -> list[tuple[str, str, Callable[[], Any]]]:
    """(file name, caption, maker) of every figure whose runs exist; a maker reads its runs
    from ``runs`` when it is called (so that a worker drawing one figure loads only those)."""
    from ..viz import paper, studies

    keys = [c for c in PAPER_CONTROLLERS if c in runs]
    eta_runs = [(v, n) for v, n in plan.eta_sweep if n in runs]
    T_runs = [(v, n) for v, n in plan.T_sweep if n in runs]
    payload_runs = [(c, n) for c, n in plan.payload_runs if n in runs]

    def main() -> dict[str, Run]:
        return runs.group(keys)

    def swept(members: list[tuple[Any, str]]) -> dict[Any, Run]:
        cut = runs.group([n for _, n in members])
        return {v: cut[n] for v, n in members}

    mass, when = PAYLOAD
    figures = [
        ("fig03_path.png", "Figure 3: end-effector path", lambda: paper.plot_path(main())),
        ("fig04_x1.png", "Figure 4: x1 trajectory and error", lambda: paper.plot_axis(main(), 0)),
        ("fig05_x2.png", "Figure 5: x2 trajectory and error", lambda: paper.plot_axis(main(), 1)),
        (
            "fig06_estimates.png",
            "Figure 6: network estimates of Hx, Cx, gx",
            lambda: paper.plot_estimates(main()["fttpnn"]),
        ),
        ("fig07_velocity.png", "Figure 7: velocity tracking", lambda: paper.plot_velocity(main())),
        (
            "fig08_torque.png",
            "Figure 8: joint torques",
            lambda: paper.plot_torque({c: runs.full(c) for c in keys}),
        ),
        (
            "fig09_errors.png",
            "Figure 9: errors against the preset bounds, transformed error",
            lambda: studies.plot_errors(main()),
        ),
        (
            "fig10_eta.png",
            "Figure 10: FTTP-NN error for different preset boundaries eta",
            lambda: studies.plot_sweep(
                swept(eta_runs), r"\eta", note=sweep_note(plan.eta_sweep, "eta", summaries)
            ),
        ),
        (
            "fig11_T.png",
            "Figure 11: FTTP-NN error for different preset times T",
            lambda: studies.plot_sweep(
                swept(T_runs), "T", "s", sweep_note(plan.T_sweep, "T", summaries)
            ),
        ),
        (
            "fig12_payload.png",
            f"Beyond the paper: a {mass:g} kg payload lands on the tip at t = {when:g} s",
            lambda: paper.plot_axis(
                swept(payload_runs),
                1,
                title=f"Beyond the paper: {mass:g} kg lands on the tip at t = {when:g} s "
                "(no controller is told); $x_2$ and its error",
            ),
        ),
    ]
    figures += _robustness_figures(plan, runs, summaries)
    if "fttpnn" not in keys:
        return []
    skip = {"fig10_eta.png"} if not eta_runs else set()
    skip |= {"fig11_T.png"} if not T_runs else set()
    skip |= {"fig12_payload.png"} if not payload_runs else set()
    return [f for f in figures if f[0] not in skip]


def _robustness_figures(
    plan: Plan, runs: _Runs, summaries: dict[str, dict[str, Any]]
) -> list[tuple[str, str, Callable[[], Any]]]:
    """Figures 13-15 (beyond the paper): the real-arm cases."""
    from ..viz import robustness

    if not plan.robustness:
        return []
    funnel = paper_scenario().funnel
    arms: dict[str, dict[str, str]] = {}
    for case in plan.robustness:
        if case.group == "example arm" and "centre" in case.setting and case.run in runs:
            arms.setdefault(case.setting, {})[case.controller] = case.run

    def example_arms() -> dict[str, dict[str, Run]]:
        out = {}
        for case, members in arms.items():
            cut = runs.group(list(members.values()))
            out[case] = {c: cut[n] for c, n in members.items()}
        return out

    return [
        (
            "fig13_saturation.png",
            "Figure 13 (beyond the paper): the paper's arm with its torque limited",
            lambda: robustness.plot_saturation(plan.robustness, summaries),
        ),
        (
            "fig14_faults.png",
            "Figure 14 (beyond the paper): sensors, plant mass error and disturbances",
            lambda: robustness.plot_faults(
                plan.robustness, summaries, funnel.eta_hi * funnel.beta_inf
            ),
        ),
        (
            "fig15_arms.png",
            "Figure 15 (beyond the paper): example arms with their URDF's effort limits",
            lambda: robustness.plot_example_arms(example_arms()),
        ),
    ]


_WORKER_RUNS: dict[str, _Runs] = {}
"""In a figure worker: the runs it has loaded, by ``runs/`` folder (one per reproduction),
kept between the figures it draws."""


def _draw(folder: str, summaries: dict[str, dict[str, Any]], filename: str, path: str) -> str:
    """Draw the figure ``filename`` of the results in ``folder`` to ``path``: the work of one
    figure task (in a worker process or in this one)."""
    from ..viz.style import save

    plan = paper_plan(paper_scenario())
    runs = _WORKER_RUNS.get(folder)
    if runs is None:
        _WORKER_RUNS.clear()  # another reproduction's runs: not read again
        runs = _WORKER_RUNS[folder] = _Runs(Path(folder), _figure_runs(plan, summaries))
    make = next(m for name, _, m in _figures(plan, runs, summaries) if name == filename)
    save(make(), path)
    return filename


def _replay(recorded: Any, path: Path) -> tuple[str | None, str, bool]:
    """Write the FTTP-NN replay page: (file name or None, note, whether it failed)."""
    from ..viz.replay.play import write_html_replay  # meshcat only when a page is written

    try:
        size = write_html_replay(recorded, path)
    except FttpnnError as exc:
        return None, f"not written: {exc}", True
    return path.name, f"{size / 1e6:.2g} MB; open it in a browser, it plays offline", False


def _start_figure_worker(parent: int) -> None:
    """A figure worker's initializer: die with the command, leave Ctrl-C to it (as the run
    workers do: :func:`fttpnn_pin.study.executors.die_with_parent`)."""
    import signal

    from ..study.executors import die_with_parent

    die_with_parent(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


FIGURE_ORDER = (
    "fig06_estimates.png", "fig09_errors.png", "fig15_arms.png", "fig10_eta.png",
    "fig11_T.png", "fig08_torque.png", "fig12_payload.png", "fig13_saturation.png",
    "fig04_x1.png", "fig07_velocity.png", "fig05_x2.png", "fig14_faults.png", "fig03_path.png",
)  # fmt: skip
"""The order figures are handed to the workers in: the costliest first (measured), so that
the last to finish are short."""


def _write_figures(
    plan: Plan,
    runs_dir: Path,
    summaries: dict[str, dict[str, Any]],
    out: Path,
    copy_to: Path | None,
    jobs: int,
    meanwhile: Callable[[], Any] = lambda: None,
) -> list[tuple[str, str]]:
    """Write every figure into ``out`` (and a copy into ``copy_to``), on ``jobs`` processes
    (1: this one), calling ``meanwhile`` in this process while the workers draw: (file name,
    caption), in the report's order. The bytes of a figure do not depend on the process that
    drew it."""
    import multiprocessing
    import os
    from concurrent.futures import ProcessPoolExecutor

    runs = _Runs(runs_dir, _figure_runs(plan, summaries))  # nothing is loaded to list them
    listed = [(name, caption) for name, caption, _ in _figures(plan, runs, summaries)]
    rank = {name: k for k, name in enumerate(FIGURE_ORDER)}
    order = sorted((name for name, _ in listed), key=lambda n: rank.get(n, len(rank)))
    folder = str(runs_dir.resolve())
    if jobs <= 1 or len(order) <= 1:
        for name in order:
            _draw(folder, summaries, name, str(out / name))
        _WORKER_RUNS.clear()
        meanwhile()
    else:
        with ProcessPoolExecutor(
            min(jobs, len(order)),
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_start_figure_worker,
            initargs=(os.getpid(),),
        ) as pool:
            futures = [pool.submit(_draw, folder, summaries, n, str(out / n)) for n in order]
            meanwhile()
            for future in futures:
                future.result()
    if copy_to is not None:
        copy_to.mkdir(parents=True, exist_ok=True)
        for name, _ in listed:
            copy_file(out / name, copy_to / name)
    return listed


def reproduce(
    out: Path,
    jobs: int,
    duration: float | None = None,
    *,
    figures_dir: Path | None = None,
    docs: Path | None = None,
    stream: TextIO | None = None,
) -> int:
    """Run the whole reproduction into ``out``, which is replaced whole when it succeeds.

    Everything is written into a stage beside ``out`` that outlives a failure
    (:func:`~fttpnn_pin.study.campaign.resumable_stage`): a failed or interrupted
    reproduction leaves an earlier ``out`` as it was, and a rerun redoes only the runs not
    finished there or in the earlier ``out`` (the module docstring).

    Args:
        out: output folder (checked with :func:`fttpnn_pin.files.check_output_folder`).
        jobs: worker processes (1: run in this process).
        duration: simulated time of every run [s]; None for the scenario's.
        figures_dir: also copy the figure PNGs there.
        docs: a Markdown file whose generated block gets the report's tables.
        stream: where progress goes (default: stderr at call time).

    Returns:
        the exit code: 0, or 1 when the replay page could not be written.

    Raises:
        RunFailedError: a run the package refused (not a divergence), naming it; the runs
            finished so far stay in the stage for a rerun.
    """
    started = time.perf_counter()
    stream = sys.stderr if stream is None else stream
    plan = paper_plan(paper_scenario())
    runs = paper_runs(plan, duration)
    command = "fttpnn-pin reproduce" + ("" if duration is None else f" --duration {duration:g}")
    target = check_output_folder(out, "--out", KINDS["reproduce"])
    executor = make_executor(jobs, None)
    try:
        with resumable_stage(target, command, KINDS["reproduce"]) as stage:
            executed = run_runs(
                longest_first(plan, runs), stage / "runs", executor, title="reproduce",
                stream=stream,
                keep=lambda run: run.spec.keep, attach=_spec, reduce=True, redo_failed=True,
                earlier=target / "runs" if target.is_dir() else None,
            )  # fmt: skip
            for run in runs:
                failed = executed.summaries[run.id].get("failed")
                if failed:
                    raise RunFailedError(f"run {run.id}: {failed}; a rerun redoes it")
            outcome = _render(stage, target, plan, executed, jobs, command, figures_dir, docs,
                              stream)  # fmt: skip
    finally:
        executor.close()
    print(
        f"reproduce: {len(plan.runs)} runs ({len(outcome['diverged'])} diverged), "
        f"{outcome['figures']} figures, "
        f"report {target / 'report.md'}; total wall time {time.perf_counter() - started:.1f} s",
        file=stream,
        flush=True,
    )
    return 1 if outcome["replay_failed"] else 0


def _render(
    out: Path,
    target: Path,
    plan: Plan,
    executed: Executed,
    jobs: int,
    command: str,
    figures_dir: Path | None,
    docs: Path | None,
    stream: TextIO,
) -> dict[str, Any]:
    """The figures, the replay page and the report, from the results in ``out`` (the stage
    of ``target``)."""
    from ..sim.results import load_run
    from . import report

    started = time.perf_counter()
    runs_dir = out / "runs"
    summaries = {s.name: executed.summaries[s.name] for s in plan.runs}
    compared = comparisons(plan, summaries, runs_dir)
    claims = evaluate_claims(summaries, plan.eta_sweep, plan.T_sweep)
    continuous = evaluate_claims(
        plan.continuous_summaries(summaries), plan.eta_sweep_continuous, plan.T_sweep_continuous
    )
    written: list[tuple[str | None, str, bool]] = [(None, "not written: the FTTP-NN run diverged",
                                                  False)]  # fmt: skip

    def replay_page() -> None:  # written while the workers draw the figures
        if "fttpnn" in _figure_runs(plan, summaries):
            path = out / "replay_fttpnn.html"
            written[0] = _replay(drawn(load_run(runs_dir / "fttpnn")), path)

    figures = _write_figures(plan, runs_dir, summaries, out, figures_dir, jobs, replay_page)
    drawing = time.perf_counter() - started
    replay, note, failed = written[0]
    print(f"figures: {len(figures)} written to {target}, and the replay page, in "
          f"{drawing:.1f} s", file=stream, flush=True)  # fmt: skip
    print(f"replay: {replay or ''} {note}", file=stream, flush=True)

    tables = [
        report.claims_table(claims, continuous),
        report.metrics_table([(s.name, s.label, summaries[s.name]) for s in plan.runs]),
        report.period_table(plan.period_cases, summaries),
        report.convergence_table(compared),
        robustness_table(plan.robustness, summaries),
        whole_arm_table(plan.whole_arms, summaries),
    ]
    walls = {n: w for n, w in executed.walls.items() if w is not None}
    info = {
        "command": command,
        "jobs": jobs,
        "run_wall": executed.wall,
        "ran": len(executed.ran),
        "runs": len(plan.runs),
        "walls": walls,
        "replay": replay,
        "replay_note": note,
    }
    md, page = render(tables, figures, info)
    atomic_write_text(out / "report.md", md)
    atomic_write_text(out / "report.html", page)
    if docs is not None:
        block = generated_block(tables, command)
        atomic_write_text(docs, splice_generated(docs.read_text(), block))
    print(f"report: {time.perf_counter() - started - drawing:.1f} s", file=stream, flush=True)
    return {
        "diverged": [n for n, s in summaries.items() if s["diverged"]],
        "figures": len(figures),
        "replay_failed": failed,
    }
