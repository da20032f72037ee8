"""``fttpnn-pin validate``: is this URDF the paper's arm, or what its model is.

``--params paper`` (default) asks "is this URDF the paper's arm?"; ``--params urdf`` "does
the paper's form with the URDF's own P, l1, l2, g describe it?", or, for an arm of 3 or more
joints, for which the paper has no closed form, "does its model have the properties the
controller relies on?", in the task ``--task`` names (planar, position, pose; with more
joints than task coordinates, in the operational-space form). The checks are
:mod:`fttpnn_pin.validate`.

Two verdicts, and the exit code says which held (:data:`fttpnn_pin.validate.EXIT_CODES`):
0 the URDF's Pinocchio model is consistent and (where compared) the paper's closed forms
describe it; 3 the model is consistent, usable with ``simulate``, but the closed forms do not
describe the arm; 1 the model itself is not consistent; 2 bad input.
"""

from __future__ import annotations

import argparse
import json

from ..errors import ConfigError, ModelError
from ..model.analytic import PAPER_PARAMS, PaperParams
from ..model.params import derive_paper_params
from ..scenario.parts import ArmConfig
from ..scenario.resolve import load_arm_config
from ..validate.report import format_report
from ..validate.session import EXIT_CODES, MAX_SAMPLES, validate_arm
from .options import add_arm_options, arm_config_from_args

__all__ = ["configure_parser", "run"]


def configure_parser(parser: argparse.ArgumentParser, command: str = "validate") -> None:
    """Add the ``validate`` arguments."""
    add_arm_options(parser, structure=True)
    parser.add_argument("--samples", type=int, default=1000, help="random states (default 1000)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument(
        "--params",
        choices=("paper", "urdf"),
        default="paper",
        help="paper: is this the paper's arm?  urdf: does the analytic form with "
        "P, l1, l2 derived from the URDF describe it? (3 or more joints: model-independent "
        "checks only, in the operational-space form when there are more joints than task "
        "coordinates) (default paper)",
    )
    parser.add_argument("--json", action="store_true", help="print the report as JSON only")
    parser.epilog = "exit codes: " + "; ".join(
        f"{code} {text}" for code, text in {**EXIT_CODES, 2: "bad input"}.items()
    )


def run(args: argparse.Namespace) -> int:
    """Run ``validate``; returns 0, 1 or 3 (the module docstring)."""
    config = arm_config_from_args(ArmConfig(), args)
    if args.samples < 1:  # before loading: the cheaper error first
        raise ConfigError(f"--samples {args.samples} must be at least 1", key="samples")
    if args.samples > MAX_SAMPLES:
        raise ConfigError(
            f"--samples {args.samples} must be in 1 .. {MAX_SAMPLES:,} (about half a millisecond "
            f"a state: {MAX_SAMPLES:,} take minutes, {args.samples:,} would take "
            f"~{args.samples * 5e-4 / 3600:.3g} h)",
            key="samples",
        )
    arm = load_arm_config(config)
    if arm.n != 2 and args.params == "paper":
        raise ModelError(
            f"{arm.urdf_path} has {arm.n} joints, so it is not the paper's arm: that needs "
            "exactly two revolute joints (--params urdf checks any arm's model)"
        )
    params: PaperParams | None
    if args.params == "paper":
        params = PAPER_PARAMS
    else:  # the paper has closed forms for a planar 2-joint arm only
        params = derive_paper_params(arm) if arm.n == 2 else None
    report = validate_arm(arm, params, args.samples, args.seed, params_label=args.params)
    print(json.dumps(report.to_dict(), indent=2) if args.json else format_report(report))
    return report.exit_code
