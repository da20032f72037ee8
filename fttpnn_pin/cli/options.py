"""Options several commands share: the arm (``--urdf``, ``--tip-frame``, ``--gravity``, ...)
and the output folder.

Parsed text becomes typed values here, once; they are applied to a scenario's
:class:`~fttpnn_pin.scenario.ArmConfig` with :func:`dataclasses.replace`, never by writing
TOML text.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from typing import Any

from ..errors import ConfigError
from ..limits import usable_cores
from ..scenario.parts import ArmConfig
from ..values import TASKS

__all__ = [
    "add_arm_options",
    "arm_config_from_args",
    "parse_gravity",
    "parse_joints",
    "parse_tip_offset",
]


def add_executor_options(parser: argparse.ArgumentParser, what: str) -> None:
    """Add ``--jobs N`` and ``--dask ADDRESS`` (one or the other): where a study's or a
    tune's runs execute (:mod:`fttpnn_pin.study.executors`); ``what`` names what does not
    depend on it (``results``, ``the trials``)."""
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        "--jobs",
        type=int,
        default=usable_cores(),
        metavar="N",
        help=f"local worker processes (default: the CPUs this process may use); {what} do not "
        "depend on it",
    )
    where.add_argument(
        "--dask",
        metavar="ADDRESS",
        help="run on a Dask scheduler (tcp://HOST:8786), or local:N for a LocalCluster of N "
        "worker processes",
    )


def add_arm_options(parser: argparse.ArgumentParser, *, structure: bool = False) -> None:
    """Add ``--urdf``, ``--tip-frame``, ``--gravity`` (and, with ``structure``, ``--tip-offset``,
    ``--joints`` and ``--task``)."""
    parser.add_argument(
        "--urdf",
        metavar="PATH",
        help="the arm: a URDF file or package://example-robot-data/... (= arm.urdf; default: "
        "the paper's arm)",
    )
    parser.add_argument(
        "--tip-frame",
        metavar="NAME",
        help="controlled frame (= arm.tip_frame; default: 'tip' or the last frame)",
    )
    parser.add_argument(
        "--gravity",
        metavar="GX,GY,GZ",
        help="world gravity [m/s^2] (= arm.gravity); write --gravity=-9.8,0,0 if it starts with -",
    )
    if structure:
        parser.add_argument(
            "--tip-offset",
            metavar="X,Y,Z",
            help="control this point [m] in the tip frame's coordinates instead of its origin "
            "(= arm.tip_offset)",
        )
        parser.add_argument(
            "--joints",
            metavar="NAME,NAME,...",
            help="keep these joints (default: the tip's chain), lock the others at their "
            "neutral angle (= arm.joints)",
        )
        parser.add_argument(
            "--task",
            choices=tuple(TASKS),
            help="what is controlled (= arm.task): planar (2 coordinates), position (x, y, z) "
            "or pose (position and orientation); default: planar with 2 joints, else position",
        )


def _parse_triple(text: str, option: str, names: str, unit: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(part) for part in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        key = f"arm.{option.replace('-', '_')}"
        raise ConfigError(
            f"--{option} (= {key}) must be three finite numbers {names} in {unit}, got '{text}'",
            key=key,
        )
    return values[0], values[1], values[2]


def parse_gravity(text: str) -> tuple[float, float, float]:
    """Parse "GX,GY,GZ" [m/s^2] into three finite floats.

    Raises:
        ConfigError: not three comma-separated finite numbers.
    """
    return _parse_triple(text, "gravity", "GX,GY,GZ", "m/s^2")


def parse_tip_offset(text: str) -> tuple[float, float, float]:
    """Parse "X,Y,Z" [m] into three finite floats.

    Raises:
        ConfigError: not three comma-separated finite numbers.
    """
    return _parse_triple(text, "tip-offset", "X,Y,Z", "m")


def parse_joints(text: str) -> tuple[str, ...]:
    """Parse "NAME,NAME,..." into joint names (checked against the URDF when it loads).

    Raises:
        ConfigError: an empty name or a name given twice.
    """
    names = tuple(part.strip() for part in text.split(","))
    if not all(names) or len(set(names)) != len(names):
        raise ConfigError(
            f"--joints (= arm.joints) must be distinct joint names separated by commas, "
            f"got '{text}'",
            key="arm.joints",
        )
    return names


def arm_config_from_args(base: ArmConfig, args: argparse.Namespace) -> ArmConfig:
    """``base`` with every arm option given on the command line applied.

    Args:
        base: the scenario's arm section (or the default, for ``validate``).
        args: parsed arguments of a parser that :func:`add_arm_options` configured.
    """
    changes: dict[str, Any] = {}
    if args.urdf is not None:
        changes["urdf"] = args.urdf
    if args.tip_frame is not None:
        changes["tip_frame"] = args.tip_frame
    if args.gravity is not None:
        changes["gravity"] = parse_gravity(args.gravity)
    if getattr(args, "tip_offset", None) is not None:
        changes["tip_offset"] = parse_tip_offset(args.tip_offset)
    if getattr(args, "joints", None) is not None:
        changes["joints"] = parse_joints(args.joints)
    if getattr(args, "task", None) is not None:
        changes["task"] = args.task
    return dataclasses.replace(base, **changes) if changes else base
