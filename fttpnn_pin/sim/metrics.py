"""Metrics of a run, the numbers behind the paper's claims (Sections 3.1 and 4).

All errors are e = x_d - x at the control instants. ``band`` is the paper's 0.03 (claim 2),
``T`` the funnel's preset time (claim 1).

Feasibility (:func:`feasibility`): whether a real arm could have performed the run at all —
within the URDF's velocity, position and effort limits, with a command the actuator could
take (:func:`command_excess`), within a torque rate limit when one is set, and without a
torque that reverses faster than a motor's torque loop can follow with an amplitude that
matters (:data:`CHATTER_HZ_MAX`, :data:`CHATTER_AMPLITUDE_MAX`). A run can hold the funnel
and still be infeasible; the summary says both (docs/robustness.md, "Feasibility").
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Literal, NotRequired, TypedDict

import numpy as np

from ..errors import SimulationDiverged
from ..scenario.core import Scenario
from .results import Run

__all__ = [
    "ACTUATOR_LIMITS",
    "BAND",
    "CHATTER_AMPLITUDE_MAX",
    "CHATTER_DEADBAND",
    "CHATTER_HZ_MAX",
    "CHATTER_RATE_SHARE",
    "COMMAND_RATIO_MAX",
    "COMMAND_TIME_MAX",
    "ENGINE_NAMES",
    "Divergence",
    "EstimateErrors",
    "FeasibilityMetrics",
    "Infeasibility",
    "LimitMetrics",
    "NullspaceMetrics",
    "RotationMetrics",
    "RunSummary",
    "WhatRan",
    "across",
    "chain_changed",
    "chatter_amplitude",
    "chatter_cutoff",
    "chatter_hz",
    "chatter_limit",
    "command_excess",
    "energy",
    "feasibility",
    "limit_metrics",
    "rms_per_joint",
    "scenario_divergence",
    "settling_time",
    "summarize",
    "torque_rate_excess",
    "torque_rate_peak",
    "what_ran",
]

BAND = 0.03
"""The steady-state error bound of Section 3.1, condition (2) [m]."""

CHATTER_HZ_MAX = 2000.0
"""The default ceiling on :func:`chatter_hz` [sign changes per second]: a torque loop of 1 kHz.

Why this number: an electric joint's torque is its motor current, and the drive's current
loop is the fastest thing between a command and the joint. A good industrial servo drive
closes that loop at 1-2 kHz bandwidth (its PWM at 8-20 kHz); hobby servos such as the
SO-101's are slower. A torque that reverses as a square wave at the loop's bandwidth f
changes sign 2 f times a second, so 2,000 sign changes per second is what a 1 kHz loop can
at best follow: the low end of industrial drives, the generous end for small servos. Above
it the applied torque is one no real motor delivers and the run's verdict would not carry
over. With an ``actuator.bandwidth`` [Hz] the ceiling is twice that instead, and
``evaluation.chatter_hz_max`` overrides both (:func:`chatter_limit`). Half the ceiling is the
torque loop's bandwidth, the cutoff of :func:`chatter_amplitude` (:func:`chatter_cutoff`):
one number for both halves of the chatter test.
"""

CHATTER_RATE_SHARE = 0.5
"""The ceiling's share of the control rate [sign changes per control period]: the rate
ceiling is at most half the control rate, a square wave at a quarter of it, which is also the
amplitude's cutoff then. Content that fast is no torque the controller means: ``scale`` sizes
every loop to h |s| <= 0.5 (:mod:`fttpnn_pin.scenario.discrete`), below a twelfth of the rate;
a torque reversing every period or every other is the sampled loop's own oscillation, the
symptom of numerical chattering (Acary & Brogliato, Syst. Control Lett. 59(5), 2010), however
fast the drive. Without it, a 1 ms loop banging joint 7 of the xArm7 between its limits every
period (1000 sign changes a second, content at 500 Hz, below a 1 kHz torque loop) was judged
feasible. At 50 us it is 10 kHz, above the default 2000: the paper's runs keep their verdicts."""

CHATTER_AMPLITUDE_MAX = 0.05
"""The default ceiling on :func:`chatter_amplitude` over the joint's torque scale [-]: 5 %.

The ``chatter`` reason needs the rate (:data:`CHATTER_HZ_MAX`) AND this: a sign-flip count
alone cannot tell a harmless dither from bang-bang (Pérez-Ventura & Fridman, arXiv:1705.09711,
compare chattering by its amplitude and averaged power, with the actuator's time constant as
the parameter; the square of this RMS is the averaged power of the torque's content above
the torque loop's bandwidth). The content above the cutoff is what the current loop does not
deliver, so the run rests on a torque that differs from a real motor's by about this RMS.
Why 5 % of the joint's torque limit: (1) the floor: a CiA 402 drive takes its torque
setpoint as an INT16 in 0.1 % of the motor's standstill torque (object 0x6071, e.g. Beckhoff
AMP8000's object dictionary), so content below 0.1 % of the rating is not a torque a drive
can even be told; 5 % is 50 such steps. (2) the gap it sits in, measured on the paper's arm
(``fttpnn-pin compare --duration 3 --set actuator.torque_limit=...``): the runs that chatter
reach 37-97 % (FTTP-NN at 200 and 1000 N m: 97 % and 88 %; ``fttpnn_aw`` at 200 N m: 37 %),
those that do not stay at or below 0.9 % (FTTP-NN at 5000 N m, whose limit clips its first
spike only: 0.86 %; PID, robust, CTC at 200 N m: <= 0.04 %). Any value from 1 % to 30 % gives
the same verdicts there; 5 % keeps a factor 6-7 from either side.
``evaluation.chatter_amplitude_max`` overrides it.
"""

COMMAND_RATIO_MAX = 10.0
"""The default multiple of the actuator's torque limit a command may exceed for no longer
than :data:`COMMAND_TIME_MAX` [-] (:func:`command_excess`).

A command within a few times the limit is ordinary saturation in a transient (PID on the
paper's arm under 200 N m asks 225 N m); ten times it, the law's own state (integrators,
adaptive weights) has wound up to where its output no longer bears on the torque it gets.
The hard bound of a real drive's interface lies above: a CiA 402 torque setpoint is an INT16
in 0.1 % of the motor's standstill torque (object 0x6071), at most 32.767 times it, and the
torque limit is at least that standstill torque. ``evaluation.command_ratio_max`` overrides it.
"""

