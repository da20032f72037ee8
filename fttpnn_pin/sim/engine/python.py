"""The Python reference engine of the sampled-data loop: every step in Python, each law in
:mod:`fttpnn_pin.control`.

Every control period Ts the controller reads the measured (q, dq) (:class:`_Sensor`: the
delay, the encoder's quantisation, the noises), the arm's kinematics and the reference, and
returns a joint torque; the actuator chain (:func:`actuate`) turns the command into the
torque that reaches the plant, held (zero-order hold) while ``pinocchio.aba`` on the real
arm's model is integrated by fixed-step RK4 (:class:`~fttpnn_pin.sim.plant.Plant`). The
compiled sampled engine (:mod:`fttpnn_pin.sim.engine.compiled`) is tested against this loop
(tests/test_native.py: every law and every Pinocchio call on random states, and whole runs).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ...control.measurement import ReferenceRows, measure
from ...control.plugins import PluginAdapter
from ...errors import SimulationDiverged
from ...model.configuration import to_angles, to_configuration
from ...model.workspace import pinocchio_workspace_dynamics
from ..plant import Plant
from ..real_arm import RealArm
from ..setup import Prepared
from .base import LoopResult, ProgressFn, one_by_one, payload_step

__all__ = ["PythonEngine", "actuate"]


class PythonEngine:
    """The reference sampled loop (:class:`~fttpnn_pin.sim.engine.base.Engine`): any
    controller, built-in or plugin, on any arm the package loads; 10-50x slower than the
    compiled engine."""

    name = "python"

    def fits(self, run: Prepared) -> str | None:
        """None for a sampled run (it runs every one); a continuous run's reason."""
        if run.scenario.timing.mode != "sampled":
            return (
                f"timing.mode = {run.scenario.timing.mode!r}: the sampled Python loop runs "
                "sampled runs; the continuous engine runs it"
            )
        return None

    def run(self, run: Prepared, progress: ProgressFn | None = None) -> LoopResult:
        """Step the run to its end in Python (raises :class:`SimulationDiverged`)."""
        return _python_loop(run, progress)

    def run_batch(
        self, runs: Sequence[Prepared], threads: int = 1
    ) -> list[LoopResult | SimulationDiverged]:
        """Each run in turn in the calling thread (``threads`` is not used)."""
        return one_by_one(self, runs)


