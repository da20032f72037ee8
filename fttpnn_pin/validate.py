"""``fttpnn-pin validate``: is this URDF the paper's arm, or what its model is.

The command line and the printed tables; the checks themselves are in
:mod:`fttpnn_pin.checks` (one run, the report), :mod:`fttpnn_pin.closed_form_checks` (the
paper's closed forms against Pinocchio), :mod:`fttpnn_pin.property_checks` (what holds for
any arm) and :mod:`fttpnn_pin.comparison` (tolerances). ``--params paper`` (default)
asks "is this URDF the paper's arm?"; ``--params urdf`` "does the paper's form with the
URDF's own P, l1, l2, g describe it?", or, for an arm of 3 joints, for which the paper has
no closed form, "does its model have the properties the controller relies on?".
"""

from __future__ import annotations

import argparse
import json
import math

from .analytic import PAPER_PARAMS
from .arm import load_arm
from .checks import DQ_RANGE, MAX_COND, TAU_RANGE, ParamRow, ValidationReport, validate_arm
from .comparison import CheckRow
from .errors import ConfigError, ModelError
from .params import derive_paper_params

__all__ = [
    "CheckRow",
    "ParamRow",
    "ValidationReport",
    "configure_parser",
    "format_report",
    "parse_gravity",
    "parse_joints",
    "parse_tip_offset",
    "run",
    "validate_arm",
]

_SOURCES = {
    "paper": "the paper's (--params paper)",
    "urdf": "derived from the URDF (--params urdf)",
}


def configure_parser(parser: argparse.ArgumentParser, command: str) -> None:
    """Add the ``validate`` arguments."""
    parser.add_argument(
        "--urdf",
        help="URDF to check, a path or package://example-robot-data/... (default: the paper's arm)",
    )
    parser.add_argument("--tip-frame", help="controlled frame (default: 'tip' or last frame)")
    parser.add_argument(
        "--tip-offset",
        metavar="X,Y,Z",
        help="control this point [m] in the tip frame's coordinates instead of its origin",
    )
    parser.add_argument(
        "--joints",
        metavar="NAME,NAME,...",
        help="keep these joints (two or three), lock the others at their neutral angle",
    )
    parser.add_argument("--samples", type=int, default=1000, help="random states (default 1000)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument(
        "--gravity",
        metavar="GX,GY,GZ",
        help="world gravity [m/s^2]; write --gravity=-9.8,0,0 if it starts with -",
    )
    parser.add_argument(
        "--params",
        choices=("paper", "urdf"),
        default="paper",
        help="paper: is this the paper's arm?  urdf: does the analytic form with "
        "P, l1, l2 derived from the URDF describe it? (3 joints: model-independent "
        "checks only) (default paper)",
    )
    parser.add_argument("--json", action="store_true", help="print the report as JSON only")


def run(args: argparse.Namespace) -> int:
    """Run ``validate``: 0 when everything passes, 1 on any mismatch."""
    gravity = None if args.gravity is None else parse_gravity(args.gravity)
    offset = None if args.tip_offset is None else parse_tip_offset(args.tip_offset)
    joints = None if args.joints is None else parse_joints(args.joints)
    if args.samples <= 0:  # before loading: the cheaper error first
        raise ConfigError(f"--samples must be positive, got {args.samples}", key="samples")
    arm = load_arm(args.urdf, args.tip_frame, gravity, tip_offset=offset, joints=joints)
    if arm.n != 2 and args.params == "paper":
        raise ModelError(
            f"{arm.urdf_path} has {arm.n} joints, so it is not the paper's arm: that needs "
            "exactly two revolute joints (--params urdf checks any arm's model)"
        )
    if args.params == "paper":
        params = PAPER_PARAMS
    else:  # the paper has closed forms for a planar 2-joint arm only
        params = derive_paper_params(arm) if arm.n == 2 else None
    report = validate_arm(arm, params, args.samples, args.seed, params_label=args.params)
    print(json.dumps(report.to_dict(), indent=2) if args.json else format_report(report))
    return 0 if report.passed else 1