COMMAND_TIME_MAX = 0.1
"""The default total time a command may spend above :data:`COMMAND_RATIO_MAX` times the
actuator's torque limit [s] (:func:`command_excess`).

Measured on the paper's arm (``fttpnn-pin simulate --duration 3 --set
actuator.torque_limit=...``): FTTP-NN's first spike, clipped by a 5000 N m limit, spends
1.6 ms above ten times it — a transient; under 1000 N m its command stays above ten times the
limit for 1.7 s of the 3 s, and the SO-101 at 1 ms (``fttpnn-pin simulate --config so101
--duration 3 --set timing.control_period=1e-3``) for 2.2 s, growing to 10^34 N m. 0.1 s lies
a factor 60 above the one and 17 below the others. ``evaluation.command_time_max`` overrides it.
"""


class EstimateErrors(TypedDict):
    """Relative RMS error of each network estimate after T, ||hat - true|| / ||true|| [-]."""

    Hx: float
    Cx: float
    gx: float


ACTUATOR_LIMITS = ("torque_limit", "rate_limit", "stall_torque", "bandwidth")
"""The ``[actuator]`` keys that can make the applied torque differ from the command: the
saturation, the rate limit, the speed-torque envelope and the lag (armature and friction
change the plant, not the torque). A run with one of them set has a ``saturated [%]``
column in every table, 0.0 included (docs/metrics.md)."""


class LimitMetrics(TypedDict):
    """The limit part of :class:`RunSummary` (:func:`limit_metrics`)."""

    peak_torque_cmd: float
    saturated_fraction: float
    actuator_limits: list[str]
    velocity_limit_violations: int
    worst_velocity_ratio: float | None
    position_limit_violations: int
    worst_position_excess: float
    worst_torque_ratio: float | None


Reason = Literal["velocity", "position", "torque", "command", "torque_rate", "chatter"]
"""Why a run is infeasible, in the order :func:`feasibility` lists them."""


class Infeasibility(TypedDict):
    """One reason a real arm could not have performed the run, with its worst value.

    ``worst``: ``velocity``: max |dq_i| / velocity limit_i [-]; ``position``: the largest
    excess past a URDF position limit [rad]; ``torque``: max applied |tau_i| / URDF effort
    limit_i [-]; ``command``: max |tau_cmd,i| / the actuator's limit_i [-] (None, JSON null,
    for a non-finite command); ``torque_rate``: max_i (peak |d tau_i / dt|) / rate limit_i
    [-]; ``chatter``: :func:`chatter_hz` [1/s].
    """

    reason: Reason
    worst: float | None


class FeasibilityMetrics(TypedDict):
    """The feasibility part of :class:`RunSummary` (:func:`feasibility`).

    Every key is absent from summaries written before these metrics existed: readers use
    ``.get`` (:func:`fttpnn_pin.sim.outcome.feasible` says None for them).
    """

    chatter_hz: NotRequired[float]
    chatter_hz_max: NotRequired[float]
    chatter_cutoff_hz: NotRequired[float]
    chatter_amplitude: NotRequired[float]
    chatter_amplitude_per_joint: NotRequired[list[float]]
    chatter_amplitude_ratio: NotRequired[float]
    chatter_amplitude_max: NotRequired[float]
    command_ratio: NotRequired[float | None]
    command_time: NotRequired[float]
    command_ratio_max: NotRequired[float]
    command_time_max: NotRequired[float]
    torque_rate_ratio: NotRequired[float | None]
    torque_rate_peak: NotRequired[float]
    energy: NotRequired[float]
    feasible: NotRequired[bool]
    infeasible: NotRequired[list[Infeasibility]]


class RotationMetrics(TypedDict):
    """A pose task's orientation error (:func:`summarize`): absent for a position task.

    The position metrics of :class:`RunSummary` then cover the position coordinates only
    (metres and radians are not added up)."""

    max_abs_rot_error: NotRequired[float]
    max_abs_rot_error_after_T: NotRequired[float | None]
    max_rot_error_norm: NotRequired[float]
    max_rot_error_norm_after_T: NotRequired[float | None]
    rms_rot_error: NotRequired[float]
    rms_rot_error_after_T: NotRequired[float | None]


class NullspaceMetrics(TypedDict):
    """A redundant arm's null-space drift (:func:`summarize`; absent when n = m): the
    largest and the last |(I - J^+ J)(q - q_p)| [rad] of the run's ``nullspace_drift``."""

    nullspace_drift_max: NotRequired[float]
    nullspace_drift_final: NotRequired[float]


ENGINE_NAMES = {"compiled": "compiled (C++)", "python": "python (the reference loop)"}
"""A run's ``engine`` as the tables name it (:data:`fttpnn_pin.sim.engine.ENGINES` minus
``auto``, which is a request, not what ran)."""


class WhatRan(TypedDict):
    """What ran the run, as ``simulate``/``compare`` print it above their tables
    (:func:`what_ran`): the engine, the time model and its integrator, the control rate."""

    engine: str | None
    mode: str
    integrator: str
    control_rate: float


def what_ran(meta: Mapping[str, Any]) -> WhatRan:
    """The engine, the mode, the plant's integrator and the control rate of a run's meta.

    Args:
        meta: ``run.meta`` (an older run file's meta may lack ``engine``: None then).

    Returns:
        ``engine``: ``compiled`` or ``python``, the loop that ran (not the ``auto`` asked
        for); ``mode``: ``sampled`` or ``continuous`` (``timing.mode``); ``integrator``:
        ``RK4, 4 substeps per period`` (sampled: the plant's fixed-step RK4 between control
        instants), or the adaptive pair and its tolerances (continuous: ``DOPRI5, rtol 1e-05,
        atol 1e-08`` compiled, ``scipy RK45 (the Python reference), ...`` in Python);
        ``control_rate``: 1 / Ts [Hz].
    """
    timing = (meta.get("scenario") or {}).get("timing") or {}
    mode = str(meta.get("mode") or timing.get("mode") or "sampled")
    engine = meta.get("engine")
    if mode == "continuous":
        method = str(meta.get("method", "RK45")).split(":")[0]  # DOPRI5: its long description
        rtol, atol = meta.get("rtol", timing.get("rtol")), meta.get("atol", timing.get("atol"))
        integrator = f"{method}, rtol {float(rtol):g}, atol {float(atol):g}"
    else:
        substeps = int(meta.get("plant_substeps", timing.get("plant_substeps", 1)))
        name = str(meta.get("plant_integrator", "rk4")).upper()
        integrator = f"{name}, {substeps} substep{'' if substeps == 1 else 's'} per period"
    return WhatRan(
        engine=None if engine is None else str(engine),
        mode=mode,
        integrator=integrator,
        control_rate=1.0 / float(meta["control_period"]),
    )


