"""``fttpnn-pin reproduce``: every simulation of the paper's Section 4, its figures and report.

The runs are data (:func:`~fttpnn_pin.paper.plan.paper_plan`): the four controllers on
the paper's scenario, the FTTP-NN sweeps over the preset boundary eta and the preset time T
(Figures 10-11), and the control-period study (FTTP-NN and PID at half and double the period,
and with twice the plant substeps). :func:`fttpnn_pin.study.execute.execute` runs them, in parallel
with ``--jobs``, into ``runs/<name>/``; the files do not depend on the number of workers. A
run that diverges is a result (reported as "diverged at t = ... s (reason)"), not a crash.
Then come the convergence comparisons (:mod:`fttpnn_pin.paper.convergence`), the claims
(:mod:`fttpnn_pin.paper.claims`), Figures 3-11 (:mod:`fttpnn_pin.viz.paper`), the HTML replay of the
FTTP-NN run, and ``report.md`` / ``report.html``. This module is the glue and the command
line; the plan's and the studies' public names are re-exported here.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TextIO

from ..control.registry import PAPER_CONTROLLERS
from ..errors import FttpnnError
from ..files import atomic_write_text, check_output_folder, copy_file, staged_folder
from ..scenario.core import apply_overrides, load_scenario, paper_scenario
from ..study.execute import execute
from ..study.progress import RunProgress
from ..study.render import generated_block, splice_generated
from .claims import evaluate_claims
from .convergence import comparisons, sweep_note
from .page import render
from .plan import PAYLOAD, Plan, paper_plan
from .robustness import robustness_table
from .whole_arms import whole_arm_table

__all__ = ["reproduce"]


def _figures(
    plan: Plan, loaded: dict[str, Any], summaries: dict[str, dict[str, Any]]
) -> list[tuple[str, str, Callable[[], Any]]]:
    """(file name, caption, maker) of every figure whose runs exist."""
    from ..viz import paper, studies

    main = {c: loaded[c] for c in PAPER_CONTROLLERS if c in loaded}
    eta = {v: loaded[n] for v, n in plan.eta_sweep if n in loaded}
    T = {v: loaded[n] for v, n in plan.T_sweep if n in loaded}
    payload = {c: loaded[n] for c, n in plan.payload_runs if n in loaded}
    mass, when = PAYLOAD
    figures = [
        ("fig03_path.png", "Figure 3: end-effector path", lambda: paper.plot_path(main)),
        ("fig04_x1.png", "Figure 4: x1 trajectory and error", lambda: paper.plot_axis(main, 0)),
        ("fig05_x2.png", "Figure 5: x2 trajectory and error", lambda: paper.plot_axis(main, 1)),
        (
            "fig06_estimates.png",
            "Figure 6: network estimates of Hx, Cx, gx",
            lambda: paper.plot_estimates(main["fttpnn"]),
        ),
        ("fig07_velocity.png", "Figure 7: velocity tracking", lambda: paper.plot_velocity(main)),
        ("fig08_torque.png", "Figure 8: joint torques", lambda: paper.plot_torque(main)),
        (
            "fig09_errors.png",
            "Figure 9: errors against the preset bounds, transformed error",
            lambda: studies.plot_errors(main),
        ),
        (
            "fig10_eta.png",
            "Figure 10: FTTP-NN error for different preset boundaries eta",
            lambda: studies.plot_sweep(
                eta, r"\eta", note=sweep_note(plan.eta_sweep, "eta", summaries)
            ),
        ),
        (
            "fig11_T.png",
            "Figure 11: FTTP-NN error for different preset times T",
            lambda: studies.plot_sweep(T, "T", "s", sweep_note(plan.T_sweep, "T", summaries)),
        ),
        (
            "fig12_payload.png",
            f"Beyond the paper: a {mass:g} kg payload lands on the tip at t = {when:g} s",
            lambda: paper.plot_axis(
                payload,
                1,
                title=f"Beyond the paper: {mass:g} kg lands on the tip at t = {when:g} s "
                "(no controller is told); $x_2$ and its error",
            ),
        ),
    ]
    figures += _robustness_figures(plan, loaded, summaries)
    if "fttpnn" not in main:
        return []
    skip = {"fig10_eta.png"} if not eta else set()
    skip |= {"fig11_T.png"} if not T else set()
    skip |= {"fig12_payload.png"} if not payload else set()
    return [f for f in figures if f[0] not in skip]


def _robustness_figures(
    plan: Plan, loaded: dict[str, Any], summaries: dict[str, dict[str, Any]]
) -> list[tuple[str, str, Callable[[], Any]]]:
    """Figures 13-15 (beyond the paper): the real-arm cases."""
    from ..viz import robustness

    if not plan.robustness:
        return []
    funnel = paper_scenario().funnel
    arms: dict[str, dict[str, Any]] = {}
    for case in plan.robustness:
        if case.group == "example arm" and "centre" in case.setting and case.run in loaded:
            arms.setdefault(case.setting, {})[case.controller] = loaded[case.run]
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
            lambda: robustness.plot_example_arms(arms),
        ),
    ]


def _replay(recorded: Any, path: Path) -> tuple[str | None, str, bool]:
    """Write the FTTP-NN replay page: (file name or None, note, whether it failed)."""
    from ..viz.replay.play import write_html_replay  # meshcat only when a page is written

    try:
        size = write_html_replay(recorded, path)
    except FttpnnError as exc:
        return None, f"not written: {exc}", True
    return path.name, f"{size / 1e6:.2g} MB; open it in a browser, it plays offline", False


def _write_figures(
    plan: Plan,
    loaded: dict[str, Any],
    summaries: dict[str, dict[str, Any]],
    out: Path,
    copy_to: Path | None,
) -> list[tuple[str, str]]:
    """Write every figure into ``out`` (and a copy into ``copy_to``): (file name, caption)."""
    from ..viz.style import save

    written = []
    for filename, caption, make in _figures(plan, loaded, summaries):
        save(make(), out / filename)
        written.append((filename, caption))
        if copy_to is not None:
            copy_to.mkdir(parents=True, exist_ok=True)
            copy_file(out / filename, copy_to / filename)
    return written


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

    Everything is written under a staging name beside ``out`` and moved into place at the
    end (:func:`fttpnn_pin.files.staged_folder`): a failed or interrupted reproduction leaves
    an earlier ``out`` as it was.

    Args:
        out: output folder (checked with :func:`fttpnn_pin.files.check_output_folder`).
        jobs: worker processes (1: run in this process).
        duration: simulated time of every run [s]; None for the scenario's.
        figures_dir: also copy the figure PNGs there.
        docs: a Markdown file whose generated block gets the report's tables.
        stream: where progress goes (default: stderr at call time).

    Returns:
        the exit code: 0, or 1 when the replay page could not be written.
    """
    started = time.perf_counter()
    stream = sys.stderr if stream is None else stream
    base = paper_scenario()
    plan = paper_plan(base)
    extra = [] if duration is None else [f"timing.duration={duration!r}"]
    # Built (and validated) here, before any worker starts.
    bases = {name: base if name == "paper" else load_scenario(name) for name in
             {s.base for s in plan.runs}}  # fmt: skip
    scenarios = {s.name: apply_overrides(bases[s.base], [*s.overrides, *extra]) for s in plan.runs}
    command = "fttpnn-pin reproduce" + ("" if duration is None else f" --duration {duration:g}")
    target = check_output_folder(out, "--out")
    with staged_folder(target, command) as stage:
        outcome = _reproduce_into(
            stage, target, plan, scenarios, jobs, command, figures_dir, docs, stream, started
        )
    print(
        f"reproduce: {len(plan.runs)} runs ({len(outcome['diverged'])} diverged), "
        f"{outcome['figures']} figures, "
        f"report {target / 'report.md'}; total wall time {time.perf_counter() - started:.1f} s",
        file=stream,
        flush=True,
    )
    return 1 if outcome["replay_failed"] else 0


