"""Check the paper's closed-form model against Pinocchio: ``fttpnn-pin validate``.

At seeded random states, sampled uniformly as q in [-pi, pi)^2 [rad], dq in [-3, 3)^2
[rad/s] and a torque tau in [-50, 50)^2 [N m], the closed forms (1)-(5), (54)-(58) and the
workspace model (50)-(53) built from them are compared with Pinocchio on the loaded URDF;
Properties 1 and 2 and eq. (50) are checked on Pinocchio's own motion (aba). Anything the
paper's form cannot express (:func:`fttpnn_pin.params.analytic_form_gaps`) is a failure
too: the sampled comparisons cannot see joint damping, for instance.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
from dataclasses import asdict, dataclass

import numpy as np

from . import analytic as an
from .analytic import PAPER_PARAMS, PaperParams
from .arm import Arm, load_arm
from .errors import ConfigError, ModelError, UnreachableError
from .params import analytic_form_gaps, derive_paper_params
from .workspace import analytic_workspace_dynamics, pinocchio_workspace_dynamics

__all__ = [
    "CheckRow",
    "ParamRow",
    "ValidationReport",
    "configure_parser",
    "format_report",
    "parse_gravity",
    "run",
    "validate_arm",
]

# Tolerances: pass when error <= rtol * scale + atol per state, scale = largest |entry| of
# the reference. The closed forms and Pinocchio both evaluate the same smooth functions in
# double precision (they agree to ~1e-15 relative), so rtol = 1e-9 leaves six orders of
# room for rounding yet catches any real parameter change (a URDF's digits are ~1e-4).
# The workspace quantities lose up to cond(J)^3 ~ 1e6 of that, hence states with
# cond(J) > _MAX_COND are skipped for them. The floor atol covers entries that vanish
# (C at dq = 0, g with no in-plane gravity). The FD check of Property 2 with step
# _FD_STEP uses the fourth-order central stencil: its truncation error grows like
# cond(J)^5 h^4 and its rounding like 1e-16 / h; at h = 1e-5 s both stay below ~1e-9
# relative over cond(J) <= 100 (measured: worst 1.3e-9 in 3000 states), so _FD_RTOL =
# 1e-6 keeps a factor 1000 while a Cx off by a fraction of a percent fails.
_RTOL = 1e-9
_ATOL = 1e-12
_FD_RTOL = 1e-6
_FD_STEP = 1e-5  # [s] along q(t) = q + t dq
_MAX_COND = 100.0
_Q_RANGE = math.pi  # [rad]
_DQ_RANGE = 3.0  # [rad/s]
_TAU_RANGE = 50.0  # [N m]
_FD_ATOL = 1e-9
_CLOSED = ("x (1)-(2)", "J (57)", "Jdot (58)", "H (54)", "C (55)", "g (56)")
_WORKSPACE = ("Hx (51)", "Cx (53)", "gx (52)")
_PARAM_NAMES = ("p1", "p2", "p3", "p4", "p5", "l1", "l2", "g")
_SOURCES = {
    "paper": "the paper's (--params paper)",
    "urdf": "derived from the URDF (--params urdf)",
}


@dataclass(frozen=True)
class CheckRow:
    """One checked quantity: worst errors over the states it was checked at.

    Attributes:
        quantity: what was compared, with its equation number.
        max_abs: largest absolute error (units of the quantity); NaN when not applicable.
        max_rel: largest error relative to the reference's largest entry.
        rtol: relative tolerance.
        atol: absolute floor of the tolerance.
        passed: every state within rtol * scale + atol.
        note: extra facts (e.g. the smallest eigenvalue).
    """

    quantity: str
    max_abs: float
    max_rel: float
    rtol: float
    atol: float
    passed: bool
    note: str = ""


@dataclass(frozen=True)
class ParamRow:
    """One lumped parameter: the paper's value and the one derived from the URDF."""

    name: str
    paper: float
    urdf: float

    @property
    def rel_diff(self) -> float:
        """|urdf - paper| / |paper| (absolute when the paper's value is 0)."""
        return abs(self.urdf - self.paper) / (abs(self.paper) or 1.0)


