"""``fttpnn-pin simulate`` and ``fttpnn-pin compare``: argument glue around :func:`simulate`."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .arm_config import arm_for
from .controllers import CONTROLLERS
from .errors import ConfigError
from .metrics import summarize
from .scenario import Scenario, apply_overrides, load_scenario
from .simulate import simulate

__all__ = ["configure_parser", "format_table", "run"]

_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("settling_time", "settle [s]", "{:.4g}"),
    ("max_abs_error_after_T", "max|e| t>T [m]", "{:.3e}"),
    ("rms_error_after_T", "RMS e t>T [m]", "{:.3e}"),
    ("iae", "IAE [m s]", "{:.3e}"),
    ("peak_torque", "peak tau [N m]", "{:.4g}"),
    ("funnel_violations", "violations", "{:d}"),
    ("first_violation_time", "first viol. [s]", "{:.4g}"),
)


def configure_parser(parser: argparse.ArgumentParser, command: str) -> None:
    """Add the arguments of ``simulate`` or ``compare``."""
    parser.add_argument(
        "--config", metavar="FILE.toml", help="scenario file (default: the paper's)"
    )
    if command == "simulate":
        parser.add_argument("--controller", choices=CONTROLLERS, default="fttpnn")
    parser.add_argument("--duration", type=float, metavar="S", help="simulated time [s]")
    parser.add_argument(
        "--urdf",
        metavar="PATH",
        help="arm to simulate (= --set arm.urdf=PATH); a file or package://example-robot-data/...",
    )
    parser.add_argument("--tip-frame", metavar="NAME", help="controlled frame (= arm.tip_frame)")
    parser.add_argument(
        "--gravity",
        metavar="GX,GY,GZ",
        help="world gravity [m/s^2] (= arm.gravity); write --gravity=-9.8,0,0 if it starts with -",
    )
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


def _scenario(args: argparse.Namespace) -> Scenario:
    scenario = load_scenario(args.config)
    overrides = []
    if args.urdf is not None:
        overrides.append(f"arm.urdf={json.dumps(args.urdf)}")
    if args.tip_frame is not None:
        overrides.append(f"arm.tip_frame={json.dumps(args.tip_frame)}")
    if args.gravity is not None:
        overrides.append(f"arm.gravity=[{args.gravity}]")
    if args.duration is not None:
        overrides.append(f"timing.duration={args.duration!r}")
    overrides += list(args.set)  # explicit --set wins
    return apply_overrides(scenario, overrides) if overrides else scenario


def format_table(summaries: list[dict[str, Any]]) -> str:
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


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    scenario = _scenario(args)
    out = Path(args.out or f"results/{args.command}")
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out} exists and is not a folder; choose another path")
    arm = arm_for(scenario)
    names = [args.controller] if args.command == "simulate" else list(CONTROLLERS)
    summaries, runs = [], {}
    for name in names:
        result = simulate(scenario, name, arm=arm, progress=_progress(name))
        summary = summarize(result)
        target = out if args.command == "simulate" else out / name
        path = result.save(target, summary)
        summaries.append(summary)
        if args.plot:
            runs[name] = result
        print(
            f"{name}: {result.meta['duration']:.4g} s simulated "
            f"in {result.wall_time:.2f} s -> {path}"
        )
    print(format_table(summaries))
    if args.plot:
        from .plots_arm import write_figures  # matplotlib only when asked for

        for path in write_figures(runs, out):
            print(f"figure: {path}")
    return 0