class RunSummary(LimitMetrics, FeasibilityMetrics, RotationMetrics, NullspaceMetrics, WhatRan):
    """What ``summary.json`` holds for a finished run (see :func:`summarize`); the limit
    metrics come from :class:`LimitMetrics`, the feasibility verdict from
    :class:`FeasibilityMetrics` (optional keys: older summaries lack them), a pose's
    orientation error from :class:`RotationMetrics`, the engine, mode, integrator and control
    rate from :class:`WhatRan`."""

    controller: str
    band: float
    preset_time: float
    duration: float
    control_period: float
    settling_time: float | None
    max_abs_error: float
    max_abs_error_after_T: float | None
    max_error_norm: float
    max_error_norm_after_T: float | None
    rms_error: float
    rms_error_after_T: float | None
    iae: float
    peak_torque: float
    peak_torque_per_joint: list[float]
    rms_torque_per_joint: list[float]
    funnel_violations: int
    time_outside_funnel: float
    first_violation_time: float | None
    estimate_errors_after_T: EstimateErrors | None


_WORDS: dict[int, type[np.unsignedinteger[Any]]] = {2: np.uint16, 4: np.uint32}
"""The unsigned integer as wide as a row of that many bools (:func:`across`)."""


def across(ufunc: np.ufunc, values: np.ndarray) -> np.ndarray:
    """``ufunc.reduce(values, axis=1)`` of an (N, m) log, one column at a time: 10x faster
    than numpy's row by row (it pays per row; 20 ms for a 10 s run's max |e_i|, 2 ms this
    way), and the same values to the bit — a max or an or is exact, and numpy adds fewer
    than 8 terms left to right, as this does (8 and more: numpy's own pairwise order)."""
    if values.ndim != 2 or not 1 <= values.shape[1] < 8:
        return ufunc.reduce(values, axis=1)
    word = _WORDS.get(values.shape[1])
    if ufunc is np.logical_or and values.dtype == np.bool_ and values.flags.c_contiguous and word:
        # a row's bools are its bytes: some is True where the row read as one word is not 0
        return values.view(word).reshape(-1) != 0
    out = np.array(values[:, 0])
    for k in range(1, values.shape[1]):
        ufunc(out, values[:, k], out=out)
    return out


def _joint_rows(values: np.ndarray, joints: np.ndarray) -> np.ndarray:
    """Columns ``joints`` of an (N, n) log as the rows of a C-ordered (k, N) copy: an
    operation on a row is contiguous, on a column of the log strided (2-4x the time)."""
    return values.T[joints]


def _ratio_max(
    values: np.ndarray, limit: np.ndarray, columns: np.ndarray, peaks: np.ndarray | None = None
) -> float:
    """``(np.abs(values[:, columns]) / limit).max()`` [-], to the bit: for a limit > 0 the
    rounded quotient is monotone in the magnitude, so the largest quotient is the largest
    magnitude's (NaN stays NaN), without dividing every value; a joint of another limit (0,
    negative, NaN) divides its values as written.

    Args:
        values: (N, n) a log of signed values [its unit].
        limit: (k,) the limits of its columns ``columns`` [the same unit].
        columns: (n,) booleans, k of them True: the joints with a limit.
        peaks: (k,) max_k |values| of those columns, when known.
    """
    joints = np.flatnonzero(columns)
    if peaks is None:
        peaks = np.abs(_joint_rows(values, joints)).max(axis=1)
    worst = []
    for joint, peak, bound in zip(joints, peaks, limit, strict=True):
        if bound > 0:
            worst.append(float(peak / bound))
        else:
            worst.append(float((np.abs(values[:, joint]) / bound).max()))
    return _largest(worst)


def _largest(values: list[float]) -> float:
    """max of some floats as numpy's max has it: NaN when one is NaN."""
    return math.nan if any(math.isnan(v) for v in values) else max(values)


def _share(flags: np.ndarray) -> float:
    """``float(np.mean(flags))`` of (N,) booleans, N > 0, to the bit: the count is exact in
    either, and one correctly rounded division of two exact numbers (numpy's mean of bools
    casts them to floats in buffered chunks: 20 us a 1 s run)."""
    return int(np.count_nonzero(flags)) / flags.size if flags.size else float(np.mean(flags))


def rms_per_joint(tau: np.ndarray) -> np.ndarray:
    """``sqrt(mean(tau**2, axis=0))`` of an (N, n) log [its unit], to the bit, in less time.

    numpy reduces a C-ordered (N, n) array down its rows one row at a time (it pays per row:
    0.38 ms for a 1 s paper run's 20,001 x 2), which for n >= 2 is a running sum from the
    first row: ``np.add.accumulate`` down the rows makes the same sums (0.16 ms; checked to
    the bit for N up to 400,001 and n from 2 to 7). A single column, or another layout,
    numpy sums in its own (pairwise) order: it gets numpy's own call.
    """
    if tau.ndim != 2 or tau.shape[1] < 2 or tau.shape[0] == 0 or not tau.flags.c_contiguous:
        return np.sqrt(np.mean(tau**2, axis=0))
    return np.sqrt(np.add.accumulate(tau**2, axis=0)[-1] / tau.shape[0])


def _limit(meta: dict[str, Any], key: str, n: int) -> np.ndarray:
    """A per-joint limit vector from a run's meta (inf where there is none, or none saved)."""
    values = (meta.get("joint_limits") or {}).get(key)
    if not values:
        return np.full(n, np.inf if key != "lower" else -np.inf)
    absent = -np.inf if key == "lower" else np.inf
    return np.array([absent if v is None else float(v) for v in values])


def _actuator(meta: Mapping[str, Any], key: str, n: int) -> np.ndarray:
    """A per-joint value of the run's actuator chain (inf where it has none).

    From ``meta["actuator"]`` (the resolved per-joint lists the loop writes), else from the
    scenario's ``[actuator]`` (a number, a list, or ``"urdf"`` for the URDF's effort): a run
    built by hand, or one written before the loop recorded the chain.
    """
    resolved = (meta.get("actuator") or {}).get(key)
    if isinstance(resolved, list) and len(resolved) == n:
        return np.array([math.inf if v is None else float(v) for v in resolved])
    value = ((meta.get("scenario") or {}).get("actuator") or {}).get(key)
    if value == "urdf":
        return _limit(dict(meta), "effort", n)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return np.full(n, float(value))
    if isinstance(value, (list, tuple)) and len(value) == n:
        return np.array([math.inf if v is None else float(v) for v in value])
    return np.full(n, math.inf)