@dataclass(frozen=True)
class ValidationReport:
    """Outcome of :func:`validate_arm`, formatted by the CLI or used as is."""

    urdf: str
    tip_frame: str
    gravity: tuple[float, float, float]
    params_label: str
    samples: int
    seed: int
    skipped: int
    rows: tuple[CheckRow, ...]
    param_rows: tuple[ParamRow, ...]
    gaps: tuple[str, ...]

    @property
    def passed(self) -> bool:
        """All checks passed and the analytic form has no gaps for this arm."""
        return all(r.passed for r in self.rows) and not self.gaps

    def to_dict(self) -> dict:
        """Plain JSON-ready form (NaN written as None)."""
        out = asdict(self)
        out["passed"] = self.passed
        out["rows"] = [{k: _finite(v) for k, v in asdict(r).items()} for r in self.rows]
        for row, src in zip(out["param_rows"], self.param_rows, strict=True):
            row["rel_diff"] = src.rel_diff
        return out


class _Worst:
    """Running worst case of one comparison."""

    def __init__(self, quantity: str, rtol: float = _RTOL, atol: float = _ATOL) -> None:
        self.quantity, self.rtol, self.atol = quantity, rtol, atol
        self.max_abs = self.max_rel = 0.0
        self.passed = True
        self.count = 0

    def add(self, err: float, scale: float) -> None:
        self.count += 1
        self.max_abs = max(self.max_abs, err)
        self.max_rel = max(
            self.max_rel, err / scale if scale > 0 else (0.0 if err == 0 else math.inf)
        )
        self.passed = self.passed and err <= self.rtol * scale + self.atol

    def compare(self, value: np.ndarray, reference: np.ndarray) -> None:
        self.add(float(np.max(np.abs(value - reference))), float(np.max(np.abs(reference))))

    def row(self, note: str = "") -> CheckRow:
        return CheckRow(
            self.quantity,
            self.max_abs,
            self.max_rel,
            self.rtol,
            self.atol,
            self.passed and self.count > 0,
            note,
        )


def _finite(v: object) -> object:
    return None if isinstance(v, float) and not math.isfinite(v) else v


