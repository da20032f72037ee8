"""The sampled-data closed loop: a digital controller on Pinocchio forward dynamics.

Every control period Ts the controller reads (q, dq) and the arm's kinematics, returns a
joint torque, and that torque is held (zero-order hold) while the plant, ``pinocchio.aba``
on the loaded URDF, is integrated by fixed-step RK4 (:mod:`fttpnn_pin.sim.plant`). The
controller's own state (network weights, integrators) advances once per period. A
non-finite or absurd torque or joint speed stops the run with :class:`SimulationDiverged`
naming the time.

:func:`simulate` is three steps: :func:`~fttpnn_pin.sim.setup.prepare` (everything that can
be refused is checked there, before the first step), :func:`run_loop` (the step loop),
:func:`finish` (the :class:`~fttpnn_pin.sim.results.Run` and its meta). A divergence gets a
hint from :func:`~fttpnn_pin.sim.diagnosis.divergence_hint`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._version import __version__
from ..errors import SimulationDiverged
from ..model.arm import Arm
from ..model.workspace import pinocchio_workspace_dynamics
from ..scenario.core import Scenario, scenario_to_dict
from .diagnosis import divergence_hint
from .plant import Plant
from .recorder import Recorder
from .results import Run
from .setup import Prepared, prepare

__all__ = ["LoopResult", "finish", "run_loop", "run_prepared", "simulate"]

ProgressFn = Callable[[float], None]


@dataclass(frozen=True, eq=False)
class LoopResult:
    """What the step loop leaves: the logs, the plant as it ended, and the wall time [s]."""

    log: Recorder
    plant: Plant
    payload_step: int
    wall_time: float


def run_loop(run: Prepared, progress: ProgressFn | None = None) -> LoopResult:
    """Step the prepared run to its end (raises :class:`SimulationDiverged` on the way)."""
    scenario, arm, ref, ctrl = run.scenario, run.arm, run.reference, run.controller
    timing, guard = scenario.timing, scenario.guard
    steps = timing.steps
    plant = Plant(arm, ref.control_period, timing.plant_substeps)
    model_every = max(1, round(timing.model_log_period / ref.control_period))
    log = Recorder(steps + 1, arm.n, arm.m, model_every, estimates=run.controller_name == "fttpnn")
    kin_data, truth_data = arm.new_data(), arm.new_data()
    report_every = max(1, steps // 100)
    payload = scenario.payload
    payload_step = (
        int(np.ceil(payload.time / ref.control_period - 1e-9)) if payload.mass > 0 else -1
    )
    q, dq = run.q0, run.dq0
    started = time.perf_counter()
    for k in range(steps + 1):
        if k == payload_step:  # the plant changes; the truth logged for plots follows it
            plant.add_tip_mass(payload.mass)
        x, dx, J, Jdot = arm.kinematics(kin_data, q, dq)
        tau = ctrl.torque(k, q, dq, x, dx, J, Jdot)
        peak = np.abs(tau).max()
        if not peak <= guard.max_torque:  # also catches NaN
            raise SimulationDiverged(
                ref.t[k],
                k,
                f"|tau| = {peak:.3g} N m exceeds guard.max_torque = {guard.max_torque:.3g}",
            )
        log.record(k, q, dq, tau, x, dx, ctrl)
        if k % model_every == 0:
            try:
                truth = pinocchio_workspace_dynamics(plant.arm, truth_data, q, dq)
            except np.linalg.LinAlgError:
                raise SimulationDiverged(ref.t[k], k, "the Jacobian is singular") from None
            log.record_model(k, truth, ctrl.estimates())
        if k == steps:
            break
        q, dq = plant.hold(q, dq, tau)
        speed = np.abs(dq).max()
        # A NaN anywhere in an RK4 stage reaches dq, and NaN fails every comparison.
        if not speed <= guard.max_joint_speed:
            raise SimulationDiverged(
                ref.t[k + 1],
                k + 1,
                f"|dq| = {speed:.3g} rad/s exceeds guard.max_joint_speed = "
                f"{guard.max_joint_speed:.3g}",
            )
        if progress is not None and k % report_every == 0:
            progress(k / steps)
    wall = time.perf_counter() - started
    if progress is not None:
        progress(1.0)
    return LoopResult(log, plant, payload_step, wall)


def finish(run: Prepared, looped: LoopResult) -> Run:
    """The :class:`Run` of a finished loop: its arrays and the meta that reproduces it."""
    scenario, arm, ref, plant = run.scenario, run.arm, run.reference, looped.plant
    timing, payload, payload_step = scenario.timing, scenario.payload, looped.payload_step
    meta: dict[str, Any] = {
        "controller": run.controller_name,
        "control_period": ref.control_period,
        "plant_substeps": timing.plant_substeps,
        "plant_integrator": "rk4",
        "plant_joint_damping": [] if plant.damping is None else plant.damping.tolist(),
        "plant_payload": {"mass": payload.mass, "time": float(ref.t[payload_step])}
        if 0 <= payload_step <= timing.steps
        else None,
        "model_log_period": looped.log.model_every * ref.control_period,
        "urdf": str(arm.urdf_path),
        "tip_frame": arm.tip_frame,
        "gravity": arm.gravity.tolist(),
        "workspace_rows": list(arm.rows),
        "n": arm.n,
        "m": arm.m,
        "duration": float(ref.t[-1]),
        "scenario": scenario_to_dict(scenario),
        "version": __version__,
    }
    return Run(arrays=looped.log.arrays(ref, run.funnel), meta=meta, wall_time=looped.wall_time)


def simulate(
    scenario: Scenario,
    controller: str = "fttpnn",
    *,
    arm: Arm | None = None,
    progress: ProgressFn | None = None,
) -> Run:
    """Run one controller on one scenario.

    Args:
        scenario: what to run (arm, reference, funnel, gains, timing).
        controller: a name of :data:`fttpnn_pin.control.CONTROLLERS` (``fttpnn``, ``pid``,
            ``robust``, ``ctc``).
        arm: an already loaded arm (saves reloading in sweeps); default: the scenario's.
        progress: called with the completed fraction, about a hundred times a run.

    Returns:
        the :class:`Run` (``wall_time`` set); its meta holds everything to reproduce it.

    Raises:
        ConfigError: an unknown controller; the reference leaves the workspace or nears a
            singularity.
        FunnelViolationError: FTTP-NN and e(0) breaks (14).
        SimulationDiverged: non-finite or absurd torque or state, with the time.
    """
    return run_prepared(prepare(scenario, controller, arm), progress)


def run_prepared(run: Prepared, progress: ProgressFn | None = None) -> Run:
    """Step a :func:`~fttpnn_pin.sim.setup.prepare`-d run and finish it.

    Raises:
        SimulationDiverged: with a hint from what was tried (the period, gains, arm scale).
    """
    try:
        looped = run_loop(run, progress)
    except SimulationDiverged as exc:
        raise exc.with_hint(divergence_hint(run)) from None
    return finish(run, looped)