def _actuator_limit(meta: Mapping[str, Any], n: int) -> np.ndarray:
    """The most torque the chain lets through per joint [N m]: the least of
    ``actuator.torque_limit`` and ``actuator.stall_torque`` (inf: neither)."""
    return np.minimum(_actuator(meta, "torque_limit", n), _actuator(meta, "stall_torque", n))


def _lag(meta: Mapping[str, Any]) -> float:
    """The chain's lag a = 1 - exp(-2 pi bandwidth Ts) [-], 0 for none (as
    :func:`fttpnn_pin.sim.real_arm.realise` computes it)."""
    bandwidth = (meta.get("actuator") or {}).get("bandwidth")
    if bandwidth is None:
        bandwidth = ((meta.get("scenario") or {}).get("actuator") or {}).get("bandwidth")
    if bandwidth is None:
        return 0.0
    return -math.expm1(-2.0 * math.pi * float(bandwidth) * float(meta["control_period"]))


_ROUNDING = 4.0 * float(np.finfo(float).eps)
"""A few ulps relative: what two or three rounded operations leave [-]."""


def chain_changed(tau_cmd: np.ndarray, tau: np.ndarray, lag: float = 0.0) -> np.ndarray:
    """At which instants a limiting stage of the actuator chain (rate limit, saturation,
    speed-torque envelope) changed the command, for some joint: (N,) booleans.

    The lag is not a limit: it shapes every sample, so with a lag (``a`` > 0) the applied
    torque is compared with the lag of the command itself, ``tau[k-1] + a (tau_cmd[k] -
    tau[k-1])`` (``tau[-1]`` = 0, the chain's own formula,
    ``fttpnn_pin.sim.engine.python.actuate``), to a few ulps of the operands; without one,
    ``tau`` with ``tau_cmd`` exactly (an unchanged command passes the chain bit for bit).

    Args:
        tau_cmd: (N, n) the controller's command [N m].
        tau: (N, n) the applied torque [N m].
        lag: the chain's a = 1 - exp(-2 pi bandwidth Ts) [-], 0 for none.
    """
    if lag <= 0.0:
        return across(np.logical_or, tau_cmd != tau)
    prev = np.zeros_like(tau)
    prev[1:] = tau[:-1]
    lagged = prev + lag * (tau_cmd - prev)
    tolerance = _ROUNDING * (np.abs(prev) + np.abs(tau_cmd))
    return across(np.logical_or, np.abs(tau - lagged) > tolerance)


def limit_metrics(run: Run) -> LimitMetrics:
    """The actuator's and the URDF's joint limits against the run (docs/robustness.md).

    Returns:
        ``peak_torque_cmd`` [N m]; ``saturated_fraction``: of the instants at which a
        limiting stage (rate limit, saturation, envelope) changed the command
        (:func:`chain_changed`; a lag alone changes none) [-]; ``actuator_limits``: the keys of
        :data:`ACTUATOR_LIMITS` the run's ``[actuator]`` sets (empty for the paper's ideal
        actuator), which tell a table to show the saturated share even at 0;
        ``velocity_limit_violations`` and ``position_limit_violations``: instants with some
        joint past its URDF limit; ``worst_velocity_ratio``: max |dq_i| / limit_i (None
        without limits); the ``worst_position_excess`` past a limit [rad];
        ``worst_torque_ratio``: the largest commanded |tau_i| over the URDF effort limit
        (None without limits).
    """
    n = run.dq.shape[1]  # joints (q is nq wide with continuous joints: their cos, sin)
    tau = run.tau
    cmd = run.arrays.get("tau_cmd", tau)
    meta = run.meta
    velocity, effort = _limit(meta, "velocity", n), _limit(meta, "effort", n)
    lower, upper = _limit(meta, "lower", n), _limit(meta, "upper", n)
    finite_v, finite_e = np.isfinite(velocity), np.isfinite(effort)
    # only the joints with a limit: past no limit is never (the paper's arm has none).
    # Each joint's column as a row of its own (_joint_rows): an (N, n) log against an (n,)
    # row of limits pays per row, a strided column 2-4x a row (limit_metrics took 0.35 ms a
    # 1 s run); the same operations on the same values, and counts and maxima are exact
    joints_v = np.flatnonzero(finite_v)
    speed = np.abs(_joint_rows(run.dq, joints_v))
    limit_v = velocity[joints_v]
    fast = np.logical_or.reduce(speed > limit_v[:, None], axis=0)
    bounded = np.flatnonzero(np.isfinite(lower) | np.isfinite(upper))
    past, excess = np.zeros(run.dq.shape[0], dtype=bool), np.zeros(0)
    if bounded.size:
        # max_k max(q_k - upper, lower - q_k) is max(max q - upper, lower - min q): a
        # rounded difference is monotone in q (and NaN stays NaN); q_k - upper > 0 exactly
        # when q_k > upper (a difference is 0 only of equal numbers)
        q = _joint_rows(run.joint_angles, bounded)  # a continuous joint has no angle limit
        up, low = upper[bounded], lower[bounded]
        past = np.logical_or.reduce((q > up[:, None]) | (q < low[:, None]), axis=0)
        excess = np.maximum(q.max(axis=1) - up, low - q.min(axis=1))
    peaks = _torque_peaks(cmd)  # max_k |cmd_i|, per joint
    actuator = (meta.get("scenario") or {}).get("actuator") or {}
    return LimitMetrics(
        peak_torque_cmd=float(peaks.max()),
        saturated_fraction=0.0 if cmd is tau else _share(chain_changed(cmd, tau, _lag(meta))),
        actuator_limits=[key for key in ACTUATOR_LIMITS if actuator.get(key) is not None],
        velocity_limit_violations=int(np.count_nonzero(fast)),
        worst_velocity_ratio=_ratio_max(run.dq, limit_v, finite_v, speed.max(axis=1))
        if joints_v.size
        else None,
        position_limit_violations=int(np.count_nonzero(past)),
        worst_position_excess=float(max(excess.max(), 0.0)) if bounded.size else 0.0,
        worst_torque_ratio=_ratio_max(cmd, effort[finite_e], finite_e, peaks[finite_e])
        if finite_e.any()
        else None,
    )


