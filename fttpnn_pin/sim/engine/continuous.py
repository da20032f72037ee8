"""The continuous engine, the paper's continuous-time setting: the closed loop as one ODE,
recorded on the grid; both of its implementations (compiled, Python).

``timing.mode = "continuous"``: the state is (q, dq) and the controller's own state (the
networks' 70 weights for the paper's FTTP-NN, PID's integral), the funnel (12)-(19), the
transformation and the adaptive laws (42)-(44) act in continuous time
(:meth:`~fttpnn_pin.control.base.Controller.continuous`), the plant is ``pinocchio.aba``
on the true model (its armature, the URDF's damping and the actuator's friction included).
The paper's own results come from such a model (a Simulink model
integrated by ode45 at RelTol 1e-3). The ODE's q is the n joint angles: on an arm with
continuous joints, each evaluation and the record take Pinocchio's configuration (their cos,
sin) from them.

The compiled engine (:class:`CompiledContinuous`) integrates it with the Dormand-Prince 5(4)
pair under scipy RK45's step control, error norm and dense output (src/native/engine.cpp,
``run_continuous``); the Python reference here (:class:`PythonContinuous`,
:func:`python_continuous`) is :func:`scipy.integrate.solve_ivp` with ``method="RK45"`` on the
same right-hand side. Both
record the run on the control grid t_k = k Ts (the same ``run.npz`` layout as a sampled
run); the meta says the method, the tolerances and the steps taken, rejected and evaluated.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from types import ModuleType
from typing import Any

import numpy as np
import pinocchio as pin

from ...control.base import Measurement, RefPoint
from ...control.funnel import Funnel
from ...control.measurement import measure
from ...control.registry import controller_info
from ...errors import ConfigError, SimulationDiverged
from ...model.workspace import pinocchio_workspace_dynamics
from ...scenario.core import Scenario
from ..plant import joint_damping, stage_torque, with_tip_mass
from ..recorder import Recorder
from ..setup import Prepared
from .base import LoopResult, ProgressFn, one_by_one, payload_step
from .bridge import arm_refusal, engine_divergence, native_arms, native_buffers, native_settings

__all__ = [
    "METHOD",
    "CompiledContinuous",
    "PythonContinuous",
    "native_reference",
    "plugin_refusal",
    "python_continuous",
    "reference_point",
]

METHOD = "DOPRI5: Dormand-Prince 5(4), scipy RK45's error norm, step control and dense output"


def plugin_refusal(controller: str) -> str:
    """Why the compiled continuous loop does not run controller plugin ``controller``: the
    one line of the ConfigError when it was asked for by name."""
    return (
        f"controller plugin '{controller}': the compiled continuous loop runs "
        "the package's own laws only; a plugin's continuous form runs on the Python loop: "
        "use --engine auto or python"
    )


def _mode_refusal(run: Prepared) -> str | None:
    """Why a continuous engine does not run a sampled run (None: it is continuous)."""
    mode = run.scenario.timing.mode
    if mode == "continuous":
        return None
    return f"timing.mode = {mode!r}: the continuous engine runs continuous runs only"


class CompiledContinuous:
    """The compiled continuous loop of ``module`` (:class:`~fttpnn_pin.sim.engine.base.Engine`):
    DOPRI5 in C++ on the package's own laws, one call a run (a continuous run takes a
    fraction of a second).

    Args:
        module: the compiled module (:func:`~fttpnn_pin.sim.engine.bridge.select`).
    """

    name = "compiled"

    def __init__(self, module: ModuleType) -> None:
        self.module = module

    def fits(self, run: Prepared) -> str | None:
        """None when the module integrates ``run``; else why not: a sampled run, a
        controller plugin, an arm it does not hold."""
        mode = _mode_refusal(run)
        if mode is not None:
            return mode
        if controller_info(run.controller_name).plugin is not None:
            return plugin_refusal(run.controller_name)
        return arm_refusal(self.module, run.arm)

    def run(self, run: Prepared, progress: ProgressFn | None = None) -> LoopResult:
        """Integrate the run to its end in C++ (raises :class:`SimulationDiverged`)."""
        return _native_continuous(run, self.module, progress)

    def run_batch(
        self, runs: Sequence[Prepared], threads: int = 1
    ) -> list[LoopResult | SimulationDiverged]:
        """Each run in turn in the calling thread (``threads`` is not used)."""
        return one_by_one(self, runs)


class PythonContinuous:
    """The Python reference of the continuous loop (:class:`~fttpnn_pin.sim.engine.base.Engine`):
    :func:`scipy.integrate.solve_ivp` (RK45) on the laws' continuous forms, any controller
    (a plugin's continuous form too)."""

    name = "python"

    def fits(self, run: Prepared) -> str | None:
        """None for a continuous run (it runs every one); a sampled run's reason."""
        return _mode_refusal(run)

    def run(self, run: Prepared, progress: ProgressFn | None = None) -> LoopResult:
        """Integrate the run to its end with scipy (raises :class:`SimulationDiverged`)."""
        log, info = python_continuous(run, progress)
        wall = info.pop("wall_time")
        landing = payload_step(run.scenario)
        info = {"engine": "python", **info}
        return LoopResult(log, joint_damping(run.arm), landing, wall, info)

    def run_batch(
        self, runs: Sequence[Prepared], threads: int = 1
    ) -> list[LoopResult | SimulationDiverged]:
        """Each run in turn in the calling thread (``threads`` is not used)."""
        return one_by_one(self, runs)


def reference_point(scenario: Scenario, funnel: Funnel, t: float) -> RefPoint:
    """The reference and the funnel at any time t [s] (not only on the grid; a position
    task: the continuous mode runs no pose)."""
    xd, dxd, ddxd = scenario.resolved_trajectory.evaluate(np.array([t]))
    m = xd.shape[1]
    return RefPoint(
        xd[0], dxd[0], ddxd[0], np.full(m, funnel.beta(t)), np.full(m, funnel.beta_dot(t))
    )


def _payload(scenario: Scenario) -> tuple[float, float]:
    """(mass [kg], time [s]) of the payload, or (0, inf) for none."""
    p = scenario.payload
    return (p.mass, p.time) if p.mass > 0 else (0.0, np.inf)


def python_continuous(
    run: Prepared, progress: ProgressFn | None
) -> tuple[Recorder, dict[str, Any]]:
    """The continuous loop in Python: scipy's RK45 on the reference laws.

    Returns:
        the filled logs and what the integrator did (meta entries).

    Raises:
        SimulationDiverged: a guard broke, or the integrator gave up; with the time.
    """
    from scipy.integrate import solve_ivp  # here: scipy costs a sampled or compiled run's start

    scenario, arm, ctrl = run.scenario, run.arm, run.controller
    timing, guard = scenario.timing, scenario.guard
    n, steps = arm.n, timing.steps
    grid = np.arange(steps + 1) * timing.control_period
    log = run.new_log()
    model_every = log.model_every
    kin, data, truth_data = arm.new_data(), arm.new_data(), arm.new_data()
    damping = np.array(arm.model.damping, dtype=float)
    mass, landing = _payload(scenario)
    plant_arm = dataclasses.replace(arm, model=run.real.plant)
    heavier = with_tip_mass(plant_arm, mass) if mass > 0 else None
    limit = run.real.torque_limit
    friction = run.real.friction
    evaluations = 0

    def measured(t: float, y: np.ndarray) -> Measurement:
        # y holds the joint angles: the configuration is Pinocchio's (a continuous joint's
        # cos, sin), the angles themselves on a revolute arm
        q = arm.configuration(y[:n])
        return measure(arm, kin, t, q, y[n : 2 * n], reference_point(scenario, run.funnel, t))

    def rhs_on(model: pin.Model) -> Callable[[float, np.ndarray], np.ndarray]:
        def rhs(t: float, y: np.ndarray) -> np.ndarray:
            nonlocal evaluations
            evaluations += 1
            s = measured(t, y)
            q, dq = s.q, s.dq
            tau, dstate = ctrl.continuous(s, y[2 * n :])
            held = np.clip(tau, -limit, limit)
            if friction is None:
                ddq = pin.aba(model, data, q, dq, held - damping * dq)
            else:  # the actuator's friction, as the sampled plant's stages
                ddq = pin.aba(model, data, q, dq, stage_torque(held, dq, damping, friction))
            return np.concatenate([dq, ddq, dstate])

        return rhs

    y = np.concatenate([arm.angles(run.q0), run.dq0, np.zeros(ctrl.state_size())])
    segments = [(0.0, min(landing, grid[-1]), plant_arm.model)]
    if heavier is not None and landing < grid[-1]:
        segments.append((landing, grid[-1], heavier.model))
    accepted = rejected = 0
    started = time.perf_counter()
    k = 0
    for t0, t1, model in segments:
        inside = (
            grid[(grid >= t0) & (grid <= t1)] if t0 == 0.0 else grid[(grid > t0) & (grid <= t1)]
        )
        sol = solve_ivp(
            rhs_on(model), (t0, t1), y, method="RK45", t_eval=inside, rtol=timing.rtol,
            atol=timing.atol, max_step=timing.max_step, dense_output=False,
        )  # fmt: skip
        accepted += int(sol.t.size)
        for j, t in enumerate(sol.t):
            yk = sol.y[:, j]
            s = measured(float(t), yk)
            q, dq, x, dx = s.q, s.dq, s.x, s.dx
            tau_cmd, _ = ctrl.continuous(s, yk[2 * n :])
            tau = np.clip(tau_cmd, -limit, limit)
            peak = float(np.abs(tau).max())
            finite = bool(np.all(np.isfinite(tau_cmd)))
            if not (peak <= guard.max_torque and finite):
                raise SimulationDiverged(float(t), k, guard.torque_reason(peak))
            speed = float(np.abs(dq).max())
            if not speed <= guard.max_joint_speed:
                raise SimulationDiverged(float(t), k, guard.speed_reason(speed))
            log.record(k, q, dq, tau, x, dx, ctrl, tau_cmd)
            if k % model_every == 0:
                truth_arm = heavier if heavier is not None and t >= landing else plant_arm
                truth = pinocchio_workspace_dynamics(truth_arm, truth_data, q, dq)
                log.record_model(k, truth, ctrl.estimates())
            k += 1
            if progress is not None and k % max(1, steps // 100) == 0:
                progress(k / (steps + 1))
        if sol.status != 0:
            t_fail = float(sol.t[-1]) if sol.t.size else t0
            raise SimulationDiverged(t_fail, k, f"the integrator stopped: {sol.message}")
        y = sol.y[:, -1] if sol.t.size else y
    if k != steps + 1:
        raise ConfigError("the continuous run did not reach every grid instant")  # a bug guard
    del rejected  # scipy does not report rejected steps
    return log, {
        "mode": "continuous",
        "method": "scipy RK45 (the Python reference)",
        "rtol": timing.rtol,
        "atol": timing.atol,
        "max_step": timing.max_step,
        "evaluations": evaluations,
        "wall_time": time.perf_counter() - started,
    }


def _native_continuous(
    run: Prepared, module: ModuleType, progress: ProgressFn | None
) -> LoopResult:
    """The compiled continuous loop (one call: a continuous run takes a fraction of a second)."""
    scenario = run.scenario
    timing, guard = scenario.timing, scenario.guard
    log = run.new_log()
    loop = native_settings(module, run, log)
    tol = module.Tolerances()
    tol.rtol, tol.atol, tol.max_step = timing.rtol, timing.atol, timing.max_step
    reference = native_reference(module, scenario)
    funnel = scenario.funnel
    reference.T, reference.beta0, reference.beta_inf = funnel.T, funnel.beta0, funnel.beta_inf
    reference.L1, reference.L2 = funnel.L1, funnel.L2
    payload = scenario.payload
    started = time.perf_counter()
    code, step, value, t_stop, accepted, rejected, evaluations = module.run_continuous(
        **native_arms(module, run),
        payload_time=payload.time if payload.mass > 0 else 0.0,
        reference=reference,
        loop=loop,
        tolerances=tol,
        **native_buffers(log),
        q0=run.q0,
        dq0=run.dq0,
    )
    wall = time.perf_counter() - started
    if code != 1:
        raise engine_divergence(
            code, int(step), float(value), run.reference, guard, time_at=float(t_stop)
        )
    if progress is not None:
        progress(1.0)
    return LoopResult(
        log,
        joint_damping(run.arm),
        payload_step(scenario),
        wall,
        {
            "engine": "compiled",
            "mode": "continuous",
            "method": METHOD,
            "rtol": timing.rtol,
            "atol": timing.atol,
            "max_step": timing.max_step,
            "steps_accepted": int(accepted),
            "steps_rejected": int(rejected),
            "evaluations": int(evaluations),
        },
    )


_KIND_CODES = {None: 0, "min_jerk": 1, "lissajous": 2, "waypoints": 3}
"""The compiled reference's ``kind`` of each :class:`~fttpnn_pin.scenario.Trajectory` kind
(src/native/engine.hpp: circle, min_jerk, lissajous, piecewise polynomials)."""


def native_reference(module: ModuleType, scenario: Scenario) -> Any:
    """The compiled engine's reference of time (continuous mode) for the scenario's
    trajectory, without the funnel: each kind's parameters, the waypoints' quintic pieces
    (:meth:`~fttpnn_pin.scenario.Trajectory.pieces`) as their coefficients."""
    traj = scenario.resolved_trajectory
    reference = module.CircleFunnel()
    if not hasattr(reference, "kind") and traj.kind is not None:
        raise ConfigError(
            f'the installed compiled engine predates trajectory.kind = "{traj.name}" in '
            "continuous mode: rebuild it (pip install -e .) or use --engine python",
            key="engine",
        )
    if traj.kind is not None:
        reference.kind = _KIND_CODES[traj.kind]
    if traj.kind in (None, "lissajous"):
        u, v = traj.directions()
        reference.centre, reference.u, reference.v = list(traj.centre or ()), u.tolist(), v.tolist()
    if traj.kind is None:
        reference.radius = traj.radius
        reference.rate = traj.angular_rate
        reference.phase = traj.phase
    elif traj.kind == "min_jerk":
        reference.start, reference.goal = list(traj.start or ()), list(traj.goal or ())
        reference.move_time = traj.move_time
    elif traj.kind == "lissajous":
        reference.amplitudes, reference.rates = list(traj.amplitudes or ()), list(traj.rates or ())
        reference.phases = list(traj.phases or (0.0, 0.0))
    else:
        breaks, coeffs = traj.pieces()
        reference.breaks, reference.coefficients = breaks.tolist(), coeffs.ravel().tolist()
        reference.order = coeffs.shape[0] - 1
    return reference
