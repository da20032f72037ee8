"""``fttpnn-pin compare``: every controller on one scenario, metrics side by side.

The options are ``simulate``'s (:mod:`fttpnn_pin.cli.simulate`) without ``--controller``;
each run lands in ``OUT/<controller>/``.
"""

from __future__ import annotations

import argparse

from ..control.registry import PAPER_CONTROLLERS
from .simulate import add_run_options, run_controllers, scenario_from_args

__all__ = ["configure_parser", "run"]


def configure_parser(parser: argparse.ArgumentParser, command: str = "compare") -> None:
    """Add the arguments of ``compare``."""
    add_run_options(parser, command)


def run(args: argparse.Namespace) -> int:
    """Run ``compare``: the paper's controllers, and the saturation-aware FTTP-NN (ours) when
    the scenario limits the torque; returns the exit code."""
    names = list(PAPER_CONTROLLERS)
    if scenario_from_args(args).actuator.torque_limit is not None:
        names.append("fttpnn_aw")
    return run_controllers(args, names, per_controller=True)
