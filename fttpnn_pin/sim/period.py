"""The check run of ``fttpnn-pin scale``: the gains sized for the period, run, judged, retried.

``scale`` keeps the control period it is given (a real arm's torque interface runs at a rate
of its own: a UR's 500 Hz, a Franka's 1 kHz) and sizes every gain for it by the
discrete-time rule (:mod:`fttpnn_pin.scenario.discrete`). The rule is linear, at the start,
without the switching term and the adaptation; :func:`check_period` runs the sized scenario
for ``funnel.T`` + :data:`CHECK_PAST_T` seconds or one lap of the circle, whichever is
longer (the loop stiffens as the funnel narrows, and a run that holds for T + 1 s can lose
the funnel later: the xArm7's did at 3.78 s of a lap), and judges it "held and feasible"
(:func:`~fttpnn_pin.sim.outcome.funnel_held` and the summary's ``feasible``). When it is not,
the gains are sized again with a tighter bound and a wider funnel (:data:`LADDER`), a few
times; when nothing passes, the best attempt is kept and :attr:`Attempt.reasons` says what
binds, one line per reason (the joint, its limit and how far past it; when the funnel was
lost), for ``scale`` to print. The period itself never changes.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError, SimulationDiverged
from ..model.arm import Arm
from ..scenario.core import Scenario
from ..scenario.discrete import RHO, Sizing, size_gains
from ..scenario.resolve import arm_for
from .metrics import CHATTER_DEADBAND, chatter_hz, chatter_limit
from .outcome import funnel_held
from .results import Run
from .run import simulate
from .setup import initial_state, one_lap

__all__ = [
    "CHECK_PAST_T",
    "LADDER",
    "Attempt",
    "PeriodCheck",
    "check_period",
    "check_seconds",
    "run_reasons",
    "sized",
    "widen_funnel",
]

CHECK_PAST_T = 3.0
"""How long the check run goes on after the funnel's preset time ``funnel.T`` [s] (or one lap
of the circle when that is longer): the xArm7's scenario held its funnel through T + 1 s
and lost it at 3.78 s of a 4 s lap."""

LADDER: tuple[tuple[float, float], ...] = (
    (1.0, 1.0), (0.5, 1.0), (0.5, 2.0), (0.25, 2.0), (0.25, 4.0),
)  # fmt: skip
"""The attempts, in order: (share of :data:`~fttpnn_pin.scenario.discrete.RHO` the rule
sizes the gains for, factor on ``funnel.beta_inf``, ``funnel.beta_inf_rot`` and
``evaluation.band``). A tighter bound lowers the gains; a wider funnel leaves the sampled
loop's error more room (with the rates capped at the same h |s|, its gains as before)."""


@dataclass(frozen=True)
class Attempt:
    """One check run.

    Attributes:
        rho: the rule's bound the gains were sized for [-].
        widen: the factor on the funnel's final width [-].
        sizing: the rule's sizing (``sizing.scenario`` is what ran, for the scenario's own
            duration).
        held: whether the funnel held (:func:`~fttpnn_pin.sim.outcome.funnel_held`).
        feasible: the summary's ``feasible`` (None: the run did not end).
        reasons: why it did not pass, one line each (empty when it passed).
        lost: when the funnel was lost or the run diverged [s]; None when it held.
    """

    rho: float
    widen: float
    sizing: Sizing
    held: bool
    feasible: bool | None
    reasons: tuple[str, ...]
    lost: float | None

    @property
    def passed(self) -> bool:
        """Held and feasible."""
        return self.held and self.feasible is True

    @property
    def scenario(self) -> Scenario:
        """The scenario of the attempt (its own duration)."""
        return self.sizing.scenario

    def describe(self) -> str:
        """``rho = 0.5, beta_inf x1``."""
        return f"rho = {self.rho:g}, beta_inf x{self.widen:g}"


@dataclass(frozen=True)
class PeriodCheck:
    """What :func:`check_period` found.

    Attributes:
        controller: the controller run.
        duration: each check run's length [s].
        attempts: every attempt, in :data:`LADDER`'s order (it stops at the first passed).
        best: the index of the attempt written: the first passed, else the best found
            (held before not, fewer reasons, the funnel lost later, earlier in the ladder).
        reference: the same check of computed torque on the written scenario (what the ideal
            model-based reference does with the arm and the path), or None.
        skipped: the rungs of the ladder the rule found no gains for, each with why.
    """

    controller: str
    duration: float
    attempts: tuple[Attempt, ...]
    best: int
    reference: Attempt | None = None
    skipped: tuple[str, ...] = ()

    @property
    def chosen(self) -> Attempt:
        """The attempt written."""
        return self.attempts[self.best]

    @property
    def passed(self) -> bool:
        """Whether the written attempt held and was feasible."""
        return self.chosen.passed

    @property
    def period(self) -> float:
        """The control period checked (the one written) [s]."""
        return self.chosen.scenario.timing.control_period


def check_seconds(scenario: Scenario) -> float:
    """The check run's length [s]: ``funnel.T`` + :data:`CHECK_PAST_T` or one lap, the longer."""
    return max(scenario.funnel.T + CHECK_PAST_T, one_lap(scenario))


