"""``fttpnn-pin simulate``: one controller on a scenario -> ``run.npz``, ``summary.json``, a table.

The scenario is read (``--config``), the arm options and ``--duration`` are applied with
:func:`dataclasses.replace`, then every ``--set`` (which wins). ``compare``
(:mod:`fttpnn_pin.cli.compare`) shares the options and the table.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from ..control.registry import CONTROLLERS
from ..errors import ConfigError
from ..scenario.core import Scenario, apply_overrides, load_scenario
from ..scenario.resolve import arm_for
from ..sim.loop import simulate
from ..sim.metrics import summarize
from .options import add_arm_options, arm_config_from_args

__all__ = ["add_run_options", "configure_parser", "format_table", "run", "run_controllers"]

_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("settling_time", "settle [s]", "{:.4g}"),
    ("max_abs_error_after_T", "max|e| t>T [m]", "{:.3e}"),
    ("rms_error_after_T", "RMS e t>T [m]", "{:.3e}"),
    ("iae", "IAE [m s]", "{:.3e}"),
    ("peak_torque", "peak tau [N m]", "{:.4g}"),
    ("funnel_violations", "violations", "{:d}"),
    ("first_violation_time", "first viol. [s]", "{:.4g}"),
)


def add_run_options(parser: argparse.ArgumentParser, command: str) -> None:
    """The options ``simulate`` and ``compare`` share."""
    parser.add_argument(
        "--config", metavar="FILE.toml", help="scenario file or shipped name (default: paper)"
    )
    parser.add_argument("--duration", type=float, metavar="S", help="simulated time [s]")
    add_arm_options(parser)
    parser.add_argument("--out", metavar="DIR", help=f"output folder (default: results/{command})")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario value, e.g. --set fttpnn.K=40 (repeatable)",
    )
    parser.add_argument(
        "--plot", action="store_true", help="also write figures (path, per-axis error, torque)"
    )


def configure_parser(parser: argparse.ArgumentParser, command: str = "simulate") -> None:
    """Add the arguments of ``simulate``."""
    parser.add_argument("--controller", choices=CONTROLLERS, default="fttpnn")
    add_run_options(parser, command)


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    """The scenario the options name: ``--config``, then the arm options and ``--duration``,
    then ``--set``."""
    scenario = load_scenario(args.config)
    arm = arm_config_from_args(scenario.arm, args)
    timing = scenario.timing
    if args.duration is not None:
        timing = dataclasses.replace(timing, duration=args.duration)
    scenario = dataclasses.replace(scenario, arm=arm, timing=timing)
    return apply_overrides(scenario, list(args.set)) if args.set else scenario


def format_table(summaries: Sequence[Mapping[str, Any]]) -> str:
    """A plain-text table of summaries, one row per controller."""
    head = ["controller", *(label for _, label, _ in _COLUMNS)]
    rows = []
    for s in summaries:
        cells = [str(s["controller"])]
        for key, _, fmt in _COLUMNS:
            v = s.get(key)
            cells.append(
                "never"
                if v is None and key == "settling_time"
                else "-"
                if v is None
                else fmt.format(v)
            )
        rows.append(cells)
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
    lines = ["  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) for r in [head, *rows]]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _progress(label: str) -> Callable[[float], None]:
    """A progress callback that redraws one line on a terminal (and prints nothing in a pipe)."""

    def report(fraction: float) -> None:
        if sys.stderr.isatty():
            print(
                f"\r{label}: {100 * fraction:5.1f} %",
                end="" if fraction < 1 else "\n",
                file=sys.stderr,
            )

    return report


def run_controllers(args: argparse.Namespace, names: Sequence[str], per_controller: bool) -> int:
    """Simulate each controller of ``names`` on the options' scenario, save, print the table.

    Args:
        args: parsed options of :func:`add_run_options`.
        names: controllers to run, in order.
        per_controller: save each run into ``OUT/<controller>/`` (else into ``OUT``).
    """
    scenario = scenario_from_args(args)
    out = Path(args.out or f"results/{args.command}")
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out} exists and is not a folder; choose another path")
    arm = arm_for(scenario)
    summaries, runs = [], {}
    for name in names:
        result = simulate(scenario, name, arm=arm, progress=_progress(name))
        summary = summarize(result)
        path = result.save(out / name if per_controller else out, summary)
        summaries.append(summary)
        if args.plot:
            runs[name] = result
        print(
            f"{name}: {result.meta['duration']:.4g} s simulated "
            f"in {result.wall_time:.2f} s -> {path}"
        )
    print(format_table(summaries))
    if args.plot:
        from ..viz.any_arm import write_figures  # matplotlib only when asked for

        for path in write_figures(runs, out):
            print(f"figure: {path}")
    return 0


def run(args: argparse.Namespace) -> int:
    """Run ``simulate``; returns the exit code."""
    return run_controllers(args, [args.controller], per_controller=False)