class _Checks:
    """All running comparisons of one validation."""

    def __init__(self, arm: Arm, params: PaperParams) -> None:
        self.arm, self.params, self.data = arm, params, arm.new_data()
        self.closed = {n: _Worst(n) for n in _CLOSED + _WORKSPACE}
        self.ik_x = _Worst("FK(IK(x)) = x, both elbows (3)-(5)")
        self.ik_q = _Worst("IK(FK(q)) = q, elbow = sign(q2)")
        self.sources = {
            "analytic": lambda q, dq: analytic_workspace_dynamics(q, dq, params),
            "Pinocchio": lambda q, dq: pinocchio_workspace_dynamics(arm, self.data, q, dq),
        }
        names = self.sources
        self.sym = {s: _Worst(f"Property 1: Hx symmetric, {s}") for s in names}
        self.skew = {
            s: _Worst(f"Property 2: dHx - 2Cx skew, {s}", _FD_RTOL, _FD_ATOL) for s in names
        }
        self.eq50 = {s: _Worst(f"(50) on aba motion, {s} Hx, Cx, gx") for s in names}
        self.min_eig = dict.fromkeys(names, math.inf)
        self.skipped = 0

    def state(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> None:
        arm, params, data = self.arm, self.params, self.data
        H, C, g = arm.joint_dynamics(data, q, dq)
        x, dx, J, Jdot = arm.kinematics(data, q, dq)
        ours = (
            an.forward_kinematics(q, params),
            an.jacobian(q, params),
            an.jacobian_dot(q, dq, params),
            an.mass_matrix(q, params),
            an.coriolis_matrix(q, dq, params),
            an.gravity_vector(q, params),
        )
        for name, value, truth in zip(_CLOSED, ours, (x, J, Jdot, H, C, g), strict=True):
            self.closed[name].compare(value, truth)
        regular = bool(np.linalg.cond(J) <= _MAX_COND)
        self._inverse_kinematics(q, x, regular)
        if not regular:
            self.skipped += 1
            return
        ddq = np.array(arm.forward_dynamics(data, q, dq, tau))
        ddx = J @ ddq + Jdot @ dq
        tau_x = np.linalg.solve(J.T, tau)
        dyn = {}
        for s, model in self.sources.items():
            Hx, Cx, gx = dyn[s] = model(q, dq)
            self.sym[s].compare(Hx, Hx.T)
            self.min_eig[s] = min(self.min_eig[s], float(np.linalg.eigvalsh(Hx + Hx.T)[0] / 2))
            # Hx depends on q only, so its rate along the motion is a difference in q
            at = [model(q + k * _FD_STEP * dq, dq)[0] for k in (-2, -1, 1, 2)]
            dHx = (at[0] - 8.0 * at[1] + 8.0 * at[2] - at[3]) / (12.0 * _FD_STEP)
            N = dHx - 2.0 * Cx
            self.skew[s].add(_amax(N + N.T), max(_amax(dHx), _amax(2.0 * Cx)))
            terms = (Hx @ ddx, Cx @ dx, gx)
            self.eq50[s].add(_amax(sum(terms) - tau_x), max(_amax(t) for t in (*terms, tau_x)))
        for name, value, truth in zip(_WORKSPACE, dyn["analytic"], dyn["Pinocchio"], strict=True):
            self.closed[name].compare(value, truth)

    def _inverse_kinematics(self, q: np.ndarray, x: np.ndarray, regular: bool) -> None:
        """IK of Pinocchio's tip position, back through Pinocchio's FK, both elbows."""
        reach = self.params.l1 + self.params.l2
        for elbow in (1, -1):
            try:
                phi = an.inverse_kinematics(x, self.params, elbow)
            except UnreachableError:
                self.ik_x.add(math.inf, reach)
                continue
            self.ik_x.add(_amax(self.arm.tip_position(self.data, phi) - x), reach)
            # near phi2 = 0 or pi, acos loses half the digits of q2: regular states only
            if regular and elbow * q[1] > 0:
                self.ik_q.add(_amax(np.angle(np.exp(1j * (phi - q)))), math.pi)

    def rows(self) -> tuple[CheckRow, ...]:
        rows = [self.closed[n].row() for n in _CLOSED + _WORKSPACE]
        rows += [self.ik_x.row(), self.ik_q.row()]
        for s in self.sources:
            eig = self.min_eig[s]
            ok = self.sym[s].count > 0 and eig > 0.0
            name = f"Property 1: Hx positive definite, {s}"
            rows += [
                self.sym[s].row(),
                CheckRow(name, math.nan, math.nan, 0.0, 0.0, ok, f"min eigenvalue {eig:.6g} kg"),
            ]
        rows += [self.skew[s].row() for s in self.sources]
        return tuple(rows + [self.eq50[s].row() for s in self.sources])


def validate_arm(
    arm: Arm, params: PaperParams, samples: int = 1000, seed: int = 0, params_label: str = "given"
) -> ValidationReport:
    """Compare the paper's model with ``params`` against Pinocchio on ``arm``.

    Args:
        arm: a planar arm with exactly two revolute joints.
        params: the lumped parameters the closed forms use.
        samples: number of random states (> 0).
        seed: seed of numpy's default_rng (>= 0).
        params_label: where params came from, for the report ("paper", "urdf").

    Raises:
        ModelError: the arm has not exactly two revolute joints.
        ConfigError: samples <= 0 or seed < 0.
    """
    _require_two_joints(arm)
    if samples <= 0:
        raise ConfigError(f"the sample count must be positive, got {samples}", key="samples")
    if seed < 0:
        raise ConfigError(f"the seed must be >= 0, got {seed}", key="seed")
    derived = derive_paper_params(arm)
    checks = _Checks(arm, params)
    rng = np.random.default_rng(seed)
    for _ in range(samples):
        q = rng.uniform(-_Q_RANGE, _Q_RANGE, 2)
        dq = rng.uniform(-_DQ_RANGE, _DQ_RANGE, 2)
        checks.state(q, dq, rng.uniform(-_TAU_RANGE, _TAU_RANGE, 2))
    paper = (*PAPER_PARAMS.p, PAPER_PARAMS.l1, PAPER_PARAMS.l2, PAPER_PARAMS.g)
    urdf = (*derived.p, derived.l1, derived.l2, derived.g)
    return ValidationReport(
        urdf=str(arm.urdf_path),
        tip_frame=arm.tip_frame,
        gravity=tuple(float(v) for v in arm.gravity),
        params_label=params_label,
        samples=samples,
        seed=seed,
        skipped=checks.skipped,
        rows=checks.rows(),
        param_rows=tuple(map(ParamRow, _PARAM_NAMES, paper, urdf)),
        gaps=tuple(analytic_form_gaps(arm)),
    )


def _require_two_joints(arm: Arm) -> None:
    if arm.n != 2:
        raise ModelError(
            f"{arm.urdf_path} has {arm.n} joints; validate needs exactly two revolute joints"
        )


def _amax(a: np.ndarray) -> float:
    return float(np.max(np.abs(a)))


def configure_parser(parser: argparse.ArgumentParser, command: str) -> None:
    """Add the ``validate`` arguments."""
    parser.add_argument("--urdf", help="URDF to check (default: the paper's arm)")
    parser.add_argument("--tip-frame", help="controlled frame (default: 'tip' or last frame)")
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
        "P, l1, l2 derived from the URDF describe it? (default paper)",
    )
    parser.add_argument("--json", action="store_true", help="print the report as JSON only")