class _Sensor:
    """What the controller reads at t_k (Python reference of the compiled engine's measure):
    the state ``delay`` periods ago, quantised to the encoder's step, with the seeded noise.

    The encoder reads angles: on an arm with continuous joints (``model``'s q holds their
    cos, sin) the quantisation and the noise act on each joint's angle, atan2(sin, cos) for
    a continuous one, which is then put back as (cos, sin)."""

    def __init__(
        self, real: RealArm, q0: np.ndarray, dq0: np.ndarray, model: pin.Model | None = None
    ) -> None:
        self.real = real
        self.history = [(q0, dq0)] * (real.delay + 1)
        self.model = model if model is not None and model.nq != model.nv else None

    def read(self, k: int, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        real, slots = self.real, len(self.history)
        self.history[k % slots] = (q, dq)
        qm, dqm = self.history[max(k - real.delay, 0) % slots]
        turned = self.model is not None and (real.q_quantum > 0 or real.q_noise is not None)
        if turned:
            qm = to_angles(self.model, qm)
        if real.q_quantum > 0:
            qm = np.floor(qm / real.q_quantum + 0.5) * real.q_quantum
        if real.q_noise is not None:
            qm = qm + real.q_noise[k]
        if turned:
            qm = to_configuration(self.model, qm)
        if real.dq_noise is not None:
            dqm = dqm + real.dq_noise[k]
        return qm, dqm


def actuate(
    tau_cmd: np.ndarray,
    tau_prev: np.ndarray,
    k: int,
    real: RealArm,
    dt: float,
    dq: np.ndarray | None = None,
) -> np.ndarray:
    """The torque reaching the plant: the actuator chain, as the compiled engine's.

    Per joint, each stage only where it is set: (1) the command ``tau_cmd``; (2) the rate
    limit, from the second instant on: the change from ``tau_prev``, the previous APPLIED
    torque (the chain's output at t_{k-1}), is cut to rate * dt; (3) the saturation
    |tau| <= torque_limit; (4) the speed-torque envelope: driving (tau dq > 0)
    |tau| <= stall max(0, 1 - |dq| / no_load), braking |tau| <= stall; (5) the first-order
    lag tau_prev + a (u - tau_prev) (tau_prev = 0 before the first instant).

    Args:
        tau_cmd: the controller's command [N m], (n,).
        tau_prev: the torque applied over the previous period [N m] (zeros at k = 0).
        k: the control instant.
        real: the run's actuator models.
        dt: the control period [s].
        dq: the plant's TRUE joint velocity at t_k [rad/s] (the motor's physics, not the
            sensor's measurement); needed only with an envelope.
    """
    tau = tau_cmd.copy()
    step = real.rate_limit * dt
    limited = np.isfinite(step)
    if k > 0 and limited.any():
        # only a change larger than the limit is touched: an unlimited one stays bit-exact
        change = tau - tau_prev
        up, down = limited & (change > step), limited & (change < -step)
        tau[up] = tau_prev[up] + step[up]
        tau[down] = tau_prev[down] - step[down]
    finite = np.isfinite(real.torque_limit)
    tau[finite] = np.clip(tau[finite], -real.torque_limit[finite], real.torque_limit[finite])
    enveloped = np.isfinite(real.stall_torque)
    if enveloped.any():
        if dq is None:
            raise ValueError("the speed-torque envelope needs the joint velocity dq")
        for i in np.flatnonzero(enveloped):
            stall = real.stall_torque[i]
            bound = stall * max(0.0, 1.0 - abs(dq[i]) / real.no_load_speed[i])
            if not tau[i] * dq[i] > 0.0:  # braking (or at rest)
                bound = stall
            tau[i] = min(max(tau[i], -bound), bound)
    if real.lag > 0.0:
        tau = tau_prev + real.lag * (tau - tau_prev)
    return tau


def _python_loop(run: Prepared, progress: ProgressFn | None) -> LoopResult:
    """The reference loop: every step in Python, each law in :mod:`fttpnn_pin.control`."""
    scenario, arm, ref, ctrl, real = run.scenario, run.arm, run.reference, run.controller, run.real
    timing, guard = scenario.timing, scenario.guard
    steps = timing.steps
    plant = Plant(
        dataclasses.replace(arm, model=real.plant),
        ref.control_period,
        timing.plant_substeps,
        real.friction,
    )
    log = run.new_log()
    model_every = log.model_every
    kin_data, sense_data, truth_data = arm.new_data(), arm.new_data(), arm.new_data()
    report_every = max(1, steps // 100)
    payload = scenario.payload
    landing = payload_step(scenario)
    sensor = _Sensor(real, run.q0, run.dq0, arm.model) if real.sensed else None
    # a plugin's records take the rows of its own read-only copy (the compiled loop's too)
    own = ctrl.rows if isinstance(ctrl, PluginAdapter) else None
    rows = own if own is not None else ReferenceRows(ref)
    nullspace = run.nullspace
    q, dq = run.q0, run.dq0
    tau_prev = np.zeros(arm.n)
    started = time.perf_counter()
    for k in range(steps + 1):
        if k == landing:  # the plant changes; the truth logged for plots follows it
            plant.add_tip_mass(payload.mass)
        point = rows.at(k)
        s = measure(arm, kin_data, ref.t[k], q, dq, point)
        x, dx = s.x, s.dx
        if sensor is not None:  # the controller sees the measurement, the log the truth
            qm, dqm = sensor.read(k, q, dq)
            s = measure(arm, sense_data, ref.t[k], qm, dqm, point)
        tau_cmd = ctrl.torque(s)
        if nullspace is not None:  # the same redundancy term for every controller
            tau_cmd = tau_cmd + nullspace.torque(s)
        tau = actuate(tau_cmd, tau_prev, k, real, ref.control_period, dq)
        tau_prev = tau
        # The guard watches the torque reaching the plant: a saturated actuator clips a
        # runaway command, which is then a result (a lost funnel), not a divergence; a
        # non-finite command is one either way.
        peak = np.abs(tau).max()
        finite = bool(np.all(np.isfinite(tau_cmd)))
        if not (peak <= guard.max_torque and finite):
            raise SimulationDiverged(ref.t[k], k, guard.torque_reason(float(peak)))
        log.record(k, q, dq, tau, x, dx, ctrl, tau_cmd)
        if k % model_every == 0:
            try:
                truth = pinocchio_workspace_dynamics(plant.arm, truth_data, q, dq)
            except np.linalg.LinAlgError:
                raise SimulationDiverged(ref.t[k], k, "the Jacobian is singular") from None
            log.record_model(k, truth, ctrl.estimates())
        if k == steps:
            break
        held = tau if real.disturbance is None else tau + real.disturbance[k]
        q, dq = plant.hold(q, dq, held)
        speed = np.abs(dq).max()
        # A NaN anywhere in an RK4 stage reaches dq, and NaN fails every comparison.
        if not speed <= guard.max_joint_speed:
            raise SimulationDiverged(ref.t[k + 1], k + 1, guard.speed_reason(float(speed)))
        if progress is not None and k % report_every == 0:
            progress(k / steps)
    wall = time.perf_counter() - started
    if progress is not None:
        progress(1.0)
    return LoopResult(log, plant.damping, landing, wall, {"engine": "python"})
