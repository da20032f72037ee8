"""One validation run: seeded states, every check, the :class:`ValidationReport`.

At seeded random states, drawn uniformly as q in [-pi, pi)^n [rad], dq in [-3, 3)^n
[rad/s] and a torque tau in [-50, 50)^n [N m] for an arm of n joints:

- with the paper's closed forms (a planar 2-joint arm and lumped parameters P, l1, l2, g):
  (1)-(5), (54)-(58) and the workspace model (51)-(53) built from them against Pinocchio
  (:mod:`fttpnn_pin.validate.closed_forms`), and anything the paper's form cannot express
  (:func:`fttpnn_pin.model.params.analytic_form_gaps`) as a failure too: the sampled
  comparisons cannot see joint damping, for instance;
- always: Properties 1-2 and eq. (50) on Pinocchio's own motion (aba)
  (:mod:`fttpnn_pin.validate.properties`), for the paper's and Pinocchio's workspace model;
- always: Pinocchio's J and Jdot against finite differences of its own kinematics.

Two verdicts come out (:class:`ValidationReport`): whether the URDF's **Pinocchio model is
consistent** (its kinematics and dynamics agree with themselves: the finite differences,
Properties 1-2 and (50) on Pinocchio's model; what ``simulate`` needs), and whether the
**paper's closed forms describe the arm** (every closed-form row, the properties of the
analytic model, no gaps; not asked without closed forms).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np

from ..errors import ConfigError, ModelError
from ..model.analytic import PAPER_PARAMS, PaperParams
from ..model.arm import Arm
from ..model.params import analytic_form_gaps, derive_paper_params
from ..model.workspace import analytic_workspace_dynamics, pinocchio_workspace_dynamics
from .closed_forms import ClosedFormChecks
from .properties import KinematicsFiniteDifferences, WorkspaceModel, WorkspaceProperties
from .tolerances import CheckRow, finite_or_none

__all__ = [
    "ABOUT_CLOSED_FORMS",
    "ABOUT_MODEL",
    "DQ_RANGE",
    "EXIT_CODES",
    "MAX_COND",
    "MAX_SAMPLES",
    "Q_RANGE",
    "TAU_RANGE",
    "ParamRow",
    "ValidationReport",
    "validate_arm",
]

MAX_SAMPLES = 1_000_000
"""Most random states one validation draws (about half a millisecond each)."""
Q_RANGE = math.pi  # [rad]
DQ_RANGE = 3.0  # [rad/s]
TAU_RANGE = 50.0  # [N m]
# (51)-(53) lose up to cond(J)^3 ~ 1e6 of double precision at cond(J) = 100, and the FD of
# Property 2 a factor cond(J)^5 in truncation, so the workspace checks skip states beyond.
MAX_COND = 100.0
_PARAM_NAMES = ("p1", "p2", "p3", "p4", "p5", "l1", "l2", "g")
ABOUT_MODEL = "model"
"""CheckRow.about of a check of Pinocchio's own model (verdict 1)."""
ABOUT_CLOSED_FORMS = "closed forms"
"""CheckRow.about of a check of the paper's closed forms (verdict 2)."""
EXIT_CODES = {
    0: "the Pinocchio model is consistent and, if compared, the closed forms describe the arm",
    1: "the URDF's Pinocchio model is not consistent: simulate would integrate a wrong model",
    3: "the Pinocchio model is consistent (usable with simulate), but the paper's closed "
    "forms do not describe this arm",
}
"""``fttpnn-pin validate``'s exit codes (2: bad input, as for every command)."""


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
    """Outcome of :func:`validate_arm`, formatted by the CLI or used as is.

    Attributes:
        urdf: the URDF file checked.
        tip_frame: the controlled frame.
        joints: names of the arm's (kept) joints, in model order.
        gravity: world gravity [m/s^2].
        params_label: where the closed forms' parameters came from ("paper", "urdf"), or
            what was asked for when there are none.
        analytic: whether the paper's closed forms were compared (False: model-independent
            checks only, e.g. for 3 joints).
        samples: number of states drawn.
        seed: seed of the states.
        skipped: states with cond(J) > MAX_COND, left out of the workspace checks.
        rows: every check, in report order.
        param_rows: the paper's and the URDF's P, l1, l2, g (empty without closed forms).
        gaps: what the paper's form cannot express in this URDF (failures).
    """

    urdf: str
    tip_frame: str
    joints: tuple[str, ...]
    gravity: tuple[float, float, float]
    params_label: str
    analytic: bool
    samples: int
    seed: int
    skipped: int
    rows: tuple[CheckRow, ...]
    param_rows: tuple[ParamRow, ...]
    gaps: tuple[str, ...]

    @property
    def consistent(self) -> bool:
        """Verdict 1: every check of Pinocchio's own model passed (usable with simulate)."""
        return all(r.passed for r in self.rows if r.about == ABOUT_MODEL)

    @property
    def described(self) -> bool | None:
        """Verdict 2: the paper's closed forms describe the arm (every closed-form check
        passed, no gaps); None when they were not compared."""
        if not self.analytic:
            return None
        return all(r.passed for r in self.rows if r.about == ABOUT_CLOSED_FORMS) and not self.gaps

    @property
    def passed(self) -> bool:
        """Both verdicts hold (the second where it was asked)."""
        return self.consistent and self.described is not False

    @property
    def exit_code(self) -> int:
        """0, 1 or 3 (:data:`EXIT_CODES`)."""
        if not self.consistent:
            return 1
        return 0 if self.passed else 3

    def to_dict(self) -> dict:
        """Plain JSON-ready form (NaN written as None)."""
        out = asdict(self)
        out["passed"] = self.passed
        out["consistent"] = self.consistent
        out["described"] = self.described
        out["exit_code"] = self.exit_code
        out["rows"] = [{k: finite_or_none(v) for k, v in asdict(r).items()} for r in self.rows]
        for row, src in zip(out["param_rows"], self.param_rows, strict=True):
            row["rel_diff"] = src.rel_diff
        return out