def run(args: argparse.Namespace) -> int:
    """Run ``validate``: 0 when everything passes, 1 on any mismatch."""
    gravity = None if args.gravity is None else parse_gravity(args.gravity)
    if args.samples <= 0:  # before loading: the cheaper error first
        raise ConfigError(f"--samples must be positive, got {args.samples}", key="samples")
    arm = _load_arm_quietly(args.urdf, args.tip_frame, gravity)
    _require_two_joints(arm)
    params = PAPER_PARAMS if args.params == "paper" else derive_paper_params(arm)
    report = validate_arm(arm, params, args.samples, args.seed, params_label=args.params)
    print(json.dumps(report.to_dict(), indent=2) if args.json else format_report(report))
    return 0 if report.passed else 1


def parse_gravity(text: str) -> tuple[float, float, float]:
    """Parse "GX,GY,GZ" [m/s^2] into three finite floats.

    Raises:
        ConfigError: not three comma-separated finite numbers.
    """
    try:
        values = tuple(float(part) for part in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise ConfigError(
            f"--gravity must be three finite numbers GX,GY,GZ in m/s^2, got '{text}'",
            key="gravity",
        )
    return values  # type: ignore[return-value]


def _load_arm_quietly(urdf: str | None, tip_frame: str | None, gravity: tuple | None) -> Arm:
    """load_arm, with urdfdom's C++ messages on fd 2 folded into the one-line error.

    urdfdom prints parse errors straight to file descriptor 2 before Pinocchio raises, so
    sys.stderr redirection cannot catch them.
    """
    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:  # no usable fd 2: nothing to keep quiet
        return load_arm(urdf, tip_frame, gravity)
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        try:
            arm, error = load_arm(urdf, tip_frame, gravity), None
        except ModelError as exc:
            arm, error = None, exc
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        sink.seek(0)
        said = sink.read().decode(errors="replace")
    if error is not None:
        found = [ln.split(":", 1)[1].strip() for ln in said.splitlines() if ln.startswith("Error:")]
        raise ModelError(f"{error} ({found[0]})" if found else str(error)) from None
    if said:
        sys.stderr.write(said)  # what a successful parse warned about stays visible
    return arm


def _fmt(v: float) -> str:
    return "-" if math.isnan(v) else f"{v:.3g}"


def format_report(report: ValidationReport) -> str:
    """The report as the readable tables ``fttpnn-pin validate`` prints."""
    g = ", ".join(f"{v:g}" for v in report.gravity)
    lines = [
        f"URDF        {report.urdf} (tip frame '{report.tip_frame}')",
        f"gravity     ({g}) m/s^2",
        f"model       P, l1, l2, g: {_SOURCES.get(report.params_label, report.params_label)}",
        f"states      {report.samples} (seed {report.seed}): q in [-pi, pi)^2 rad, "
        f"dq in [-{_DQ_RANGE:g}, {_DQ_RANGE:g})^2 rad/s, tau in [-{_TAU_RANGE:g}, "
        f"{_TAU_RANGE:g})^2 N m",
        f"skipped     {report.skipped} near-singular states (cond J > {_MAX_COND:g}) for Hx, "
        "Cx, gx, Properties 1-2, (50) and IK(FK(q))",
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
    lines += ["", f"{'parameter':<10} {'paper':>12} {'from URDF':>12} {'rel diff':>10}"]
    for p in report.param_rows:
        lines.append(f"{p.name:<10} {p.paper:>12.6g} {p.urdf:>12.6g} {p.rel_diff:>10.2g}")
    lines.append("")
    if report.gaps:
        lines.append("what the analytic form cannot express in this URDF (failures):")
        lines += [f"  - {gap}" for gap in report.gaps]
    else:
        lines.append("analytic-form gaps: none")
    failed = sum(not r.passed for r in report.rows) + len(report.gaps)
    lines.append("result: PASS" if report.passed else f"result: FAIL ({failed} failed)")
    return "\n".join(lines)
