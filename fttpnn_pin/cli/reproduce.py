"""``fttpnn-pin reproduce``: the paper's Section 4 (:mod:`fttpnn_pin.paper.reproduction`)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..errors import ConfigError
from ..files import (
    KINDS,
    check_not_inside,
    check_output_dir,
    check_output_file,
    check_output_folder,
)
from ..limits import usable_cores
from ..paper.reproduction import reproduce
from ..study.render import BEGIN, END

__all__ = ["configure_parser", "run"]


def configure_parser(parser: argparse.ArgumentParser, command: str = "reproduce") -> None:
    """Add the arguments of ``reproduce``."""
    parser.add_argument(
        "--out",
        metavar="DIR",
        default="results/reproduce",
        help="output folder, replaced whole when the reproduction succeeds; a rerun resumes, "
        "running only what is not finished (default: results/reproduce)",
    )
    parser.add_argument(
        "--jobs",
        type=int,
        default=usable_cores(),
        metavar="N",
        help="runs in parallel (default: the CPUs this process may use); the results do not "
        "depend on it",
    )
    parser.add_argument(
        "--duration",
        type=float,
        metavar="S",
        help="simulated time of every run [s] (default: the paper's 10 s)",
    )
    parser.add_argument("--figures", metavar="DIR", help="also copy the figure PNGs into DIR")
    parser.add_argument(
        "--docs", metavar="FILE.md", help=f"rewrite the tables between {BEGIN} and {END} in FILE.md"
    )


def run(args: argparse.Namespace) -> int:
    """Check the arguments, then run :func:`reproduce`."""
    out = check_output_folder(args.out, "--out", KINDS["reproduce"])
    if args.jobs < 1:
        raise ConfigError(f"--jobs {args.jobs} must be >= 1", key="jobs")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise ConfigError(f"--duration {args.duration} must be a finite number > 0 [s]")
    figures = Path(args.figures) if args.figures else None
    if figures is not None:
        # a folder the figures are copied into (not replaced): a folder or absent, writable
        check_output_dir(figures, "--figures")
        check_not_inside(figures, "--figures", out, "--out")
    docs = Path(args.docs) if args.docs else None
    if docs is not None:
        check_output_file(docs, "--docs")  # before it is read: a FIFO would never answer
        if not docs.is_file() or BEGIN not in docs.read_text(errors="replace"):
            raise ConfigError(
                f"--docs {docs} must be an existing file with a {BEGIN} ... {END} block"
            )
    return reproduce(out, args.jobs, args.duration, figures_dir=figures, docs=docs)
