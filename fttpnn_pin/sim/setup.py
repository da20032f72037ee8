"""Setting a run up: everything that can be refused is checked here, before the first step.

:func:`prepare` loads nothing it is not given (the arm comes from the scenario unless
passed), builds the funnel once, precomputes the reference (:func:`make_reference`), solves
the initial joint state (:func:`initial_state`), checks the path a real arm drives
(:func:`~fttpnn_pin.scenario.drivable.check_drivable`: reach, singularities, joint angle and
speed limits, collisions) and the initial error against (14), and starts the controller.

What depends only on a scenario's sections, not on the run's draws, is done once per process
and kept: the reference (:data:`REFERENCES` of them, read-only; each run gets a copy) and a
passed path check (:data:`PATH_CHECKS`), keyed by the exact ``repr`` of the sections they
read (so 0.0 and -0.0, or 1 and 1.0, are different keys) and by the arm object
(:func:`arm_for` keeps one per arm section). A study's runs differ in seeds, noises,
limits: in one worker, its second run of a scenario skips them (0.25-0.5 s of a 10 s paper
run's 1.6 s loop, measured 2026-12-17 on a shared 2-core Xeon). A refused check is not
kept: it is redone, and refuses again, each time.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..control.base import Controller, Reference
from ..control.funnel import Funnel, FunnelParams
from ..control.nullspace import NullSpaceTerm
from ..control.plugins import PluginAdapter
from ..control.registry import build_controller, controller_info
from ..errors import ConfigError
from ..model.arm import Arm, check_task_rank
from ..model.ik import solve_position
from ..scenario.core import Scenario
from ..scenario.drivable import check_drivable
from ..scenario.parts import Timing
from ..scenario.path_check import MIN_CONDITION
from ..scenario.resolve import arm_for
from ..scenario.trajectory import Trajectory
from .real_arm import RealArm, realise
from .recorder import Recorder

__all__ = [
    "PATH_CHECKS",
    "REFERENCES",
    "Prepared",
    "available_memory",
    "check_memory",
    "desired_orientation",
    "initial_state",
    "make_reference",
    "memory_needed",
    "nullspace_for",
    "one_lap",
    "prepare",
]

_MEMORY_SHARE = 0.8
"""A run may use at most this share of the memory available when it starts [-]."""
REFERENCES = 1
"""References a process keeps: the last (a 10 s run's 200,001 rows: 14 MB for a planar arm,
37 MB for a pose task, on top of the run's own copy); a study's runs mostly share one."""
PATH_CHECKS = 64
"""Passed path checks a process keeps (a few hundred bytes each)."""


def available_memory() -> int | None:
    """Memory available to a new allocation now [bytes] (Linux: MemAvailable), or None."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def memory_needed(scenario: Scenario, arm: Arm) -> int:
    """Bytes a run's arrays take: the reference, the per-instant logs, the model logs.

    Per control instant: t, x_d and its two derivatives, beta, beta_dot (reference); q, dq,
    tau (n each), x, dx, eps (m each) (logs); e, the two bounds (m each, built when the run
    is finished); every ``model_log_period`` the true and estimated H_x, C_x, g_x.
    """
    timing, n, m = scenario.timing, arm.n, arm.m
    rows = timing.steps + 1
    per_row = (3 + 3 * m) + (3 * n + 3 * m) + 3 * m
    model_rows = rows // timing.model_every + 1
    per_model_row = 2 * (2 * m * m + m)
    return 8 * (rows * per_row + model_rows * per_model_row)


def check_memory(scenario: Scenario, arm: Arm, runs: int = 1) -> None:
    """Refuse, before anything is allocated, runs whose arrays would not fit in memory.

    Args:
        runs: how many runs' arrays are held at once (``compare --plot`` keeps them all).

    Raises:
        ConfigError: with the memory needed, the memory available and how to shrink the run.
    """
    need = runs * memory_needed(scenario, arm)
    have = available_memory()
    if have is None or need <= _MEMORY_SHARE * have:
        return
    timing = scenario.timing
    raise ConfigError(
        f"timing.duration / timing.control_period = {timing.duration:g} s / "
        f"{timing.control_period:g} s = {timing.steps:,} control steps"
        + (f" x {runs} runs" if runs > 1 else "")
        + f" need about {need / 2**30:.3g} GiB for the run's arrays, more than the "
        f"{have / 2**30:.3g} GiB available; shorten timing.duration or lengthen "
        "timing.control_period",
        key="timing.duration",
    )


def make_reference(
    scenario: Scenario, funnel: Funnel | None = None, orientation: np.ndarray | None = None
) -> Reference:
    """Precompute x_d, its derivatives and the funnel at every control instant.

    Args:
        scenario: the run's scenario.
        funnel: the run's funnel; None builds one from ``scenario.funnel``.
        orientation: a pose task's desired orientation at the start, a rotation vector
            [rad] (:func:`desired_orientation`): x_d gains three more coordinates, held
            there or moving to a min_jerk's ``orientation_goal_rpy``
            (:meth:`~fttpnn_pin.scenario.trajectory.Trajectory.orientation`), and the funnel
            its rotational bounds.
    """
    return _reference(
        scenario.timing,
        scenario.resolved_trajectory,
        funnel or Funnel(scenario.funnel),
        orientation,
    )


def _reference(
    timing: Timing, trajectory: Trajectory, funnel: Funnel, orientation: np.ndarray | None
) -> Reference:
    """:func:`make_reference` from the sections it reads."""
    ts = timing.control_period
    t = np.arange(timing.steps + 1) * ts
    beta_rot = beta_rot_dot = None
    with np.errstate(over="ignore", invalid="ignore"):  # refused below, in one line
        xd, dxd, ddxd = trajectory.evaluate(t)
        beta, beta_dot = funnel.schedule(t)
        if orientation is not None:
            rot, omega, domega = trajectory.orientation(t, np.asarray(orientation, dtype=float))
            xd = np.column_stack([xd, rot])
            dxd = np.column_stack([dxd, omega])
            ddxd = np.column_stack([ddxd, domega])
            beta_rot, beta_rot_dot = funnel.rotational().schedule(t)
    for name, values, keys in (
        ("the reference (x_d and its derivatives)", (xd, dxd, ddxd), "trajectory.*"),
        ("the funnel (beta and its derivative)", (beta, beta_dot), "funnel.*"),
    ):
        bad = ~np.all(
            np.isfinite(np.column_stack([np.reshape(v, (t.size, -1)) for v in values])), axis=1
        )
        if bad.any():
            raise ConfigError(
                f"{name} is not finite at t = {float(t[np.argmax(bad)]):.6g} s: {keys} holds "
                "values too large or too small for floating point; bring them to the arm's scale",
                key=keys.split(".")[0],
            )
    return Reference(
        t=t, xd=xd, dxd=dxd, ddxd=ddxd, beta=beta, beta_dot=beta_dot, control_period=ts,
        beta_rot=beta_rot, beta_rot_dot=beta_rot_dot,
    )  # fmt: skip


def desired_orientation(scenario: Scenario, arm: Arm) -> np.ndarray | None:
    """A pose task's desired orientation as a rotation vector [rad] (None for a position
    task): ``trajectory.orientation_rpy``, or the tip's orientation where inverse kinematics
    puts the start position (x0, or x_d(0) on the path) from ``initial.q_guess``."""
    if not arm.pose:
        return None
    rpy = scenario.trajectory.orientation_rpy
    if rpy:
        return np.asarray(pin.log3(pin.rpy.rpyToMatrix(*map(float, rpy))), dtype=float)
    x0, _dx0 = _start(scenario, arm)
    q0 = solve_position(arm, x0, np.asarray(scenario.initial.q_guess, dtype=float))
    return arm.tip_coordinates(arm.new_data(), q0)[3:]


def _start(scenario: Scenario, arm: Arm) -> tuple[np.ndarray, np.ndarray]:
    """The start's position and velocity [m, m/s] in the position coordinates."""
    init = scenario.initial
    if len(init.x0) != len(arm.rows):
        raise ConfigError(
            f"initial.x0 has {len(init.x0)} components but the arm controls "
            f"{len(arm.rows)} position coordinates (world axes {list(arm.rows)})",
            key="initial.x0",
        )
    if init.on_path:  # start on the reference: x(0) = x_d(0), dx(0) = dx_d(0)
        xd, dxd, _ = scenario.resolved_trajectory.evaluate(np.zeros(1))
        return xd[0], dxd[0]
    return np.asarray(init.x0, dtype=float), np.asarray(init.dx0, dtype=float)


def one_lap(scenario: Scenario) -> float:
    """The reference's whole length [s]: a circle's lap (it repeats after that, 0 for a
    circle at rest), any other kind's :meth:`span
    <fttpnn_pin.scenario.trajectory.Trajectory.span>` within the run."""
    trajectory = scenario.resolved_trajectory
    if trajectory.kind is None:
        w = abs(trajectory.angular_rate or 0.0)
        return 2 * np.pi / w if w > 0 else 0.0
    return trajectory.span(scenario.timing.duration)


def initial_state(
    scenario: Scenario, arm: Arm, orientation: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The initial joint state (q0 [rad], dq0 [rad/s]) from the workspace start.

    Args:
        orientation: a pose task's desired orientation (rotation vector [rad]); the start
            holds it, at rest in rotation (None: :func:`desired_orientation`).
    """
    init = scenario.initial
    x0, dx0 = _start(scenario, arm)
    if arm.pose:
        held = desired_orientation(scenario, arm) if orientation is None else orientation
        x0 = np.concatenate([x0, np.asarray(held, dtype=float)])
        dx0 = np.concatenate([dx0, np.zeros(3)])
    q0 = solve_position(arm, x0, np.asarray(init.q_guess))
    _x, _dx, J, _Jd = arm.kinematics(arm.new_data(), q0, np.zeros(arm.n))
    sv = np.linalg.svd(J, compute_uv=False)
    if not sv[-1] > MIN_CONDITION * sv[0]:
        cond = math.inf if sv[-1] == 0 else sv[0] / sv[-1]
        raise ConfigError(
            f"initial.x0 = {x0.tolist()} puts the arm at a singularity: cond(J) = {cond:.3g} "
            f"at q0 = {np.round(arm.angles(q0), 6).tolist()} rad (at most "
            f"{1 / MIN_CONDITION:g} accepted); "
            "start away from a stretched or folded arm, or pick the other elbow with "
            "initial.q_guess",
            key="initial.x0",
        )
    # the joint speeds of least norm for a redundant arm; J dq0 = dx0 exactly either way
    dq0 = np.linalg.solve(J, dx0) if arm.n == arm.m else np.linalg.lstsq(J, dx0, rcond=None)[0]
    return q0, dq0


@dataclass(frozen=True, eq=False)
class Prepared:
    """A run ready to start: everything checked, nothing stepped.

    Attributes:
        scenario: what runs.
        controller_name: the registry name of the controller.
        arm: the arm (its model is the nominal one the controller's kinematics use).
        funnel: the run's funnel (12)-(19), built once.
        reference: x_d and beta at every control instant.
        controller: the controller, started.
        q0: the initial configuration (nq,): the joint angles [rad], a continuous joint's
            (cos, sin) (:mod:`fttpnn_pin.model.configuration`).
        dq0: initial joint velocities [rad/s] (n,).
        real: the real-arm models made concrete: the plant, limits, noises, disturbance.
        nullspace: the redundancy term of an arm with n > m (None when n = m).
    """

    scenario: Scenario
    controller_name: str
    arm: Arm
    funnel: Funnel
    reference: Reference
    controller: Controller
    q0: np.ndarray
    dq0: np.ndarray
    real: RealArm
    nullspace: NullSpaceTerm | None = None

    def new_log(self, truth: bool = True) -> Recorder:
        """The run's empty log: every control instant, the model every model_log_period
        (without ``truth``, Pinocchio's H_x, C_x, g_x only where estimates are logged beside
        them: :class:`~fttpnn_pin.sim.recorder.Recorder`)."""
        timing = self.scenario.timing
        estimates = controller_info(self.controller_name).estimates
        arm = self.arm
        return Recorder(timing.steps + 1, arm.n, arm.m, timing.model_every, estimates, arm.nq,
                        truth)  # fmt: skip


def prepare(scenario: Scenario, controller: str = "fttpnn", arm: Arm | None = None) -> Prepared:
    """Check and set up one run (see :func:`simulate` for what is refused)."""
    info = controller_info(controller)
    arm = arm or arm_for(scenario)
    whole = arm.m != arm.n or arm.pose
    if whole and scenario.timing.mode == "continuous":
        raise ConfigError(
            f'timing.mode = "continuous" runs arms with as many joints as task '
            f"coordinates on a position task; this one has {arm.n} joints and a {arm.task} "
            f'task (m = {arm.m}): use timing.mode = "sampled"',
            key="timing.mode",
        )
    if info.section == "fttpnn" and scenario.timing.mode == "continuous":
        sampled_only = scenario.fttpnn.sampled_only()  # FTTP-NN's variants (V1), (V2)
        if sampled_only:
            raise ConfigError(
                f"{' and '.join(sampled_only)} (a discretization of the sampled law) has no "
                'continuous-time form: use timing.mode = "sampled", or drop it',
                key="timing.mode",
            )
    _checked_rank(arm)
    check_memory(scenario, arm)
    real = realise(scenario, arm)
    funnel = Funnel(scenario.funnel)
    orientation = desired_orientation(scenario, arm)
    trajectory = scenario.resolved_trajectory
    ref = _own_copy(
        _kept_reference(
            repr((scenario.timing, trajectory, scenario.funnel)),
            scenario.timing,
            trajectory,
            scenario.funnel,
            None if orientation is None else orientation.tobytes(),
        )
    )
    ctrl = build_controller(
        info.name, getattr(scenario, info.section), funnel, arm, real.torque_limit
    )
    q, dq = _kept_start(scenario, arm, orientation)
    _passed_path(
        arm,
        repr(trajectory),
        trajectory,
        q.tobytes(),
        float(min(ref.t[-1], one_lap(scenario))),
        None if orientation is None else orientation.tobytes(),
        tuple(scenario.arm.locked_q),
    )
    if info.section == "fttpnn" and scenario.fttpnn.transform:
        e0 = arm.task_error(ref.xd[0], arm.tip_coordinates(arm.new_data(), q))
        funnel.check_initial(e0)
    if isinstance(ctrl, PluginAdapter):  # a plugin is told its arm (docs/your-controller.md)
        ctrl.start(ref, q, arm=arm, real=real, actuator=scenario.actuator,
                   locked_q=tuple(scenario.arm.locked_q))  # fmt: skip
    else:
        ctrl.start(ref, q)
    return Prepared(
        scenario, info.name, arm, funnel, ref, ctrl, q, dq, real, nullspace_for(scenario, arm, q)
    )


@functools.lru_cache(maxsize=REFERENCES)
def _kept_reference(
    key: str,
    timing: Timing,
    trajectory: Trajectory,
    funnel: FunnelParams,
    orientation: bytes | None,
) -> Reference:
    """:func:`make_reference` of the sections ``key`` spells (their exact repr: the cache
    also compares the sections, which take 0.0 for -0.0), made read-only: every run that
    shares them shares it."""
    held = None if orientation is None else np.frombuffer(orientation, dtype=float)
    ref = _reference(timing, trajectory, Funnel(funnel), held)
    for value in vars(ref).values():
        if isinstance(value, np.ndarray):
            value.setflags(write=False)
    return ref


def _own_copy(ref: Reference) -> Reference:
    """A writable copy of a kept reference's arrays for one run (the compiled engine takes
    writable arrays; a copy is a few ms, making them 100 ms)."""
    fields: dict[str, Any] = {
        k: np.array(v) for k, v in vars(ref).items() if isinstance(v, np.ndarray)
    }
    return dataclasses.replace(ref, **fields)


@functools.lru_cache(maxsize=PATH_CHECKS)
def _checked_rank(arm: Arm) -> None:
    """:func:`~fttpnn_pin.model.arm.check_task_rank` once per arm object (16 Jacobians:
    0.16 ms a run of a study otherwise); raises as it does (a refusal is not kept)."""
    check_task_rank(arm)


_STARTS: dict[tuple[Any, ...], tuple[np.ndarray, np.ndarray]] = {}
"""Initial states found, by arm object and the sections they depend on (:func:`_kept_start`)."""


def _kept_start(
    scenario: Scenario, arm: Arm, orientation: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`initial_state`, solved once per arm object, ``initial`` and trajectory
    sections (their exact repr) and orientation, at most :data:`PATH_CHECKS` kept: the
    inverse kinematics and the singularity check cost 0.45 ms a run of a study whose runs
    share them. A copy for each run; a refusal is not kept."""
    key = (arm, repr((scenario.initial, scenario.resolved_trajectory)),
           None if orientation is None else orientation.tobytes())  # fmt: skip
    found = _STARTS.get(key)
    if found is None:
        found = initial_state(scenario, arm, orientation)
        if len(_STARTS) >= PATH_CHECKS:
            del _STARTS[next(iter(_STARTS))]  # the oldest
        _STARTS[key] = found
    return found[0].copy(), found[1].copy()


@functools.lru_cache(maxsize=PATH_CHECKS)
def _passed_path(
    arm: Arm,
    key: str,
    trajectory: Trajectory,
    q0: bytes,
    duration: float,
    orientation: bytes | None,
    locked_q: tuple[float, ...] = (),
) -> None:
    """:func:`~fttpnn_pin.scenario.drivable.check_drivable` (reach, singularities, joint
    angle and speed limits, collisions) once per arm object, trajectory (``key``: its exact
    repr, ``trajectory.check`` with it), start and span; raises as it does (a refusal is not
    kept)."""
    held = None if orientation is None else np.frombuffer(orientation, dtype=float)
    start = np.frombuffer(q0, dtype=float)
    check_drivable(arm, trajectory, start, duration, orientation=held, locked_q=locked_q)


def nullspace_for(scenario: Scenario, arm: Arm, q0: np.ndarray) -> NullSpaceTerm | None:
    """The redundancy term of an arm with more joints than task coordinates (else None).

    Raises:
        ConfigError: ``nullspace.posture`` of the wrong length.
    """
    if arm.n == arm.m:
        return None
    params = scenario.nullspace
    angles = np.asarray(params.posture, dtype=float) if params.posture else None
    if angles is not None and angles.shape != (arm.n,):
        raise ConfigError(
            f"nullspace.posture has {angles.size} angles but the arm has {arm.n} joints "
            f"({', '.join(arm.model.names[1:])}); give one per joint, or none for q(0)",
            key="nullspace.posture",
        )
    # joint angles, as a configuration (a continuous joint's cos, sin)
    posture = np.array(q0) if angles is None else np.array(arm.configuration(angles))
    return NullSpaceTerm(params, posture, arm.model)
