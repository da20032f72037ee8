"""``fttpnn-pin scale``: a complete scenario for your arm, the paper's tuning scaled to it.

    fttpnn-pin scale --urdf ARM.urdf [--tip-frame F] [--centre C1,C2[,C3] --radius R] > my.toml

The gain-scaling rule of docs/your-arm.md as a command (:func:`fttpnn_pin.scenario.fit`):
a reference circle (chosen when not given), mu measured at x(0), funnel and gains scaled, the
URDF's effort limits as ``actuator.torque_limit`` when it gives them. The TOML goes to stdout
(``--config my.toml`` runs it); what was measured goes into its header comments.
"""

from __future__ import annotations

import argparse
import math

from ..errors import ConfigError
from ..scenario.fit import fit_scenario
from ..scenario.parts import ArmConfig
from ..scenario.toml_text import scenario_to_toml
from .options import add_arm_options, arm_config_from_args

__all__ = ["configure_parser", "run"]


def _numbers(text: str, option: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if not values or not all(math.isfinite(v) for v in values):
        raise ConfigError(f"{option} must be finite numbers separated by commas, got '{text}'")
    return values


def configure_parser(parser: argparse.ArgumentParser, command: str = "scale") -> None:
    """Add the arguments of ``scale``."""
    add_arm_options(parser, structure=True)
    parser.add_argument(
        "--centre", metavar="C1,C2[,C3]", help="circle centre [m] (default: chosen)"
    )
    parser.add_argument("--radius", type=float, metavar="R", help="circle radius [m]")
    parser.add_argument(
        "--on-path", action="store_true", help="start on the circle, not at its centre"
    )
    parser.add_argument(
        "--torque-limit",
        default="auto",
        metavar="auto|urdf|none|N",
        help="actuator.torque_limit: auto (the URDF's effort limits if it has them), urdf, "
        "none, or a number [N m]",
    )
    parser.add_argument("--name", help="the scenario's name (default: the URDF's file name)")


def run(args: argparse.Namespace) -> int:
    """Print the fitted scenario as TOML."""
    config = arm_config_from_args(ArmConfig(), args)
    centre = None if args.centre is None else _numbers(args.centre, "--centre")
    if args.radius is not None and not (math.isfinite(args.radius) and args.radius > 0):
        raise ConfigError(f"--radius {args.radius} must be a finite number > 0 [m]")
    limit: str | float = args.torque_limit
    if limit not in ("auto", "urdf", "none"):
        limit = _numbers(str(limit), "--torque-limit")[0]
        if not limit > 0:
            raise ConfigError(f"--torque-limit {limit} must be > 0 [N m]")
    fit = fit_scenario(
        config,
        centre=centre,
        radius=args.radius,
        on_path=args.on_path,
        torque_limit=limit,
        name=args.name,
    )
    effort = ", ".join("none" if e is None else f"{e:g}" for e in fit.effort)
    header = (
        f"Written by fttpnn-pin scale for {config.urdf or 'the paper arm'}.\n"
        f"The paper's funnel and gains scaled by s = {fit.length:.4g} (the circle's radius over "
        f"the paper's 0.5 m)\nand mu = {fit.mass:.4g} (workspace inertia at x(0) over the paper "
        f"arm's; docs/your-arm.md).\nURDF effort limits [N m]: {effort}."
        + (" The circle was chosen here: check it fits your task." if fit.chosen else "")
    )
    print(scenario_to_toml(fit.scenario, header), end="")
    return 0