CHATTER_DEADBAND = 1e-9
"""A torque within this share of the run's largest applied |tau| counts as zero for
:func:`chatter_hz` [-]: rounding, not a torque. A joint the computed torque leaves idle (a
UR5 wrist on the pose task) carries 3e-14 N m that flips sign at every sample; 1e-9 of that
run's 52 N m peak is 5e-8 N m. Relative to the run, not to a URDF's effort (the paper's URDF
says 1e5 N m, a placeholder): a real switching torque, Es sgn(r) of 0.5 N m, is 10^7 times
larger, so no verdict on a real reversal moves."""


def chatter_hz(tau: np.ndarray, duration: float, deadband: float | np.ndarray = 0.0) -> float:
    """How often the torque reverses: the most, over joints, of sign changes per second.

    A change is strictly positive to strictly negative or back; zeros are skipped (+, 0, -
    is one change, +, 0, + none), so a torque resting at 0 between two pushes the same way
    is not chatter. |tau_i| <= ``deadband`` counts as zero.

    Args:
        tau: (N, n) the applied torque at the control instants [N m].
        duration: the run's length [s].
        deadband: per joint (or one for all) [N m]; :func:`feasibility` takes
            :data:`CHATTER_DEADBAND` of the run's largest |tau|.

    Returns:
        max_i (sign changes of tau_i) / duration [1/s]; 0 for a run of no length.
    """
    if duration <= 0:
        return 0.0
    worst = 0
    limits = np.broadcast_to(np.asarray(deadband, dtype=float), tau.shape[1:])
    # a joint a row of one copy: the (N, n) sign log at once costs 3x as much (numpy pays
    # per row of n), a strided column reads the whole log; the signs dropped are the zeros
    # either way (a NaN torque keeps its NaN sign)
    for row, limit in zip(_joint_rows(tau, np.arange(tau.shape[1])), limits, strict=True):
        if limit >= 0 and not np.isnan(row).any():
            # the same signs as bytes: |tau| > limit >= 0 is tau > limit or tau < -limit
            signs = (row > limit).view(np.int8) - (row < -limit).view(np.int8)
        else:
            signs = np.sign(row[~(np.abs(row) <= limit)])
        signs = signs[signs != 0]
        worst = max(worst, int(np.count_nonzero(signs[1:] != signs[:-1])))
    return worst / duration


def torque_rate_peak(tau: np.ndarray, ts: float) -> float:
    """max over joints and periods of |tau_i[k+1] - tau_i[k]| / Ts [N m/s] (0 for one sample).

    Args:
        tau: (N, n) the applied torque [N m].
        ts: the control period [s].
    """
    if tau.shape[0] < 2:
        return 0.0
    return float(np.abs(np.diff(tau, axis=0)).max() / ts)


def energy(tau: np.ndarray, dq: np.ndarray, ts: float) -> float:
    """The motors' absolute work: sum over periods and joints of |tau_i dq_i| Ts [J].

    Per joint and absolute: a joint that brakes spends energy too (no motor regenerates into
    another here). The last sample is the run's end, no torque is held after it (as ``iae``).

    Args:
        tau: (N, n) the applied torque [N m].
        dq: (N, n) the joint velocities at the same instants [rad/s].
        ts: the control period [s].
    """
    return float(np.sum(np.abs(tau[:-1] * dq[:-1])) * ts)


def _evaluation(scenario: Mapping[str, Any], key: str, default: float) -> float:
    """``evaluation.<key>`` when the scenario sets it, else ``default``."""
    chosen = (scenario.get("evaluation") or {}).get(key)
    return default if chosen is None else float(chosen)


def chatter_limit(scenario: Mapping[str, Any]) -> float:
    """The ceiling on :func:`chatter_hz` a run is held to [1/s].

    ``evaluation.chatter_hz_max`` when the scenario sets it; else twice
    ``actuator.bandwidth`` [Hz] (a square wave at the torque loop's bandwidth; the smallest
    joint's if one per joint) when the actuator has one; else :data:`CHATTER_HZ_MAX`; in
    either case at most :data:`CHATTER_RATE_SHARE` of the control rate (a sign change every
    other period), so that a torque banging at the control rate is chatter whatever the
    drive could follow.

    Args:
        scenario: the run's scenario as a dict (``run.meta["scenario"]``).
    """
    chosen = (scenario.get("evaluation") or {}).get("chatter_hz_max")
    if chosen is not None:
        return float(chosen)
    ceiling = CHATTER_HZ_MAX
    # the actuator chain's lag (actuator.bandwidth, one number; a list is read too)
    bandwidth = (scenario.get("actuator") or {}).get("bandwidth")
    if bandwidth is not None:
        values = bandwidth if isinstance(bandwidth, (list, tuple)) else [bandwidth]
        ceiling = 2.0 * float(min(values))
    period = (scenario.get("timing") or {}).get("control_period")
    if isinstance(period, (int, float)) and period > 0:
        ceiling = min(ceiling, CHATTER_RATE_SHARE / float(period))
    return ceiling


def chatter_cutoff(scenario: Mapping[str, Any]) -> float:
    """The torque loop's bandwidth, the cutoff of :func:`chatter_amplitude` [Hz]: half
    :func:`chatter_limit` (``actuator.bandwidth``, else ``evaluation.chatter_hz_max`` / 2,
    else 1 kHz), the loop whose square wave at that bandwidth sets the rate's ceiling."""
    return 0.5 * chatter_limit(scenario)


