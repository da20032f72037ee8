"""``fttpnn-pin compare``: every controller on one scenario, metrics side by side.

The options are ``simulate``'s (:mod:`fttpnn_pin.cli.simulate`) without ``--controller``;
each run lands in ``OUT/<controller>/``.
"""

from __future__ import annotations

import argparse

from ..control.registry import CONTROLLERS
from .simulate import add_run_options, run_controllers

__all__ = ["configure_parser", "run"]


def configure_parser(parser: argparse.ArgumentParser, command: str = "compare") -> None:
    """Add the arguments of ``compare``."""
    add_run_options(parser, command)


def run(args: argparse.Namespace) -> int:
    """Run ``compare``; returns the exit code."""
    return run_controllers(args, CONTROLLERS, per_controller=True)