def widen_funnel(scenario: Scenario, factor: float) -> Scenario:
    """``scenario`` with ``funnel.beta_inf``, ``funnel.beta_inf_rot`` and ``evaluation.band``
    times ``factor`` (each kept under its beta(0)); unchanged at 1."""
    if factor == 1.0:
        return scenario
    f = scenario.funnel
    inf = min(f.beta_inf * factor, 0.5 * f.beta0)
    rot = min(f.beta_inf_rot * factor, 0.5 * f.beta_0_rot)
    band = scenario.evaluation.band * inf / f.beta_inf
    return dataclasses.replace(
        scenario,
        funnel=dataclasses.replace(
            f, beta_inf=float(f"{inf:.6g}"), beta_inf_rot=float(f"{rot:.6g}")
        ),
        evaluation=dataclasses.replace(scenario.evaluation, band=float(f"{band:.6g}")),
    )


def sized(scenario: Scenario, arm: Arm | None = None, *, rho: float = RHO) -> Sizing:
    """:func:`~fttpnn_pin.scenario.discrete.size_gains` at the run's own start q(0)
    (:func:`~fttpnn_pin.sim.setup.initial_state`)."""
    arm = arm_for(scenario) if arm is None else arm
    q0, _dq0 = initial_state(scenario, arm)
    return size_gains(scenario, arm, q0, rho=rho)


def _names(run: Run, n: int) -> list[str]:
    names = run.meta.get("joint_names") or (run.meta.get("arm") or {}).get("joints")
    return list(names) if names and len(names) == n else [f"joint {i + 1}" for i in range(n)]


def _limit(run: Run, key: str, n: int) -> np.ndarray:
    values = (run.meta.get("joint_limits") or {}).get(key) or []
    absent = -np.inf if key == "lower" else np.inf
    out = np.array([absent if v is None else float(v) for v in values], dtype=float)
    return out if out.size == n else np.full(n, absent)


def _worst(excess: np.ndarray, t: np.ndarray) -> tuple[int, float, float, float]:
    """Where ``excess`` (N, n; > 0 past a limit) is largest: the joint, the excess, when it
    was first past the limit there and when the worst was [s]."""
    excess = np.where(np.isfinite(excess), excess, -np.inf)
    k, j = np.unravel_index(int(np.argmax(excess)), excess.shape)
    past = np.flatnonzero(excess[:, j] > 0)
    first = int(past[0]) if past.size else int(k)
    return int(j), float(excess[k, j]), float(t[first]), float(t[k])


def run_reasons(run: Run, summary: Mapping[str, Any], names: list[str] | None = None) -> list[str]:
    """Why a run that ended is not "held and feasible", one line per reason: the funnel lost
    (when, which coordinate, by how much), then each infeasibility the summary names with the
    joint where it is worst (velocity and torque as multiples of the URDF's limit, position
    past it [rad], chatter against its ceiling)."""
    out: list[str] = []
    n = run.dq.shape[1]
    names = names if names is not None and len(names) == n else _names(run, n)
    t = run.t
    if not funnel_held(summary):
        first = summary.get("first_violation_time")
        e, lo, hi = run.arrays["e"], run.arrays["bound_lo"], run.arrays["bound_hi"]
        outside = (e <= lo) | (e >= hi)
        rows = np.flatnonzero(outside.any(axis=1))
        if rows.size:
            k = int(rows[0])
            i = int(np.flatnonzero(outside[k])[0])
            bound = hi[k, i] if e[k, i] >= hi[k, i] else lo[k, i]
            out.append(
                f"funnel lost at t = {t[k]:.4g} s: task coordinate {i + 1}'s error "
                f"{e[k, i]:.3g} reached its bound {bound:.3g}"
                + (" (it returned)" if not outside[-1].any() else "")
            )
        else:
            out.append(f"funnel lost at t = {first} s")
    reasons = summary.get("infeasible") or []
    for item in reasons:
        reason = item.get("reason") if isinstance(item, Mapping) else None
        if reason in ("velocity", "position", "torque"):
            if reason == "velocity":
                limit = _limit(run, "velocity", n)
                j, v, first, worst = _worst(np.abs(run.dq) / limit - 1.0, t)
                size = f"at {v + 1:.3g}x its URDF limit ({limit[j]:g} rad/s)"
            elif reason == "position":
                lower, upper = _limit(run, "lower", n), _limit(run, "upper", n)
                q = run.joint_angles
                j, v, first, worst = _worst(np.maximum(q - upper, lower - q), t)
                size = f"{v:.3g} rad past its URDF limit"
            else:
                effort = _limit(run, "effort", n)
                j, v, first, worst = _worst(np.abs(run.tau) / effort - 1.0, t)
                size = f"applied {v + 1:.3g}x its URDF effort limit ({effort[j]:g} N m)"
            out.append(f"{reason}: {names[j]} {size}, past it from t = {first:.4g} s, the "
                       f"worst at t = {worst:.4g} s")  # fmt: skip
        elif reason == "chatter":
            tau = run.tau
            duration = float(t[-1] - t[0])
            dead = CHATTER_DEADBAND * float(np.max(np.abs(tau))) if tau.size else 0.0
            rates = [chatter_hz(tau[:, [j]], duration, dead) for j in range(n)]
            j = int(np.argmax(rates))
            ceiling = chatter_limit(run.meta.get("scenario") or {})
            out.append(f"chatter: {names[j]}'s applied torque reverses {rates[j]:.4g} times "
                       f"a second, over the ceiling of {ceiling:g} (docs/metrics.md)")  # fmt: skip
        elif reason == "command":
            worst = item.get("worst")
            spent = summary.get("command_time")
            size = "non-finite" if worst is None else f"at {float(worst):.3g}x"
            out.append(f"command: the commanded torque {size} the actuator's torque limit"
                       + ("" if spent is None else f", {float(spent):.3g} s above "
                          f"{summary.get('command_ratio_max', '?')}x it"))  # fmt: skip
        elif isinstance(item, Mapping):
            value = item.get("worst")
            shown = f"{float(value):.3g}x its limit" if isinstance(value, (int, float)) else value
            out.append(f"{str(reason).replace('_', ' ')}: worst {shown} (docs/metrics.md)")
    if summary.get("feasible") is None and not out:
        out.append("feasibility not recorded")
    return out


