"""The sampled-data closed loop: a digital controller on Pinocchio forward dynamics.

Every control period Ts the controller reads (q, dq) and the arm's kinematics, returns a
joint torque, and that torque is held (zero-order hold) while the plant, ``pinocchio.aba``
on the loaded URDF, is integrated by fixed-step RK4 with ``plant_substeps`` steps. The
controller's own state (network weights, integrators) advances once per period. A
non-finite or absurd torque or joint speed stops the run with :class:`SimulationDiverged`
naming the time.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numba import njit

from . import __version__
from .arm import Arm, load_arm
from .controllers import (
    CONTROLLERS,
    ComputedTorqueController,
    Controller,
    FttpnnController,
    PidController,
    Reference,
    RobustController,
)
from .errors import ConfigError, ModelError, RunFileError, SimulationDiverged
from .funnel import Funnel
from .ik import solve_position
from .path_check import check_path
from .results import Run
from .scenario import Scenario, scenario_to_dict
from .workspace import pinocchio_workspace_dynamics

__all__ = ["arm_for", "arm_from_meta", "build_controller", "make_reference", "rk4_step", "simulate"]

ProgressFn = Callable[[float], None]


def arm_for(scenario: Scenario, with_visuals: bool = False) -> Arm:
    """Load the arm a scenario names (the shipped paper arm when ``arm.urdf`` is empty)."""
    cfg = scenario.arm
    return load_arm(
        cfg.urdf or None,
        tip_frame=cfg.tip_frame or None,
        gravity=cfg.gravity or None,
        with_visuals=with_visuals,
        tip_offset=cfg.tip_offset or None,
        joints=cfg.joints or None,
        locked_q=cfg.locked_q or None,
    )


def arm_from_meta(meta: dict[str, Any], with_visuals: bool = True) -> Arm:
    """Reload the arm a saved run used, from its metadata (for replay and re-integration).

    Raises:
        RunFileError: the run's URDF is gone or no longer loads.
    """
    scenario = meta.get("scenario")
    arm_table = scenario.get("arm") if isinstance(scenario, dict) else None
    if not isinstance(arm_table, dict):
        raise RunFileError(
            "the run's meta has no scenario.arm table; it was not written by fttpnn-pin"
        )
    cfg = dict(arm_table)
    urdf = meta.get("urdf", "")
    if not Path(urdf).is_file():
        raise RunFileError(f"the run's URDF {urdf!r} is gone; restore it or re-run the simulation")
    try:
        return load_arm(
            urdf,
            tip_frame=cfg.get("tip_frame") or None,
            gravity=meta.get("gravity") or None,
            with_visuals=with_visuals,
            tip_offset=tuple(cfg.get("tip_offset") or ()) or None,
            joints=tuple(cfg.get("joints") or ()) or None,
            locked_q=tuple(cfg.get("locked_q") or ()) or None,
        )
    except ModelError as exc:
        raise RunFileError(f"the run's arm no longer loads: {exc}") from None


def build_controller(name: str, scenario: Scenario, arm: Arm) -> Controller:
    """The controller called ``name`` with the scenario's gains."""
    if name == "fttpnn":
        return FttpnnController(scenario.fttpnn, scenario.funnel)
    if name == "pid":
        return PidController(scenario.pid)
    if name == "robust":
        return RobustController(scenario.robust)
    if name == "ctc":
        return ComputedTorqueController(scenario.ctc, arm)
    raise ConfigError(f"unknown controller '{name}'; choose one of {', '.join(CONTROLLERS)}")


def make_reference(scenario: Scenario) -> Reference:
    """Precompute x_d, its derivatives and the funnel at every control instant."""
    timing = scenario.timing
    ts = timing.control_period
    t = np.arange(timing.steps + 1) * ts
    xd, dxd, ddxd = scenario.trajectory.evaluate(t)
    beta, beta_dot = Funnel(scenario.funnel).schedule(t)
    return Reference(
        t=t, xd=xd, dxd=dxd, ddxd=ddxd, beta=beta, beta_dot=beta_dot, control_period=ts
    )


@njit(cache=True)
def _stage(
    q: np.ndarray, dq: np.ndarray, v: np.ndarray, a: np.ndarray, h: float
):  # pragma: no cover
    return q + h * v, dq + h * a