def _reproduce_into(
    out: Path,
    target: Path,
    plan: Plan,
    scenarios: dict[str, Any],
    jobs: int,
    command: str,
    figures_dir: Path | None,
    docs: Path | None,
    stream: TextIO,
    started: float,
) -> dict[str, Any]:
    """The reproduction written into ``out`` (the staging folder of ``target``)."""
    from ..sim.results import load_run
    from . import report

    runs_dir = out / "runs"
    progress = RunProgress(len(plan.runs), stream)
    summaries = execute(plan.runs, scenarios, runs_dir, jobs, progress)
    run_wall = time.perf_counter() - started

    compared = comparisons(plan, summaries, runs_dir)
    claims = evaluate_claims(summaries, plan.eta_sweep, plan.T_sweep)
    continuous = evaluate_claims(
        plan.continuous_summaries(summaries), plan.eta_sweep_continuous, plan.T_sweep_continuous
    )
    swept = (*plan.eta_sweep, *plan.T_sweep, *plan.payload_runs)
    needed = {*PAPER_CONTROLLERS, *(name for _, name in swept)}
    needed |= {c.run for c in plan.robustness if c.group == "example arm" and "centre" in c.setting}
    loaded = {n: load_run(runs_dir / n) for n in sorted(needed) if not summaries[n]["diverged"]}
    figures = _write_figures(plan, loaded, summaries, out, figures_dir)
    print(f"figures: {len(figures)} written to {target}", file=stream, flush=True)
    replay, note, failed = None, "not written: the FTTP-NN run diverged", False
    if "fttpnn" in loaded:
        replay, note, failed = _replay(loaded["fttpnn"], out / "replay_fttpnn.html")
    print(f"replay: {replay or ''} {note}", file=stream, flush=True)

    tables = [
        report.claims_table(claims, continuous),
        report.metrics_table([(s.name, s.label, summaries[s.name]) for s in plan.runs]),
        report.period_table(plan.period_cases, summaries),
        report.convergence_table(compared),
        robustness_table(plan.robustness, summaries),
        whole_arm_table(plan.whole_arms, summaries),
    ]
    info = {
        "command": command,
        "jobs": jobs,
        "run_wall": run_wall,
        "walls": progress.walls,
        "replay": replay,
        "replay_note": note,
    }
    md, page = render(tables, figures, info)
    atomic_write_text(out / "report.md", md)
    atomic_write_text(out / "report.html", page)
    if docs is not None:
        block = generated_block(tables, command)
        atomic_write_text(docs, splice_generated(docs.read_text(), block))
    return {
        "diverged": [n for n, s in summaries.items() if s["diverged"]],
        "figures": len(figures),
        "replay_failed": failed,
    }