def chatter_amplitude(tau: np.ndarray, ts: float, cutoff: float) -> np.ndarray:
    """The RMS of each joint's torque content above ``cutoff``: the chatter's size [N m].

    Per joint, the straight line through the first and the last sample is taken off and the
    last sample, then equal to the first (0), dropped: the M = N - 1 samples y are one
    period of a continuous periodic series (a torque that ends elsewhere than it started
    leaks no step into the high frequencies, and a run's duplicated end point no kink). By
    Parseval's theorem over the discrete Fourier transform Y = rfft(y) (numpy), the mean
    square of the part above the cutoff is sum_{f_k > cutoff} c_k |Y_k|^2 / M^2, f_k = k /
    (M Ts), c_k = 2 (1 at Nyquist): a brick-wall high-pass, no filter roll-off to choose. A
    square wave +-A at the Nyquist frequency gives A, a sine of amplitude A above the cutoff
    A / sqrt(2), a constant, a ramp or a slow sine 0 (to rounding). A cutoff at or above
    Nyquist (1 / (2 Ts)) leaves nothing above it: 0 (a sampled torque has no faster
    content; the loop follows every sample).

    Args:
        tau: (N, n) the applied torque at the control instants [N m], finite.
        ts: the control period [s].
        cutoff: the torque loop's bandwidth [Hz] (:func:`chatter_cutoff`).

    Returns:
        (n,) RMS above the cutoff [N m]; zeros for fewer than three samples.

    Raises:
        ValueError: a non-finite torque (a finished run has none: the guard stops it).
    """
    rows, joints = tau.shape
    if not np.all(np.isfinite(tau)):
        raise ValueError("chatter_amplitude: the torque holds non-finite values")
    if rows < 3 or not cutoff < 0.5 / ts:
        return np.zeros(joints)
    period = rows - 1
    ramp = np.arange(period) / period
    # tau[:-1] - tau[0] - outer(ramp, tau[-1] - tau[0]), a column at a time (the same
    # operations on the same values: the same bits, in a third of the time)
    detrended = np.empty((period, joints))
    for j in range(joints):
        np.subtract(tau[:-1, j], tau[0, j], out=detrended[:, j])
        detrended[:, j] -= ramp * (tau[-1, j] - tau[0, j])
    power = np.abs(np.fft.rfft(detrended, axis=0)) ** 2
    freq = np.fft.rfftfreq(period, ts)
    weight = np.where(freq > cutoff, 2.0, 0.0)
    if period % 2 == 0:  # the Nyquist bin has no mirror image
        weight[-1] *= 0.5
    return np.sqrt(weight @ power) / period


def _torque_scale(
    meta: Mapping[str, Any], tau: np.ndarray, rms: np.ndarray | None = None
) -> np.ndarray:
    """Each joint's torque limit [N m]: the least of the actuator's ``torque_limit`` and
    ``stall_torque`` and the URDF's effort; for a joint without any, the largest RMS applied
    torque over the joints (the arm's working torque: an idle joint's own RMS would make its
    rounding dither 100 %; ``rms``: :func:`rms_per_joint` of ``tau``, if computed already)."""
    n = tau.shape[1]
    limit = np.minimum(_actuator_limit(meta, n), _limit(dict(meta), "effort", n))
    working = float((rms_per_joint(tau) if rms is None else rms).max()) if tau.size else 0.0
    return np.where(np.isfinite(limit), limit, working)


def command_excess(
    tau_cmd: np.ndarray, limit: np.ndarray, ts: float, ratio_max: float
) -> tuple[float | None, float, bool]:
    """How far and how long the command went past the actuator's torque limit.

    Args:
        tau_cmd: (N, n) the controller's command [N m].
        limit: (n,) the actuator's limit per joint [N m] (inf: none).
        ts: the control period [s].
        ratio_max: the multiple of the limit counted as excess [-].

    Returns:
        (max_i max_k |tau_cmd,i| / limit_i over the limited joints [-], None without a
        limit; inf for a non-finite command), the time with some |tau_cmd,i| >
        ratio_max limit_i or a non-finite command (samples x Ts) [s], and whether some
        command is non-finite.
    """
    finite_rows = across(np.logical_and, np.isfinite(tau_cmd))
    nonfinite = not bool(finite_rows.all())
    bounded = np.flatnonzero(np.isfinite(limit))
    over = ~finite_rows
    ratio: float | None = None
    if bounded.size:
        # a column at a time (an (N, n) log against an (n,) row pays per row); a max is exact
        relative = [np.abs(tau_cmd[:, j]) / limit[j] for j in bounded]
        for column in relative:
            over |= column > ratio_max
        ratio = math.inf if nonfinite else float(np.max([column.max() for column in relative]))
    elif nonfinite:
        ratio = math.inf
    return ratio, float(np.count_nonzero(over) * ts), nonfinite


def torque_rate_excess(tau: np.ndarray, ts: float, limit: np.ndarray) -> float | None:
    """The applied torque's rate against a rate limit: max_i (max_k |tau_i[k+1] - tau_i[k]|
    / Ts) / limit_i over the joints with a limit [-] when some change exceeds limit_i Ts by
    more than rounding (a few ulps of the torques: the chain's rate limit lands on the
    limit itself); 0.0 when none does; None without a limit.

    Args:
        tau: (N, n) the applied torque [N m].
        ts: the control period [s].
        limit: (n,) per joint [N m/s] (inf: none).
    """
    bounded = np.isfinite(limit)
    if not bounded.any():
        return None
    if tau.shape[0] < 2:
        return 0.0
    column = tau[:, bounded]
    step = np.abs(np.diff(column, axis=0))
    slack = _ROUNDING * (np.abs(column[1:]) + np.abs(column[:-1]))
    if not np.any(step > limit[bounded] * ts + slack):
        return 0.0
    return float((step.max(axis=0) / ts / limit[bounded]).max())


def _worst_applied_torque_ratio(run: Run, peaks: np.ndarray | None = None) -> float | None:
    """max applied |tau_i| / URDF effort limit_i [-], None without effort limits (``peaks``:
    :func:`_torque_peaks` of the run's tau, if computed already)."""
    effort = _limit(run.meta, "effort", run.dq.shape[1])
    finite = np.isfinite(effort)
    if not finite.any():
        return None
    # a joint a row (an (N, n) log against an (n,) row pays per row); a max is exact
    return _ratio_max(run.tau, effort[finite], finite, None if peaks is None else peaks[finite])


def _torque_peaks(tau: np.ndarray) -> np.ndarray:
    """max_k |tau_i[k]| per joint of an (N, n) log, N > 0 [its unit]: (n,).

    The joints as the rows of one copy (numpy's max down the rows of (N, n) pays per row,
    and a strided column reads the whole log's memory); a max is exact: the max of these is
    the log's max |tau| (NaN stays NaN)."""
    return np.abs(_joint_rows(tau, np.arange(tau.shape[1]))).max(axis=1)