@njit(cache=True)
def _combine(q, dq, v2, v3, v4, a1, a2, a3, a4, h):  # pragma: no cover
    h6 = h / 6.0
    return q + h6 * (dq + 2.0 * (v2 + v3) + v4), dq + h6 * (a1 + 2.0 * (a2 + a3) + a4)


def rk4_step(
    arm: Arm,
    data: pin.Data,
    q: np.ndarray,
    dq: np.ndarray,
    tau: np.ndarray,
    h: float,
    damping: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """One classical RK4 step [h in s] of (q, dq) under constant torque, on ``pinocchio.aba``.

    Args:
        damping: viscous joint damping [N m s/rad] (the URDF's ``<dynamics damping>``,
            which ABA itself ignores), applied as -damping * dq at every stage; None for none.

    The stage arithmetic is compiled (numba): on 2-vectors numpy's per-operation overhead
    would cost more than the four ABA calls.
    """
    model = arm.model
    h2 = 0.5 * h
    if damping is None:
        a1 = pin.aba(model, data, q, dq, tau)
        q2, v2 = _stage(q, dq, dq, a1, h2)
        a2 = pin.aba(model, data, q2, v2, tau)
        q3, v3 = _stage(q, dq, v2, a2, h2)
        a3 = pin.aba(model, data, q3, v3, tau)
        q4, v4 = _stage(q, dq, v3, a3, h)
        a4 = pin.aba(model, data, q4, v4, tau)
    else:
        a1 = pin.aba(model, data, q, dq, tau - damping * dq)
        q2, v2 = _stage(q, dq, dq, a1, h2)
        a2 = pin.aba(model, data, q2, v2, tau - damping * v2)
        q3, v3 = _stage(q, dq, v2, a2, h2)
        a3 = pin.aba(model, data, q3, v3, tau - damping * v3)
        q4, v4 = _stage(q, dq, v3, a3, h)
        a4 = pin.aba(model, data, q4, v4, tau - damping * v4)
    return _combine(q, dq, v2, v3, v4, a1, a2, a3, a4, h)


def _one_lap(scenario: Scenario) -> float:
    """Time of one lap of the reference circle [s] (it repeats after that)."""
    w = abs(scenario.trajectory.angular_rate)
    return 2 * np.pi / w if w > 0 else 0.0


def _initial_state(scenario: Scenario, arm: Arm) -> tuple[np.ndarray, np.ndarray]:
    init = scenario.initial
    if len(init.x0) != arm.m:
        raise ConfigError(
            f"initial.x0 has {len(init.x0)} components but the arm controls {arm.m} "
            f"(world axes {list(arm.rows)})",
            key="initial.x0",
        )
    q0 = solve_position(arm, np.asarray(init.x0), np.asarray(init.q_guess))
    _x, _dx, J, _Jd = arm.kinematics(arm.new_data(), q0, np.zeros(arm.n))
    dq0 = np.linalg.solve(J, np.asarray(init.dx0, dtype=float))
    return q0, dq0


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
        controller: one of ``fttpnn``, ``pid``, ``robust``, ``ctc``.
        arm: an already loaded arm (saves reloading in sweeps); default: the scenario's.
        progress: called with the completed fraction, about a hundred times a run.

    Returns:
        the :class:`Run`; its meta holds everything needed to reproduce it.

    Raises:
        FunnelViolationError: FTTP-NN and e(0) breaks (14).
        SimulationDiverged: non-finite or absurd torque or state, with the time.
    """
    arm = arm or arm_for(scenario)
    if arm.m != arm.n:
        raise ConfigError(
            f"the arm has {arm.n} joints but {arm.m} workspace coordinates; J must be square"
        )
    ref = make_reference(scenario)
    ctrl = build_controller(controller, scenario, arm)
    q, dq = _initial_state(scenario, arm)
    check_path(arm, scenario.trajectory, q, min(ref.t[-1], _one_lap(scenario)))
    funnel = Funnel(scenario.funnel)
    if controller == "fttpnn" and scenario.fttpnn.transform:
        funnel.check_initial(ref.xd[0] - arm.tip_position(arm.new_data(), q))
    ctrl.start(ref, q)

    steps = scenario.timing.steps
    n, m, ts = arm.n, arm.m, ref.control_period
    substeps = scenario.timing.plant_substeps
    h = ts / substeps
    log_every = max(1, round(scenario.timing.model_log_period / ts))
    rows = steps + 1
    log = {k: np.empty((rows, n)) for k in ("q", "dq", "tau")}
    log.update({k: np.empty((rows, m)) for k in ("x", "dx")})
    eps_log = np.empty((rows, m)) if controller == "fttpnn" else None
    k_model = np.arange(0, rows, log_every)
    model_log = {
        "Hx_true": np.empty((k_model.size, m, m)),
        "Cx_true": np.empty((k_model.size, m, m)),
        "gx_true": np.empty((k_model.size, m)),
    }
    if controller == "fttpnn":
        model_log.update(
            {
                "Hx_hat": np.empty((k_model.size, m, m)),
                "Cx_hat": np.empty((k_model.size, m, m)),
                "gx_hat": np.empty((k_model.size, m)),
            }
        )
    kin_data, plant_data, truth_data = arm.new_data(), arm.new_data(), arm.new_data()
    max_tau, max_speed = scenario.guard.max_torque, scenario.guard.max_joint_speed
    damping = np.array(arm.model.damping, dtype=float)
    damping = damping if np.any(damping) else None
    report_every = max(1, rows // 100)
    started = time.perf_counter()
    for k in range(rows):
        x, dx, J, Jdot = arm.kinematics(kin_data, q, dq)
        tau = ctrl.torque(k, q, dq, x, dx, J, Jdot)
        peak = np.abs(tau).max()
        if not peak <= max_tau:  # also catches NaN
            raise SimulationDiverged(
                ref.t[k], k, f"|tau| = {peak:.3g} N m exceeds guard.max_torque = {max_tau:.3g}"
            )
        log["q"][k], log["dq"][k], log["tau"][k], log["x"][k], log["dx"][k] = q, dq, tau, x, dx
        if eps_log is not None:
            eps_log[k] = ctrl.transformed_error()  # type: ignore[assignment]
        if k % log_every == 0:
            j = k // log_every
            try:
                truth = pinocchio_workspace_dynamics(arm, truth_data, q, dq)
            except np.linalg.LinAlgError:
                raise SimulationDiverged(ref.t[k], k, "the Jacobian is singular") from None
            for name, value in zip(("Hx_true", "Cx_true", "gx_true"), truth, strict=True):
                model_log[name][j] = value
            est = ctrl.estimates()
            if est is not None:
                for name, value in zip(("Hx_hat", "Cx_hat", "gx_hat"), est, strict=True):
                    model_log[name][j] = value
        if k == steps:
            break
        for _ in range(substeps):
            q, dq = rk4_step(arm, plant_data, q, dq, tau, h, damping)
        speed = np.abs(dq).max()
        # A NaN anywhere in an RK4 stage reaches dq, and NaN fails every comparison.
        if not speed <= max_speed:
            raise SimulationDiverged(
                ref.t[k + 1],
                k + 1,
                f"|dq| = {speed:.3g} rad/s exceeds guard.max_joint_speed = {max_speed:.3g}",
            )
        if progress is not None and k % report_every == 0:
            progress(k / steps)
    wall = time.perf_counter() - started
    if progress is not None:
        progress(1.0)

    e = ref.xd - log["x"]
    lo, hi = funnel.bounds(ref.beta)
    lo, hi = np.repeat(lo[:, None], m, axis=1), np.repeat(hi[:, None], m, axis=1)
    eps = eps_log if eps_log is not None else funnel.transform(e, ref.beta[:, None])
    arrays = {
        "t": ref.t,
        **log,
        "xd": ref.xd,
        "dxd": ref.dxd,
        "e": e,
        "bound_lo": lo,
        "bound_hi": hi,
        "eps": eps,
        "t_model": ref.t[k_model],
        **model_log,
    }
    meta = {
        "controller": controller,
        "control_period": ts,
        "plant_substeps": substeps,
        "plant_integrator": "rk4",
        "plant_joint_damping": [] if damping is None else damping.tolist(),
        "model_log_period": log_every * ts,
        "urdf": str(arm.urdf_path),
        "tip_frame": arm.tip_frame,
        "gravity": arm.gravity.tolist(),
        "workspace_rows": list(arm.rows),
        "n": n,
        "m": m,
        "duration": float(ref.t[-1]),
        "scenario": scenario_to_dict(scenario),
        "version": __version__,
    }
    run = Run(arrays=arrays, meta=meta)
    object.__setattr__(run, "wall_time", wall)
    return run