def _attempt(
    sizing: Sizing, arm: Arm, controller: str, seconds: float, engine: str, widen: float
) -> Attempt:
    scenario = sizing.scenario
    timing = scenario.timing
    period = timing.control_period
    run_for = period * max(1, round(seconds / period))
    log = period * max(1, round(timing.model_log_period / period))
    check = dataclasses.replace(
        scenario,
        timing=dataclasses.replace(timing, duration=run_for, model_log_period=log),
    )
    names = list(arm.model.names[1:])
    try:
        run = simulate(check, controller, engine=engine)
    except SimulationDiverged as exc:
        line = f"diverged at t = {exc.time:.4g} s: {exc.reason}"
        return Attempt(sizing.rho, widen, sizing, False, None, (line,), exc.time)
    summary = dict(run.summary())
    held = funnel_held(summary)
    verdict = summary.get("feasible")
    feasible = verdict if isinstance(verdict, bool) else None
    passed = held and feasible is True
    reasons = () if passed else tuple(run_reasons(run, summary, names))
    lost = None if held else summary.get("first_violation_time")
    when = float(lost) if isinstance(lost, (int, float)) else None
    return Attempt(sizing.rho, widen, sizing, held, feasible, reasons, when)


def _rank(index: int, a: Attempt) -> tuple[Any, ...]:
    return (a.passed, a.held, a.lost is None or a.feasible is not None, -len(a.reasons),
            a.lost if a.lost is not None else float("inf"), -index)  # fmt: skip


def check_period(
    base: Scenario,
    arm: Arm | None = None,
    *,
    controller: str = "fttpnn",
    first: Sizing | None = None,
    ladder: tuple[tuple[float, float], ...] = LADDER,
    engine: str = "auto",
    reference: str | None = "ctc",
    progress: Callable[[Attempt], None] | None = None,
) -> PeriodCheck:
    """Size, run and judge ``base`` at its control period, down :data:`LADDER` until an
    attempt holds its funnel and is feasible.

    Args:
        base: the scenario whose gains are the rule's ceilings (``scale``'s scaled ones) at
            the period to check.
        arm: its arm (default: loaded from it).
        controller: the controller run.
        first: the first attempt's sizing, when already done (it must be ``base`` sized at
            :data:`~fttpnn_pin.scenario.discrete.RHO`).
        ladder: the attempts' (share of RHO, funnel factor).
        engine: ``auto``, ``compiled`` or ``python``.
        reference: a controller checked once more on the written scenario (None: none).
        progress: called with each attempt as it ends.

    Raises:
        ConfigError: the scenario cannot run at all (as ``simulate``).
        FunnelViolationError: the initial error starts outside FTTP-NN's funnel.
    """
    arm = arm_for(base) if arm is None else arm
    seconds = check_seconds(base)
    attempts: list[Attempt] = []
    skipped: list[str] = []
    for k, (share, widen) in enumerate(ladder):
        if k == 0 and first is not None and share == 1.0 and widen == 1.0:
            sizing = first
        else:
            try:
                sizing = sized(widen_funnel(base, widen), arm, rho=RHO * share)
            except ConfigError as exc:  # this rung has no gains by the rule: the next may
                if not attempts and k == len(ladder) - 1:
                    raise
                skipped.append(f"rho = {RHO * share:g}, beta_inf x{widen:g}: {exc}")
                continue
        attempt = _attempt(sizing, arm, controller, seconds, engine, widen)
        attempts.append(attempt)
        if progress is not None:
            progress(attempt)
        if attempt.passed:
            break
    best = max(range(len(attempts)), key=lambda i: _rank(i, attempts[i]))
    ref = None
    if reference is not None and reference != controller:
        chosen = attempts[best]
        ref = _attempt(chosen.sizing, arm, reference, seconds, engine, chosen.widen)
    return PeriodCheck(controller, seconds, tuple(attempts), best, ref, tuple(skipped))