def feasibility(
    run: Run,
    limits: LimitMetrics | None = None,
    rms: np.ndarray | None = None,
    peaks: np.ndarray | None = None,
) -> FeasibilityMetrics:
    """Could a real arm have performed this run? The reasons it could not, worst values too.

    Infeasible, in this order, for ``velocity`` when some |dq_i| exceeded the URDF's velocity
    limit; ``position`` when some q_i went past a URDF position limit; ``torque`` when the
    APPLIED |tau_i| exceeded the URDF's effort limit (a saturating actuator at that limit
    passes); ``command`` when the command is non-finite, or spent more than
    ``evaluation.command_time_max`` (:data:`COMMAND_TIME_MAX`) in total above
    ``evaluation.command_ratio_max`` (:data:`COMMAND_RATIO_MAX`) times the actuator's limit
    (the least of ``actuator.torque_limit`` and ``stall_torque``; none set: no check, the
    command is then what the plant gets and ``torque`` judges it): a law run away behind
    saturation; ``torque_rate`` when some applied change exceeded the rate limit
    (``evaluation.torque_rate_max`` when set, else ``actuator.rate_limit``; none: no check)
    by more than rounding; ``chatter`` when BOTH :func:`chatter_hz` (rounding-level torques,
    under :data:`CHATTER_DEADBAND` of the run's peak, taken as zero) exceeds
    :func:`chatter_limit` AND the worst joint's :func:`chatter_amplitude` (above
    :func:`chatter_cutoff`) exceeds ``evaluation.chatter_amplitude_max``
    (:data:`CHATTER_AMPLITUDE_MAX`) times its torque limit (:func:`_torque_scale`). The URDF
    checks apply only where the URDF has the limit (the paper's arm has none).

    Args:
        run: a finished run.
        limits: its :func:`limit_metrics`, if already computed.
        rms: its applied torque's :func:`rms_per_joint` [N m], if already computed.
        peaks: its applied torque's :func:`_torque_peaks` [N m], if already computed.

    Returns:
        ``chatter_hz`` [1/s], ``chatter_hz_max`` (the ceiling applied) [1/s],
        ``chatter_cutoff_hz`` [Hz], ``chatter_amplitude`` (the worst joint's) [N m],
        ``chatter_amplitude_per_joint`` [N m], ``chatter_amplitude_ratio`` (max over joints
        of amplitude / torque scale) [-], ``chatter_amplitude_max`` (the ceiling applied)
        [-], ``command_ratio`` (:func:`command_excess`; None without an actuator limit) [-],
        ``command_time`` [s], ``command_ratio_max`` [-] and ``command_time_max`` [s] (the
        thresholds applied), ``torque_rate_ratio`` (:func:`torque_rate_excess`; None without
        a rate limit) [-], ``torque_rate_peak`` [N m/s], ``energy`` [J], ``feasible`` and
        ``infeasible`` (a list of :class:`Infeasibility`, empty when feasible).
    """
    limits = limit_metrics(run) if limits is None else limits
    meta, tau = run.meta, run.tau
    scenario = meta.get("scenario") or {}
    n = tau.shape[1]
    ts = run.control_period
    duration = float(run.t[-1] - run.t[0])
    if tau.size and peaks is None:
        peaks = _torque_peaks(tau)
    peak = float(peaks.max()) if tau.size and peaks is not None else 0.0
    chatter = chatter_hz(tau, duration, CHATTER_DEADBAND * peak)
    ceiling = chatter_limit(scenario)
    cutoff = chatter_cutoff(scenario)
    amplitude = chatter_amplitude(tau, ts, cutoff)
    scale = _torque_scale(meta, tau, rms)
    relative = np.divide(amplitude, scale, out=np.zeros(n), where=scale > 0)
    amplitude_max = _evaluation(scenario, "chatter_amplitude_max", CHATTER_AMPLITUDE_MAX)
    ratio_max = _evaluation(scenario, "command_ratio_max", COMMAND_RATIO_MAX)
    time_max = _evaluation(scenario, "command_time_max", COMMAND_TIME_MAX)
    cmd = run.arrays.get("tau_cmd", tau)
    ratio, over, nonfinite = command_excess(cmd, _actuator_limit(meta, n), ts, ratio_max)
    chosen_rate = (scenario.get("evaluation") or {}).get("torque_rate_max")
    rate_limit = (_actuator(meta, "rate_limit", n) if chosen_rate is None
                  else np.full(n, float(chosen_rate)))  # fmt: skip
    rate = torque_rate_excess(tau, ts, rate_limit)
    torque = _worst_applied_torque_ratio(run, peaks)
    reasons: list[Infeasibility] = []
    velocity = limits["worst_velocity_ratio"]
    if velocity is not None and velocity > 1:
        reasons.append(Infeasibility(reason="velocity", worst=velocity))
    if limits["worst_position_excess"] > 0:
        reasons.append(Infeasibility(reason="position", worst=limits["worst_position_excess"]))
    if torque is not None and torque > 1:
        reasons.append(Infeasibility(reason="torque", worst=torque))
    if nonfinite or over > time_max:
        reasons.append(Infeasibility(reason="command", worst=ratio))
    if rate is not None and rate > 0:
        reasons.append(Infeasibility(reason="torque_rate", worst=rate))
    worst_relative = float(relative.max()) if n else 0.0
    if chatter > ceiling and worst_relative > amplitude_max:
        reasons.append(Infeasibility(reason="chatter", worst=chatter))
    return FeasibilityMetrics(
        chatter_hz=chatter,
        chatter_hz_max=ceiling,
        chatter_cutoff_hz=cutoff,
        chatter_amplitude=float(amplitude.max()) if n else 0.0,
        chatter_amplitude_per_joint=amplitude.tolist(),
        chatter_amplitude_ratio=worst_relative,
        chatter_amplitude_max=amplitude_max,
        command_ratio=ratio,
        command_time=over,
        command_ratio_max=ratio_max,
        command_time_max=time_max,
        torque_rate_ratio=rate,
        torque_rate_peak=torque_rate_peak(tau, ts),
        energy=energy(tau, run.dq, ts),
        feasible=not reasons,
        infeasible=reasons,
    )


class Divergence(TypedDict):
    """Where and why a run stopped (see :class:`~fttpnn_pin.errors.SimulationDiverged`)."""

    time: float
    step: int
    reason: str
    hint: str


def scenario_divergence(
    scenario: Scenario, controller: str, exc: SimulationDiverged
) -> dict[str, Any]:
    """The ``summary.json`` of a run that diverged: what it was, and ``diverged``.

    A divergence is a result: in ``compare``, ``reproduce`` and studies the run's folder holds
    this summary (and no ``run.npz``); every metric is absent.
    """
    timing = scenario.timing
    return {
        "controller": controller,
        "control_period": timing.control_period,
        "plant_substeps": timing.plant_substeps,
        "duration": timing.duration,
        "preset_time": scenario.funnel.T,
        # the engine is not known here (the loop that raised chose it); the mode and rate are
        "mode": timing.mode,
        "control_rate": 1.0 / timing.control_period,
        "diverged": Divergence(time=exc.time, step=exc.step, reason=exc.reason, hint=exc.hint),
    }