def _parse_triple(text: str, option: str, names: str, unit: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(part) for part in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise ConfigError(
            f"--{option} must be three finite numbers {names} in {unit}, got '{text}'",
            key=option.replace("-", "_"),
        )
    return values  # type: ignore[return-value]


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
    """Parse "NAME,NAME,..." into joint names (checked against the URDF by load_arm).

    Raises:
        ConfigError: an empty name or a name given twice.
    """
    names = tuple(part.strip() for part in text.split(","))
    if not all(names) or len(set(names)) != len(names):
        raise ConfigError(
            f"--joints must be distinct joint names separated by commas, got '{text}'",
            key="joints",
        )
    return names


def _fmt(v: float) -> str:
    return "-" if math.isnan(v) else f"{v:.3g}"


def _header(report: ValidationReport) -> list[str]:
    n = len(report.joints)
    g = ", ".join(f"{v:g}" for v in report.gravity)
    if report.analytic:
        model = f"P, l1, l2, g: {_SOURCES.get(report.params_label, report.params_label)}"
        skipped_for = "Hx, Cx, gx, Properties 1-2, (50) and IK(FK(q))"
    else:
        model = f"none: {_no_closed_form(n)}"
        skipped_for = "Properties 1-2 and (50)"
    return [
        f"URDF        {report.urdf} (tip frame '{report.tip_frame}')",
        f"joints      {', '.join(report.joints)}",
        f"gravity     ({g}) m/s^2",
        f"model       {model}",
        f"states      {report.samples} (seed {report.seed}): q in [-pi, pi)^{n} rad, "
        f"dq in [-{DQ_RANGE:g}, {DQ_RANGE:g})^{n} rad/s, tau in [-{TAU_RANGE:g}, "
        f"{TAU_RANGE:g})^{n} N m",
        f"skipped     {report.skipped} near-singular states (cond J > {MAX_COND:g}) for "
        + skipped_for,
    ]


def _no_closed_form(n: int) -> str:
    if n == 2:
        return "no analytic comparison was asked for"
    return f"no analytic comparison exists for {n} joints (the paper's is for 2, planar)"


def format_report(report: ValidationReport) -> str:
    """The report as the readable tables ``fttpnn-pin validate`` prints."""
    lines = [
        *_header(report),
        "",
        f"{'quantity':<44} {'max abs err':>12} {'max rel err':>12}  {'tolerance':<18} pass",
    ]
    for r in report.rows:
        tol = f"{r.rtol:.0e} rel + {r.atol:.0e}" if r.rtol else "min eig > 0"
        mark = "yes" if r.passed else "NO"
        note = f"  {r.note}" if r.note else ""
        lines.append(
            f"{r.quantity:<44} {_fmt(r.max_abs):>12} {_fmt(r.max_rel):>12}  {tol:<18} {mark}{note}"
        )
    lines.append("")
    if report.analytic:
        lines.append(f"{'parameter':<10} {'paper':>12} {'from URDF':>12} {'rel diff':>10}")
        for p in report.param_rows:
            lines.append(f"{p.name:<10} {p.paper:>12.6g} {p.urdf:>12.6g} {p.rel_diff:>10.2g}")
        lines.append("")
        if report.gaps:
            lines.append("what the analytic form cannot express in this URDF (failures):")
            lines += [f"  - {gap}" for gap in report.gaps]
        else:
            lines.append("analytic-form gaps: none")
    else:
        lines += [
            f"{_no_closed_form(len(report.joints))}: model-independent checks only",
            "  (J and Jdot against finite differences of Pinocchio's own kinematics, Properties",
            "  1-2 and (50) on Pinocchio's model; no P, l1, l2, g and no analytic-form gaps)",
        ]
    failed = sum(not r.passed for r in report.rows) + len(report.gaps)
    lines.append("result: PASS" if report.passed else f"result: FAIL ({failed} failed)")
    return "\n".join(lines)