class _Run:
    """All running checks of one validation; ``params`` None for no closed forms."""

    def __init__(self, arm: Arm, params: PaperParams | None) -> None:
        self.arm, self.data = arm, arm.new_data()
        self.closed = None if params is None else ClosedFormChecks(arm, params)
        self.fd = KinematicsFiniteDifferences(arm)
        models: dict[str, WorkspaceModel] = {}
        if params is not None:
            models["analytic"] = lambda q, dq: analytic_workspace_dynamics(q, dq, params)
        models["Pinocchio"] = lambda q, dq: pinocchio_workspace_dynamics(arm, self.data, q, dq)
        self.properties = WorkspaceProperties(models)
        self.skipped = 0

    def state(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> None:
        arm, data = self.arm, self.data
        H, C, g = arm.joint_dynamics(data, q, dq)
        x, dx, J, Jdot = arm.kinematics(data, q, dq)
        regular = bool(np.linalg.cond(J) <= MAX_COND)
        if self.closed is not None:
            self.closed.state(q, dq, (x, J, Jdot, H, C, g), regular)
        self.fd.state(q, dq, J, Jdot)
        if not regular:
            self.skipped += 1
            return
        ddq = np.array(arm.forward_dynamics(data, q, dq, tau))
        ddx = J @ ddq + Jdot @ dq
        values = self.properties.state(q, dq, dx, ddx, np.linalg.solve(J.T, tau))
        if self.closed is not None:
            self.closed.workspace(values["analytic"], values["Pinocchio"])

    def rows(self) -> tuple[CheckRow, ...]:
        closed = [] if self.closed is None else self.closed.rows()
        # the properties come per workspace model: the analytic one's judge the closed forms
        properties = [
            replace(r, about=ABOUT_CLOSED_FORMS) if _of_analytic_model(r.quantity) else r
            for r in self.properties.rows()
        ]
        return tuple(
            [replace(r, about=ABOUT_CLOSED_FORMS) for r in closed] + self.fd.rows() + properties
        )


def _of_analytic_model(quantity: str) -> bool:
    """Whether a property row checks the analytic workspace model (not Pinocchio's)."""
    return quantity.endswith(", analytic") or ", analytic " in quantity


def validate_arm(
    arm: Arm,
    params: PaperParams | None,
    samples: int = 1000,
    seed: int = 0,
    params_label: str = "given",
) -> ValidationReport:
    """Compare the paper's model with ``params`` against Pinocchio on ``arm``.

    Args:
        arm: a planar arm with exactly two revolute joints; any loaded arm when ``params``
            is None.
        params: the lumped parameters the closed forms use; None for the model-independent
            checks only (J, Jdot by finite differences, Properties 1-2, (50)), the only ones
            that exist for an arm the paper has no closed form for (3 joints).
        samples: number of random states (> 0).
        seed: seed of numpy's default_rng (>= 0).
        params_label: where params came from, for the report ("paper", "urdf").

    Raises:
        ModelError: ``params`` given but the arm has not exactly two revolute joints.
        ConfigError: samples <= 0 or seed < 0.
    """
    if params is not None and arm.n != 2:
        raise ModelError(
            f"{arm.urdf_path} has {arm.n} joints; the paper's closed forms need exactly two "
            "revolute joints (params=None checks the model-independent properties only)"
        )
    if samples <= 0:
        raise ConfigError(f"the sample count must be positive, got {samples}", key="samples")
    if seed < 0:
        raise ConfigError(f"the seed must be >= 0, got {seed}", key="seed")
    param_rows: tuple[ParamRow, ...] = ()
    gaps: tuple[str, ...] = ()
    if params is not None:  # first: a tip frame giving a zero link length fails here
        derived = derive_paper_params(arm)
        paper = (*PAPER_PARAMS.p, PAPER_PARAMS.l1, PAPER_PARAMS.l2, PAPER_PARAMS.g)
        urdf = (*derived.p, derived.l1, derived.l2, derived.g)
        param_rows = tuple(map(ParamRow, _PARAM_NAMES, paper, urdf))
        gaps = tuple(analytic_form_gaps(arm))
    run = _Run(arm, params)
    rng = np.random.default_rng(seed)
    n = arm.n
    for _ in range(samples):
        q = rng.uniform(-Q_RANGE, Q_RANGE, n)
        dq = rng.uniform(-DQ_RANGE, DQ_RANGE, n)
        run.state(q, dq, rng.uniform(-TAU_RANGE, TAU_RANGE, n))
    return ValidationReport(
        urdf=str(arm.urdf_path),
        tip_frame=arm.tip_frame,
        joints=tuple(arm.model.names[1:]),
        gravity=(float(arm.gravity[0]), float(arm.gravity[1]), float(arm.gravity[2])),
        params_label=params_label,
        analytic=params is not None,
        samples=samples,
        seed=seed,
        skipped=run.skipped,
        rows=run.rows(),
        param_rows=param_rows,
        gaps=gaps,
    )