def settling_time(t: np.ndarray, err_inf: np.ndarray, band: float) -> float | None:
    """First instant after which max_i |e_i| stays below ``band`` for the rest of the run.

    Args:
        t: instants [s].
        err_inf: max_i |e_i(t_k)| [m].
        band: the band [m].

    Returns:
        the settling time [s], or None when the last sample is still outside the band.
    """
    outside = np.flatnonzero(~(err_inf < band))
    if outside.size == 0:
        return float(t[0])
    last = outside[-1]
    return None if last + 1 >= t.size else float(t[last + 1])


def _estimate_errors(run: Run, after: float) -> EstimateErrors | None:
    if "Hx_hat" not in run:
        return None
    sel = run["t_model"] >= after
    if not np.any(sel):
        return None
    out: dict[str, float] = {}
    for name in ("Hx", "Cx", "gx"):
        est, true = run[f"{name}_hat"][sel], run[f"{name}_true"][sel]
        axes = tuple(range(1, est.ndim))
        num = np.sqrt(np.mean(np.sum((est - true) ** 2, axis=axes)))
        den = np.sqrt(np.mean(np.sum(true**2, axis=axes)))
        out[name] = float(num / den) if den > 0 else math.nan
    return EstimateErrors(Hx=out["Hx"], Cx=out["Cx"], gx=out["gx"])


def summarize(run: Run, band: float | None = None, preset_time: float | None = None) -> RunSummary:
    """The summary written as ``summary.json``.

    Args:
        run: a finished run.
        band: steady-state band [m]; default: the scenario's ``evaluation.band`` (0.03).
        preset_time: T [s]; default: the run's funnel T.

    Returns:
        settling time into ``band`` [s] (None if never), max_i |e_i| (per axis, the funnel's
        and the band's measure) and max ||e||_2 (Euclidean, beside the RMS) over the run and
        after T [m], RMS of ||e|| over the run and after T [m], IAE = int sum_i |e_i| dt
        [m s], peak and RMS torque per joint [N m], funnel violations (samples with e
        outside (13): count, first time [s], and count x Ts [s], which does not depend on
        the period), the networks'
        relative RMS estimate errors after T (FTTP-NN only), the limit metrics
        (:func:`limit_metrics`), the feasibility verdict (:func:`feasibility`) and what
        ran it (:func:`what_ran`: the engine, mode, integrator, control rate). A pose
        task's errors are split: the position metrics over its position coordinates [m],
        the ``*_rot_*`` ones (|log3(R_d R^T)| per coordinate, the max and the RMS of its
        norm) over the orientation [rad]; the funnel counts both. Every key's formula, norm,
        unit and window: :data:`fttpnn_pin.sim.metric_defs.METRIC_DEFS` (docs/metrics.md).
    """
    t, e_all, tau = run.t, run.e, run.tau
    pose = run.meta.get("task") == "pose"
    e = e_all[:, :3] if pose else e_all
    scenario = run.meta["scenario"]
    T = float(scenario["funnel"]["T"]) if preset_time is None else preset_time
    if band is None:
        band = float(scenario.get("evaluation", {}).get("band", BAND))
    ts = run.control_period
    err_inf = across(np.maximum, np.abs(e))
    after = t >= T
    norm2 = across(np.add, e**2)
    outside = across(np.logical_or, (e_all <= run.bound_lo) | (e_all >= run.bound_hi))
    first = float(t[np.argmax(outside)]) if outside.any() else None
    limits = limit_metrics(run)
    rms = rms_per_joint(tau)
    peaks = _torque_peaks(tau)
    rotation = _rotation_metrics(e_all[:, 3:], after) if pose else {}
    drift = run.arrays.get("nullspace_drift")
    nullspace = (
        NullspaceMetrics(nullspace_drift_max=float(np.max(drift)),
                         nullspace_drift_final=float(drift[-1]))
        if drift is not None and np.size(drift) else {}
    )  # fmt: skip
    return RunSummary(
        controller=run.controller,
        band=band,
        preset_time=T,
        duration=float(t[-1]),
        control_period=ts,
        settling_time=settling_time(t, err_inf, band),
        max_abs_error=float(err_inf.max()),
        max_abs_error_after_T=float(err_inf[after].max()) if after.any() else None,
        # the norm's max from the squares' max: sqrt is monotone, one sqrt instead of N
        max_error_norm=float(np.sqrt(norm2.max())),
        max_error_norm_after_T=float(np.sqrt(norm2[after].max())) if after.any() else None,
        rms_error=float(np.sqrt(norm2.mean())),
        rms_error_after_T=float(np.sqrt(norm2[after].mean())) if after.any() else None,
        iae=float(np.sum(np.abs(e[:-1])) * ts),
        peak_torque=float(peaks.max()),  # the applied torque (after the actuator)
        # per joint, from one copy: numpy's max down the rows of (N, n) pays per row
        peak_torque_per_joint=peaks.tolist(),
        rms_torque_per_joint=rms.tolist(),
        funnel_violations=int(outside.sum()),
        time_outside_funnel=float(outside.sum() * ts),
        first_violation_time=first,
        estimate_errors_after_T=_estimate_errors(run, T),
        **what_ran(run.meta),
        **rotation,
        **nullspace,
        **limits,
        **feasibility(run, limits, rms, peaks),
    )


def _rotation_metrics(e_rot: np.ndarray, after: np.ndarray) -> RotationMetrics:
    """The orientation error's max |e_rot,i|, max of its norm and RMS of its norm [rad],
    over the run and after T."""
    err_inf = across(np.maximum, np.abs(e_rot))
    norm2 = across(np.add, e_rot**2)
    return RotationMetrics(
        max_abs_rot_error=float(err_inf.max()),
        max_abs_rot_error_after_T=float(err_inf[after].max()) if after.any() else None,
        max_rot_error_norm=float(np.sqrt(norm2.max())),
        max_rot_error_norm_after_T=float(np.sqrt(norm2[after].max())) if after.any() else None,
        rms_rot_error=float(np.sqrt(norm2.mean())),
        rms_rot_error_after_T=float(np.sqrt(norm2[after].mean())) if after.any() else None,
    )
